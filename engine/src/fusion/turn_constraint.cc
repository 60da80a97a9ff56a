#include "xins/engine/fusion/turn_constraint.h"

#include <cmath>

#include "xins/engine/angles.h"
#include "xins/engine/fusion/fast_trig.h"

namespace xins::engine {
namespace {


// Yaws are finite and of any branch; beyond 1e6 rad WrapPi stops being exact.
double Wrap(double a) { return WrapPi(std::fmod(a, 2 * kPi)); }

}  // namespace

bool TurnConstraintOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  for (double a : {start_rad, settle_rad, min_turn_rad, max_snap_rad}) {
    if (!(a > 0 && a < kPi)) return fail("turn constraint angles must be in (0, pi)");
  }
  if (settle_rad > start_rad) return fail("settle_rad must be <= start_rad");
  if (max_steps < 1) return fail("max_steps must be >= 1");
  if (!(lookback_m >= 0 && lookback_m <= 20)) return fail("lookback_m must be in [0, 20]");
  return true;
}

bool TurnDetector::Add(double yaw_rad, double* turn_rad) {
  if (!std::isfinite(yaw_rad)) return false;
  const double previous = last_;
  const bool had_last = have_last_;
  last_ = yaw_rad;
  have_last_ = true;
  if (!had_last) return false;
  const double change = std::abs(Wrap(yaw_rad - previous));
  if (!turning_) {
    if (change > options_.start_rad) {
      turning_ = true;
      start_ = previous;
      turn_steps_ = 1;
    }
    return false;
  }
  ++turn_steps_;
  if (change >= options_.settle_rad && turn_steps_ < options_.max_steps) return false;
  turning_ = false;
  const double total = Wrap(yaw_rad - start_);
  if (std::abs(total) < options_.min_turn_rad) return false;
  if (turn_rad) *turn_rad = total;
  return true;
}

void TurnDetector::SaveState(StateWriter& w) const {
  w.Bool(have_last_);
  w.F64(last_);
  w.Bool(turning_);
  w.F64(start_);
  w.I32(turn_steps_);
}

bool TurnDetector::LoadState(StateReader& r) {
  bool have_last, turning;
  double last, start;
  int32_t steps;
  if (!r.Bool(&have_last) || !r.F64(&last) || !r.Bool(&turning) || !r.F64(&start) ||
      !r.I32(&steps)) {
    return false;
  }
  if (!std::isfinite(last) || !std::isfinite(start) || steps < 0) {
    return r.Fail("the turn detector's yaws or step count are invalid");
  }
  have_last_ = have_last;
  last_ = last;
  turning_ = turning;
  start_ = start;
  turn_steps_ = steps;
  return true;
}

int ConstrainTurn(const Venue& venue, const TurnConstraintOptions& options,
                  ParticleFilter* filter) {
  const std::vector<Floor>& floors = venue.floors();
  const double lookback = options.lookback_m;
  return filter->SnapHeadings(
      [&floors, lookback](int floor, double x, double y,
                          double heading) -> const std::vector<double>* {
        if (floor < 0 || floor >= static_cast<int>(floors.size())) return nullptr;
        const LandmarkIndex& index = floors[floor].landmarks;
        if (index.empty()) return nullptr;
        // Here, or where the particle was before its last steps (straight
        // back along its new heading: the turn is over).
        const Vec2 back(-std::sin(heading), -std::cos(heading));
        for (double d = 0.0; d <= lookback + 1e-9; d += 1.0) {
          const int i = index.FindAt(Vec2(x, y) + d * back);
          if (i >= 0 && !index.landmarks()[i].axes_rad.empty()) return &index.landmarks()[i].axes_rad;
        }
        return nullptr;
      },
      options.max_snap_rad);
}

}  // namespace xins::engine
