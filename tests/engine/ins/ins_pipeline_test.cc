// Tests for engine/src/ins/ins_pipeline.cc: synthetic walks end to end
// (steps, VEM candidates, attitude yaw, floor changes), and every kind of bad
// input (NaN / inf, backwards time, gaps of seconds, missing gyroscope or
// magnetometer) producing warnings and never NaN. Seeded std::mt19937 only.
#include "xins/engine/ins/ins_pipeline.h"

#include <algorithm>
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

using testing::AxisErrorDeg;
using testing::HeadingErrorDeg;
using testing::Median;
using testing::Placement;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

struct FeedOptions {
  bool gyro = true;
  bool mag = true;
  bool rotation_vector = false;
};

// Feeds a trace in time order and collects everything.
InsOutput RunTrace(InsPipeline* p, const testing::WalkerTrace& tr,
                   const FeedOptions& f = FeedOptions()) {
  InsOutput all, out;
  auto drain = [&] {
    p->TakeOutput(&out);
    all.steps.insert(all.steps.end(), out.steps.begin(), out.steps.end());
    all.floor_changes.insert(all.floor_changes.end(), out.floor_changes.begin(),
                             out.floor_changes.end());
    all.warnings.insert(all.warnings.end(), out.warnings.begin(),
                        out.warnings.end());
    all.rotation_vector_comparisons.insert(
        all.rotation_vector_comparisons.end(),
        out.rotation_vector_comparisons.begin(),
        out.rotation_vector_comparisons.end());
  };
  for (size_t i = 0; i < tr.accel.size(); ++i) {
    if (f.gyro) p->AddGyroscope(tr.gyro[i]);
    if (f.mag) p->AddMagnetometer(tr.mag[i]);
    if (f.rotation_vector && i % 2 == 0) {
      Eigen::Quaterniond q = tr.truth_q[i];
      p->AddRotationVector({tr.accel[i].t_us, q.x(), q.y(), q.z(), q.w()});
    }
    p->AddAccelerometer(tr.accel[i]);
    if (i % 10 == 9) drain();  // 200 ms batches.
  }
  p->Finish();
  drain();
  return all;
}

void ExpectAllFinite(const InsOutput& out) {
  for (const InsStep& s : out.steps) {
    EXPECT_TRUE(std::isfinite(s.length_m));
    EXPECT_TRUE(std::isfinite(s.cadence_hz));
    EXPECT_TRUE(std::isfinite(s.confidence));
    EXPECT_TRUE(std::isfinite(s.vem_heading_deg[0]));
    EXPECT_TRUE(std::isfinite(s.vem_heading_deg[1]));
    EXPECT_TRUE(std::isfinite(s.vem_linearity));
    EXPECT_TRUE(std::isfinite(s.vem_energy));
    EXPECT_TRUE(std::isfinite(s.attitude_yaw_deg));
  }
  for (const FloorChangeEvent& e : out.floor_changes) {
    EXPECT_TRUE(std::isfinite(e.height_change_m));
    EXPECT_TRUE(std::isfinite(e.confidence));
  }
  for (const AttitudeComparison& c : out.rotation_vector_comparisons) {
    EXPECT_TRUE(std::isfinite(c.difference.angle_deg));
  }
}

long long WarningCount(const InsOutput& out, WarningReason reason,
                       SensorStream stream) {
  long long n = 0;
  for (const Warning& w : out.warnings) {
    if (w.reason == reason && w.stream == stream) n += w.count;
  }
  return n;
}

// Heading error figures over the steps well inside the walk.
struct HeadingFigures {
  double vem_median = 0.0;    // mod 180.
  double yaw_median = 0.0;    // mod 360.
  double preferred_ok = 0.0;  // Share with the right preferred candidate.
  int n = 0;
};
HeadingFigures Evaluate(const InsOutput& out, const testing::WalkerTrace& tr,
                        double heading) {
  std::vector<double> vem, yaw;
  int ok = 0;
  for (const InsStep& s : out.steps) {
    if (s.t_us < tr.walk_start_us + 4000000 || s.t_us > tr.walk_end_us)
      continue;
    if (!s.vem_valid) continue;
    vem.push_back(AxisErrorDeg(s.vem_heading_deg[0], heading));
    if (s.attitude_yaw_valid) {
      yaw.push_back(HeadingErrorDeg(s.attitude_yaw_deg, heading));
    }
    if (s.preferred_candidate >= 0 &&
        HeadingErrorDeg(s.vem_heading_deg[s.preferred_candidate], heading) <
            45) {
      ++ok;
    }
  }
  HeadingFigures f;
  f.n = static_cast<int>(vem.size());
  f.vem_median = Median(vem);
  f.yaw_median = Median(yaw);
  f.preferred_ok = vem.empty() ? 0.0 : static_cast<double>(ok) / vem.size();
  return f;
}

TEST(InsPipelineTest, SwingingWalkEndToEnd) {
  std::vector<double> vem_errors;
  for (int trial = 0; trial < 6; ++trial) {
    testing::WalkerConfig c =
        testing::ConfigFor(Placement::kSwingingHand, 50 + trial);
    const double heading = 5.0 + 59.0 * trial;
    c.headings = {{0.0, heading}};
    c.num_steps = 60;
    const testing::WalkerTrace tr = testing::GenerateWalk(c);
    InsPipeline p;
    const InsOutput out = RunTrace(&p, tr);
    ExpectAllFinite(out);
    EXPECT_NEAR(static_cast<int>(out.steps.size()), 60, 1);
    const HeadingFigures f = Evaluate(out, tr, heading);
    ASSERT_GT(f.n, 30);
    EXPECT_LT(f.vem_median, 5.0);
    vem_errors.push_back(f.vem_median);
    for (const InsStep& s : out.steps) {
      EXPECT_TRUE(s.yaw_absolute || s.t_us < tr.walk_start_us);
      EXPECT_FALSE(s.attitude_degraded);
      EXPECT_DOUBLE_EQ(
          std::fmod(s.vem_heading_deg[1] - s.vem_heading_deg[0] + 360.0, 360.0),
          180.0);
    }
    EXPECT_TRUE(out.warnings.empty());
  }
  std::cout << "[ figures ] pipeline swinging hand, 6 headings: per-walk "
               "median VEM error (mod 180) max "
            << *std::max_element(vem_errors.begin(), vem_errors.end())
            << " deg\n";
}

// A swinging arm with pendulum kinematics (synthetic_walker.h arm_length_m):
// the hand's tangential acceleration along the walk has the stride frequency
// (half the step frequency), and its cross term with the body's forward surge
// makes |a| alternate between a tall and a split, low peak from one step to
// the next, so peak-picking on |a| loses every other step. The vertical
// specific force (attitude-levelled) has one peak per step: the arm's
// centripetal acceleration at the bottom of each swing.
TEST(InsPipelineTest, SwingingArmPendulumCountsEveryStep) {
  int worst_missing_vertical = 0, worst_missing_magnitude = 0;
  for (int trial = 0; trial < 4; ++trial) {
    testing::WalkerConfig c = testing::ConfigFor(Placement::kSwingingHand, 90 + trial);
    c.swing_amp = 0.0;  // The arm's motion comes from the pendulum instead.
    c.arm_length_m = 0.55 + 0.05 * trial;
    c.swing_deg = 19.0 + 3.0 * trial;  // 0.33 to 0.49 rad.
    c.step_hz = 1.7 + 0.12 * trial;
    c.forward_amp = 1.0 + 0.2 * trial;
    c.bounce_amp = 0.7;  // The arm damps the body's bounce.
    c.impact_amp = 0.6;  // And the heel strike (the paper's Fig. 5).
    c.headings = {{0.0, 30.0 + 80.0 * trial}};
    c.num_steps = 80;
    const testing::WalkerTrace tr = testing::GenerateWalk(c);
    InsPipeline vertical;
    const InsOutput ov = RunTrace(&vertical, tr);
    InsPipelineOptions mo;
    mo.step_signal = StepSignal::kMagnitude;
    InsPipeline magnitude(mo);
    const InsOutput om = RunTrace(&magnitude, tr);
    ExpectAllFinite(ov);
    EXPECT_NEAR(static_cast<int>(ov.steps.size()), c.num_steps, 2) << "trial " << trial;
    worst_missing_vertical =
        std::max(worst_missing_vertical, c.num_steps - static_cast<int>(ov.steps.size()));
    worst_missing_magnitude =
        std::max(worst_missing_magnitude, c.num_steps - static_cast<int>(om.steps.size()));
  }
  // Control: the scenario does defeat peak-picking on |a| (else this test
  // would prove nothing about the signal choice).
  EXPECT_GT(worst_missing_magnitude, 10);
  std::cout << "[ figures ] swinging arm (pendulum), 80 steps: worst missing "
            << worst_missing_vertical << " on the vertical specific force, "
            << worst_missing_magnitude << " on |a|\n";
}

TEST(InsPipelineTest, SteadyHandYawAndPreferredCandidate) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 60);
  // Walking north-east, phone held in front, top forward.
  c.headings = {{0.0, 40.0}};
  c.num_steps = 60;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  const InsOutput out = RunTrace(&p, tr);
  const HeadingFigures f = Evaluate(out, tr, 40.0);
  ASSERT_GT(f.n, 30);
  EXPECT_LT(f.yaw_median, 3.0);
  EXPECT_LT(f.vem_median, 5.0);
  EXPECT_GT(f.preferred_ok, 0.9);
  std::cout << "[ figures ] steady hand: attitude yaw median error "
            << f.yaw_median << " deg, VEM " << f.vem_median
            << " deg, preferred candidate right " << 100 * f.preferred_ok
            << "%\n";
}

// A step is walked from its spike to the next (fusion/session.h, "Time alignment"), so its
// walking yaw comes from that stretch: the first step after a sharp turn ending at a heel strike
// already points the new way, and the step before it the old way. (Averaged over the samples
// since the previous step's confirmation, as before, the first step after the turn came out
// about halfway between the two.)
TEST(InsPipelineTest, AStepsYawIsTakenOverTheStepItself) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 62);
  c.step_jitter = 0.0;  // Heel strikes every 1 / step_hz exactly.
  c.num_steps = 40;
  c.turn_s = 0.1;  // 900 deg/s: within the gyroscope's range.
  const int kTurnStep = 20;
  const double t_turn = kTurnStep / c.step_hz;  // That heel strike; the turn ends there.
  c.headings = {{0.0, 0.0}, {t_turn - c.turn_s, 90.0}};
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  const InsOutput out = RunTrace(&p, tr);
  const int64_t turn_us = tr.walk_start_us + static_cast<int64_t>(t_turn * 1e6);
  const InsStep* before = nullptr;
  const InsStep* after = nullptr;
  for (const InsStep& s : out.steps) {
    if (s.t_us < turn_us - 100000) before = &s;
    if (s.t_us >= turn_us - 100000 && after == nullptr) after = &s;
  }
  ASSERT_NE(before, nullptr);
  ASSERT_NE(after, nullptr);
  ASSERT_TRUE(before->attitude_yaw_valid && after->attitude_yaw_valid);
  EXPECT_LT(std::abs(after->t_us - turn_us), 100000) << "the turn's own step was not found";
  EXPECT_LT(HeadingErrorDeg(before->attitude_yaw_deg, 0.0), 10.0);
  EXPECT_LT(HeadingErrorDeg(after->attitude_yaw_deg, 90.0), 10.0);
  std::cout << "[ figures ] sharp turn at a heel strike: yaw of the step before "
            << before->attitude_yaw_deg << " deg (walked 0), of the turn's step "
            << after->attitude_yaw_deg << " deg (walked 90)\n";
}

TEST(InsPipelineTest, TurnsAroundTheBlock) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSwingingHand, 61);
  c.num_steps = 96;
  const double seg = 24 / c.step_hz;  // 24 steps per side.
  c.headings = {{0.0, 180.0}, {seg, 90.0}, {2 * seg, 0.0}, {3 * seg, 270.0}};
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  const InsOutput out = RunTrace(&p, tr);
  std::vector<double> errors;
  for (const InsStep& s : out.steps) {
    const double tw = 1e-6 * static_cast<double>(s.t_us - tr.walk_start_us);
    const double into_segment = std::fmod(tw, seg);
    if (tw < 0 || into_segment < 3.0 || !s.vem_valid) continue;
    errors.push_back(AxisErrorDeg(s.vem_heading_deg[0], tr.HeadingAt(c, tw)));
  }
  ASSERT_GT(errors.size(), 40u);
  EXPECT_LT(Median(errors), 5.0);
  std::cout << "[ figures ] pipeline around the block: VEM median "
            << Median(errors) << " deg over " << errors.size() << " steps\n";
}

TEST(InsPipelineTest, RotationVectorComparison) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 62);
  c.num_steps = 30;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  FeedOptions f;
  f.rotation_vector = true;
  const InsOutput out = RunTrace(&p, tr, f);
  ASSERT_GT(out.rotation_vector_comparisons.size(), 100u);
  EXPECT_EQ(p.stats().rotation_vector_compared,
            static_cast<long long>(out.rotation_vector_comparisons.size()));
  EXPECT_LT(p.stats().rotation_vector_mean_angle_deg, 3.0);
  std::cout << "[ figures ] attitude vs truth rotation vector (steady walk): "
               "mean "
            << p.stats().rotation_vector_mean_angle_deg << " deg, max "
            << p.stats().rotation_vector_max_angle_deg << " deg, mean |yaw| "
            << p.stats().rotation_vector_mean_abs_yaw_deg << " deg\n";
  // A garbage rotation vector is dropped with OUT_OF_RANGE.
  p.AddRotationVector({tr.walk_end_us + 2000000, 2.0, 2.0, 2.0, 0.0});
  InsOutput o2;
  p.TakeOutput(&o2);
  EXPECT_EQ(WarningCount(o2, WarningReason::kOutOfRange,
                         SensorStream::kRotationVector),
            1);
}

TEST(InsPipelineTest, NanAndInfSamplesAreDroppedWithWarnings) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSwingingHand, 63);
  c.num_steps = 40;
  testing::WalkerTrace tr = testing::GenerateWalk(c);
  std::mt19937 rng(64);
  std::uniform_int_distribution<int> pick(
      0, static_cast<int>(tr.accel.size()) - 1);
  int bad_accel = 0, bad_gyro = 0, bad_mag = 0;
  for (int k = 0; k < 30; ++k) {
    tr.accel[pick(rng)].v.x() = kNan;
    tr.gyro[pick(rng)].v.y() = kInf;
    tr.mag[pick(rng)].v.z() = -kInf;
  }
  for (const auto& s : tr.accel) bad_accel += s.v.allFinite() ? 0 : 1;
  for (const auto& s : tr.gyro) bad_gyro += s.v.allFinite() ? 0 : 1;
  for (const auto& s : tr.mag) bad_mag += s.v.allFinite() ? 0 : 1;
  InsPipeline p;
  const InsOutput out = RunTrace(&p, tr);
  ExpectAllFinite(out);
  EXPECT_EQ(WarningCount(out, WarningReason::kNotFinite,
                         SensorStream::kAccelerometer),
            bad_accel);
  EXPECT_EQ(
      WarningCount(out, WarningReason::kNotFinite, SensorStream::kGyroscope),
      bad_gyro);
  EXPECT_EQ(
      WarningCount(out, WarningReason::kNotFinite, SensorStream::kMagnetometer),
      bad_mag);
  EXPECT_NEAR(static_cast<int>(out.steps.size()), 40, 2);
  // Out of range: 100 g.
  p.AddAccelerometer({tr.walk_end_us + 2000000, Eigen::Vector3d(1000, 0, 0)});
  p.AddPressure({tr.walk_end_us + 2000000, 5000.0});
  p.AddPressure({tr.walk_end_us + 2000000, kNan});
  InsOutput o2;
  p.TakeOutput(&o2);
  EXPECT_EQ(WarningCount(o2, WarningReason::kOutOfRange,
                         SensorStream::kAccelerometer),
            1);
  EXPECT_EQ(
      WarningCount(o2, WarningReason::kOutOfRange, SensorStream::kPressure), 1);
  EXPECT_EQ(
      WarningCount(o2, WarningReason::kNotFinite, SensorStream::kPressure), 1);
}

TEST(InsPipelineTest, BackwardsTimestampsAreDropped) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 65);
  c.num_steps = 40;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  InsOutput all, out;
  int injected = 0;
  for (size_t i = 0; i < tr.accel.size(); ++i) {
    p.AddGyroscope(tr.gyro[i]);
    p.AddMagnetometer(tr.mag[i]);
    p.AddAccelerometer(tr.accel[i]);
    if (i > 100 && i % 97 == 0) {
      // A stale sample from half a second ago.
      p.AddAccelerometer({tr.accel[i].t_us - 500000, tr.accel[i - 25].v});
      p.AddGyroscope({tr.gyro[i].t_us - 500000, tr.gyro[i - 25].v});
      ++injected;
    }
  }
  p.Finish();
  p.TakeOutput(&out);
  ExpectAllFinite(out);
  EXPECT_EQ(WarningCount(out, WarningReason::kOutOfOrder,
                         SensorStream::kAccelerometer),
            injected);
  EXPECT_EQ(
      WarningCount(out, WarningReason::kOutOfOrder, SensorStream::kGyroscope),
      injected);
  EXPECT_NEAR(static_cast<int>(out.steps.size()), 40, 1);
  for (size_t i = 1; i < out.steps.size(); ++i) {
    EXPECT_GT(out.steps[i].t_us, out.steps[i - 1].t_us);
  }
}

TEST(InsPipelineTest, GapOfSecondsIsReportedAndWalkingResumes) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSwingingHand, 66);
  c.num_steps = 80;
  c.headings = {{0.0, 120.0}};
  testing::WalkerTrace tr = testing::GenerateWalk(c);
  const int64_t gap_from = tr.walk_start_us + 15000000;
  const int64_t gap_to = gap_from + 5000000;
  testing::WalkerTrace cut = tr;
  cut.accel.clear();
  cut.gyro.clear();
  cut.mag.clear();
  cut.truth_q.clear();
  for (size_t i = 0; i < tr.accel.size(); ++i) {
    if (tr.accel[i].t_us >= gap_from && tr.accel[i].t_us < gap_to) continue;
    cut.accel.push_back(tr.accel[i]);
    cut.gyro.push_back(tr.gyro[i]);
    cut.mag.push_back(tr.mag[i]);
    cut.truth_q.push_back(tr.truth_q[i]);
  }
  InsPipeline p;
  const InsOutput out = RunTrace(&p, cut);
  ExpectAllFinite(out);
  EXPECT_EQ(
      WarningCount(out, WarningReason::kGap, SensorStream::kAccelerometer), 1);
  EXPECT_EQ(WarningCount(out, WarningReason::kGap, SensorStream::kGyroscope),
            1);
  int expected = 0, after = 0;
  for (int64_t t : tr.step_us)
    expected += (t < gap_from || t >= gap_to) ? 1 : 0;
  EXPECT_NEAR(static_cast<int>(out.steps.size()), expected, 3);
  std::vector<double> errors;
  for (const InsStep& s : out.steps) {
    if (s.t_us > gap_to + 4000000 && s.t_us < tr.walk_end_us && s.vem_valid) {
      errors.push_back(AxisErrorDeg(s.vem_heading_deg[0], 120.0));
      ++after;
    }
  }
  ASSERT_GT(after, 10);
  EXPECT_LT(Median(errors), 5.0);
}

TEST(InsPipelineTest, MissingGyroscopeDegradesWithWarning) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 67);
  c.num_steps = 60;
  c.headings = {{0.0, 250.0}};
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  FeedOptions f;
  f.gyro = false;
  const InsOutput out = RunTrace(&p, tr, f);
  ExpectAllFinite(out);
  EXPECT_EQ(WarningCount(out, WarningReason::kMissingSensor,
                         SensorStream::kGyroscope),
            1);
  EXPECT_NEAR(static_cast<int>(out.steps.size()), 60, 1);
  for (const InsStep& s : out.steps) EXPECT_TRUE(s.attitude_degraded);
  const HeadingFigures fig = Evaluate(out, tr, 250.0);
  std::cout << "[ figures ] no gyroscope (steady hand): VEM median "
            << fig.vem_median << " deg, yaw median " << fig.yaw_median
            << " deg\n";
  EXPECT_LT(fig.vem_median, 10.0);
  EXPECT_LT(fig.yaw_median, 10.0);
}

TEST(InsPipelineTest, MissingMagnetometerGivesRelativeYawWithWarning) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSwingingHand, 68);
  c.num_steps = 40;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  FeedOptions f;
  f.mag = false;
  const InsOutput out = RunTrace(&p, tr, f);
  ExpectAllFinite(out);
  EXPECT_EQ(WarningCount(out, WarningReason::kMissingSensor,
                         SensorStream::kMagnetometer),
            1);
  ASSERT_GT(out.steps.size(), 30u);
  for (const InsStep& s : out.steps) EXPECT_FALSE(s.yaw_absolute);
}

TEST(InsPipelineTest, NoGyroNoMagStillCountsSteps) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kPocket, 69);
  c.num_steps = 50;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline p;
  FeedOptions f;
  f.gyro = false;
  f.mag = false;
  const InsOutput out = RunTrace(&p, tr, f);
  ExpectAllFinite(out);
  EXPECT_NEAR(static_cast<int>(out.steps.size()), 50, 1);
  EXPECT_EQ(WarningCount(out, WarningReason::kMissingSensor,
                         SensorStream::kGyroscope),
            1);
  EXPECT_EQ(WarningCount(out, WarningReason::kMissingSensor,
                         SensorStream::kMagnetometer),
            1);
}

TEST(InsPipelineTest, BarometerStairsThroughPipeline) {
  InsPipeline p;
  std::mt19937 rng(70);
  std::normal_distribution<double> n(0.0, 0.02);
  InsOutput out;
  std::vector<FloorChangeEvent> events;
  for (int i = 0; i < 1000; ++i) {  // 100 s at 10 Hz.
    const double t = i * 0.1;
    const double h = t < 40 ? 0.0 : (t < 55 ? 0.3 * (t - 40) : 4.5);
    const double hpa =
        1010.0 * std::pow(1.0 - h / 44330.8, 1.0 / 0.190263) + n(rng);
    p.AddPressure({static_cast<int64_t>(std::llround(t * 1e6)), hpa});
    p.TakeOutput(&out);
    events.insert(events.end(), out.floor_changes.begin(),
                  out.floor_changes.end());
  }
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].direction, 1);
  EXPECT_NEAR(1e-6 * events[0].start_us, 40.0, 2.0);
  EXPECT_NEAR(1e-6 * events[0].end_us, 55.0, 2.0);
  EXPECT_NEAR(p.barometric_height_m(), 4.5, 0.5);
}

TEST(InsPipelineTest, RandomGarbageNeverCrashesOrEmitsNan) {
  std::mt19937 rng(71);
  std::uniform_int_distribution<int> kind(0, 4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> special(0, 9);
  auto value = [&](double scale) {
    switch (special(rng)) {
      case 0:
        return kNan;
      case 1:
        return kInf;
      case 2:
        return 1e30;
      default:
        return scale * u(rng);
    }
  };
  InsPipeline p;
  InsOutput out, all;
  int64_t t = 0;
  for (int i = 0; i < 20000; ++i) {
    // Mostly forward time, sometimes backwards or a multi-second jump.
    const int jump = special(rng);
    t += jump == 0 ? -300000 : (jump == 1 ? 4000000 : 20000);
    const Eigen::Vector3d v(value(20), value(20), value(20));
    switch (kind(rng)) {
      case 0:
        p.AddAccelerometer({t, v + Eigen::Vector3d(0, 0, 9.8)});
        break;
      case 1:
        p.AddGyroscope({t, v * 0.2});
        break;
      case 2:
        p.AddMagnetometer({t, v * 3});
        break;
      case 3:
        p.AddRotationVector({t, value(1), value(1), value(1), value(1)});
        break;
      case 4:
        p.AddPressure({t, 1000.0 + value(5)});
        break;
    }
    if (i % 50 == 0) {
      p.TakeOutput(&out);
      ExpectAllFinite(out);
      all.warnings.insert(all.warnings.end(), out.warnings.begin(),
                          out.warnings.end());
    }
  }
  p.Finish();
  p.TakeOutput(&out);
  ExpectAllFinite(out);
  EXPECT_TRUE(p.attitude().q_enu_from_phone.coeffs().allFinite());
  EXPECT_TRUE(p.attitude().linear_acceleration_enu.allFinite());
  EXPECT_FALSE(all.warnings.empty());
}

TEST(InsPipelineTest, DeterministicAndOptionsChecked) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSwingingHand, 72);
  c.num_steps = 30;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline a, b;
  const InsOutput oa = RunTrace(&a, tr), ob = RunTrace(&b, tr);
  ASSERT_EQ(oa.steps.size(), ob.steps.size());
  for (size_t i = 0; i < oa.steps.size(); ++i) {
    EXPECT_EQ(oa.steps[i].t_us, ob.steps[i].t_us);
    EXPECT_EQ(oa.steps[i].length_m, ob.steps[i].length_m);
    EXPECT_EQ(oa.steps[i].vem_heading_deg[0], ob.steps[i].vem_heading_deg[0]);
  }
  InsPipelineOptions bad;
  bad.steps.moving_average_n = 0;
  std::string why;
  EXPECT_EQ(InsPipeline::Create(bad, &why), nullptr);
  EXPECT_NE(why.find("steps"), std::string::npos);
  InsPipeline fallback(bad);
  EXPECT_FALSE(fallback.options_error().empty());
  EXPECT_NE(InsPipeline::Create(InsPipelineOptions(), &why), nullptr);
}

TEST(InsPipelineTest, WalkerScaleReachesSteps) {
  testing::WalkerConfig c = testing::ConfigFor(Placement::kSteadyHand, 73);
  c.num_steps = 30;
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  InsPipeline a, b;
  b.SetWalkerScale(1.25);
  const InsOutput oa = RunTrace(&a, tr), ob = RunTrace(&b, tr);
  ASSERT_EQ(oa.steps.size(), ob.steps.size());
  ASSERT_GT(oa.steps.size(), 20u);
  double sa = 0, sb = 0;
  for (size_t i = 0; i < oa.steps.size(); ++i) {
    sa += oa.steps[i].length_m;
    sb += ob.steps[i].length_m;
  }
  EXPECT_NEAR(sb / sa, 1.25, 0.02);
}

TEST(InsPipelineTest, WarningNamesMatchProto) {
  // xins.v1.TrackWarning.Reason numbering.
  EXPECT_EQ(static_cast<int>(WarningReason::kNotFinite), 1);
  EXPECT_EQ(static_cast<int>(WarningReason::kOutOfOrder), 2);
  EXPECT_EQ(static_cast<int>(WarningReason::kGap), 3);
  EXPECT_EQ(static_cast<int>(WarningReason::kMissingSensor), 4);
  EXPECT_EQ(static_cast<int>(WarningReason::kOutOfRange), 7);
  EXPECT_STREQ(SensorStreamName(SensorStream::kAccelerometer), "accelerometer");
  EXPECT_STREQ(SensorStreamName(SensorStream::kRotationVector),
               "rotation_vector");
  EXPECT_STREQ(WarningReasonName(WarningReason::kMissingSensor),
               "MISSING_SENSOR");
  WarningAccumulator acc;
  acc.Add(WarningReason::kGap, SensorStream::kGyroscope, 2, "a");
  acc.Add(WarningReason::kGap, SensorStream::kGyroscope, 3, "b");
  std::vector<Warning> w;
  acc.Drain(&w);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].count, 5);
  EXPECT_EQ(w[0].message, "a");
  EXPECT_TRUE(acc.empty());
  EXPECT_EQ(acc.Total(WarningReason::kGap, SensorStream::kGyroscope), 5);
}

}  // namespace
}  // namespace xins::engine
