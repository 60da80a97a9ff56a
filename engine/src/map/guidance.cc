#include "xins/engine/map/guidance.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace xins::engine {

bool GuidanceOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (!(off_route_m > 0.0 && off_route_m <= 100.0)) return fail("off_route_m must be in (0, 100]");
  if (!(sure_factor >= 0.0 && sure_factor <= 10.0)) return fail("sure_factor must be in [0, 10]");
  if (!(off_route_s >= 0.0 && off_route_s <= 60.0)) return fail("off_route_s must be in [0, 60]");
  if (!(fire_ahead_m >= 0.0 && fire_ahead_m <= 100.0)) return fail("fire_ahead_m must be in [0, 100]");
  if (!(arrive_m >= 0.0 && arrive_m <= 100.0)) return fail("arrive_m must be in [0, 100]");
  if (!(max_speed_mps > 0.0 && max_speed_mps <= 100.0)) return fail("max_speed_mps must be in (0, 100]");
  if (!(hold_back_m >= 0.0 && hold_back_m <= 100.0)) return fail("hold_back_m must be in [0, 100]");
  if (!(back_window_m >= 0.0 && back_window_m <= 1000.0)) {
    return fail("back_window_m must be in [0, 1000]");
  }
  return true;
}

RouteGuide::RouteGuide(Route route, std::vector<RouteInstruction> instructions,
                       const GuidanceOptions& options)
    : route_(std::move(route)), instructions_(std::move(instructions)), options_(options) {
  for (const RouteLeg& leg : route_.legs) {
    for (size_t k = 1; k < leg.points.size(); ++k) {
      segments_.push_back({leg.floor, leg.points[k - 1], leg.points[k], length_m_});
      length_m_ += (leg.points[k] - leg.points[k - 1]).norm();
    }
    if (leg.points.size() == 1) segments_.push_back({leg.floor, leg.points[0], leg.points[0], length_m_});
  }
}

GuideState RouteGuide::Update(int64_t t_us, int floor, const Vec2& p, double uncertainty_m) {
  GuideState s;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // The clock is the newest time seen (a session's estimates may come a little out of time
  // order: those aligned to a step carry the step's time). Differences in double: client times
  // may be anything.
  if (now_us_ == kNever) now_us_ = progress_us_ = t_us;
  now_us_ = std::max(now_us_, t_us);
  // How far ahead of the progress the walker can be by now.
  const double ahead_m = options_.off_route_m + options_.max_speed_mps *
                             (static_cast<double>(now_us_) - static_cast<double>(progress_us_)) / 1e6;
  double nearest = kInf;      // to any segment on this floor
  double best = kInf, best_along = along_m_;  // within the window
  for (const Segment& seg : segments_) {
    if (seg.floor != floor) continue;
    const Vec2 q = ClosestPointOnSegment(p, seg.a, seg.b);
    const double d = (q - p).norm();
    const double along = seg.at_m + (q - seg.a).norm();
    nearest = std::min(nearest, d);
    if (along < along_m_ - options_.back_window_m || along > along_m_ + ahead_m) continue;
    if (d < best - 1e-9 || (d <= best + 1e-9 && along > best_along)) best = d, best_along = along;
  }
  // Only an estimate near the route moves the progress (one off it says nothing of it), and
  // noise near a corner moves the projection back and forth: small steps back are held.
  if (best <= options_.off_route_m) {
    progress_us_ = now_us_;
    if (!(best_along < along_m_ && along_m_ - best_along < options_.hold_back_m)) {
      along_m_ = best_along;
    }
  }
  // Arrived: near the goal, and near it along the route too (not beside it through a wall).
  const bool on_last_floor = !route_.legs.empty() && route_.legs.back().floor == floor;
  if (!route_.legs.empty() && !route_.legs.back().points.empty() && on_last_floor &&
      (p - route_.legs.back().points.back()).norm() <= options_.arrive_m &&
      length_m_ - along_m_ <= options_.arrive_m + options_.off_route_m) {
    arrived_ = true;
  }
  while (fired_ < static_cast<int>(instructions_.size()) &&
         instructions_[fired_].at_m <= along_m_ + options_.fire_ahead_m) {
    ++fired_;
  }
  if (!instructions_.empty() && fired_ == static_cast<int>(instructions_.size())) arrived_ = true;
  if (arrived_) fired_ = static_cast<int>(instructions_.size());
  s.along_m = along_m_;
  s.distance_left_m = arrived_ ? 0.0 : std::max(0.0, length_m_ - along_m_);
  s.arrived = arrived_;
  if (fired_ < static_cast<int>(instructions_.size())) {
    s.next_instruction = fired_;
    s.distance_to_next_m = std::max(0.0, instructions_[fired_].at_m - along_m_);
  }
  s.off_route_m = nearest;
  const double u = std::isfinite(uncertainty_m) ? std::max(0.0, uncertainty_m) : kInf;
  s.off_route = !arrived_ && nearest > options_.off_route_m && nearest > options_.sure_factor * u;
  // Back within off_route_m of the route, the walker is on it again; an estimate off it but
  // not sure of it stops nothing.
  if (nearest <= options_.off_route_m || arrived_) {
    off_since_us_ = kNever;
  } else if (s.off_route) {
    if (off_since_us_ == kNever) off_since_us_ = now_us_;
    s.reroute = static_cast<double>(now_us_) - static_cast<double>(off_since_us_) >=
                options_.off_route_s * 1e6;
  }
  return s;
}

}  // namespace xins::engine
