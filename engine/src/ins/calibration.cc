#include "xins/engine/ins/calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Dense"
#include "xins/engine/angles.h"

namespace xins::engine {
namespace {


bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

bool Positive(double v) { return std::isfinite(v) && v > 0.0; }
bool NonNegative(double v) { return std::isfinite(v) && v >= 0.0; }

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  // atan2 of |a x b| and a.b: accurate for small and large angles.
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / kPi;
}

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}

// Median of the positive steps of increasing timestamps, in seconds (0 if
// none).
double MedianStepS(const std::vector<int64_t>& t_us) {
  std::vector<int64_t> steps;
  steps.reserve(t_us.size());
  for (size_t i = 1; i < t_us.size(); ++i) {
    if (t_us[i] > t_us[i - 1]) steps.push_back(t_us[i] - t_us[i - 1]);
  }
  if (steps.empty()) return 0.0;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2,
                   steps.end());
  return 1e-6 * static_cast<double>(steps[steps.size() / 2]);
}

}  // namespace

// ---------------------------------------------------------------------------
bool AccelCalibration::IsValid(std::string* why) const {
  if (!bias.allFinite()) return Fail(why, "calibration bias is not finite");
  if (!scale.allFinite() || (scale.array() <= 0.0).any()) {
    return Fail(why, "calibration scale must be finite and positive");
  }
  return true;
}

// ---------------------------------------------------------------------------
bool AllanOptions::IsValid(std::string* why) const {
  if (!NonNegative(sample_period_s))
    return Fail(why, "sample_period_s must be >= 0");
  if (points_per_decade < 1) return Fail(why, "points_per_decade must be >= 1");
  if (!NonNegative(min_tau_s) || !NonNegative(max_tau_s)) {
    return Fail(why, "min_tau_s and max_tau_s must be >= 0");
  }
  if (max_tau_s > 0.0 && max_tau_s < min_tau_s) {
    return Fail(why, "max_tau_s must be >= min_tau_s");
  }
  if (min_clusters < 3) return Fail(why, "min_clusters must be >= 3");
  return true;
}

std::vector<double> AllanVarianceOfSequence(
    const std::vector<double>& y, const std::vector<int>& cluster_sizes,
    bool overlapping) {
  const int64_t count = static_cast<int64_t>(y.size());
  std::vector<double> out(cluster_sizes.size(), std::nan(""));
  if (count < 2) return out;
  // Cumulative sums of the centred sequence (centring keeps the sums small).
  double mean = 0.0;
  for (double v : y) mean += v;
  mean /= static_cast<double>(count);
  std::vector<double> cumsum(count + 1, 0.0);
  for (int64_t i = 0; i < count; ++i) cumsum[i + 1] = cumsum[i] + (y[i] - mean);

  for (size_t k = 0; k < cluster_sizes.size(); ++k) {
    const int64_t m = cluster_sizes[k];
    if (m < 1) continue;
    const double inv_m = 1.0 / static_cast<double>(m);
    double sum = 0.0;
    int64_t terms = 0;
    if (overlapping) {
      // ybar_j = (C[j+m] - C[j]) / m, j = 0 .. M-m; differences ybar_{j+m} -
      // ybar_j.
      for (int64_t j = 0; j + 2 * m <= count; ++j) {
        const double d = ((cumsum[j + 2 * m] - cumsum[j + m]) -
                          (cumsum[j + m] - cumsum[j])) *
                         inv_m;
        sum += d * d;
        ++terms;
      }
    } else {
      const int64_t blocks = count / m;
      for (int64_t i = 1; i < blocks; ++i) {
        const double d = ((cumsum[(i + 1) * m] - cumsum[i * m]) -
                          (cumsum[i * m] - cumsum[(i - 1) * m])) *
                         inv_m;
        sum += d * d;
        ++terms;
      }
    }
    if (terms > 0) out[k] = 0.5 * sum / static_cast<double>(terms);
  }
  return out;
}

AllanResult ComputeAllanVariance(const std::vector<Vector3Sample>& samples,
                                 const AllanOptions& options) {
  AllanResult result;
  if (!options.IsValid(&result.why)) return result;
  std::vector<double> axis[3];
  std::vector<int64_t> times;
  for (const Vector3Sample& s : samples) {
    if (!s.v.allFinite()) {
      ++result.num_dropped;
      continue;
    }
    for (int a = 0; a < 3; ++a) axis[a].push_back(s.v[a]);
    times.push_back(s.t_us);
  }
  const int64_t count = static_cast<int64_t>(times.size());
  result.num_samples = static_cast<int>(count);
  result.sample_period_s = options.sample_period_s > 0.0
                               ? options.sample_period_s
                               : MedianStepS(times);
  if (!(result.sample_period_s > 0.0)) {
    result.why =
        "cannot determine the sample period (timestamps do not increase)";
    return result;
  }
  const double dt = result.sample_period_s;
  int64_t m_min = 1;
  if (options.min_tau_s > 0.0) {
    m_min = std::max<int64_t>(
        1, static_cast<int64_t>(std::ceil(options.min_tau_s / dt - 1e-9)));
  }
  int64_t m_max =
      std::min<int64_t>(count / options.min_clusters, (count - 1) / 2);
  if (options.max_tau_s > 0.0) {
    m_max = std::min<int64_t>(
        m_max, static_cast<int64_t>(std::floor(options.max_tau_s / dt + 1e-9)));
  }
  if (m_max < m_min) {
    result.why =
        "recording too short: " + std::to_string(count) +
        " finite samples give no averaging time in the requested range";
    return result;
  }
  std::vector<int> sizes;
  for (int k = 0;; ++k) {
    const double m = std::round(
        static_cast<double>(m_min) *
        std::pow(10.0, static_cast<double>(k) / options.points_per_decade));
    if (m > static_cast<double>(m_max)) break;
    const int mi = static_cast<int>(m);
    if (sizes.empty() || mi > sizes.back()) sizes.push_back(mi);
  }
  std::vector<double> var[3];
  for (int a = 0; a < 3; ++a)
    var[a] = AllanVarianceOfSequence(axis[a], sizes, options.overlapping);
  for (size_t k = 0; k < sizes.size(); ++k) {
    AllanPoint p;
    p.cluster_size = sizes[k];
    p.tau_s = sizes[k] * dt;
    p.num_differences = static_cast<int>(
        options.overlapping ? count - 2 * sizes[k] + 1 : count / sizes[k] - 1);
    p.variance = Eigen::Vector3d(var[0][k], var[1][k], var[2][k]);
    if (p.variance.allFinite()) result.points.push_back(p);
  }
  if (result.points.empty()) {
    result.why = "no Allan variance could be computed";
    return result;
  }
  result.ok = true;
  return result;
}

bool AveragingWindowOptions::IsValid(std::string* why) const {
  if (!Positive(min_window_s) || !Positive(max_window_s) ||
      max_window_s < min_window_s) {
    return Fail(why, "need 0 < min_window_s <= max_window_s");
  }
  if (!NonNegative(floor_tolerance))
    return Fail(why, "floor_tolerance must be >= 0");
  if (!NonNegative(absolute_tolerance))
    return Fail(why, "absolute_tolerance must be >= 0");
  return true;
}

AveragingWindowResult ChooseAveragingWindow(
    const AllanResult& allan, const AveragingWindowOptions& options) {
  AveragingWindowResult result;
  if (!options.IsValid(&result.why)) return result;
  if (!allan.ok) {
    result.why = "Allan variance not available: " + allan.why;
    return result;
  }
  // Small slack so that grid values like 0.999999 s count as 1 s.
  const double lo = options.min_window_s * (1.0 - 1e-9);
  const double hi = options.max_window_s * (1.0 + 1e-9);
  std::vector<const AllanPoint*> in_range;
  for (const AllanPoint& p : allan.points) {
    if (p.tau_s >= lo && p.tau_s <= hi) in_range.push_back(&p);
  }
  if (in_range.empty()) {
    result.why = "no Allan point between " + Num(options.min_window_s) +
                 " s and " + Num(options.max_window_s) +
                 " s (recording too short?)";
    return result;
  }
  for (int a = 0; a < 3; ++a) {
    double d_min = std::sqrt(in_range.front()->variance[a]);
    for (const AllanPoint* p : in_range)
      d_min = std::min(d_min, std::sqrt(p->variance[a]));
    result.axis_min_deviation[a] = d_min;
    const double bound = (1.0 + options.floor_tolerance) * d_min;
    for (const AllanPoint* p : in_range) {
      const double d = std::sqrt(p->variance[a]);
      if (d <= bound || (options.absolute_tolerance > 0.0 &&
                         d <= options.absolute_tolerance)) {
        result.axis_window_s[a] = p->tau_s;
        break;
      }
    }
  }
  result.window_s = result.axis_window_s.maxCoeff();
  result.ok = true;
  return result;
}

// ---------------------------------------------------------------------------
bool QuasiStaticOptions::IsValid(std::string* why) const {
  if (!Positive(min_duration_s)) return Fail(why, "min_duration_s must be > 0");
  if (!Positive(detector_window_s))
    return Fail(why, "detector_window_s must be > 0");
  if (min_window_samples < 2)
    return Fail(why, "min_window_samples must be >= 2");
  if (!Positive(max_axis_stddev) || !Positive(max_magnitude_stddev)) {
    return Fail(why, "max_axis_stddev and max_magnitude_stddev must be > 0");
  }
  if (!Positive(gravity)) return Fail(why, "gravity must be > 0");
  if (!Positive(max_gravity_deviation))
    return Fail(why, "max_gravity_deviation must be > 0");
  if (!NonNegative(edge_trim_s)) return Fail(why, "edge_trim_s must be >= 0");
  if (!Positive(max_gap_s)) return Fail(why, "max_gap_s must be > 0");
  return true;
}

namespace {

// Mean and per-axis sample standard deviation of samples [begin, end).
CalibrationSet MakeSet(const std::vector<Vector3Sample>& s, size_t begin,
                       size_t end) {
  CalibrationSet set;
  set.num_samples = static_cast<int>(end - begin);
  set.start_us = s[begin].t_us;
  set.end_us = s[end - 1].t_us;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (size_t i = begin; i < end; ++i) sum += s[i].v;
  set.mean = sum / static_cast<double>(set.num_samples);
  if (set.num_samples > 1) {
    Eigen::Vector3d sq = Eigen::Vector3d::Zero();
    for (size_t i = begin; i < end; ++i) sq += (s[i].v - set.mean).cwiseAbs2();
    set.stddev = (sq / static_cast<double>(set.num_samples - 1)).cwiseSqrt();
  }
  return set;
}

// The detector's test of one window of `count` samples, from its sums relative
// to `ref`: sum and sumsq of (a - ref) per axis, msum and msumsq of
// (|a| - gravity).
bool IsQuietWindow(size_t count, const Eigen::Vector3d& ref,
                   const Eigen::Vector3d& sum, const Eigen::Vector3d& sumsq,
                   double msum, double msumsq, const QuasiStaticOptions& o) {
  if (count < static_cast<size_t>(o.min_window_samples)) return false;
  const double cn = static_cast<double>(count);
  const Eigen::Vector3d var = (sumsq - sum.cwiseAbs2() / cn) / (cn - 1.0);
  const double mvar = (msumsq - msum * msum / cn) / (cn - 1.0);
  const Eigen::Vector3d mean = ref + sum / cn;
  return (var.array() <= o.max_axis_stddev * o.max_axis_stddev).all() &&
         mvar <= o.max_magnitude_stddev * o.max_magnitude_stddev &&
         std::abs(mean.norm() - o.gravity) <= o.max_gravity_deviation;
}

// Detects static segments in one gap-free chunk [c0, c1) of cleaned samples.
void DetectInChunk(const std::vector<Vector3Sample>& s, size_t c0, size_t c1,
                   const QuasiStaticOptions& o,
                   std::vector<CalibrationSet>* sets) {
  const size_t n = c1 - c0;
  if (n < static_cast<size_t>(o.min_window_samples)) return;
  // Prefix sums relative to a reference, to keep cancellation small.
  const Eigen::Vector3d ref = s[c0].v;
  std::vector<Eigen::Vector3d> p1(n + 1, Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> p2(n + 1, Eigen::Vector3d::Zero());
  std::vector<double> q1(n + 1, 0.0), q2(n + 1, 0.0);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d d = s[c0 + i].v - ref;
    const double mag = s[c0 + i].v.norm() - o.gravity;
    p1[i + 1] = p1[i] + d;
    p2[i + 1] = p2[i] + d.cwiseAbs2();
    q1[i + 1] = q1[i] + mag;
    q2[i + 1] = q2[i] + mag * mag;
  }
  const int64_t window_us =
      static_cast<int64_t>(std::llround(o.detector_window_s * 1e6));

  // Quiet windows [i, e_i) in chunk-local indices; runs of consecutive quiet
  // starts.
  auto emit = [&](size_t seg_begin,
                  size_t seg_end) {  // chunk-local, [begin, end)
    const int64_t trim_us =
        static_cast<int64_t>(std::llround(o.edge_trim_s * 1e6));
    const int64_t t_lo = s[c0 + seg_begin].t_us + trim_us;
    const int64_t t_hi = s[c0 + seg_end - 1].t_us - trim_us;
    size_t b = c0 + seg_begin, e = c0 + seg_end;
    while (b < e && s[b].t_us < t_lo) ++b;
    while (e > b && s[e - 1].t_us > t_hi) --e;
    if (e <= b + 1) return;
    // Time covered by the samples: the span plus one sample period.
    const double span = 1e-6 * static_cast<double>(s[e - 1].t_us - s[b].t_us);
    const double covered =
        span * static_cast<double>(e - b) / static_cast<double>(e - b - 1);
    if (covered + 1e-9 < o.min_duration_s) return;
    sets->push_back(MakeSet(s, b, e));
  };

  size_t e = 0;
  bool in_run = false;
  size_t run_begin = 0, run_end = 0;
  for (size_t i = 0; i < n; ++i) {
    if (e < i) e = i;
    while (e < n && s[c0 + e].t_us < s[c0 + i].t_us + window_us) ++e;
    if (e >= n)
      break;  // The window [i, i + W) is not complete within the chunk.
    const bool quiet = IsQuietWindow(e - i, ref, p1[e] - p1[i], p2[e] - p2[i],
                                     q1[e] - q1[i], q2[e] - q2[i], o);
    if (quiet) {
      if (!in_run) {
        in_run = true;
        run_begin = i;
      }
      run_end = e;
    } else if (in_run) {
      emit(run_begin, run_end);
      in_run = false;
    }
  }
  if (in_run) emit(run_begin, run_end);
}

}  // namespace

QuasiStaticResult DetectQuasiStaticSets(
    const std::vector<Vector3Sample>& samples,
    const QuasiStaticOptions& options) {
  QuasiStaticResult result;
  if (!options.IsValid(&result.why)) return result;
  std::vector<Vector3Sample> clean;
  clean.reserve(samples.size());
  for (const Vector3Sample& s : samples) {
    if (!s.v.allFinite() || (!clean.empty() && s.t_us <= clean.back().t_us)) {
      ++result.num_samples_dropped;
      continue;
    }
    clean.push_back(s);
  }
  result.num_samples_used = static_cast<int>(clean.size());
  const int64_t max_gap_us =
      static_cast<int64_t>(std::llround(options.max_gap_s * 1e6));
  size_t chunk_begin = 0;
  for (size_t i = 1; i <= clean.size(); ++i) {
    if (i == clean.size() || clean[i].t_us - clean[i - 1].t_us > max_gap_us) {
      DetectInChunk(clean, chunk_begin, i, options, &result.sets);
      chunk_begin = i;
    }
  }
  result.ok = true;
  return result;
}

// ---------------------------------------------------------------------------
AlternatingMinimizerOptions CalibrationOptions::DefaultMinimizerOptions() {
  AlternatingMinimizerOptions o;
  // x = [g (S - 1); b] in m/s^2: a 0.05 m/s^2 simplex probes 0.5% of scale and
  // 0.05 of bias.
  o.nelder_mead.initial_step = 0.05;
  o.nelder_mead.max_iterations = 4000;
  o.nelder_mead.x_tolerance = 1e-7;
  o.nelder_mead.cost_tolerance_abs = 1e-16;
  o.nelder_mead.cost_tolerance_rel = 1e-12;
  o.gradient_descent.initial_step = 0.01;
  o.gradient_descent.max_iterations = 5000;
  o.gradient_descent.gradient_tolerance = 1e-12;
  o.max_rounds = 10;
  o.round_tolerance_abs = 1e-15;
  o.round_tolerance_rel = 1e-9;
  return o;
}

bool CalibrationOptions::IsValid(std::string* why) const {
  if (!Positive(gravity)) return Fail(why, "gravity must be > 0");
  if (min_sets < 6) return Fail(why, "min_sets must be >= 6 (six unknowns)");
  if (!NonNegative(min_orientation_spread_deg) ||
      min_orientation_spread_deg > 180.0) {
    return Fail(why, "min_orientation_spread_deg must be in [0, 180]");
  }
  if (!NonNegative(min_reciprocal_condition) ||
      min_reciprocal_condition >= 1.0) {
    return Fail(why, "min_reciprocal_condition must be in [0, 1)");
  }
  if (!Positive(max_abs_bias)) return Fail(why, "max_abs_bias must be > 0");
  if (!Positive(min_scale) || !Positive(max_scale) || max_scale <= min_scale) {
    return Fail(why, "need 0 < min_scale < max_scale");
  }
  return minimizer.IsValid(why);
}

double CalibrationCost(const std::vector<CalibrationSet>& sets,
                       const AccelCalibration& calibration, double gravity,
                       Eigen::Matrix<double, 6, 1>* gradient) {
  double cost = 0.0;
  if (gradient != nullptr) gradient->setZero();
  for (const CalibrationSet& set : sets) {
    if (!set.mean.allFinite()) continue;
    const Eigen::Vector3d d = set.mean - calibration.bias;
    const Eigen::Vector3d u = calibration.scale.cwiseProduct(d);
    const double norm = u.norm();
    const double r = norm - gravity;  // XINS eq. (3) residual.
    cost += r * r;
    if (gradient != nullptr && norm > 0.0) {
      const double k = 2.0 * r / norm;
      gradient->head<3>() += k * u.cwiseProduct(d);
      gradient->tail<3>() -= k * u.cwiseProduct(calibration.scale);
    }
  }
  return cost;
}

namespace {

// Whether the sets can determine eq. (1)'s six unknowns: they span more than one orientation,
// and the residuals' Jacobian at the guess is well conditioned (result->why says why not).
bool CheckSetGeometry(const std::vector<CalibrationSet>& sets, const AccelCalibration& guess,
                      const CalibrationOptions& options, CalibrationResult* result) {
  const int n = static_cast<int>(sets.size());
  const double g = options.gravity;
  // One orientation?
  double spread = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      spread = std::max(spread, AngleDeg(sets[i].mean, sets[j].mean));
    }
  }
  if (spread < options.min_orientation_spread_deg) {
    result->why = "degenerate calibration sets: all " + std::to_string(n) +
                 " lie in one orientation (largest angle between them " +
                 Num(spread) + " deg < " +
                 Num(options.min_orientation_spread_deg) + " deg)";
    return false;
  }

  // Do the sets constrain all six parameters? Jacobian of the residuals with
  // respect to the preconditioned x = [g (S - 1); b], at the initial guess.
  Eigen::MatrixXd jacobian(n, 6);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = sets[i].mean - guess.bias;
    const Eigen::Vector3d u = guess.scale.cwiseProduct(d);
    const double norm = u.norm();
    if (!(norm > 0.0)) {
      jacobian.row(i).setZero();
      continue;
    }
    jacobian.row(i).head<3>() = (u.cwiseProduct(d) / (norm * g)).transpose();
    jacobian.row(i).tail<3>() =
        (-u.cwiseProduct(guess.scale) / norm).transpose();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(jacobian);
  const Eigen::VectorXd sv = svd.singularValues();
  result->reciprocal_condition = sv(0) > 0.0 ? sv(sv.size() - 1) / sv(0) : 0.0;
  if (!(result->reciprocal_condition >= options.min_reciprocal_condition)) {
    result->why =
        "degenerate calibration sets: their orientations do not constrain all "
        "six "
        "parameters (reciprocal condition " +
        Num(result->reciprocal_condition) + " < " +
        Num(options.min_reciprocal_condition) +
        "); collect sets with the phone in more orientations";
    return false;
  }
  return true;
}

}  // namespace

CalibrationResult Calibrate(const std::vector<CalibrationSet>& sets,
                            const CalibrationOptions& options,
                            const AccelCalibration& initial_guess) {
  CalibrationResult result;
  result.calibration = initial_guess;
  if (!options.IsValid(&result.why)) return result;
  std::string why;
  if (!initial_guess.IsValid(&why)) {
    result.why = "initial guess: " + why;
    return result;
  }
  std::vector<CalibrationSet> usable;
  usable.reserve(sets.size());
  for (const CalibrationSet& set : sets) {
    if (!set.mean.allFinite() || !(set.mean.norm() > 0.0)) {
      ++result.num_sets_skipped;
      continue;
    }
    usable.push_back(set);
  }
  result.num_sets = static_cast<int>(usable.size());
  const int n = result.num_sets;
  const double g = options.gravity;
  result.initial_cost = CalibrationCost(usable, initial_guess, g);
  if (n < options.min_sets) {
    result.why =
        "too few calibration sets: " + std::to_string(n) + " usable (" +
        std::to_string(result.num_sets_skipped) + " skipped), need at least " +
        std::to_string(options.min_sets) + " for the 6 unknowns of eq. (1)";
    return result;
  }

  if (!CheckSetGeometry(usable, initial_guess, options, &result)) return result;

  auto to_calibration = [g](const Eigen::VectorXd& x) {
    AccelCalibration c;
    c.scale = Eigen::Vector3d::Ones() + x.head<3>() / g;
    c.bias = x.tail<3>();
    return c;
  };
  const CostFunctionWithGradient f = [&](const Eigen::VectorXd& x,
                                         Eigen::VectorXd* grad) {
    Eigen::Matrix<double, 6, 1> g6;
    const double cost =
        CalibrationCost(usable, to_calibration(x), g, grad ? &g6 : nullptr);
    if (grad != nullptr) {
      grad->resize(6);
      grad->head<3>() = g6.head<3>() / g;  // d/d(g (S - 1)) = (1/g) d/dS.
      grad->tail<3>() = g6.tail<3>();
    }
    return cost;
  };
  Eigen::VectorXd x0(6);
  x0.head<3>() = g * (initial_guess.scale - Eigen::Vector3d::Ones());
  x0.tail<3>() = initial_guess.bias;
  const MinimizerResult min = MinimizeAlternating(f, x0, options.minimizer);
  result.rounds = min.iterations;
  result.evaluations = min.evaluations;
  result.converged = min.converged;
  const AccelCalibration found = to_calibration(min.x);
  if (!found.bias.allFinite() || !found.scale.allFinite() ||
      !std::isfinite(min.cost)) {
    result.why = "minimisation failed: " + min.termination;
    return result;
  }
  if ((found.bias.array().abs() > options.max_abs_bias).any() ||
      (found.scale.array() < options.min_scale).any() ||
      (found.scale.array() > options.max_scale).any()) {
    result.why = "implausible calibration (bias [" + Num(found.bias.x()) +
                 ", " + Num(found.bias.y()) + ", " + Num(found.bias.z()) +
                 "], scale [" + Num(found.scale.x()) + ", " +
                 Num(found.scale.y()) + ", " + Num(found.scale.z()) +
                 "]); sets may include motion";
    result.cost = min.cost;
    return result;
  }
  result.calibration = found;
  result.cost = min.cost;
  result.rms_residual = std::sqrt(min.cost / n);
  result.ok = true;
  return result;
}

MagnitudeStats EvaluateMagnitudes(const std::vector<CalibrationSet>& sets,
                                  const AccelCalibration& calibration,
                                  double gravity) {
  MagnitudeStats stats;
  std::vector<double> mags;
  for (const CalibrationSet& set : sets) {
    if (!set.mean.allFinite()) continue;
    const double m = calibration.Apply(set.mean).norm();
    if (std::isfinite(m)) mags.push_back(m);
  }
  stats.num_sets = static_cast<int>(mags.size());
  if (mags.empty()) return stats;
  for (double m : mags) stats.mean += m;
  stats.mean /= static_cast<double>(mags.size());
  for (double m : mags) {
    stats.variance += (m - stats.mean) * (m - stats.mean);
    stats.mean_squared_gravity_error += (m - gravity) * (m - gravity);
  }
  stats.variance /= static_cast<double>(mags.size());
  stats.mean_squared_gravity_error /= static_cast<double>(mags.size());
  return stats;
}

// ---------------------------------------------------------------------------
bool MergeOptions::IsValid(std::string* why) const {
  if (max_sets < 1) return Fail(why, "max_sets must be >= 1");
  if (!NonNegative(min_separation_deg) || min_separation_deg > 180.0) {
    return Fail(why, "min_separation_deg must be in [0, 180]");
  }
  return true;
}

std::vector<CalibrationSet> MergeCalibrationSets(
    const std::vector<CalibrationSet>& stored,
    const std::vector<CalibrationSet>& fresh, const MergeOptions& options) {
  std::vector<CalibrationSet> kept;
  if (!options.IsValid(nullptr)) return kept;
  auto consider = [&](const CalibrationSet& set) {
    if (static_cast<int>(kept.size()) >= options.max_sets) return;
    if (!set.mean.allFinite() || !(set.mean.norm() > 0.0)) return;
    for (const CalibrationSet& k : kept) {
      if (AngleDeg(k.mean, set.mean) < options.min_separation_deg) return;
    }
    kept.push_back(set);
  };
  for (const CalibrationSet& set : fresh) consider(set);
  for (const CalibrationSet& set : stored) consider(set);
  return kept;
}

// ---------------------------------------------------------------------------
bool OnlineCalibrationOptions::IsValid(std::string* why) const {
  if (!detector.IsValid(why) || !calibration.IsValid(why) || !merge.IsValid(why)) return false;
  if (!Positive(check_interval_s) || !Positive(max_buffer_s) ||
      max_buffer_s < detector.min_duration_s + 2.0 * detector.edge_trim_s) {
    return Fail(why, "need check_interval_s > 0 and max_buffer_s >= the detector's "
                     "min_duration_s plus both edge trims");
  }
  if (max_buffer_samples < 2 * detector.min_window_samples) {
    return Fail(why, "max_buffer_samples must hold two detector windows");
  }
  return true;
}

OnlineCalibrator::OnlineCalibrator(const OnlineCalibrationOptions& options,
                                   std::optional<AccelCalibration> stored,
                                   std::vector<CalibrationSet> stored_sets)
    : options_(options.IsValid(nullptr) ? options : OnlineCalibrationOptions()),
      calibration_(std::move(stored)),
      stored_(std::move(stored_sets)) {
  merged_ = MergeCalibrationSets(stored_, {}, options_.merge);
}

namespace {

// A CalibrationSet: 6 doubles, an int32 and two int64.
constexpr size_t kCalibrationSetBytes = 6 * 8 + 4 + 2 * 8;
// No session keeps more (MergeOptions::max_sets bounds the fresh and the merged sets; the
// stored ones come from the store, which keeps the merged ones).
constexpr size_t kMaxStateSets = 100000;

void SaveSets(const std::vector<CalibrationSet>& sets, StateWriter& w) {
  w.U32(static_cast<uint32_t>(sets.size()));
  for (const CalibrationSet& s : sets) {
    for (int i = 0; i < 3; ++i) w.F64(s.mean[i]);
    for (int i = 0; i < 3; ++i) w.F64(s.stddev[i]);
    w.I32(s.num_samples);
    w.I64(s.start_us);
    w.I64(s.end_us);
  }
}

bool LoadSets(StateReader& r, std::vector<CalibrationSet>* sets) {
  size_t n;
  if (!r.Count(kCalibrationSetBytes, kMaxStateSets, &n)) return false;
  std::vector<CalibrationSet> out(n);
  for (CalibrationSet& s : out) {
    for (int i = 0; i < 3; ++i) {
      if (!r.F64(&s.mean[i])) return false;
    }
    for (int i = 0; i < 3; ++i) {
      if (!r.F64(&s.stddev[i])) return false;
    }
    int32_t samples;
    if (!r.I32(&samples) || !r.I64(&s.start_us) || !r.I64(&s.end_us)) return false;
    s.num_samples = samples;
  }
  *sets = std::move(out);
  return true;
}

}  // namespace

void OnlineCalibrator::SaveState(StateWriter& w) const {
  w.Bool(calibration_.has_value());
  const AccelCalibration c = calibration_.value_or(AccelCalibration::Identity());
  for (int i = 0; i < 3; ++i) w.F64(c.bias[i]);
  for (int i = 0; i < 3; ++i) w.F64(c.scale[i]);
  SaveSets(stored_, w);
  SaveSets(fresh_, w);
  w.I32(found_);
  w.Bool(refit_);
  w.F64(residual_);
}

bool OnlineCalibrator::LoadState(StateReader& r) {
  bool has_calibration;
  AccelCalibration c;
  if (!r.Bool(&has_calibration)) return false;
  for (int i = 0; i < 3; ++i) {
    if (!r.F64(&c.bias[i])) return false;
  }
  for (int i = 0; i < 3; ++i) {
    if (!r.F64(&c.scale[i])) return false;
  }
  std::vector<CalibrationSet> stored, fresh;
  int32_t found;
  bool refit;
  double residual;
  if (!LoadSets(r, &stored) || !LoadSets(r, &fresh) || !r.I32(&found) || !r.Bool(&refit) ||
      !r.F64(&residual)) {
    return false;
  }
  std::string why;
  if (has_calibration && !c.IsValid(&why)) {
    return r.Fail("the calibration in use is invalid: " + why);
  }
  if (found < 0 || !std::isfinite(residual)) return r.Fail("the calibration counts are invalid");
  OnlineCalibrator loaded(options_, std::nullopt, std::move(stored));
  if (has_calibration) loaded.calibration_ = c;
  loaded.fresh_ = std::move(fresh);
  loaded.merged_ = MergeCalibrationSets(loaded.stored_, loaded.fresh_, options_.merge);
  loaded.found_ = found;
  loaded.refit_ = refit;
  loaded.residual_ = residual;
  *this = std::move(loaded);
  return true;
}

bool OnlineCalibrator::Add(const Vector3Sample& raw) {
  if (!raw.v.allFinite() || (!buffer_.empty() && raw.t_us <= buffer_.back().t_us)) {
    return false;
  }
  if (buffer_.empty()) {
    next_check_us_ = raw.t_us + static_cast<int64_t>(options_.check_interval_s * 1e6);
  }
  buffer_.push_back(raw);
  const bool full =
      static_cast<int>(buffer_.size()) >= options_.max_buffer_samples ||
      1e-6 * static_cast<double>(raw.t_us - buffer_.front().t_us) >= options_.max_buffer_s;
  if (!full && raw.t_us < next_check_us_) return false;
  next_check_us_ = raw.t_us + static_cast<int64_t>(options_.check_interval_s * 1e6);
  if (!full && TailIsQuiet()) return false;  // A static segment may still be open.
  return Detect(false);
}

bool OnlineCalibrator::Finish() { return Detect(true); }

bool OnlineCalibrator::TailIsQuiet() const {
  const int64_t window_us =
      static_cast<int64_t>(std::llround(options_.detector.detector_window_s * 1e6));
  const int64_t max_gap_us =
      static_cast<int64_t>(std::llround(options_.detector.max_gap_s * 1e6));
  const Vector3Sample& last = buffer_.back();
  const Eigen::Vector3d ref = last.v;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sumsq = Eigen::Vector3d::Zero();
  double msum = 0.0, msumsq = 0.0;
  size_t count = 0;
  for (size_t i = buffer_.size(); i-- > 0;) {
    const Vector3Sample& s = buffer_[i];
    if (s.t_us <= last.t_us - window_us) break;
    if (i + 1 < buffer_.size() && buffer_[i + 1].t_us - s.t_us > max_gap_us) break;
    const Eigen::Vector3d d = s.v - ref;
    const double mag = s.v.norm() - options_.detector.gravity;
    sum += d;
    sumsq += d.cwiseAbs2();
    msum += mag;
    msumsq += mag * mag;
    ++count;
  }
  return IsQuietWindow(count, ref, sum, sumsq, msum, msumsq, options_.detector);
}

bool OnlineCalibrator::Detect(bool all) {
  if (buffer_.empty()) return false;
  const QuasiStaticResult found = DetectQuasiStaticSets(buffer_, options_.detector);
  // Keep the last detector window: a segment starting there is not lost.
  const int64_t keep_from =
      all ? buffer_.back().t_us + 1
          : buffer_.back().t_us -
                static_cast<int64_t>(std::llround(options_.detector.detector_window_s * 1e6));
  buffer_.erase(buffer_.begin(),
                std::find_if(buffer_.begin(), buffer_.end(),
                             [&](const Vector3Sample& s) { return s.t_us >= keep_from; }));
  return found.ok && Absorb(found.sets);
}

bool OnlineCalibrator::Absorb(const std::vector<CalibrationSet>& found) {
  if (found.empty()) return false;
  found_ += static_cast<int>(found.size());
  // Newest first, as many as the merge can keep: a long session holds a bounded list, and
  // its latest sets describe the sensor as it is now.
  fresh_.insert(fresh_.begin(), found.rbegin(), found.rend());
  if (static_cast<int>(fresh_.size()) > options_.merge.max_sets) {
    fresh_.resize(options_.merge.max_sets);
  }
  merged_ = MergeCalibrationSets(stored_, fresh_, options_.merge);
  if (static_cast<int>(merged_.size()) < options_.calibration.min_sets) return false;
  const CalibrationResult fit = Calibrate(
      merged_, options_.calibration, calibration_.value_or(AccelCalibration::Identity()));
  if (!fit.ok) return false;
  calibration_ = fit.calibration;
  refit_ = true;
  residual_ = fit.cost;
  return true;
}

}  // namespace xins::engine
