// One tracking session: everything between the sensor samples of a phone and
// its position estimates (docs/design.md "fusion/session"). The server keeps one
// SessionEngine per Track stream; xins-sim-experiment runs the same class in-process, so
// the same trace and seed give the same estimates through both.
//
// Process(batch) consumes one batch of samples. Samples are merged across
// streams in timestamp order; samples older than what was already consumed
// are dropped with a kOutOfOrder warning. The pipeline per sample:
//   accelerometer (calibrated by eq. (1) when a device calibration is known,
//   and collecting quasi-static sets to refine it) -> attitude -> VEM and
//   smooth-spike steps -> ParticleFilter::Step per detected step;
//   floor-change events -> ParticleFilter::ChangeFloor;
//   WiFi scans (and iBeacons) -> ParticleFilter::Observe. GPS and peer fixes
//   (x_signal.h) are not fed in yet: the server warns and drops them.
// The filter starts at the first WiFi scan that localises (WiFi fix on the
// floor the scan classifies) or from options.initial_position. A walk without
// WiFi (none for 10 s, or none yet) localises on its iBeacon sightings alone:
// those of 2 s become a scan once no WiFi scan came to take them.
//
// Estimates are emitted for every detected step, for every X signal, and at
// the end of every batch that advanced time (so at least once per batch).
//
// Time alignment of the position (options.align_steps): step k is detected at
// its spike t_k (the heel strike) but confirmed only min_step_interval_s later
// (steps.h), and the body covers it during [t_k, t_k + T_k], T_k the step
// period (1 / cadence). The filter (eqs. (4)-(6)) adds the whole step at once,
// so its mean P_k is where the walker is at the next strike, t_k + T_k. The
// estimate at time t is therefore
//   P_k + clamp((t - t_k) / T_k - 1, -1, kMaxLead) (P_k - P_{k-1}),
// i.e. P_{k-1} at the strike, P_k one period later, and a bounded
// continuation along the same step while the next one awaits confirmation
// (kMaxLead = 0.8 steps); more than 2.5 periods after the last step the
// walker has stopped and the estimate is P_k. P_k - P_{k-1} is the mean's
// displacement by the step itself. Only the reported position moves; the
// particles do not. The step's direction is likewise the attitude yaw over
// [t_k, confirmation] (InsStep::attitude_yaw_deg), the part of its stretch
// known when it is filtered.

// Each carries the recommended delay before the next WiFi scan (XINS
// contribution 4): short while the posterior is wide, long while it is tight.
#ifndef XINS_ENGINE_FUSION_SESSION_H_
#define XINS_ENGINE_FUSION_SESSION_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "xins/engine/fusion/particle_filter.h"
#include "xins/engine/fusion/smoother.h"
#include "xins/engine/fusion/turn_constraint.h"
#include "xins/engine/ins/calibration.h"
#include "xins/engine/ins/sensor_data.h"
#include "xins/engine/ins/warnings.h"
#include "xins/engine/map/venue.h"
#include "xins/engine/x/wifi_locate.h"
#include "xins/engine/x/wifi_types.h"
#include "xins/engine/x/x_signal.h"

namespace xins::engine {

enum class TrackMode : int {
  kFull = 1,      // INS + X signals + map constraints
  kPdrWifi = 2,   // INS + X signals, no walls
  kWifiOnly = 3,  // X signals only (each scan localised on its own)
  kPdrOnly = 4,   // INS only, from initial_position
};

// Engine-side mirror of xins.v1.SensorBatch (the server converts).
struct SensorBatchInput {
  uint64_t seq = 0;
  std::vector<Vector3Sample> accelerometer, gyroscope, magnetometer;
  bool accelerometer_uncalibrated = false;
  std::vector<RotationVectorSample> rotation_vector;
  std::vector<PressureSample> pressure;
  // WiFi scans. Each may already carry iBeacon entries (BeaconId ids).
  std::vector<WifiScan> wifi;
  // iBeacon sightings on their own (t_us, one entry each): they join the next WiFi scan
  // measured within kBeaconJoinWindowUs of them, as the survey fingerprints do.
  std::vector<WifiScan> beacons;
};

struct InitialPosition {
  int floor = 0;  // index into the venue's floors
  Vec2 position = Vec2::Zero();
  double sigma_m = 2.0;
  std::optional<double> heading_rad;
};

// How an estimate's spread becomes the uncertainty it reports, the radius of its 68% disc
// (Android's Location.getAccuracy()): r68 = sqrt((scale * spread)^2 + floor_m^2). The filter's
// cloud and a WiFi fix's spread measure what the models know, not the survey's own error,
// which is correlated along a walk and which no particle represents; the floor carries it.
// Both are chosen so that about 68% of the errors fall within r68, on held-out survey walks
// (docs/tuning.md); scale >= 0, floor_m >= 0, meters.
struct UncertaintyCalibration {
  double scale = 1.0;
  double floor_m = 0.0;
  double Radius68(double spread_m) const;
  bool IsValid(std::string* why) const;
};

// What a device's earlier sessions learnt, handed to its next session (the server keeps it in
// the store per device and device model).
struct DevicePrior {
  // The accelerometer calibration, if any, and the quasi-static sets it was fitted on
  // (calibration.h).
  std::optional<AccelCalibration> calibration;
  std::vector<CalibrationSet> calibration_sets;
  // The device model's RSSI offset, dB within +-40, and the evidence behind it (pseudo-scans,
  // >= 0; 0 = none: the estimator's own prior weight applies).
  double rssi_offset_db = 0.0;
  double rssi_offset_weight = 0.0;
  // The walker's step-length scale (steps.h StepLengthOptions::walker_scale), > 0, and the
  // evidence behind it (steps the map or WiFi constrained, >= 0; 0 = none: the model's 1.0).
  double walker_scale = 1.0;
  double walker_scale_steps = 0.0;
  bool IsValid(std::string* why) const;
};

// What a session leaves for its device's next sessions (SessionEngine::Summary), after
// FinishCalibration.
struct SessionSummary {
  // The calibration in use (the prior's, or this session's refit), and the prior's sets merged
  // with this session's; how many of them this session found; whether it refit eq. (3), and
  // that refit's residual (0 when it made none).
  std::optional<AccelCalibration> calibration;
  std::vector<CalibrationSet> calibration_sets;
  int fresh_calibration_sets = 0;
  bool calibration_refit = false;
  double calibration_residual = 0.0;
  // The RSSI offset and its evidence: the prior's weight plus the scans this session folded in.
  double rssi_offset_db = 0.0;
  double rssi_offset_weight = 0.0;
  // Steps the INS detected.
  int64_t steps = 0;
  // The walker's step-length scale pooled over sessions: the prior's and this session's (that
  // times its filter's mean per-particle scale after its last constrained step), weighted by
  // their steps; and that weight (the prior's steps plus this session's constrained ones, at
  // most kMaxWalkerScaleSteps, so that a changed gait shows within a few sessions). This
  // session's constrained steps (tracked in a mode with the map or WiFi; 0: nothing to add).
  double walker_scale = 1.0;
  double walker_scale_steps = 0.0;
  int64_t walker_scale_fresh_steps = 0;
};

struct SessionOptions {
  TrackMode mode = TrackMode::kFull;
  uint64_t seed = 1;  // The particle filter's random seed.
  ParticleFilterOptions filter;
  std::optional<InitialPosition> initial_position;
  // What the device's earlier sessions learnt. The session adds the calibration sets it finds
  // and, with refine_calibration, refits eq. (3) and applies the result from then on.
  DevicePrior device;
  bool refine_calibration = true;
  // The INS multiplies its step lengths by device.walker_scale, and the filter's per-particle
  // scales (the session's deviation from it) start with the spread
  // filter.initial_scale_sigma * sqrt(k / (k + device.walker_scale_steps)),
  // k = walker_scale_prior_steps (> 0), but at least stored_scale_sigma (a fraction of the
  // scale, >= 0; default 0.04, docs/tuning.md): a scale from one short walk is trusted less
  // than one from many. A new walker's first straight walk is where a scale error shows: the
  // filter learns it only at the first turn or wall.
  double walker_scale_prior_steps = 20.0;
  double stored_scale_sigma = 0.04;
  // Exponent on the (already tempered) WiFi likelihood in the filter's correction: > 1 trusts
  // WiFi more against the INS, < 1 less.
  double wifi_weight = 1.0;
  // How the filter's WiFi values give way where the survey is thin (x_signal.h).
  CoverageFlattening wifi_flattening = {2.0, 3.0};
  // Algorithm 2's preference for particles in WiFi-supported landmarks
  // (landmark_preference.h), in the full mode (it needs the map). Off by default: where
  // landmarks cover much of the walkable area it pulls the cloud into them (docs/tuning.md).
  bool landmark_preference = false;
  // Landmarks constrain turns (turn_constraint.h): after a turn the INS
  // detects, particles in an aisle junction are turned onto its nearest
  // corridor. In the modes with the map (full, pdr_only; not with walls off). On by
  // default (docs/tuning.md).
  bool turn_constraint = true;
  TurnConstraintOptions turn;
  // Report positions aligned to the walker's progress through the current
  // step (see the file comment); false reports the filter mean as it is.
  bool align_steps = true;
  // How often a tracking filter re-checks, against a search of every floor's heat map, that it
  // has not lost the walker (ParticleFilter::Observe's recovery hypotheses). That search is
  // the largest cost of a session on a large venue (site2's 9 floors of ~230 m x 220 m: about
  // 2 ms a scan, `xins-wifi-eval`; a quarter of xinsd's CPU under 500 real-time sessions, the
  // particle updates about half of that). A scan closer than this to the last check is applied
  // without recovery hypotheses, unless the filter's uncertainty is at least
  // recovery_check_uncertainty_m (meters); 0 checks at every scan. Seconds, [0, 3600];
  // default 8 (docs/tuning.md).
  double recovery_check_interval_s = 8.0;
  double recovery_check_uncertainty_m = 8.0;
  // That search (wifi_locate.h LocateEachFloor): the filter's hypotheses are blobs around the
  // 8 best fine points of each plausible floor (their sigma grows with the spread), on a 2 m
  // fine grid, since a hypothesis is at least 3 m wide anyway (docs/tuning.md).
  WifiLocateOptions hypothesis_search = [] {
    WifiLocateOptions o;
    o.top_k_fine = 8;
    o.fine_step_m = 2.0;
    return o;
  }();
  // A session started from a position its client knows (initial_position with sigma_m at most
  // this) makes no recovery checks while its filter lives: they exist to find a walker, and
  // from a known start what they find is the heat maps' error, a re-seed 10-20 m off and often
  // on another floor. Only a filter whose particles all hit walls (collapsed) is re-seeded.
  // Meters, >= 0; 0 keeps the checks for every session (docs/tuning.md).
  double trusted_start_sigma_m = 10.0;
  // Smoothing (smoother.h). Every filter event's moments are kept (at most
  // smoother_max_records); with smoothing_lag_s > 0 the session also emits, for each event
  // that has become smoothing_lag_s old, its estimate smoothed with everything since
  // (SessionEstimate::revised). SmoothedTrajectory() gives the whole history smoothed. The
  // lag is in seconds, [0, 60]; 0 emits no revisions.
  double smoothing_lag_s = 5.0;
  int smoother_max_records = 20000;
  // The reported uncertainty (UncertaintyCalibration): of a WiFi fix (wifi_only; the spread is
  // WifiFix::sigma_m), of the filter (the spread is FilterEstimate::uncertainty_m, the cloud's
  // RMS radius), of the filter started from a trusted position, and of the smoothed estimates
  // (the spread is smoother.h's Radius68 of the smoothed covariance).
  UncertaintyCalibration wifi_uncertainty = {2.0, 3.0};
  UncertaintyCalibration filter_uncertainty = {1.0, 6.0};
  UncertaintyCalibration trusted_start_uncertainty = {1.5, 2.0};
  UncertaintyCalibration smoothed_uncertainty = {1.5, 5.0};
  // A session with a trusted start may model WiFi's walk-correlated error with this bias
  // spread (m; ParticleFilterOptions::wifi_bias_sigma_m, replacing filter.wifi_bias_sigma_m):
  // from a known position the bias is observable. 0 (the default): off. docs/tuning.md has
  // what it gave on held-out walks and in the simulated routine.
  double trusted_start_wifi_bias_sigma_m = 0.0;

  bool IsValid(std::string* why) const;
};

enum class CalibrationStateKind : int { kUncalibrated = 1, kCollecting = 2, kCalibrated = 3 };

struct SessionEstimate {
  int64_t t_us = 0;
  int floor = 0;  // index into the venue's floors
  double floor_probability = 0.0;
  Vec2 position = Vec2::Zero();
  double heading_rad = 0.0;
  double uncertainty_m = 0.0;
  int landmark = -1;  // Index into the floor's landmarks (Algorithm 1 at position), or -1.
  int next_wifi_scan_delay_ms = 0;
  int particles = 0;
  CalibrationStateKind calibration = CalibrationStateKind::kUncalibrated;
  int calibration_sets = 0;           // The device's quasi-static sets so far.
  AccelCalibration accel_calibration;  // In use; meaningful when kCalibrated.
  // A smoothed estimate of t_us (Process's revisions, SmoothedTrajectory), not a live one;
  // position, floor and uncertainty are set, heading is 0.
  bool revised = false;
};

inline constexpr int64_t kBeaconJoinWindowUs = 2000000;
inline constexpr double kMaxWalkerScaleSteps = 2000.0;

class SessionEngine {
 public:
  // `venue` is the pinned snapshot; it must hold a WiFi model for the X modes.
  SessionEngine(std::shared_ptr<const Venue> venue, const SessionOptions& options);
  ~SessionEngine();

  // Consumes one batch; appends its live estimates to `estimates` and, when `revisions` is
  // given, the fixed-lag smoothed revisions that fell due (SessionOptions::smoothing_lag_s,
  // each marked revised) to `revisions`.
  void Process(const SensorBatchInput& batch, std::vector<SessionEstimate>* estimates,
               std::vector<Warning>* warnings,
               std::vector<SessionEstimate>* revisions = nullptr);
  // Whether Process(batch) may run the all-floor WiFi search (a scan that initialises the
  // filter, or meets a recovery check, or any scan in wifi_only): a batch that costs
  // milliseconds where the others cost tens of microseconds, which xinsd schedules apart. A
  // guess from the state before the batch (the check itself looks at the state at its scan);
  // it changes nothing in how the batch is processed.
  bool MaySearch(const SensorBatchInput& batch) const;

  const Venue& venue() const { return *venue_; }
  // End of the session's samples: a quasi-static segment still open becomes a calibration
  // set (and may refit the calibration). Call before reading the calibration for the store.
  void FinishCalibration();
  // What the session leaves for its device's next sessions (call FinishCalibration first).
  SessionSummary Summary() const;
  // The session's whole trajectory (its last smoother_max_records filter events), smoothed
  // (smoother.h), in time order, each marked revised. Empty in wifi_only (no filter) and before
  // the filter starts.
  std::vector<SessionEstimate> SmoothedTrajectory() const;

  // The session's resumable state: bytes that RestoreState takes on an engine built with the
  // same venue and options (SessionOptions; the device part may differ: what the session learnt
  // is in the state). A compact versioned binary format, little-endian, starting with a magic
  // and a format version.
  //
  // Format version 1 (state_io.h): the magic "XSES", the version (u32), the mode (u8), the
  // venue's floor count (u32), then tagged sections. They hold what decides the positions after
  // a resume:
  //  - the particle filter whole: every particle (doubles as doubles) and its random generator,
  //    so that it continues exactly as it would have (ParticleFilter::SaveState);
  //  - the device prior the session started from (walker scale and RSSI offset with their
  //    evidence: the filter's scale spread and Summary's pooling use it) and what it learnt
  //    since: the calibration in use and the quasi-static sets, the RSSI offset, the steps and
  //    the constrained steps with their mean scale;
  //  - the INS's calibration, walker scale and attitude, and each sensor stream's last sample
  //    time, so that samples older than the save are still dropped (InsPipeline::SaveState);
  //    the turn detector, the times of the last scans and recovery check, the last step's
  //    displacement and period (step alignment), and the last WiFi fix (wifi_only).
  // Not in it, restarting empty on a restore (they re-warm within a second or two of samples, so
  // the estimates right after a resume may differ a little from the saving engine's): the step
  // detector's window and pending spike (the first step after a resume starts a bout), VEM,
  // the floor-change detectors (a floor change under way at the save is not completed), the
  // attitude's sample times (the first samples after a resume do not integrate across the
  // gap), the calibrator's sample buffer, the iBeacon sightings waiting for a scan, and the
  // fixed-lag smoother's history: a resumed session's revisions and SmoothedTrajectory cover
  // what came after the resume.
  // Size: 44 bytes a particle (60 with the WiFi bias), 64 a quasi-static set, 8 a floor (the
  // last fix's floor probabilities), and about 730 more.
  std::string SaveState() const;
  // Replaces this engine's state with a saved one. False, with *error saying why, when the
  // bytes are truncated, of another format version, or do not fit this engine's venue (floor
  // count) or mode; then the engine is unchanged.
  bool RestoreState(std::string_view bytes, std::string* error);

 private:
  struct Impl;
  std::shared_ptr<const Venue> venue_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_FUSION_SESSION_H_
