// Tests for engine/src/ins/calibration.cc and engine/src/ins/minimizer.cc on
// simulated data with known truth (XINS "Accelerometer Calibration" and
// "Evaluation of the accelerometer calibration"). All randomness comes from
// seeded std::mt19937 generators in this file.
#include "xins/engine/ins/calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "gtest/gtest.h"
#include "xins/engine/fusion/session.h"
#include "xins/engine/ins/minimizer.h"
#include "xins/engine/ins/sensor_data.h"

namespace xins::engine {
namespace {

constexpr double kG = kStandardGravity;
constexpr double kPi = 3.14159265358979323846;
constexpr double kRate = 50.0;      // Hz.
constexpr int64_t kStepUs = 20000;  // 1 / kRate.
constexpr double kNoise = 0.02;     // m/s^2 per sample and axis.

Eigen::Vector3d RandomUnit(std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = Eigen::Vector3d(n(*rng), n(*rng), n(*rng));
  } while (v.norm() < 1e-6);
  return v.normalized();
}

// A per-device error: |b| in [0.1, 0.3] m/s^2 with random sign, S in
// [0.97, 1.03].
AccelCalibration RandomDeviceError(std::mt19937* rng) {
  std::uniform_real_distribution<double> mag(0.1, 0.3), scale(0.97, 1.03);
  std::bernoulli_distribution sign(0.5);
  AccelCalibration truth;
  for (int a = 0; a < 3; ++a) {
    truth.bias[a] = (sign(*rng) ? 1.0 : -1.0) * mag(*rng);
    truth.scale[a] = scale(*rng);
  }
  return truth;
}

// Raw samples of a phone at rest with gravity direction `up` (phone frame): the
// true specific force is g * up, the sensor reports truth.Distort(g * up) plus
// white noise.
std::vector<Vector3Sample> StaticSamples(const AccelCalibration& truth,
                                         const Eigen::Vector3d& up, int count,
                                         int64_t t0_us, std::mt19937* rng,
                                         double noise = kNoise) {
  std::normal_distribution<double> n(0.0, noise);
  std::vector<Vector3Sample> out;
  const Eigen::Vector3d clean = truth.Distort(kG * up);
  for (int i = 0; i < count; ++i) {
    out.push_back({t0_us + i * kStepUs,
                   clean + Eigen::Vector3d(n(*rng), n(*rng), n(*rng))});
  }
  return out;
}

// A calibration set computed the way the detector does: the mean of the
// samples.
CalibrationSet SetFromSamples(const std::vector<Vector3Sample>& s) {
  CalibrationSet set;
  for (const auto& x : s) set.mean += x.v;
  set.mean /= static_cast<double>(s.size());
  set.num_samples = static_cast<int>(s.size());
  set.start_us = s.front().t_us;
  set.end_us = s.back().t_us;
  return set;
}

std::vector<CalibrationSet> RandomSets(const AccelCalibration& truth, int count,
                                       int samples_per_set, std::mt19937* rng) {
  std::vector<CalibrationSet> sets;
  for (int k = 0; k < count; ++k) {
    sets.push_back(SetFromSamples(StaticSamples(
        truth, RandomUnit(rng), samples_per_set, k * 10'000'000LL, rng)));
  }
  return sets;
}

// ---------------------------------------------------------------------------
// CalibrationTest: the must-show, over several seeds.
class CalibrationSeedTest : public ::testing::TestWithParam<int> {};

TEST_P(CalibrationSeedTest,
       RecoversDeviceErrorFrom12RandomSetsAndFlattensOther38) {
  std::mt19937 rng(GetParam());
  const AccelCalibration truth = RandomDeviceError(&rng);
  // 50 sets of 2 s at 50 Hz in random orientations; 12 train, 38 test (the
  // paper's split).
  const std::vector<CalibrationSet> all = RandomSets(truth, 50, 100, &rng);
  const std::vector<CalibrationSet> train(all.begin(), all.begin() + 12);
  const std::vector<CalibrationSet> test(all.begin() + 12, all.end());

  const CalibrationResult result = Calibrate(train);
  ASSERT_TRUE(result.ok) << result.why;
  EXPECT_TRUE(result.converged);
  EXPECT_EQ(result.num_sets, 12);
  EXPECT_LT(result.cost, result.initial_cost);

  // The minimiser truly minimised: the truth is no better than the result on
  // the train sets.
  EXPECT_LE(result.cost, CalibrationCost(train, truth, kG) + 1e-12);

  const Eigen::Vector3d bias_error =
      (result.calibration.bias - truth.bias).cwiseAbs();
  const Eigen::Vector3d scale_error =
      (result.calibration.scale - truth.scale).cwiseAbs();
  EXPECT_LE(bias_error.maxCoeff(), 0.03)
      << "bias " << result.calibration.bias.transpose() << " truth "
      << truth.bias.transpose();
  EXPECT_LE(scale_error.maxCoeff(), 0.005)
      << "scale " << result.calibration.scale.transpose() << " truth "
      << truth.scale.transpose();

  const MagnitudeStats before =
      EvaluateMagnitudes(test, AccelCalibration::Identity());
  const MagnitudeStats after = EvaluateMagnitudes(test, result.calibration);
  ASSERT_EQ(after.num_sets, 38);
  EXPECT_LE(after.variance, 1e-3);
  EXPECT_LE(after.mean_squared_gravity_error, 1e-3);
  EXPECT_LT(after.variance, before.variance / 10.0);
  std::cout << "[figures] seed " << GetParam() << " max|bias err| "
            << bias_error.maxCoeff() << " max|scale err| "
            << scale_error.maxCoeff() << " test var before " << before.variance
            << " after " << after.variance << " (mse vs g before "
            << before.mean_squared_gravity_error << " after "
            << after.mean_squared_gravity_error << ") rounds " << result.rounds
            << " evals " << result.evaluations << " rcond "
            << result.reciprocal_condition << "\n";
}

INSTANTIATE_TEST_SUITE_P(Seeds, CalibrationSeedTest, ::testing::Range(1, 11));

TEST(CalibrationTest, ApplyAndDistortAreInverse) {
  AccelCalibration c;
  c.bias = Eigen::Vector3d(0.2, -0.1, 0.3);
  c.scale = Eigen::Vector3d(1.02, 0.98, 1.01);
  const Eigen::Vector3d a(1.0, -2.0, 9.0);
  EXPECT_LT((c.Apply(c.Distort(a)) - a).norm(), 1e-12);
  // XINS eq. (1): a_c = S (a_raw - b).
  EXPECT_NEAR(c.Apply(a).x(), 1.02 * (1.0 - 0.2), 1e-12);
  EXPECT_NEAR(c.Apply(a).z(), 1.01 * (9.0 - 0.3), 1e-12);
  std::string why;
  EXPECT_TRUE(c.IsValid(&why));
  c.scale.y() = -1.0;
  EXPECT_FALSE(c.IsValid(&why));
  EXPECT_FALSE(why.empty());
}

TEST(CalibrationTest, CostGradientMatchesFiniteDifferences) {
  std::mt19937 rng(7);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const std::vector<CalibrationSet> sets = RandomSets(truth, 12, 20, &rng);
  AccelCalibration at;
  at.bias = Eigen::Vector3d(0.05, -0.2, 0.1);
  at.scale = Eigen::Vector3d(1.01, 0.99, 1.02);
  Eigen::Matrix<double, 6, 1> grad;
  CalibrationCost(sets, at, kG, &grad);
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    AccelCalibration plus = at, minus = at;
    if (k < 3) {
      plus.scale[k] += h;
      minus.scale[k] -= h;
    } else {
      plus.bias[k - 3] += h;
      minus.bias[k - 3] -= h;
    }
    const double fd =
        (CalibrationCost(sets, plus, kG) - CalibrationCost(sets, minus, kG)) /
        (2 * h);
    EXPECT_NEAR(grad[k], fd, 1e-5 * std::max(1.0, std::abs(fd)))
        << "parameter " << k;
  }
}

TEST(CalibrationTest, CostIsEq3) {
  // Two sets, identity calibration: f = sum (|m_i| - g)^2.
  std::vector<CalibrationSet> sets(2);
  sets[0].mean = Eigen::Vector3d(0.0, 0.0, 10.0);
  sets[1].mean = Eigen::Vector3d(3.0, 4.0, 0.0);
  const double expected = (10.0 - kG) * (10.0 - kG) + (5.0 - kG) * (5.0 - kG);
  EXPECT_NEAR(CalibrationCost(sets, AccelCalibration::Identity(), kG), expected,
              1e-12);
}

TEST(CalibrationTest, RefusesTooFewSets) {
  std::mt19937 rng(3);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const CalibrationResult result = Calibrate(RandomSets(truth, 5, 100, &rng));
  EXPECT_FALSE(result.ok);
  EXPECT_NE(result.why.find("too few"), std::string::npos) << result.why;
  EXPECT_EQ(result.num_sets, 5);
  // The initial guess comes back untouched.
  EXPECT_EQ(result.calibration.bias, Eigen::Vector3d::Zero());
  EXPECT_FALSE(Calibrate({}).ok);
}

TEST(CalibrationTest, RefusesSetsInOneOrientation) {
  std::mt19937 rng(4);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const Eigen::Vector3d up = RandomUnit(&rng);
  std::vector<CalibrationSet> sets;
  for (int k = 0; k < 12; ++k) {
    sets.push_back(
        SetFromSamples(StaticSamples(truth, up, 100, k * 10'000'000LL, &rng)));
  }
  const CalibrationResult result = Calibrate(sets);
  EXPECT_FALSE(result.ok);
  EXPECT_NE(result.why.find("one orientation"), std::string::npos)
      << result.why;
}

TEST(CalibrationTest, RefusesRotationsAboutOneAxis) {
  // Every gravity direction in the phone's x-y plane: b_z and S_z are
  // unobservable.
  std::mt19937 rng(5);
  const AccelCalibration truth = RandomDeviceError(&rng);
  std::vector<CalibrationSet> sets;
  for (int k = 0; k < 12; ++k) {
    const double angle = 2.0 * kPi * k / 12.0 + 0.1;
    const Eigen::Vector3d up(std::cos(angle), std::sin(angle), 0.0);
    sets.push_back(
        SetFromSamples(StaticSamples(truth, up, 100, k * 10'000'000LL, &rng)));
  }
  const CalibrationResult result = Calibrate(sets);
  EXPECT_FALSE(result.ok);
  EXPECT_NE(result.why.find("constrain"), std::string::npos) << result.why;
}

TEST(CalibrationTest, SkipsNonFiniteSets) {
  std::mt19937 rng(6);
  const AccelCalibration truth = RandomDeviceError(&rng);
  std::vector<CalibrationSet> sets = RandomSets(truth, 12, 100, &rng);
  CalibrationSet bad;
  bad.mean = Eigen::Vector3d(std::nan(""), 0.0, 9.8);
  sets.insert(sets.begin() + 3, bad);
  bad.mean = Eigen::Vector3d(0.0, std::numeric_limits<double>::infinity(), 9.8);
  sets.push_back(bad);
  const CalibrationResult result = Calibrate(sets);
  ASSERT_TRUE(result.ok) << result.why;
  EXPECT_EQ(result.num_sets, 12);
  EXPECT_EQ(result.num_sets_skipped, 2);
  EXPECT_TRUE(result.calibration.bias.allFinite());
  EXPECT_LE((result.calibration.bias - truth.bias).cwiseAbs().maxCoeff(), 0.03);

  // Mostly bad: too few usable sets remain.
  std::vector<CalibrationSet> mostly_bad(10, bad);
  for (int k = 0; k < 4; ++k) mostly_bad.push_back(sets[k == 3 ? 4 : k]);
  const CalibrationResult refused = Calibrate(mostly_bad);
  EXPECT_FALSE(refused.ok);
  EXPECT_NE(refused.why.find("too few"), std::string::npos) << refused.why;
}

TEST(CalibrationTest, RejectsInvalidOptionsAndInitialGuess) {
  std::mt19937 rng(8);
  const std::vector<CalibrationSet> sets =
      RandomSets(RandomDeviceError(&rng), 12, 50, &rng);
  CalibrationOptions options;
  options.gravity = -1.0;
  EXPECT_FALSE(Calibrate(sets, options).ok);
  options = CalibrationOptions();
  options.min_sets = 3;
  EXPECT_FALSE(Calibrate(sets, options).ok);
  AccelCalibration guess;
  guess.bias.x() = std::nan("");
  const CalibrationResult r = Calibrate(sets, CalibrationOptions(), guess);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.why.find("initial guess"), std::string::npos) << r.why;
}

TEST(CalibrationTest, LocalGravityOption) {
  // A device at a place where g = 9.78: calibrating with the right g recovers
  // the truth.
  std::mt19937 rng(9);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const double local_g = 9.78;
  std::vector<CalibrationSet> sets;
  std::normal_distribution<double> n(0.0, kNoise / 10.0);
  for (int k = 0; k < 12; ++k) {
    CalibrationSet s;
    s.mean = truth.Distort(local_g * RandomUnit(&rng)) +
             Eigen::Vector3d(n(rng), n(rng), n(rng));
    s.num_samples = 100;
    sets.push_back(s);
  }
  CalibrationOptions options;
  options.gravity = local_g;
  const CalibrationResult result = Calibrate(sets, options);
  ASSERT_TRUE(result.ok) << result.why;
  EXPECT_LE((result.calibration.scale - truth.scale).cwiseAbs().maxCoeff(),
            0.005);
  EXPECT_LE((result.calibration.bias - truth.bias).cwiseAbs().maxCoeff(), 0.03);
}

TEST(CalibrationTest, RefinesAcrossSessionsFromStoredCalibration) {
  std::mt19937 rng(10);
  const AccelCalibration truth = RandomDeviceError(&rng);
  // Session 1: 8 sets. Session 2: 8 more. Test on 30 others.
  const std::vector<CalibrationSet> session1 = RandomSets(truth, 8, 100, &rng);
  const std::vector<CalibrationSet> session2 = RandomSets(truth, 8, 100, &rng);
  const std::vector<CalibrationSet> test = RandomSets(truth, 30, 100, &rng);
  const CalibrationResult first = Calibrate(session1);
  ASSERT_TRUE(first.ok) << first.why;

  const std::vector<CalibrationSet> merged =
      MergeCalibrationSets(session1, session2);
  EXPECT_EQ(merged.size(), 16u);
  const CalibrationResult refined =
      Calibrate(merged, CalibrationOptions(), first.calibration);
  ASSERT_TRUE(refined.ok) << refined.why;
  const CalibrationResult cold = Calibrate(merged);
  ASSERT_TRUE(cold.ok) << cold.why;
  // Seeding from the stored calibration starts much closer to the optimum ...
  EXPECT_LT(refined.initial_cost, cold.initial_cost / 10.0);
  // ... and ends at the same optimum as a cold start.
  EXPECT_NEAR(refined.cost, cold.cost, 1e-9 + 1e-6 * cold.cost);
  EXPECT_LT((refined.calibration.bias - cold.calibration.bias).norm(), 1e-4);
  EXPECT_LE((refined.calibration.bias - truth.bias).cwiseAbs().maxCoeff(),
            0.03);
  EXPECT_LE(EvaluateMagnitudes(test, refined.calibration).variance, 1e-3);
}

TEST(CalibrationTest, MergeKeepsFreshFirstDropsRedundantAndCaps) {
  std::vector<CalibrationSet> stored(3), fresh(2);
  stored[0].mean = Eigen::Vector3d(0, 0, 9.8);
  stored[1].mean = Eigen::Vector3d(9.8, 0, 0);
  stored[2].mean = Eigen::Vector3d(0, 9.8, 0);
  stored[2].num_samples = 1;
  fresh[0].mean =
      Eigen::Vector3d(0.05, 0, 9.8);  // 0.3 deg from stored[0]: redundant.
  fresh[1].mean = Eigen::Vector3d(0, -9.8, 0);
  fresh[0].num_samples = 7;
  const std::vector<CalibrationSet> merged =
      MergeCalibrationSets(stored, fresh);
  ASSERT_EQ(merged.size(), 4u);
  EXPECT_EQ(merged[0].num_samples, 7);  // The fresh one won over stored[0].
  EXPECT_EQ(merged[1].mean, fresh[1].mean);
  EXPECT_EQ(merged[2].mean, stored[1].mean);
  MergeOptions cap;
  cap.max_sets = 2;
  EXPECT_EQ(MergeCalibrationSets(stored, fresh, cap).size(), 2u);
  stored[1].mean.x() = std::nan("");
  EXPECT_EQ(MergeCalibrationSets(stored, fresh).size(), 3u);
}

// ---------------------------------------------------------------------------
// AllanVarianceTest.

// Least-squares slope of log(var) against log(tau) over points with tau in [lo,
// hi].
double LogLogSlope(const AllanResult& r, int axis, double lo, double hi) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (const AllanPoint& p : r.points) {
    if (p.tau_s < lo || p.tau_s > hi) continue;
    const double x = std::log(p.tau_s), y = std::log(p.variance[axis]);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
    ++n;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

// Stationary recording: white noise of std `white` per sample plus (optionally)
// a random walk of the bias with rate-random-walk coefficient k (m/s^2 /
// sqrt(s)).
std::vector<Vector3Sample> StaticRecording(double minutes, double white,
                                           double k, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  const int count = static_cast<int>(minutes * 60.0 * kRate);
  const double walk_step = k * std::sqrt(1.0 / kRate);
  Eigen::Vector3d walk = Eigen::Vector3d::Zero();
  const Eigen::Vector3d gravity(0.3, -0.2, kG);
  std::vector<Vector3Sample> out(count);
  for (int i = 0; i < count; ++i) {
    walk += walk_step * Eigen::Vector3d(n(rng), n(rng), n(rng));
    out[i].t_us = i * kStepUs;
    out[i].v = gravity + walk + white * Eigen::Vector3d(n(rng), n(rng), n(rng));
  }
  return out;
}

TEST(AllanVarianceTest, WhiteNoiseFallsAsOneOverTau) {
  const std::vector<Vector3Sample> rec = StaticRecording(30.0, kNoise, 0.0, 11);
  for (bool overlapping : {true, false}) {
    AllanOptions options;
    options.overlapping = overlapping;
    const AllanResult r = ComputeAllanVariance(rec, options);
    ASSERT_TRUE(r.ok) << r.why;
    EXPECT_NEAR(r.sample_period_s, 0.02, 1e-12);
    EXPECT_EQ(r.num_samples, static_cast<int>(rec.size()));
    ASSERT_GT(r.points.size(), 20u);
    EXPECT_EQ(r.points.front().cluster_size, 1);
    for (int a = 0; a < 3; ++a) {
      const double slope = LogLogSlope(r, a, 0.02, 20.0);
      EXPECT_NEAR(slope, -1.0, 0.08)
          << "axis " << a << " overlapping " << overlapping;
      // sigma^2(m dt) = white^2 / m for white noise.
      for (const AllanPoint& p : r.points) {
        if (p.cluster_size == 1 || p.cluster_size == 10 ||
            p.cluster_size == 50) {
          EXPECT_NEAR(p.variance[a], kNoise * kNoise / p.cluster_size,
                      0.15 * kNoise * kNoise / p.cluster_size)
              << "m " << p.cluster_size;
        }
      }
    }
    // Increasing tau, at least min_clusters blocks at the largest.
    for (size_t i = 1; i < r.points.size(); ++i) {
      EXPECT_GT(r.points[i].tau_s, r.points[i - 1].tau_s);
    }
    EXPECT_GE(static_cast<int>(rec.size()) / r.points.back().cluster_size,
              options.min_clusters);
  }
}

TEST(AllanVarianceTest,
     OverlappingMatchesNonOverlappingOnHandComputedSequence) {
  // y = 0, 1, 0, 1, ...: blocks of m=1 differ by 1 -> 0.5; blocks of m=2 are
  // all 0.5 -> 0.
  std::vector<double> y;
  for (int i = 0; i < 20; ++i) y.push_back(i % 2);
  for (bool overlapping : {true, false}) {
    const std::vector<double> v =
        AllanVarianceOfSequence(y, {1, 2, 20}, overlapping);
    EXPECT_NEAR(v[0], 0.5, 1e-12);
    EXPECT_NEAR(v[1], 0.0, 1e-12);
    EXPECT_TRUE(std::isnan(v[2]));  // One block only.
  }
  // y = 0, 0, 1, 1, ...: disjoint pairs alternate 0, 1 -> 0.5; overlapping pair
  // means run 0, 0.5, 1, 0.5, ... so half the lag-2 differences are 0 -> 0.25.
  std::vector<double> pairs;
  for (int i = 0; i < 40; ++i) pairs.push_back((i / 2) % 2);
  EXPECT_NEAR(AllanVarianceOfSequence(pairs, {2}, false)[0], 0.5, 1e-12);
  EXPECT_NEAR(AllanVarianceOfSequence(pairs, {2}, true)[0], 0.25, 0.01);
  // A ramp y = i: block means differ by m, so sigma^2 = m^2 / 2.
  std::vector<double> ramp;
  for (int i = 0; i < 30; ++i) ramp.push_back(i);
  const std::vector<double> v = AllanVarianceOfSequence(ramp, {3}, false);
  EXPECT_NEAR(v[0], 4.5, 1e-9);
}

TEST(AllanVarianceTest, RandomWalkTurnsTheCurveUpAndWindowIsAtTheKnee) {
  // 160 minutes like the paper. White N = 0.02 * sqrt(0.02) and a bias random
  // walk K chosen so that the curve's minimum is at T* = sqrt(3) N / K = 15 s.
  const double n_coef = kNoise * std::sqrt(1.0 / kRate);
  const double t_star = 15.0;
  const double k_coef = std::sqrt(3.0) * n_coef / t_star;
  const std::vector<Vector3Sample> rec =
      StaticRecording(160.0, kNoise, k_coef, 12);
  const AllanResult r = ComputeAllanVariance(rec);
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_GT(r.points.back().tau_s, 500.0);
  for (int a = 0; a < 3; ++a) {
    // Minimum location.
    const AllanPoint* min_point = &r.points.front();
    for (const AllanPoint& p : r.points) {
      if (p.variance[a] < min_point->variance[a]) min_point = &p;
    }
    EXPECT_GT(min_point->tau_s, t_star / 2.5) << "axis " << a;
    EXPECT_LT(min_point->tau_s, t_star * 2.5) << "axis " << a;
    // White-noise slope on the left, rising on the right.
    EXPECT_NEAR(LogLogSlope(r, a, 0.02, 1.0), -1.0, 0.1);
    EXPECT_GT(LogLogSlope(r, a, 5.0 * t_star, 1000.0), 0.4);
    EXPECT_GT(r.points.back().variance[a], 3.0 * min_point->variance[a]);
  }

  // The window: analytic knee of D(T) = sqrt(N^2/T + K^2 T/3) with the same
  // rule.
  const AveragingWindowOptions wo;
  auto d = [&](double t) {
    return std::sqrt(n_coef * n_coef / t + k_coef * k_coef * t / 3.0);
  };
  const double d_min = d(std::min(t_star, wo.max_window_s));
  double knee = wo.min_window_s;
  while (d(knee) > (1.0 + wo.floor_tolerance) * d_min) knee *= 1.001;
  const AveragingWindowResult w = ChooseAveragingWindow(r, wo);
  ASSERT_TRUE(w.ok) << w.why;
  EXPECT_GE(w.window_s, wo.min_window_s);
  EXPECT_LE(w.window_s, wo.max_window_s);
  EXPECT_GT(w.window_s, knee / 1.5) << "knee " << knee;
  EXPECT_LT(w.window_s, knee * 1.5) << "knee " << knee;
  std::cout << "[figures] allan: T* " << t_star << " s, analytic knee " << knee
            << " s, chosen window " << w.window_s << " s (axes "
            << w.axis_window_s.transpose() << ")\n";
}

TEST(AllanVarianceTest, WhiteNoiseWindowFollowsTheToleranceRule) {
  const std::vector<Vector3Sample> rec = StaticRecording(20.0, kNoise, 0.0, 13);
  const AllanResult r = ComputeAllanVariance(rec);
  ASSERT_TRUE(r.ok);
  // No floor: the rule picks near max_window / (1 + tol)^2.
  AveragingWindowOptions wo;
  AveragingWindowResult w = ChooseAveragingWindow(r, wo);
  ASSERT_TRUE(w.ok) << w.why;
  const double expected =
      wo.max_window_s / std::pow(1.0 + wo.floor_tolerance, 2);
  EXPECT_GT(w.window_s, expected / 1.4);
  EXPECT_LE(w.window_s, wo.max_window_s);
  // The absolute criterion: D(T) = N / sqrt(T) <= 0.002 m/s^2 at T = N^2 /
  // 0.002^2 = 2 s.
  wo.absolute_tolerance = 0.002;
  w = ChooseAveragingWindow(r, wo);
  ASSERT_TRUE(w.ok) << w.why;
  EXPECT_GT(w.window_s, 1.5);
  EXPECT_LT(w.window_s, 2.8);
}

TEST(AllanVarianceTest, DropsNonFiniteSamplesAndRejectsShortInput) {
  std::vector<Vector3Sample> rec = StaticRecording(10.0, kNoise, 0.0, 14);
  const AllanResult clean = ComputeAllanVariance(rec);
  ASSERT_TRUE(clean.ok);
  // Corrupt 1% of the samples.
  for (size_t i = 0; i < rec.size(); i += 100) {
    rec[i].v[i % 3] =
        (i % 200 == 0) ? std::nan("") : std::numeric_limits<double>::infinity();
  }
  const AllanResult r = ComputeAllanVariance(rec);
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_EQ(r.num_dropped, static_cast<int>((rec.size() + 99) / 100));
  ASSERT_EQ(r.points.size(), clean.points.size());
  for (size_t i = 0; i < r.points.size(); ++i) {
    ASSERT_TRUE(r.points[i].variance.allFinite());
    if (r.points[i].tau_s < 10.0) {
      EXPECT_NEAR(r.points[i].variance.x() / clean.points[i].variance.x(), 1.0,
                  0.15);
    }
  }
  const std::vector<Vector3Sample> tiny(rec.begin() + 1, rec.begin() + 5);
  const AllanResult short_result = ComputeAllanVariance(tiny);
  EXPECT_FALSE(short_result.ok);
  EXPECT_FALSE(short_result.why.empty());
  EXPECT_FALSE(ChooseAveragingWindow(short_result).ok);
  // No window in range: the recording is far shorter than min_window_s allows.
  AveragingWindowOptions wo;
  wo.min_window_s = 100.0;
  wo.max_window_s = 200.0;
  const std::vector<Vector3Sample> minute(rec.begin(), rec.begin() + 3000);
  EXPECT_FALSE(ChooseAveragingWindow(ComputeAllanVariance(minute), wo).ok);
}

// ---------------------------------------------------------------------------
// QuasiStaticTest.

struct Segment {
  bool still;
  double seconds;
};

struct SimulatedStream {
  std::vector<Vector3Sample> samples;
  std::vector<std::pair<int64_t, int64_t>>
      static_spans;  // True [start, end] of still parts.
  std::vector<Eigen::Vector3d> static_means;  // True raw mean of each.
};

// Still segments hold a fresh random orientation; moving segments rotate the
// phone from the previous orientation to the next one while shaking it with 2
// m/s^2 at 2 Hz.
SimulatedStream Simulate(const std::vector<Segment>& segments,
                         const AccelCalibration& truth, std::mt19937* rng) {
  SimulatedStream out;
  std::normal_distribution<double> n(0.0, kNoise);
  std::vector<Eigen::Vector3d> ups;
  for (const Segment& s : segments)
    ups.push_back(s.still ? RandomUnit(rng) : Eigen::Vector3d());
  int64_t t = 0;
  for (size_t k = 0; k < segments.size(); ++k) {
    const int count =
        static_cast<int>(std::lround(segments[k].seconds * kRate));
    if (segments[k].still) {
      out.static_spans.push_back({t, t + (count - 1) * kStepUs});
      out.static_means.push_back(truth.Distort(kG * ups[k]));
      for (int i = 0; i < count; ++i, t += kStepUs) {
        out.samples.push_back(
            {t, truth.Distort(kG * ups[k]) +
                    Eigen::Vector3d(n(*rng), n(*rng), n(*rng))});
      }
    } else {
      const Eigen::Vector3d from =
          k > 0 ? ups[k - 1] : Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d to =
          k + 1 < segments.size() ? ups[k + 1] : Eigen::Vector3d::UnitX();
      const Eigen::Vector3d shake_axis = RandomUnit(rng);
      for (int i = 0; i < count; ++i, t += kStepUs) {
        const double u = static_cast<double>(i) / count;
        const double smooth = u * u * (3.0 - 2.0 * u);
        const Eigen::Vector3d up =
            ((1.0 - smooth) * from + smooth * to).normalized();
        const double ts = i / kRate;
        const Eigen::Vector3d a =
            kG * up + 2.0 * std::sin(2.0 * kPi * 2.0 * ts) * shake_axis;
        out.samples.push_back(
            {t, truth.Distort(a) + Eigen::Vector3d(n(*rng), n(*rng), n(*rng))});
      }
    }
  }
  return out;
}

TEST(QuasiStaticTest, FindsStaticSegmentsWithTheirTimesAndIgnoresMotion) {
  std::mt19937 rng(21);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const SimulatedStream s =
      Simulate({{true, 8.0},
                {false, 3.0},
                {true, 10.0},
                {false, 2.0},
                {true, 4.0},  // Shorter than min_duration_s: ignored.
                {false, 2.5},
                {true, 7.0},
                {false, 1.5}},
               truth, &rng);
  const QuasiStaticResult r = DetectQuasiStaticSets(s.samples);
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_EQ(r.num_samples_dropped, 0);
  ASSERT_EQ(r.sets.size(), 3u);
  const int truth_index[3] = {0, 1, 3};
  for (int k = 0; k < 3; ++k) {
    const auto& span = s.static_spans[truth_index[k]];
    const CalibrationSet& set = r.sets[k];
    EXPECT_NEAR(set.start_us * 1e-6, span.first * 1e-6, 0.5) << "set " << k;
    EXPECT_NEAR(set.end_us * 1e-6, span.second * 1e-6, 0.5) << "set " << k;
    // Never reaches into the motion.
    EXPECT_GE(set.start_us, span.first);
    EXPECT_LE(set.end_us, span.second);
    EXPECT_GE(set.DurationS(), QuasiStaticOptions().min_duration_s - 0.05);
    EXPECT_LT((set.mean - s.static_means[truth_index[k]]).norm(), 0.01)
        << "set " << k;
    EXPECT_NEAR(set.stddev.x(), kNoise, 0.005);
    EXPECT_EQ(set.num_samples,
              static_cast<int>((set.end_us - set.start_us) / kStepUs) + 1);
  }
}

TEST(QuasiStaticTest, MinDurationComesFromOptions) {
  std::mt19937 rng(22);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const SimulatedStream s = Simulate(
      {{true, 4.0}, {false, 2.0}, {true, 4.0}, {false, 2.0}}, truth, &rng);
  EXPECT_EQ(DetectQuasiStaticSets(s.samples).sets.size(), 0u);  // 6 s default.
  QuasiStaticOptions o;
  o.min_duration_s = 3.0;
  EXPECT_EQ(DetectQuasiStaticSets(s.samples, o).sets.size(), 2u);
}

TEST(QuasiStaticTest, SkipsBadSamplesAndSplitsAtGaps) {
  std::mt19937 rng(23);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const Eigen::Vector3d up = RandomUnit(&rng);
  std::vector<Vector3Sample> still =
      StaticSamples(truth, up, 500, 0, &rng);  // 10 s.
  // NaN, inf and a backwards timestamp inside the still segment.
  std::vector<Vector3Sample> bad = still;
  bad[100].v.x() = std::nan("");
  bad[200].v.z() = -std::numeric_limits<double>::infinity();
  bad.insert(bad.begin() + 300, Vector3Sample{bad[299].t_us - 5 * kStepUs,
                                              Eigen::Vector3d(50, 50, 50)});
  QuasiStaticResult r = DetectQuasiStaticSets(bad);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.num_samples_dropped, 3);
  ASSERT_EQ(r.sets.size(), 1u);
  EXPECT_TRUE(r.sets[0].mean.allFinite());
  EXPECT_LT((r.sets[0].mean - truth.Distort(kG * up)).norm(), 0.01);

  // A 1 s gap halves the segment into two 4.5 s parts, both shorter than 6 s.
  std::vector<Vector3Sample> gapped = still;
  for (size_t i = 250; i < gapped.size(); ++i) gapped[i].t_us += 1'000'000;
  r = DetectQuasiStaticSets(gapped);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.sets.size(), 0u);
  EXPECT_EQ(DetectQuasiStaticSets(still).sets.size(), 1u);

  // Still but the wrong magnitude (steady 3 m/s^2 linear acceleration): not a
  // set.
  std::vector<Vector3Sample> pushed = still;
  for (auto& x : pushed) x.v *= 1.3;
  EXPECT_EQ(DetectQuasiStaticSets(pushed).sets.size(), 0u);

  QuasiStaticOptions o;
  o.max_axis_stddev = 0.0;
  EXPECT_FALSE(DetectQuasiStaticSets(still, o).ok);
  EXPECT_TRUE(DetectQuasiStaticSets({}).ok);
}

TEST(QuasiStaticTest, EndToEndStreamToCalibration) {
  // A day of use compressed: 14 still periods of 7 s in random orientations
  // between motion.
  std::mt19937 rng(24);
  const AccelCalibration truth = RandomDeviceError(&rng);
  std::vector<Segment> segments;
  for (int k = 0; k < 14; ++k) {
    segments.push_back({false, 2.0});
    segments.push_back({true, 7.0});
  }
  const SimulatedStream s = Simulate(segments, truth, &rng);
  const QuasiStaticResult detected = DetectQuasiStaticSets(s.samples);
  ASSERT_TRUE(detected.ok);
  EXPECT_EQ(detected.sets.size(), 14u);
  const CalibrationResult result = Calibrate(detected.sets);
  ASSERT_TRUE(result.ok) << result.why;
  EXPECT_LE((result.calibration.bias - truth.bias).cwiseAbs().maxCoeff(), 0.03);
  EXPECT_LE((result.calibration.scale - truth.scale).cwiseAbs().maxCoeff(),
            0.005);
}

// ---------------------------------------------------------------------------
// OnlineCalibratorTest: the same detector and fit, fed one sample at a time.

// `periods` still periods of 7 s in random orientations, 2 s of motion between.
SimulatedStream UseOfADay(int periods, const AccelCalibration& truth, std::mt19937* rng) {
  std::vector<Segment> segments;
  for (int k = 0; k < periods; ++k) {
    segments.push_back({false, 2.0});
    segments.push_back({true, 7.0});
  }
  segments.push_back({false, 2.0});
  return Simulate(segments, truth, rng);
}

TEST(OnlineCalibratorTest, StreamingFindsTheBatchDetectorsSetsAndFitsOnceThereAreEnough) {
  std::mt19937 rng(31);
  const AccelCalibration truth = RandomDeviceError(&rng);
  const SimulatedStream s = UseOfADay(12, truth, &rng);
  const QuasiStaticResult batch = DetectQuasiStaticSets(s.samples);
  ASSERT_EQ(batch.sets.size(), 12u);

  OnlineCalibrator online(OnlineCalibrationOptions(), std::nullopt, {});
  int changes = 0;
  int64_t first_change_us = -1;
  for (const Vector3Sample& x : s.samples) {
    if (online.Add(x)) {
      if (changes++ == 0) first_change_us = x.t_us;
    }
    // A still period and the seconds around it, never the whole stream.
    EXPECT_LE(online.buffered_samples(), 11 * static_cast<int>(kRate));
  }
  online.Finish();
  ASSERT_EQ(online.fresh_sets(), 12);
  ASSERT_EQ(online.sets().size(), 12u);
  for (const CalibrationSet& b : batch.sets) {
    bool same = false;
    for (const CalibrationSet& o : online.sets()) {
      same |= o.start_us == b.start_us && o.end_us == b.end_us && (o.mean - b.mean).norm() < 1e-9;
    }
    EXPECT_TRUE(same) << "batch set at " << b.start_us * 1e-6 << " s";
  }
  // The first fit comes with the 7th set (CalibrationOptions::min_sets), within its period.
  ASSERT_TRUE(online.calibration().has_value());
  EXPECT_TRUE(online.refit());
  EXPECT_GE(changes, 1);
  EXPECT_GE(first_change_us, s.static_spans[6].second);
  EXPECT_LE(first_change_us, s.static_spans[6].second + 3'000'000);
  EXPECT_LE((online.calibration()->bias - truth.bias).cwiseAbs().maxCoeff(), 0.03);
  EXPECT_LE((online.calibration()->scale - truth.scale).cwiseAbs().maxCoeff(), 0.005);
  EXPECT_GT(online.residual(), 0.0);
}

TEST(OnlineCalibratorTest, LaterSessionsRefineWhatEarlierOnesStored) {
  std::mt19937 rng(32);
  const AccelCalibration truth = RandomDeviceError(&rng);
  // Session 1: five still periods, too few for the six unknowns' fit.
  OnlineCalibrator first(OnlineCalibrationOptions(), std::nullopt, {});
  for (const Vector3Sample& x : UseOfADay(5, truth, &rng).samples) EXPECT_FALSE(first.Add(x));
  EXPECT_FALSE(first.Finish());
  EXPECT_FALSE(first.calibration().has_value());
  ASSERT_EQ(first.sets().size(), 5u);
  // Session 2 starts from what session 1 stored and fits once they are seven together.
  OnlineCalibrator second(OnlineCalibrationOptions(), std::nullopt, first.sets());
  EXPECT_EQ(second.sets().size(), 5u);
  for (const Vector3Sample& x : UseOfADay(7, truth, &rng).samples) second.Add(x);
  second.Finish();
  EXPECT_EQ(second.fresh_sets(), 7);
  EXPECT_EQ(second.sets().size(), 12u);
  ASSERT_TRUE(second.calibration().has_value());
  EXPECT_LE((second.calibration()->bias - truth.bias).cwiseAbs().maxCoeff(), 0.03);
  EXPECT_LE((second.calibration()->scale - truth.scale).cwiseAbs().maxCoeff(), 0.005);
  // Session 3 starts calibrated; without still periods it keeps the calibration untouched.
  OnlineCalibrator third(OnlineCalibrationOptions(), second.calibration(), second.sets());
  for (const Vector3Sample& x : Simulate({{false, 20.0}}, truth, &rng).samples) {
    EXPECT_FALSE(third.Add(x));
  }
  EXPECT_FALSE(third.refit());
  EXPECT_EQ(third.fresh_sets(), 0);
  EXPECT_EQ(third.calibration()->bias, second.calibration()->bias);
}

TEST(OnlineCalibratorTest, ALongStillPeriodIsCutIntoBoundedSetsAndBadSamplesAreSkipped) {
  std::mt19937 rng(33);
  const AccelCalibration truth = RandomDeviceError(&rng);
  SimulatedStream s = Simulate({{false, 2.0}, {true, 150.0}, {false, 2.0}}, truth, &rng);
  s.samples[3000].v.x() = std::nan("");
  s.samples[4000].t_us = s.samples[3990].t_us;  // backwards
  OnlineCalibrationOptions o;
  OnlineCalibrator online(o, std::nullopt, {});
  int most = 0;
  for (const Vector3Sample& x : s.samples) {
    online.Add(x);
    most = std::max(most, online.buffered_samples());
  }
  online.Finish();
  EXPECT_LE(most, static_cast<int>(o.max_buffer_s * kRate) + 1);
  // 150 s in 60 s pieces: three sets in one orientation, which the merge keeps once.
  EXPECT_EQ(online.fresh_sets(), 3);
  ASSERT_EQ(online.sets().size(), 1u);
  EXPECT_LT((online.sets()[0].mean - s.static_means[0]).norm(), 0.01);
  EXPECT_FALSE(online.calibration().has_value());
}

TEST(OnlineCalibratorTest, ALongSessionKeepsItsNewestSetsBounded) {
  std::mt19937 rng(35);
  const AccelCalibration truth = RandomDeviceError(&rng);
  OnlineCalibrator online(OnlineCalibrationOptions(), std::nullopt, {});
  for (const Vector3Sample& x : UseOfADay(60, truth, &rng).samples) online.Add(x);
  online.Finish();
  EXPECT_EQ(online.fresh_sets(), 60);
  const int max_sets = MergeOptions().max_sets;
  ASSERT_LE(static_cast<int>(online.sets().size()), max_sets);
  EXPECT_GE(static_cast<int>(online.sets().size()), max_sets - 5);  // a few near-duplicates
  for (size_t k = 1; k < online.sets().size(); ++k) {
    EXPECT_GT(online.sets()[k - 1].start_us, online.sets()[k].start_us) << "newest first";
  }
  ASSERT_TRUE(online.calibration().has_value());
  EXPECT_LE((online.calibration()->bias - truth.bias).cwiseAbs().maxCoeff(), 0.03);
}

TEST(OnlineCalibratorTest, ASessionReportsCollectingThenCalibratedAndCanBeTurnedOff) {
  std::mt19937 rng(34);
  const AccelCalibration truth = RandomDeviceError(&rng);
  std::vector<Floor> floors(1);
  floors[0].name = "F1";
  auto venue = std::make_shared<const Venue>("v", 1, std::move(floors));
  SessionOptions o;
  o.mode = TrackMode::kPdrOnly;
  InitialPosition init;
  o.initial_position = init;
  auto run = [&](SessionOptions options, int periods) {
    auto session = std::make_unique<SessionEngine>(venue, options);
    const SimulatedStream s = UseOfADay(periods, truth, &rng);
    std::vector<SessionEstimate> est;
    std::vector<Warning> warnings;
    for (size_t i = 0; i < s.samples.size(); i += 10) {
      SensorBatchInput b;
      for (size_t j = i; j < std::min(i + 10, s.samples.size()); ++j) {
        b.accelerometer.push_back(s.samples[j]);
      }
      session->Process(b, &est, &warnings);
    }
    session->FinishCalibration();
    return std::make_pair(std::move(session), est);
  };
  auto [first, est1] = run(o, 4);
  ASSERT_FALSE(est1.empty());
  EXPECT_EQ(est1.front().calibration, CalibrationStateKind::kUncalibrated);
  EXPECT_EQ(est1.back().calibration, CalibrationStateKind::kCollecting);
  EXPECT_EQ(est1.back().calibration_sets, 4);
  EXPECT_FALSE(first->Summary().calibration.has_value());
  EXPECT_EQ(first->Summary().fresh_calibration_sets, 4);

  o.device.calibration_sets = first->Summary().calibration_sets;
  auto [second, est2] = run(o, 8);
  EXPECT_EQ(est2.front().calibration, CalibrationStateKind::kCollecting);
  EXPECT_EQ(est2.back().calibration, CalibrationStateKind::kCalibrated);
  EXPECT_EQ(est2.back().calibration_sets, 12);
  const SessionSummary refit = second->Summary();
  ASSERT_TRUE(refit.calibration.has_value());
  EXPECT_TRUE(refit.calibration_refit);
  EXPECT_LE((refit.calibration->bias - truth.bias).cwiseAbs().maxCoeff(), 0.03);

  o.refine_calibration = false;
  o.device.calibration_sets.clear();
  auto [off, est3] = run(o, 8);
  EXPECT_EQ(est3.back().calibration, CalibrationStateKind::kUncalibrated);
  EXPECT_FALSE(off->Summary().calibration.has_value());
}

// ---------------------------------------------------------------------------
// NelderMeadTest / GradientDescentTest / AlternatingMinimizerTest.

// f = (x - c)^T A (x - c) + 3 with A = diag(1, 4, 9, 16).
double Quadratic(const Eigen::VectorXd& x, Eigen::VectorXd* grad) {
  const Eigen::Vector4d c(1.0, -2.0, 0.5, 3.0);
  const Eigen::Vector4d a(1.0, 4.0, 9.0, 16.0);
  const Eigen::Vector4d d = x - c;
  if (grad != nullptr) *grad = 2.0 * a.cwiseProduct(d);
  return d.dot(a.cwiseProduct(d)) + 3.0;
}

double Rosenbrock(const Eigen::VectorXd& x, Eigen::VectorXd* grad) {
  const double a = 1.0 - x[0], b = x[1] - x[0] * x[0];
  if (grad != nullptr) {
    grad->resize(2);
    (*grad)[0] = -2.0 * a - 400.0 * x[0] * b;
    (*grad)[1] = 200.0 * b;
  }
  return a * a + 100.0 * b * b;
}

TEST(NelderMeadTest, MinimisesQuadratic) {
  const MinimizerResult r =
      NelderMead([](const Eigen::VectorXd& x) { return Quadratic(x, nullptr); },
                 Eigen::Vector4d::Zero(), NelderMeadOptions());
  EXPECT_TRUE(r.converged) << r.termination;
  EXPECT_LT((r.x - Eigen::Vector4d(1.0, -2.0, 0.5, 3.0)).norm(), 1e-5);
  EXPECT_NEAR(r.cost, 3.0, 1e-9);
  EXPECT_GT(r.initial_cost, r.cost);
}

TEST(NelderMeadTest, MinimisesRosenbrock) {
  NelderMeadOptions o;
  o.initial_step = 0.5;
  const MinimizerResult r = NelderMead(
      [](const Eigen::VectorXd& x) { return Rosenbrock(x, nullptr); },
      Eigen::Vector2d(-1.2, 1.0), o);
  EXPECT_TRUE(r.converged) << r.termination;
  EXPECT_LT((r.x - Eigen::Vector2d(1.0, 1.0)).norm(), 1e-4);
}

TEST(NelderMeadTest, RejectsNonFiniteCostsAndInvalidOptions) {
  // f is NaN for x < 0: the method must stay in x >= 0 and find the minimum at
  // x = 2.
  auto f = [](const Eigen::VectorXd& x) {
    return x[0] < 0.0 ? std::nan("") : (x[0] - 2.0) * (x[0] - 2.0);
  };
  Eigen::VectorXd x0(1);
  x0[0] = 0.0;
  const MinimizerResult r = NelderMead(f, x0, NelderMeadOptions());
  EXPECT_NEAR(r.x[0], 2.0, 1e-5);
  NelderMeadOptions bad;
  bad.initial_step = -1.0;
  const MinimizerResult rb = NelderMead(f, x0, bad);
  EXPECT_FALSE(rb.converged);
  EXPECT_NE(rb.termination.find("invalid"), std::string::npos);
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_FALSE(why.empty());
}

TEST(GradientDescentTest, MinimisesQuadratic) {
  const MinimizerResult r = GradientDescent(Quadratic, Eigen::Vector4d::Zero(),
                                            GradientDescentOptions());
  EXPECT_TRUE(r.converged) << r.termination;
  EXPECT_LT((r.x - Eigen::Vector4d(1.0, -2.0, 0.5, 3.0)).norm(), 1e-5);
}

TEST(GradientDescentTest, MinimisesRosenbrock) {
  GradientDescentOptions o;
  o.max_iterations = 100000;
  const MinimizerResult r =
      GradientDescent(Rosenbrock, Eigen::Vector2d(-1.2, 1.0), o);
  EXPECT_LT((r.x - Eigen::Vector2d(1.0, 1.0)).norm(), 1e-3) << r.termination;
  EXPECT_LT(r.cost, r.initial_cost);
}

TEST(GradientDescentTest, NeverIncreasesCost) {
  // A start at a non-finite point fails cleanly.
  Eigen::Vector2d x0(std::nan(""), 0.0);
  const MinimizerResult r =
      GradientDescent(Rosenbrock, x0, GradientDescentOptions());
  EXPECT_FALSE(r.converged);
  GradientDescentOptions o;
  o.max_iterations = 5;
  const MinimizerResult r5 =
      GradientDescent(Rosenbrock, Eigen::Vector2d(-1.2, 1.0), o);
  EXPECT_LE(r5.cost, r5.initial_cost);
  EXPECT_EQ(r5.iterations, 5);
  EXPECT_FALSE(r5.converged);
}

TEST(AlternatingMinimizerTest, NoWorseThanEitherMethodAlone) {
  for (const Eigen::Vector2d& x0 :
       {Eigen::Vector2d(-1.2, 1.0), Eigen::Vector2d(2.0, -1.0),
        Eigen::Vector2d(-3.0, 5.0)}) {
    // Deliberately small budgets so that neither method alone finishes.
    AlternatingMinimizerOptions o;
    o.nelder_mead.max_iterations = 60;
    o.gradient_descent.max_iterations = 60;
    const MinimizerResult nm = NelderMead(
        [](const Eigen::VectorXd& x) { return Rosenbrock(x, nullptr); }, x0,
        o.nelder_mead);
    const MinimizerResult gd =
        GradientDescent(Rosenbrock, x0, o.gradient_descent);
    const MinimizerResult alt = MinimizeAlternating(Rosenbrock, x0, o);
    EXPECT_LE(alt.cost, nm.cost) << x0.transpose();
    EXPECT_LE(alt.cost, gd.cost) << x0.transpose();
    EXPECT_LT((alt.x - Eigen::Vector2d(1.0, 1.0)).norm(), 1e-4)
        << x0.transpose();
    EXPECT_TRUE(alt.converged) << alt.termination;
    EXPECT_GE(alt.iterations, 2);  // It needed more than one round.
  }
}

TEST(AlternatingMinimizerTest, StopsWhenNeitherImproves) {
  AlternatingMinimizerOptions o;
  const MinimizerResult r =
      MinimizeAlternating(Quadratic, Eigen::Vector4d(1.0, -2.0, 0.5, 3.0), o);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_NEAR(r.cost, 3.0, 1e-12);
  o.max_rounds = 0;
  EXPECT_FALSE(
      MinimizeAlternating(Quadratic, Eigen::Vector4d::Zero(), o).converged);
}

}  // namespace
}  // namespace xins::engine
