// Accelerometer calibration (XINS "Accelerometer Calibration", eqs. (1)-(3)).
//
// Pipeline, as in the paper:
//  1. Allan variance (eq. 2) of a static recording tells how long samples
//     must be averaged before the average stops changing significantly:
//     ComputeAllanVariance + ChooseAveragingWindow.
//  2. A quasi-static detector finds the windows of everyday use in which the
//     phone lies still for at least that long; the mean of each is one
//     calibration set (a noisy measurement of gravity in the phone frame):
//     DetectQuasiStaticSets.
//  3. The six parameters (S_x, S_y, S_z, b_x, b_y, b_z) minimise cost eq. (3)
//     over the sets, by Nelder-Mead and gradient descent in alternation:
//     Calibrate.
// Calibration is per device. The server stores the result and the sets and
// refines them over sessions: Calibrate takes an initial guess (the stored
// calibration) and MergeCalibrationSets combines stored and fresh sets.
//
// Everything here is pure and deterministic: no I/O, no clocks, no randomness.
#ifndef XINS_ENGINE_INS_CALIBRATION_H_
#define XINS_ENGINE_INS_CALIBRATION_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "xins/engine/ins/minimizer.h"
#include "xins/engine/ins/sensor_data.h"
#include "xins/engine/state_io.h"

namespace xins::engine {

// Standard gravity (CGPM 1901), m/s^2. Local gravity varies by about
// +-0.03 m/s^2 over the Earth's surface (9.78 at the equator, 9.83 at the
// poles); pass the local value in CalibrationOptions::gravity when known.
inline constexpr double kStandardGravity = 9.80665;

// ---------------------------------------------------------------------------
// Error model.
// XINS eq. (1):
//   a_c = S (a_raw - b - V),  S = diag(S_x, S_y, S_z),
// b the bias and V the random error. V has zero mean and is removed by
// averaging over the Allan-chosen window, so the deterministic part applied
// to a sample is a_c = S (a_raw - b).
struct AccelCalibration {
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();   // b, m/s^2.
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();  // diag(S), no unit.

  static AccelCalibration Identity() { return AccelCalibration{}; }

  // a_c = S (a_raw - b).
  Eigen::Vector3d Apply(const Eigen::Vector3d& raw) const {
    return scale.cwiseProduct(raw - bias);
  }
  // The inverse, a_raw = S^-1 a_c + b: what a sensor with this error reports
  // for the true specific force a_c (used by simulators and tests).
  Eigen::Vector3d Distort(const Eigen::Vector3d& calibrated) const {
    return calibrated.cwiseQuotient(scale) + bias;
  }
  // Finite bias, finite positive scale.
  bool IsValid(std::string* why) const;
};

// ---------------------------------------------------------------------------
// Allan variance.
// XINS eq. (2) (Allan 1966), written out in full. For averaging time
// T = m * dt (m samples of period dt) let y(i, T) be the mean of the i-th
// block of m consecutive samples. Then
//   sigma^2(T) = 1 / (2 (N - 1)) * sum_{i=1}^{N-1} [y(i, T) - y(i - 1, T)]^2
// (the paper's print drops the square and the 1 / (N - 1)).
//  - Non-overlapping: the blocks are disjoint, N = floor(M / m) for M samples.
//  - Overlapping (default; same expectation, lower estimator variance): a
//    block starts at every sample, so
//      sigma^2(T) = 1 / (2 (M - 2m + 1))
//                   * sum_{j=0}^{M-2m} [ybar_{j+m} - ybar_j]^2
//    with ybar_j the mean of samples j .. j+m-1 (from cumulative sums, O(M)
//    per T).
// Reading the curve: white noise gives sigma^2 ~ 1/T (slope -1 on log-log
// axes), bias instability a flat floor, and a random walk of the bias
// sigma^2 = K^2 T / 3 (slope +1).
//
// Non-finite samples are dropped. The samples are treated as one uniformly
// sampled sequence: dt is the median positive time step (or
// AllanOptions::sample_period_s) and gaps are not modelled, so feed one
// contiguous static recording.
struct AllanOptions {
  bool overlapping = true;
  double sample_period_s = 0.0;  // 0: median positive step of the timestamps.
  int points_per_decade = 10;    // Log-spaced cluster sizes m = 1 .. m_max.
  double min_tau_s = 0.0;        // 0: one sample.
  double max_tau_s = 0.0;        // 0: no limit beyond min_clusters.
  int min_clusters = 9;          // T is limited so that M / m >= min_clusters.
  bool IsValid(std::string* why) const;
};

struct AllanPoint {
  double tau_s = 0.0;       // Averaging time T = m * dt.
  int cluster_size = 0;     // m.
  int num_differences = 0;  // Number of terms in the sum.
  // sigma^2(T) per axis, (m/s^2)^2.
  Eigen::Vector3d variance = Eigen::Vector3d::Zero();
  // Allan deviation sigma(T) per axis, m/s^2.
  Eigen::Vector3d Deviation() const { return variance.cwiseSqrt(); }
};

struct AllanResult {
  bool ok = false;
  std::string why;  // Set when !ok.
  double sample_period_s = 0.0;
  int num_samples = 0;             // Finite samples used.
  int num_dropped = 0;             // Non-finite samples dropped.
  std::vector<AllanPoint> points;  // Increasing tau.
};

AllanResult ComputeAllanVariance(const std::vector<Vector3Sample>& samples,
                                 const AllanOptions& options = AllanOptions());

// Single-sequence form: sigma^2 for each cluster size in `cluster_sizes`
// (NaN where there are fewer than 2 blocks). The caller removes non-finite
// values.
std::vector<double> AllanVarianceOfSequence(
    const std::vector<double>& y, const std::vector<int>& cluster_sizes,
    bool overlapping);

// The averaging-window rule. The paper picks the averaging time at which the
// Allan curve of the slowest axis "converges": longer averages "will surely
// reduce the Allan Variance but in an insignificant way". Made precise: for
// each axis, with D(T) the Allan deviation and D_min its minimum over T in
// [min_window_s, max_window_s], the axis' window is the smallest T in that
// range with
//   D(T) <= (1 + floor_tolerance) * D_min   (the curve reached its floor), or
//   D(T) <= absolute_tolerance              (already stable enough; 0: off).
// The window is the largest of the three axes' windows (the paper: the z axis
// "takes the longest time interval of 6 seconds to converge").
// Examples: with white noise plus a bias random walk,
//   D^2(T) = N^2 / T + K^2 T / 3
// has its minimum at T* = sqrt(3) N / K, and the default tolerance 0.25 picks
// about 0.38 T*. With white noise alone D keeps falling, its minimum is at
// max_window_s and the rule picks about max_window_s / 1.56.
struct AveragingWindowOptions {
  double min_window_s = 1.0;   // The paper's Fig. 3 starts at 1 s.
  double max_window_s = 15.0;  // "T > 15 sec doesn't change significantly".
  double floor_tolerance = 0.25;
  double absolute_tolerance = 0.0;  // m/s^2; 0 disables the criterion.
  bool IsValid(std::string* why) const;
};

struct AveragingWindowResult {
  bool ok = false;
  std::string why;
  double window_s = 0.0;  // The chosen averaging time (max over axes).
  Eigen::Vector3d axis_window_s = Eigen::Vector3d::Zero();
  // D_min per axis, m/s^2.
  Eigen::Vector3d axis_min_deviation = Eigen::Vector3d::Zero();
};

AveragingWindowResult ChooseAveragingWindow(
    const AllanResult& allan,
    const AveragingWindowOptions& options = AveragingWindowOptions());

// ---------------------------------------------------------------------------
// Quasi-static detection. XINS: "We use the same quasi-static detector as that
// used in [7]. When we detect a static state lasting for at least 6 seconds,
// the average of 3-axis accelerometer signals forms a calibration data set."
//
// A window of detector_window_s slides over the stream one sample at a time.
// It is quiet when
//  - the sample standard deviation of every axis is <= max_axis_stddev,
//  - that of the magnitude |a| is <= max_magnitude_stddev, and
//  - | |mean| - gravity | <= max_gravity_deviation.
// A static segment is a maximal run of consecutive quiet windows (the union
// of their samples); edge_trim_s is cut from both ends (motion starts and
// stops gradually), and a segment that still covers at least min_duration_s
// becomes one calibration set: the mean of its samples.
// The stream is split at gaps longer than max_gap_s. Samples with a
// non-finite value, or a timestamp not after the previous kept sample, are
// dropped and counted.
struct CalibrationSet {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();    // Raw mean, m/s^2.
  Eigen::Vector3d stddev = Eigen::Vector3d::Zero();  // Per axis, m/s^2.
  int num_samples = 0;
  int64_t start_us = 0;  // First sample in the set.
  int64_t end_us = 0;    // Last sample in the set.
  double DurationS() const {
    return 1e-6 * static_cast<double>(end_us - start_us);
  }
};

struct QuasiStaticOptions {
  double min_duration_s = 6.0;     // From ChooseAveragingWindow (paper: 6 s).
  double detector_window_s = 1.0;  // Sliding variance window.
  int min_window_samples = 10;     // A window with fewer is never quiet.
  // m/s^2; a few times the noise of a phone at rest.
  double max_axis_stddev = 0.08;
  double max_magnitude_stddev = 0.08;  // m/s^2.
  double gravity = kStandardGravity;
  // Bound on | |mean| - gravity |, m/s^2: rejects free fall and steady linear
  // acceleration.
  double max_gravity_deviation = 1.5;
  double edge_trim_s = 0.25;
  double max_gap_s = 0.25;
  bool IsValid(std::string* why) const;
};

struct QuasiStaticResult {
  bool ok = false;
  std::string why;
  std::vector<CalibrationSet> sets;  // In time order.
  int num_samples_used = 0;
  int num_samples_dropped = 0;  // Non-finite or out of time order.
};

QuasiStaticResult DetectQuasiStaticSets(
    const std::vector<Vector3Sample>& samples,
    const QuasiStaticOptions& options = QuasiStaticOptions());

// ---------------------------------------------------------------------------
// Cost and minimisation.
// XINS eq. (3):
//   f(S, b) = sum_{i=1}^{n} (||a_ci|| - ||a_g||)^2,  a_ci = S (mean_i - b).
// Gradient, with d_i = mean_i - b, u_i = S d_i, r_i = ||u_i|| - g:
//   df/dS_j = sum_i 2 r_i u_ij d_ij / ||u_i||,
//   df/db_j = -sum_i 2 r_i u_ij S_j / ||u_i||.
//
// Minimisation works on the preconditioned vector x = [g (S - 1); b] (both
// blocks in m/s^2, so the Hessian blocks have comparable size) with
// MinimizeAlternating (minimizer.h), started from the initial guess (the
// identity, or a stored calibration).
//
// Refusals (ok = false, with why):
//  - invalid options or initial guess;
//  - fewer than min_sets usable sets (six unknowns; the paper wants an
//    over-determined system and uses 12);
//  - all set directions within min_orientation_spread_deg of each other (one
//    orientation);
//  - sets that do not constrain all six parameters: the reciprocal condition
//    number of the normalised Jacobian of the residuals at the initial guess
//    (rows ~ [u_i^2, -u_i] for unit directions u_i) is below
//    min_reciprocal_condition (e.g. every set is a rotation about one axis;
//    12 random directions give ~0.1-0.4, directions within 45 degrees of one
//    axis ~1e-3);
//  - a result outside the plausibility bounds (sets that include motion).
// Sets with a non-finite or zero mean are skipped and counted.
struct CalibrationOptions {
  double gravity = kStandardGravity;  // ||a_g||, m/s^2.
  int min_sets = 7;
  double min_orientation_spread_deg = 20.0;
  double min_reciprocal_condition = 1e-3;
  double max_abs_bias = 2.0;  // Plausibility of the result, m/s^2 per axis.
  double min_scale = 0.8;     // Plausibility of the result, per axis.
  double max_scale = 1.25;
  AlternatingMinimizerOptions minimizer = DefaultMinimizerOptions();
  bool IsValid(std::string* why) const;

  static AlternatingMinimizerOptions DefaultMinimizerOptions();
};

struct CalibrationResult {
  bool ok = false;
  std::string why;
  AccelCalibration calibration;  // The initial guess when !ok.
  double initial_cost = 0.0;     // Eq. (3) at the initial guess, (m/s^2)^2.
  double cost = 0.0;             // Eq. (3) at the result.
  double rms_residual = 0.0;     // sqrt(cost / n), m/s^2.
  double reciprocal_condition = 0.0;
  int num_sets = 0;          // Sets used.
  int num_sets_skipped = 0;  // Sets with a non-finite or zero mean.
  int rounds = 0;            // Nelder-Mead + gradient-descent rounds.
  int evaluations = 0;
  // The alternation stopped because neither method improved.
  bool converged = false;
};

// Eq. (3) at `calibration`; when gradient != nullptr, also
// df / d(S_x, S_y, S_z, b_x, b_y, b_z) in that order. Sets with a non-finite
// mean are ignored.
double CalibrationCost(const std::vector<CalibrationSet>& sets,
                       const AccelCalibration& calibration, double gravity,
                       Eigen::Matrix<double, 6, 1>* gradient = nullptr);

CalibrationResult Calibrate(
    const std::vector<CalibrationSet>& sets,
    const CalibrationOptions& options = CalibrationOptions(),
    const AccelCalibration& initial_guess = AccelCalibration());

// The paper's evaluation ("Evaluation of the accelerometer calibration"): the
// spread of the calibrated magnitudes ||S (mean_i - b)|| over test sets.
// Non-finite sets are ignored.
struct MagnitudeStats {
  int num_sets = 0;
  double mean = 0.0;      // m/s^2.
  double variance = 0.0;  // Population variance about the mean, (m/s^2)^2.
  double mean_squared_gravity_error = 0.0;  // Mean of (||a_ci|| - gravity)^2.
};
MagnitudeStats EvaluateMagnitudes(const std::vector<CalibrationSet>& sets,
                                  const AccelCalibration& calibration,
                                  double gravity = kStandardGravity);

// ---------------------------------------------------------------------------
// Per-device refinement across sessions. Keeps the fresh sets first (they
// describe the sensor as it is now), then the stored ones, skipping any set
// whose direction is within min_separation_deg of a set already kept (it adds
// no orientation information), until max_sets are kept. Non-finite sets are
// dropped; invalid options give an empty result. Feed the result, with the
// stored calibration as initial guess, to Calibrate.
struct MergeOptions {
  int max_sets = 50;
  double min_separation_deg = 3.0;
  bool IsValid(std::string* why) const;
};
std::vector<CalibrationSet> MergeCalibrationSets(
    const std::vector<CalibrationSet>& stored,
    const std::vector<CalibrationSet>& fresh,
    const MergeOptions& options = MergeOptions());

// ---------------------------------------------------------------------------
// Online refinement during a session (the paper's "non-intrusive" calibration:
// the sets come from everyday use, the phone lying still now and then).
// Raw accelerometer samples stream in; the quasi-static detector above runs on
// a bounded buffer of the recent ones:
//  - every check_interval_s of buffered time, the last detector window is
//    tested; while it is quiet a static segment may still be open and the
//    buffer grows (at most max_buffer_s or max_buffer_samples, beyond which the
//    open segment is closed as one set and a new one begins);
//  - once it is not quiet, DetectQuasiStaticSets runs on the buffer, its sets
//    are kept, and the buffer is cut to its last detector window.
// So memory is bounded and walking costs one short detection a second. Each new
// set is merged with the stored ones (MergeCalibrationSets: fresh first) and,
// once the merge holds calibration.min_sets, Calibrate refits eq. (3) from the
// calibration in use (or the identity). A fit Calibrate refuses (too few
// orientations, implausible) leaves the calibration as it was.
struct OnlineCalibrationOptions {
  QuasiStaticOptions detector;
  CalibrationOptions calibration;
  MergeOptions merge;
  double check_interval_s = 1.0;
  double max_buffer_s = 60.0;
  int max_buffer_samples = 4096;
  bool IsValid(std::string* why) const;
};

class OnlineCalibrator {
 public:
  // `stored` / `stored_sets`: what earlier sessions of this device left.
  // Precondition: options.IsValid() (else the defaults are used).
  OnlineCalibrator(const OnlineCalibrationOptions& options,
                   std::optional<AccelCalibration> stored,
                   std::vector<CalibrationSet> stored_sets);

  // One raw sample (before eq. (1)). Non-finite or out-of-order samples are
  // skipped by the detector. True when it completed a set and the refit changed
  // the calibration.
  bool Add(const Vector3Sample& raw);
  // End of the stream: a static segment still open becomes a set. True when
  // the calibration changed.
  bool Finish();

  // The calibration in use: the stored one, or the latest refit.
  const std::optional<AccelCalibration>& calibration() const { return calibration_; }
  // The sets to store: this session's merged with the stored ones.
  const std::vector<CalibrationSet>& sets() const { return merged_; }
  // Sets found in this session (before merging).
  int fresh_sets() const { return found_; }
  // Samples held for the detector (bounded by the options).
  int buffered_samples() const { return static_cast<int>(buffer_.size()); }
  // Whether this session refit the calibration, and eq. (3)'s cost of the
  // latest refit over its sets, (m/s^2)^2 (0 without one).
  bool refit() const { return refit_; }
  double residual() const { return residual_; }

  // The calibrator's resumable state (state_io.h): the calibration in use, the stored and the
  // fresh sets (sets() is merged from them again), the count of sets found, refit() and
  // residual(). Not the buffer of recent samples: a static segment open at the save starts
  // again with the next samples. Load into a calibrator built with the same options; false
  // (the reader says why) leaves it unchanged.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);

 private:
  bool Detect(bool all);
  bool Absorb(const std::vector<CalibrationSet>& found);
  bool TailIsQuiet() const;

  OnlineCalibrationOptions options_;
  std::optional<AccelCalibration> calibration_;
  std::vector<CalibrationSet> stored_;
  std::vector<CalibrationSet> fresh_;  // This session's, newest first, at most merge.max_sets.
  std::vector<CalibrationSet> merged_;
  std::vector<Vector3Sample> buffer_;
  int64_t next_check_us_ = 0;
  int found_ = 0;
  bool refit_ = false;
  double residual_ = 0.0;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_CALIBRATION_H_
