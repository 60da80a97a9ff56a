// Tests for engine/src/ins/steps.cc (XINS "Step detection": smooth-spike,
// N = 5 moving average, local maxima) and the step-length models, on
// synthetic walks with known step times. Seeded std::mt19937 only.
#include "xins/engine/ins/steps.h"

#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "synthetic_walker.h"

namespace xins::engine {
namespace {

using testing::Placement;

struct Detection {
  std::vector<StepEvent> steps;
};

Detection Detect(const std::vector<Vector3Sample>& accel,
                 const StepOptions& options = StepOptions()) {
  StepDetector det(options);
  Detection d;
  StepEvent e;
  for (const Vector3Sample& s : accel) {
    if (det.Add(s.t_us, s.v.norm(), &e)) d.steps.push_back(e);
  }
  if (det.Flush(&e)) d.steps.push_back(e);
  return d;
}

struct Match {
  int true_positives = 0;
  int false_positives = 0;
  int missed = 0;
  double mean_abs_error_s = 0.0;
  double max_abs_error_s = 0.0;
};

// Greedy one-to-one matching of detections to truth within `tolerance_s`.
Match MatchSteps(const std::vector<int64_t>& truth,
                 const std::vector<StepEvent>& detected, double tolerance_s) {
  Match m;
  std::vector<bool> used(detected.size(), false);
  double sum = 0.0;
  for (int64_t t : truth) {
    int best = -1;
    double best_err = tolerance_s;
    for (size_t j = 0; j < detected.size(); ++j) {
      if (used[j]) continue;
      const double err =
          std::abs(1e-6 * static_cast<double>(detected[j].t_us - t));
      if (err <= best_err) {
        best_err = err;
        best = static_cast<int>(j);
      }
    }
    if (best < 0) {
      ++m.missed;
    } else {
      used[best] = true;
      ++m.true_positives;
      sum += best_err;
      m.max_abs_error_s = std::max(m.max_abs_error_s, best_err);
    }
  }
  for (bool u : used) m.false_positives += u ? 0 : 1;
  if (m.true_positives > 0) m.mean_abs_error_s = sum / m.true_positives;
  return m;
}

TEST(StepsTest, HundredStepsInEachPlacement) {
  for (auto placement :
       {Placement::kSteadyHand, Placement::kSwingingHand, Placement::kPocket}) {
    for (uint32_t seed : {1u, 2u, 3u}) {
      testing::WalkerConfig c = testing::ConfigFor(placement, seed);
      c.num_steps = 100;
      const testing::WalkerTrace tr = testing::GenerateWalk(c);
      const Detection d = Detect(tr.accel);
      const Match m = MatchSteps(tr.step_us, d.steps, 0.15);
      EXPECT_NEAR(static_cast<int>(d.steps.size()), 100, 1)
          << "placement " << static_cast<int>(placement) << " seed " << seed;
      EXPECT_GE(m.true_positives, 99);
      EXPECT_LE(m.false_positives, 1);
      EXPECT_LT(m.mean_abs_error_s, 0.06);
      if (seed == 1) {
        std::cout << "[ figures ] placement " << static_cast<int>(placement)
                  << " (0 steady, 1 swinging, 2 pocket): detected "
                  << d.steps.size() << "/100, missed " << m.missed << ", false "
                  << m.false_positives << ", timing mean "
                  << 1000 * m.mean_abs_error_s << " ms, max "
                  << 1000 * m.max_abs_error_s << " ms\n";
      }
    }
  }
}

TEST(StepsTest, CadenceRange) {
  for (double hz : {1.3, 1.6, 2.0, 2.4}) {
    testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 7);
    c.step_hz = hz;
    c.num_steps = 80;
    const testing::WalkerTrace tr = testing::GenerateWalk(c);
    const Detection d = Detect(tr.accel);
    EXPECT_NEAR(static_cast<int>(d.steps.size()), 80, 1) << hz << " Hz";
    // Cadence of the non-bout-start steps.
    double sum = 0.0;
    int n = 0;
    for (const StepEvent& e : d.steps) {
      if (!e.bout_start) {
        sum += e.cadence_hz;
        ++n;
      }
    }
    ASSERT_GT(n, 0);
    EXPECT_NEAR(sum / n, hz, 0.05 * hz);
  }
}

TEST(StepsTest, DoubleSpikesAreMergedNotDoubleCounted) {
  // Toe and heel spikes 120-180 ms apart, both tall.
  for (double gap : {0.12, 0.15, 0.18}) {
    testing::WalkerConfig c = testing::ConfigFor(Placement::kPocket, 9);
    c.double_spike_gap_s = gap;
    c.num_steps = 100;
    const testing::WalkerTrace tr = testing::GenerateWalk(c);
    const Detection d = Detect(tr.accel);
    EXPECT_NEAR(static_cast<int>(d.steps.size()), 100, 1) << "gap " << gap;
    // Without the refractory merge (min interval tiny) and with a weak
    // prominence test the second spikes show up as extra steps: the test
    // is sensitive to the merge.
    StepOptions no_merge;
    no_merge.min_step_interval_s = 0.02;
    no_merge.moving_average_n = 1;
    no_merge.min_prominence_mps2 = 0.3;
    const Detection raw = Detect(tr.accel, no_merge);
    EXPECT_GT(static_cast<int>(raw.steps.size()), 150) << "gap " << gap;
  }
}

TEST(StepsTest, NoStepsWhenStaticOrTrembling) {
  std::mt19937 rng(41);
  std::normal_distribution<double> n(0.0, 1.0);
  for (double noise : {0.02, 0.1, 0.2}) {
    std::vector<Vector3Sample> accel;
    for (int i = 0; i < 50 * 120; ++i) {
      const double t = i * 0.02;
      // Hand tremor at 8 Hz plus white noise, phone tilted.
      const Eigen::Vector3d f =
          Eigen::Vector3d(1.0, 3.0, 9.2).normalized() * kStandardGravity +
          Eigen::Vector3d(n(rng), n(rng), n(rng)) * noise +
          Eigen::Vector3d(0, 0, 1) * noise * std::sin(2 * testing::kPi * 8 * t);
      accel.push_back({static_cast<int64_t>(i) * 20000, f});
    }
    EXPECT_EQ(Detect(accel).steps.size(), 0u) << "noise " << noise;
  }
}

TEST(StepsTest, StepLengthModel) {
  StepLengthOptions o;
  // Weinberg: monotone in the peak-to-peak, fourth root; the intercept and
  // the cadence term add.
  const double l1 = StepLength(o, 2.0, 1.8), l2 = StepLength(o, 8.0, 1.8);
  EXPECT_GT(l2, l1);
  EXPECT_NEAR(l2 - l1, o.weinberg_k * (std::pow(8.0, 0.25) - std::pow(2.0, 0.25)), 1e-9);
  EXPECT_NEAR(StepLength(o, 8.0, 2.2) - l2, o.weinberg_cadence_m_s * 0.4, 1e-9);
  // Cadence clamped to [1, 3] Hz; unknown (a bout start) is the reference.
  EXPECT_NEAR(StepLength(o, 8.0, 9.0), StepLength(o, 8.0, 3.0), 1e-12);
  EXPECT_NEAR(StepLength(o, 8.0, 0.0), StepLength(o, 8.0, o.reference_cadence_hz), 1e-12);
  StepLengthOptions plain = o;  // Weinberg's own model
  plain.weinberg_intercept_m = plain.weinberg_cadence_m_s = 0.0;
  EXPECT_NEAR(StepLength(plain, 8.0, 1.2) / StepLength(plain, 2.0, 2.5), std::pow(4.0, 0.25),
              1e-9);
  // The walker scale multiplies.
  StepLengthOptions s = o;
  s.walker_scale = 1.2;
  EXPECT_NEAR(StepLength(s, 4.0, 1.8), 1.2 * StepLength(o, 4.0, 1.8), 1e-9);
  // Clamped, and never NaN.
  EXPECT_EQ(StepLength(o, 0.0, 0.0), o.min_length_m);
  EXPECT_EQ(StepLength(o, 1e9, 0.0), o.max_length_m);
  EXPECT_EQ(StepLength(o, std::numeric_limits<double>::quiet_NaN(), 0.0),
            o.min_length_m);
  // Cadence model: L = scale (c0 + c1 f); default cadence when unknown.
  StepLengthOptions c;
  c.model = StepLengthModel::kCadence;
  EXPECT_NEAR(StepLength(c, 0.0, 2.0), 0.25 + 0.25 * 2.0, 1e-12);
  EXPECT_NEAR(StepLength(c, 0.0, 0.0), 0.25 + 0.25 * c.default_cadence_hz,
              1e-12);
}

TEST(StepsTest, LengthsOfSyntheticWalksAreSane) {
  for (auto placement :
       {Placement::kSteadyHand, Placement::kSwingingHand, Placement::kPocket}) {
    testing::WalkerConfig c = testing::ConfigFor(placement, 5);
    c.num_steps = 60;
    const testing::WalkerTrace tr = testing::GenerateWalk(c);
    const Detection d = Detect(tr.accel);
    ASSERT_GT(d.steps.size(), 50u);
    double sum = 0.0;
    for (const StepEvent& e : d.steps) {
      EXPECT_TRUE(std::isfinite(e.length_m));
      EXPECT_GE(e.confidence, 0.0);
      EXPECT_LE(e.confidence, 1.0);
      sum += e.length_m;
    }
    const double mean = sum / d.steps.size();
    std::cout << "[ figures ] placement " << static_cast<int>(placement)
              << ": mean Weinberg step length " << mean << " m\n";
    EXPECT_GT(mean, 0.45);
    EXPECT_LT(mean, 1.0);
  }
  // Harder impacts -> longer steps (Weinberg is monotone in the swing).
  testing::WalkerConfig soft = testing::ConfigFor(Placement::kSteadyHand, 6);
  testing::WalkerConfig hard = soft;
  hard.impact_amp *= 2.5;
  hard.bounce_amp *= 2.5;
  auto mean_len = [](const Detection& d) {
    double s = 0.0;
    for (const StepEvent& e : d.steps) s += e.length_m;
    return s / std::max<size_t>(1, d.steps.size());
  };
  EXPECT_GT(mean_len(Detect(testing::GenerateWalk(hard).accel)),
            1.1 * mean_len(Detect(testing::GenerateWalk(soft).accel)));
}

TEST(StepsTest, SetWalkerScaleChangesLengths) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSwingingHand, 8);
  c.num_steps = 20;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  StepDetector a, b;
  b.set_walker_scale(1.3);
  EXPECT_DOUBLE_EQ(b.walker_scale(), 1.3);
  b.set_walker_scale(std::numeric_limits<double>::quiet_NaN());  // Ignored.
  EXPECT_DOUBLE_EQ(b.walker_scale(), 1.3);
  StepEvent ea, eb;
  int n = 0;
  for (const Vector3Sample& s : tr.accel) {
    const bool ga = a.Add(s.t_us, s.v.norm(), &ea);
    const bool gb = b.Add(s.t_us, s.v.norm(), &eb);
    ASSERT_EQ(ga, gb);
    if (ga) {
      ++n;
      EXPECT_NEAR(eb.length_m, std::clamp(1.3 * ea.length_m, 0.2, 1.4), 1e-9);
    }
  }
  EXPECT_GT(n, 15);
}

TEST(StepsTest, GapsBackwardsTimeAndNanDoNotBreakDetection) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 10);
  c.num_steps = 60;
  testing::WalkerTrace tr = testing::GenerateWalk(c);
  // Remove 3 s in the middle (a gap), insert NaN and a backwards sample.
  std::vector<Vector3Sample> accel;
  const int64_t gap_from = tr.walk_start_us + 15000000;
  const int64_t gap_to = gap_from + 3000000;
  for (const Vector3Sample& s : tr.accel) {
    if (s.t_us >= gap_from && s.t_us < gap_to) continue;
    accel.push_back(s);
    if (accel.size() == 500) {
      accel.push_back(
          {s.t_us + 1000, Eigen::Vector3d::Constant(
                              std::numeric_limits<double>::quiet_NaN())});
      accel.push_back({s.t_us - 500000, s.v});
    }
  }
  const Detection d = Detect(accel);
  int expected = 0;
  for (int64_t t : tr.step_us)
    expected += (t < gap_from || t >= gap_to) ? 1 : 0;
  EXPECT_NEAR(static_cast<int>(d.steps.size()), expected, 3);
  for (const StepEvent& e : d.steps) {
    EXPECT_TRUE(std::isfinite(e.length_m));
    EXPECT_TRUE(std::isfinite(e.cadence_hz));
    EXPECT_TRUE(std::isfinite(e.confidence));
  }
}

TEST(StepsTest, OptionsValidation) {
  StepOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.moving_average_n = 0;
  EXPECT_FALSE(o.IsValid(&why));
  o = StepOptions();
  o.max_step_interval_s = 0.1;
  EXPECT_FALSE(o.IsValid(&why));
  o = StepOptions();
  o.length.walker_scale = -1.0;
  EXPECT_FALSE(o.IsValid(&why));
}

}  // namespace
}  // namespace xins::engine
