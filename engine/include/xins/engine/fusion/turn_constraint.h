// Landmarks constrain turns (XINS "X Signals and Landmark Detection": "around
// a landmark, XINS can conduct joint inference with X and INS signals. For
// instance, a turn can be determined to be 90 deg to the left even though INS
// reports it to be a 80 deg because the landmark provides such a navigation
// constraint").
//
// TurnDetector finds the turns in the per-step walking yaw (the attitude
// yaw the filter steps with): a turn starts at a step whose yaw differs from
// the previous step's by more than start_rad and ends at the first step that
// differs by less than settle_rad (or after max_steps steps); it is reported
// at that step when the yaw changed by at least min_turn_rad since the step
// before it started. Gyroscope turns are right in shape but a few degrees off
// in size (scale error, bias, the circular mean over a step); that error
// stays in every later heading.
//
// ConstrainTurn then applies the landmark's constraint to the cloud: each
// particle standing in an aisle junction (map/landmarks.h, axes_rad: the
// corridors leaving it), or just out of one (lookback_m), whose walking
// direction is within max_snap_rad of one of those corridors is turned onto it
// (ParticleFilter::SnapHeadings changes its phone-to-walking offset, so the
// correction lasts). Particles elsewhere, or heading nowhere near a corridor,
// keep theirs: the map, not the INS, decides where a turn can be rounded.
// Junctions are the only landmarks with a shape to give; a door or stairs
// constrains nothing here.
#ifndef XINS_ENGINE_FUSION_TURN_CONSTRAINT_H_
#define XINS_ENGINE_FUSION_TURN_CONSTRAINT_H_

#include <string>

#include "xins/engine/fusion/particle_filter.h"
#include "xins/engine/map/venue.h"
#include "xins/engine/state_io.h"

namespace xins::engine {

struct TurnConstraintOptions {
  double start_rad = 0.2;       // ~11 deg in one step starts a turn.
  double settle_rad = 0.1;      // ~6 deg in one step ends it.
  int max_steps = 8;            // A turn longer than this ends anyway.
  double min_turn_rad = 0.785;  // 45 deg: smaller changes are not turns.
  double max_snap_rad = 0.35;   // 20 deg: the most a turn is corrected.
  // A turn is reported a step or two after the walker left the junction: a
  // particle counts as in one if it is, or if a point up to lookback_m behind
  // it along its new heading is (checked every metre).
  double lookback_m = 2.0;
  bool IsValid(std::string* why) const;
};

class TurnDetector {
 public:
  explicit TurnDetector(const TurnConstraintOptions& options = {}) : options_(options) {}
  // One step's walking yaw (rad, any branch). True when a turn ended at this
  // step; *turn_rad (optional) gets its signed size (clockwise positive).
  bool Add(double yaw_rad, double* turn_rad = nullptr);
  bool turning() const { return turning_; }
  // The detector's state (state_io.h): the last yaw and the turn under way, if any.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);

 private:
  TurnConstraintOptions options_;
  bool have_last_ = false;
  double last_ = 0.0;
  bool turning_ = false;
  double start_ = 0.0;  // Yaw before the turn's first step.
  int turn_steps_ = 0;
};

// Snaps the particles standing in aisle junctions of `venue` (see the file
// comment). Returns how many moved.
int ConstrainTurn(const Venue& venue, const TurnConstraintOptions& options,
                  ParticleFilter* filter);

}  // namespace xins::engine

#endif  // XINS_ENGINE_FUSION_TURN_CONSTRAINT_H_
