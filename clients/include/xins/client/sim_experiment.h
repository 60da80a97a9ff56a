// The paper's localisation experiment in simulation (XINS "Evaluation of
// Localization using XINS"): the 5.35 m x 13.35 m rectangle walked clockwise
// and counterclockwise from its south-west corner, with the phone in a static
// hand, a swinging hand and a front trouser pocket; INS-only tracking against
// the particle filter (the paper's Fig. 8, red against blue).
//
// Everything runs in-process, with no server:
//   venue   the simulator's venue (xins/sim/venue.h) as the map store would
//           publish it: each floor's GeoJSON imported (mapstore BuildVenue),
//           WiFi heat maps built (mapstore BuildModels) from the fingerprints
//           of `survey_walks` simulated survey walks (static hand, two laps,
//           alternating direction, seeds 101, 102, ...; the same walks
//           `make run` surveys the demo venue with), positioned as
//           xins-survey import-ilc positions them (client/survey.h).
//   run     one simulated walk (known truth) streamed through an
//           engine::SessionEngine in 200 ms batches, as xins-replay streams a
//           trace (the calibrated gyroscope and magnetometer streams, the
//           accelerometer as recorded, rotation vector, barometer, WiFi; no
//           floor, no waypoints).
//   modes   `full` starts from the first WiFi scan like a live session;
//           `pdr_only` starts at the true start position
//           (TrackOptions.initial_position, sigma 0.3 m, no heading), run
//           twice: without walls (INS-only, the paper's red line) and with
//           them (pdr_only as xinsd runs it: INS + map constraints); and
//           `full` once more from the true start (the paper's walker starts
//           at the known south-west corner).
// Error: every estimate against the truth position at its time (linear
// interpolation between the 50 Hz truth samples), from the first estimate to
// the end of the recording: RMS, mean and max; also the mean over the
// trace's waypoints (the ILC metric xins-replay prints, same floor).
//
// Deterministic: fixed simulator and filter seeds.
#ifndef XINS_CLIENT_SIM_EXPERIMENT_H_
#define XINS_CLIENT_SIM_EXPERIMENT_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "xins/engine/fusion/session.h"
#include "xins/engine/map/venue.h"
#include "xins/sim/motion.h"
#include "xins/sim/sensors.h"
#include "xins/sim/venue.h"

namespace xins::client {

struct SimVenueOptions {
  int survey_walks = 6;
  uint64_t first_survey_seed = 101;
  int survey_laps = 2;
};

struct SimExperimentVenue {
  sim::Venue sim;                               // Truth geometry and APs.
  std::shared_ptr<const engine::Venue> engine;  // What sessions pin.
  int64_t fingerprints = 0;
};

absl::StatusOr<SimExperimentVenue> BuildSimExperimentVenue(const SimVenueOptions& options);

struct SimRunOptions {
  uint64_t seed = 7;  // Walk, device and sensor seed (xins-sim walk --seed).
  sim::Placement placement = sim::Placement::kStaticHand;
  sim::Direction direction = sim::Direction::kClockwise;
  int laps = 2;
  uint64_t filter_seed = 7;
  int batch_ms = 200;
  engine::ParticleFilterOptions filter;  // Defaults = what xinsd uses.
  double pdr_initial_sigma_m = 0.3;
  // The walker's step-length scale from an earlier session, and its steps
  // (engine::SessionOptions::walker_scale; 0 steps: none, a new walker).
  double walker_scale = 1.0;
  double walker_scale_steps = 0;
};

struct TrackPoint {
  int64_t t_us = 0;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
};

struct ModeResult {
  engine::TrackMode mode = engine::TrackMode::kFull;
  std::vector<TrackPoint> estimates;
  int estimates_scored = 0;
  double rms_m = 0, mean_m = 0, max_m = 0;
  double waypoint_mean_m = 0;
  double final_error_m = 0;
  int64_t steps_detected = 0;
  // What the session would store for the walker (SessionEngine::walker_scale).
  double walker_scale = 1.0;
  double walker_scale_steps = 0;
};

// INS against the truth, per detected step (diagnostics).
struct InsDiagnostics {
  int truth_steps = 0;
  int detected_steps = 0;
  double truth_mean_step_m = 0;   // Walked distance / truth steps.
  double mean_step_length_m = 0;  // Mean of the INS step lengths.
  // Walking-direction errors (deg) against the true heading at the step:
  // the attitude's pointing heading (signed mean and RMS, wrapped to
  // +-180), and VEM's axis (RMS mod 180, only where VEM is valid).
  double attitude_mean_deg = 0, attitude_rms_deg = 0;
  double vem_axis_rms_deg = 0;
  double vem_valid_fraction = 0;
  double vem_mean_linearity = 0;
  // Mean time from the last true heel strike to each detected step, as a
  // fraction of the step period (0: at the strike; 0.5: mid-step).
  double step_phase = 0;
};

struct SimRunResult {
  SimRunOptions options;
  sim::WalkTruth truth;
  ModeResult full;
  ModeResult full_known_start;  // full, from the true start (as pdr_only).
  ModeResult ins_only;  // pdr_only, walls off.
  ModeResult pdr_map;   // pdr_only, walls on (as xinsd).
  // The same walker returning: its earlier session (the same walker, device
  // and seed walking the routine the other way round, `full` from WiFi) left
  // its step-length scale in the store (`earlier`), and this walk's `full`
  // and `full` from the true start begin from it.
  ModeResult earlier;
  ModeResult returning_full;
  ModeResult returning_known_start;
  InsDiagnostics ins;
};

// Simulates the walk and runs it in `full` and `pdr_only` mode, and the
// returning walker's sessions (SimRunResult::earlier).
SimRunResult RunSimExperiment(const SimExperimentVenue& venue, const SimRunOptions& options);

// One mode only (the recording as SimulateSensors made it); `use_walls` false
// turns the map constraints off (options.filter.use_walls); `known_start`
// gives the true start position (always for pdr_only).
ModeResult RunSessionOnRecording(const SimExperimentVenue& venue, const sim::WalkTruth& truth,
                                 const sim::SimRecording& recording, engine::TrackMode mode,
                                 const SimRunOptions& options, bool use_walls = true,
                                 bool known_start = false);

// The recording of a walk as xins-sim walk makes it (device errors from the seed).
sim::SimRecording SimulateRecording(const sim::Venue& venue, const sim::WalkTruth& truth,
                                    uint64_t seed);

InsDiagnostics DiagnoseIns(const sim::WalkTruth& truth, const sim::SimRecording& recording);

// Truth position (x, y) at t_us, linearly interpolated (clamped at the ends).
Eigen::Vector2d TruthPositionAt(const sim::WalkTruth& truth, int64_t t_us);

}  // namespace xins::client

#endif  // XINS_CLIENT_SIM_EXPERIMENT_H_
