#include "xins/server/session_guide.h"

#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "xins/server/route_planner.h"

namespace xins::server {

bool SessionGuide::Plan(const engine::Venue& venue, const v1::TrackEstimate& estimate,
                        std::vector<v1::TrackWarning>* warnings) {
  const v1::Estimate& e = estimate.estimate();
  const int64_t retry_us = static_cast<int64_t>(kRetryS * 1e6);
  next_try_us_ = e.t_us() > std::numeric_limits<int64_t>::max() - retry_us
                     ? std::numeric_limits<int64_t>::max()
                     : e.t_us() + retry_us;
  v1::FloorPoint at;
  at.set_floor(e.floor());
  at.set_x_m(e.x_m());
  at.set_y_m(e.y_m());
  absl::StatusOr<PlannedRoute> planned;
  auto from = FloorPointOn(venue, at, "from");
  if (!from.ok()) {
    planned = from.status();
  } else {
    planned = PlanRoute(venue, *from, destination_, accessible_, speed_mps_);
  }
  if (!planned.ok()) {
    v1::TrackWarning w;
    w.set_reason(v1::TrackWarning::REASON_NO_ROUTE);
    w.set_stream("guidance");
    w.set_batch_seq(estimate.batch_seq());
    w.set_message(absl::StrCat("no route to the destination from the estimate (", e.floor(), " ",
                               std::lround(e.x_m()), ", ", std::lround(e.y_m()), "): ",
                               planned.status().message(), "; trying again in ", kRetryS, " s"));
    warnings->push_back(std::move(w));
    return false;
  }
  guide_.emplace(std::move(planned->route), std::move(planned->instructions));
  route_ = std::move(planned->response);
  ++route_seq_;
  announce_ = true;
  return true;
}

void SessionGuide::Guide(const engine::Venue& venue, v1::TrackEstimate* estimate,
                         std::vector<v1::TrackWarning>* warnings) {
  const v1::Estimate& e = estimate->estimate();
  const engine::Floor* floor = venue.FindFloorByName(e.floor());
  if (floor == nullptr) return;
  const int f = static_cast<int>(floor - venue.floors().data());
  const engine::Vec2 p(e.x_m(), e.y_m());
  if (!guide_.has_value()) {
    if (e.t_us() < next_try_us_ || !Plan(venue, *estimate, warnings)) return;
  }
  engine::GuideState s = guide_->Update(e.t_us(), f, p, e.uncertainty_m());
  if (s.reroute && e.t_us() >= next_try_us_) {
    std::optional<engine::RouteGuide> old = std::move(guide_);
    if (Plan(venue, *estimate, warnings)) {
      rerouted_ = true;
      s = guide_->Update(e.t_us(), f, p, e.uncertainty_m());
    } else {
      guide_ = std::move(old);  // keep guiding along the old one meanwhile
    }
  }
  v1::Guidance* g = estimate->mutable_guidance();
  if (announce_) {
    *g->mutable_route() = route_;
    g->set_rerouted(rerouted_);
    announce_ = rerouted_ = false;
  }
  g->set_route_seq(route_seq_);
  g->set_distance_left_m(s.distance_left_m);
  g->set_next_instruction(s.next_instruction);
  if (s.next_instruction >= 0) {
    *g->mutable_next() = route_.instructions(s.next_instruction);
    g->set_distance_to_next_m(s.distance_to_next_m);
  }
  g->set_off_route_m(std::isfinite(s.off_route_m) ? s.off_route_m : 1e9);
  g->set_off_route(s.off_route);
  g->set_arrived(s.arrived);
}

}  // namespace xins::server
