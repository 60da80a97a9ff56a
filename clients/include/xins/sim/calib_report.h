// The logic of the xins-calib tool, as a library so that tests call it
// directly (the tool's main only reads the trace and prints). Pure engine
// code (no I/O), which is why it lives in xins_sim beside the simulator that
// produces its test recordings.
//
// `accel` (XINS "Accelerometer Calibration", the pipeline of
// engine/ins/calibration.h):
//  1. The averaging window T. Either given (AccelReportOptions::window_s),
//     or from the Allan variance (eq. 2) of a static recording
//     (allan_samples, e.g. `xins-calib accel TRACE --allan STATIC_TRACE`),
//     or from the trace itself: its longest quasi-static segment, when that
//     is long enough for Allan points up to the window rule's max_window_s
//     (with min_clusters = 9: 9 x 15 s = 135 s). Otherwise the paper's
//     value, 6 s ("the Nexus-S requires the phone to be stationary for at
//     least 6 seconds"), reported as window_source "default".
//  2. Quasi-static sets of at least T (DetectQuasiStaticSets).
//  3. Calibrate (eq. 3, Nelder-Mead and gradient descent in alternation).
//  4. The spread of the set magnitudes before (identity) and after.
// A refusal (too few sets, one orientation, an implausible result) gives
// ok = false with `error` (the engine's why) and `hint` (what to do).
//
// `allan`: the Allan deviation per axis against tau and the chosen window,
// on the whole recording (which should be one static recording).
#ifndef XINS_SIM_CALIB_REPORT_H_
#define XINS_SIM_CALIB_REPORT_H_

#include <string>
#include <vector>

#include "xins/engine/ins/calibration.h"
#include "xins/engine/ins/sensor_data.h"

namespace xins::sim {

struct AccelReportOptions {
  double window_s = 0.0;  // > 0: use this averaging window.
  double default_window_s = 6.0;
  // A segment used for the in-trace Allan estimate must be at least this
  // long (and Allan points must reach window.max_window_s).
  double min_allan_segment_s = 135.0;
  engine::AllanOptions allan;
  engine::AveragingWindowOptions window;
  engine::QuasiStaticOptions
      quasi_static;  // min_duration_s is overwritten by T.
  engine::CalibrationOptions calibration;
  bool IsValid(std::string* why) const;
};

struct AccelReport {
  bool ok = false;
  std::string error, hint;
  int num_samples = 0;
  double duration_s = 0.0;
  double window_s = 0.0;
  std::string
      window_source;  // "option", "allan-recording", "allan-trace", "default".
  std::string window_note;  // Why the default was used.
  int static_windows = 0;   // Calibration sets found (and used).
  engine::CalibrationResult calibration;
  engine::MagnitudeStats uncalibrated, calibrated;  // Over the sets.
  std::vector<engine::CalibrationSet> sets;
};

// allan_samples: an optional separate static recording for step 1 (empty:
// none).
AccelReport RunAccelCalibration(
    const std::vector<engine::Vector3Sample>& samples,
    const std::vector<engine::Vector3Sample>& allan_samples,
    const AccelReportOptions& options = AccelReportOptions());

// One JSON object (one line): bias [3], scale [3] (a_c = S (a_raw - b)),
// static_windows, window_s, window_source, cost, initial_cost,
// rms_residual, converged, rounds, reciprocal_condition,
// magnitude_variance_uncalibrated / _calibrated, mean magnitudes, and
// "error" + "hint" when !ok (bias/scale are then the identity).
std::string AccelReportJson(const AccelReport& report);

struct AllanReport {
  engine::AllanResult allan;
  engine::AveragingWindowResult window;
};
AllanReport RunAllan(const std::vector<engine::Vector3Sample>& samples,
                     const engine::AllanOptions& allan = engine::AllanOptions(),
                     const engine::AveragingWindowOptions& window =
                         engine::AveragingWindowOptions());
// JSON lines: one {"tau_s", "m", "n", "adev": [x, y, z]} per point, then
// {"chosen_window_s", "axis_window_s": [3], "axis_min_adev": [3],
//  "sample_period_s", "num_samples"} (or {"error": ...}).
std::string AllanReportJsonl(const AllanReport& report);

}  // namespace xins::sim

#endif  // XINS_SIM_CALIB_REPORT_H_
