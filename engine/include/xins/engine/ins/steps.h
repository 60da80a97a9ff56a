// Step detection and step length (XINS "Step detection").
//
// Smooth-spike detection, as in the paper:
//  1. The calibrated accelerometer magnitude |a_c| (eq. (1) applied by the
//     caller) of each sample.
//  2. "Smooth": the moving average over the last N = 5 samples,
//       s_i = 1/N sum_{j=i-N+1}^{i} |a_c,j|,
//     which merges the toe and heel spikes of one step into one. It is
//     time-stamped at the centre of its window (sample i - (N-1)/2), which
//     removes the (N-1)/2-sample lag the paper mentions.
//  3. "Spike": s_{i-1} is a spike when s_{i-1} > s_{i-2} and s_{i-1} >= s_i.
// Made robust for streams of everyday use (our additions, documented):
//  - height: the spike must reach baseline + min_peak_height_mps2, with
//    baseline a slow low-pass of s (time constant baseline_time_constant_s,
//    ~gravity; robust to a residual calibration error of |a| at rest);
//  - prominence: spike - (lowest s since the previous accepted spike)
//    >= min_prominence_mps2 (rejects ripple and hand tremor);
//  - refractory merge: two spikes closer than min_step_interval_s are one
//    step (the larger is kept), which also merges toe/heel double spikes that
//    survive the smoothing. A spike becomes a step once min_step_interval_s
//    has passed without a larger one, so steps are reported about
//    min_step_interval_s + (N-1)/2 samples after they happen;
//  - bouts: a step more than max_step_interval_s after the previous one
//    starts a new walking bout (no cadence; lower confidence).
//
// Step length (the paper only says "approximately as ... Constandache [4]";
// we provide two models, each times a per-walker scale that fusion refines):
//  - kWeinberg (default; Weinberg 2002, with an intercept and a cadence term):
//      L = walker_scale * (weinberg_intercept_m + weinberg_k * (s_max - s_min)^(1/4)
//                          + weinberg_cadence_m_s * (f - reference_cadence_hz)),
//    s_max / s_min the extremes of the smoothed magnitude over the step, f the
//    step's cadence (the previous interval's inverse, clamped to [1, 3] Hz;
//    reference_cadence_hz at a bout start). Intercept 0 and cadence term 0 is
//    Weinberg's model. The three coefficients were fitted to the ILC 2.0
//    survey walks (docs/tuning.md). The cadence term
//    is negative on those walks: steps at a higher cadence add up to less
//    than Weinberg's term predicts (quicker walkers taking relatively short
//    steps, or early spikes that are not strides; the fit cannot tell), and
//    steps after a long interval to more.
//  - kCadence (linear in step frequency f, Hz):
//      L = walker_scale * (cadence_intercept_m + cadence_slope_m_s * f),
//    f the previous interval's inverse, default_cadence_hz for a bout start.
//  The result is clamped to [min_length_m, max_length_m].
//
// Confidence in [0, 1]: min(1, prominence / (2 min_prominence)) times
// (0.5 + 0.5 regularity), regularity = exp(-((dt - mean dt) / (0.2 mean dt))^2
// / 2) for the interval dt against the running mean interval (0 for a bout
// start).
//
// Pure, deterministic; no allocation after construction.
#ifndef XINS_ENGINE_INS_STEPS_H_
#define XINS_ENGINE_INS_STEPS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "xins/engine/ins/calibration.h"
#include "xins/engine/state_io.h"

namespace xins::engine {

enum class StepLengthModel { kWeinberg = 0, kCadence = 1 };

struct StepLengthOptions {
  StepLengthModel model = StepLengthModel::kWeinberg;
  // For N = 5 smoothing; fitted on the ILC 2.0 survey walks (see above).
  double weinberg_k = 0.412;              // m / (m/s^2)^(1/4)
  double weinberg_intercept_m = -0.062;
  double weinberg_cadence_m_s = -0.20;    // m per Hz of cadence above the reference
  double reference_cadence_hz = 1.95;     // the survey walks' median
  double cadence_intercept_m = 0.25;
  double cadence_slope_m_s = 0.25;  // m per Hz: 1.8 Hz -> 0.7 m.
  double default_cadence_hz = 1.8;
  double walker_scale = 1.0;  // Per walker; fusion refines it.
  double min_length_m = 0.2;
  double max_length_m = 1.4;
  bool IsValid(std::string* why) const;
};

// The length model alone (s_max - s_min in m/s^2, cadence in Hz, 0 if
// unknown).
double StepLength(const StepLengthOptions& options, double peak_to_peak_mps2,
                  double cadence_hz);

struct StepOptions {
  int moving_average_n = 5;  // XINS: N = 5.
  double min_peak_height_mps2 = 0.5;
  double min_prominence_mps2 = 0.8;
  double min_step_interval_s = 0.3;
  double max_step_interval_s = 2.0;
  double baseline_time_constant_s = 2.0;
  double gravity = kStandardGravity;  // Initial baseline.
  double max_gap_s = 0.5;  // A longer sample gap flushes and restarts.
  StepLengthOptions length;
  bool IsValid(std::string* why) const;
};

struct StepEvent {
  int64_t t_us = 0;   // Time of the (smoothed) spike.
  int64_t index = 0;  // 0, 1, 2, ... per detector.
  double length_m = 0.0;
  double cadence_hz = 0.0;  // 1 / interval; 0 at a bout start.
  double interval_s = 0.0;  // Since the previous step; 0 at a bout start.
  bool bout_start = false;
  double confidence = 0.0;
  double peak_mps2 = 0.0;  // Smoothed magnitude at the spike.
  double prominence_mps2 = 0.0;
  double peak_to_peak_mps2 = 0.0;  // s_max - s_min over the step.
};

class StepDetector {
 public:
  explicit StepDetector(const StepOptions& options = {});

  // One calibrated magnitude. Returns true and fills *step when a step is
  // confirmed (at most one per call). Non-finite magnitudes are ignored;
  // timestamps going backwards restart the detector.
  bool Add(int64_t t_us, double magnitude_mps2, StepEvent* step);
  // Emits the pending spike, if any (end of stream, before a gap).
  bool Flush(StepEvent* step);
  // Clears the smoothing window and the pending spike; keeps the step index,
  // the mean interval and the walker scale.
  void Restart();
  void set_walker_scale(double scale);
  double walker_scale() const { return options_.length.walker_scale; }
  // What outlasts a resume (state_io.h): the walker scale, the step index and the mean
  // interval. The smoothing window, the pending spike and the last step's time are not kept:
  // a loaded detector starts a walking bout afresh (its first step has no cadence), as after a
  // gap. LoadState refuses a scale that is not finite and > 0.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);
  const StepOptions& options() const { return options_; }

 private:
  struct Spike {
    int64_t t_us = 0;
    double value = 0.0;
    double prominence = 0.0;
  };
  bool Emit(StepEvent* step);

  StepOptions options_;
  // Moving-average ring.
  std::vector<double> ring_values_;
  std::vector<int64_t> ring_times_;
  int ring_pos_ = 0;
  int ring_count_ = 0;
  double ring_sum_ = 0.0;
  bool have_last_input_ = false;
  int64_t last_input_us_ = 0;
  // Smoothed history.
  int num_smoothed_ = 0;
  double s_prev2_ = 0.0, s_prev1_ = 0.0;
  int64_t t_prev1_ = 0;
  double baseline_ = 0.0;
  bool baseline_init_ = false;
  int64_t last_smoothed_us_ = 0;
  double valley_ = 0.0;  // Lowest s since the last accepted spike.
  bool have_valley_ = false;
  double step_max_ = 0.0, step_min_ = 0.0;  // Extremes since the last step.
  bool have_extremes_ = false;
  bool have_pending_ = false;
  Spike pending_;
  // Steps.
  int64_t next_index_ = 0;
  bool have_last_step_ = false;
  int64_t last_step_us_ = 0;
  double mean_interval_s_ = 0.0;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_STEPS_H_
