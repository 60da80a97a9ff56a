// Tests for engine/src/ins/vem.cc (XINS "Vibration Energy Model", steps
// 1-4) on synthetic world-frame accelerations with a known walking heading,
// and through the attitude estimator on a simulated phone. Seeded
// std::mt19937 only.
#include "xins/engine/ins/vem.h"

#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "synthetic_walker.h"
#include "xins/engine/ins/attitude.h"

namespace xins::engine {
namespace {

using testing::AxisErrorDeg;
using testing::Deg2Rad;
using testing::kPi;
using testing::Median;

// Horizontal (east, north) body acceleration of a walker with compass
// heading h: swing along h at the stride frequency, surge at the step
// frequency, lateral sway, white noise.
struct HorizontalWalk {
  double heading_deg = 0.0;
  double step_hz = 1.8;
  double swing_amp = 2.0;
  double surge_amp = 0.8;
  double lateral_amp = 0.4;
  double noise = 0.2;
  double dc_east = 0.0;  // Offset (tilt error leakage), from dc_start_s.
  double dc_start_s = 0.0;
};

void Feed(Vem* vem, const HorizontalWalk& w, double t0_s, double seconds,
          std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const double h = Deg2Rad(w.heading_deg);
  const Eigen::Vector2d fwd(std::sin(h), std::cos(h));
  const Eigen::Vector2d left(-std::cos(h), std::sin(h));
  for (int i = 0; i < static_cast<int>(seconds * 50); ++i) {
    const double t = t0_s + i * 0.02;
    const double f = w.swing_amp * std::sin(kPi * w.step_hz * t) +
                     w.surge_amp * std::sin(2 * kPi * w.step_hz * t);
    // Sway in quadrature with the swing (uncorrelated: no axis bias).
    const double l = w.lateral_amp * std::cos(kPi * w.step_hz * t);
    const Eigen::Vector2d a =
        f * fwd + l * left + w.noise * Eigen::Vector2d(n(*rng), n(*rng)) +
        Eigen::Vector2d(t >= w.dc_start_s ? w.dc_east : 0.0, 0.0);
    vem->Add(static_cast<int64_t>(std::llround(t * 1e6)), a.x(), a.y());
  }
}

TEST(VemTest, ClosedFormMaximisesProjectedEnergy) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    // A random positive semi-definite energy matrix.
    const double theta = Deg2Rad(360.0 * u(rng));
    const double l1 = 0.01 + 5.0 * u(rng), l2 = l1 * u(rng);
    const double c = std::cos(theta), s = std::sin(theta);
    const double p = l1 * c * c + l2 * s * s;
    const double r = l1 * s * s + l2 * c * c;
    const double q = (l1 - l2) * c * s;
    const VemEstimate e = VemFromEnergy(p, q, r);
    ASSERT_TRUE(e.valid);
    auto f = [&](double a) {
      return p * std::cos(a) * std::cos(a) + 2 * q * std::cos(a) * std::sin(a) +
             r * std::sin(a) * std::sin(a);
    };
    // Brute force over a 0.05 degree grid: nothing beats alpha.
    const double fa = f(Deg2Rad(e.alpha_deg));
    for (double a = 0.0; a < 180.0; a += 0.05) {
      ASSERT_GE(fa + 1e-12, f(Deg2Rad(a)));
    }
    EXPECT_NEAR(fa, e.lambda_major, 1e-9);
    // Candidates: compass headings of the axis, exactly 180 apart.
    EXPECT_DOUBLE_EQ(e.heading_deg[1] - e.heading_deg[0], 180.0);
    EXPECT_GE(e.heading_deg[0], 0.0);
    EXPECT_LT(e.heading_deg[0], 180.0);
    // alpha from east towards north <-> heading clockwise from north.
    EXPECT_LT(AxisErrorDeg(e.heading_deg[0], 90.0 - theta * 180.0 / kPi), 1e-6);
    EXPECT_NEAR(e.linearity, (l1 - l2) / (l1 + l2), 1e-9);
  }
}

TEST(VemTest, AxisAlignedCases) {
  // Pure north-south swing: a^2 = 0, ab = 0 -> headings 0 and 180.
  VemEstimate e = VemFromEnergy(0.0, 0.0, 2.0);
  ASSERT_TRUE(e.valid);
  EXPECT_NEAR(e.heading_deg[0], 0.0, 1e-9);
  EXPECT_NEAR(e.heading_deg[1], 180.0, 1e-9);
  // Pure east-west: 90 and 270.
  e = VemFromEnergy(2.0, 0.0, 0.0);
  EXPECT_NEAR(e.heading_deg[0], 90.0, 1e-9);
  EXPECT_NEAR(e.heading_deg[1], 270.0, 1e-9);
  // Diagonal NE-SW (a = b): 45 / 225; NW-SE (a = -b): 135 / 315.
  e = VemFromEnergy(1.0, 1.0, 1.0);
  EXPECT_NEAR(e.heading_deg[0], 45.0, 1e-9);
  e = VemFromEnergy(1.0, -1.0, 1.0);
  EXPECT_NEAR(e.heading_deg[0], 135.0, 1e-9);
}

TEST(VemTest, ZeroAndNonFiniteEnergyGiveNoDirectionAndNoNan) {
  for (const VemEstimate& e :
       {VemFromEnergy(0.0, 0.0, 0.0),
        VemFromEnergy(std::numeric_limits<double>::quiet_NaN(), 0.0, 1.0),
        VemFromEnergy(1.0, std::numeric_limits<double>::infinity(), 1.0)}) {
    EXPECT_FALSE(e.valid);
    EXPECT_TRUE(std::isfinite(e.heading_deg[0]));
    EXPECT_TRUE(std::isfinite(e.heading_deg[1]));
    EXPECT_TRUE(std::isfinite(e.linearity));
    EXPECT_TRUE(std::isfinite(e.energy));
  }
  Vem vem;
  for (int i = 0; i < 500; ++i) vem.Add(i * 20000, 0.0, 0.0);
  VemEstimate e = vem.Estimate();
  EXPECT_FALSE(e.valid);
  EXPECT_TRUE(std::isfinite(e.heading_deg[0]));
  // NaN / inf input is ignored.
  vem.Add(10000000, std::numeric_limits<double>::quiet_NaN(), 1.0);
  vem.Add(10020000, 1.0, std::numeric_limits<double>::infinity());
  e = vem.Estimate();
  EXPECT_TRUE(std::isfinite(e.p) && std::isfinite(e.q) && std::isfinite(e.r));
}

TEST(VemTest, SyntheticWalksAtManyHeadings) {
  std::mt19937 rng(32);
  std::vector<double> errors;
  const std::vector<double> headings = {0.0,   45.0,  90.0,  135.0, 180.0,
                                        225.0, 270.0, 315.0, 0.5,   89.7,
                                        179.6, 270.4, 10.0,  93.7,  200.0};
  for (double h : headings) {
    Vem vem;
    HorizontalWalk w;
    w.heading_deg = h;
    Feed(&vem, w, 0.0, 4.0, &rng);
    double worst = 0.0;
    // Sample the estimate over the next 10 s (as at each step).
    for (int k = 0; k < 20; ++k) {
      Feed(&vem, w, 4.0 + 0.5 * k, 0.5, &rng);
      const VemEstimate e = vem.Estimate();
      ASSERT_TRUE(e.valid);
      EXPECT_DOUBLE_EQ(e.heading_deg[1] - e.heading_deg[0], 180.0);
      const double err =
          std::min(testing::HeadingErrorDeg(e.heading_deg[0], h),
                   testing::HeadingErrorDeg(e.heading_deg[1], h));
      worst = std::max(worst, err);
      errors.push_back(err);
    }
    EXPECT_LT(worst, 4.0) << "heading " << h;
  }
  std::cout << "[ figures ] VEM on world-frame walks, 15 headings: median "
            << Median(errors) << " deg, max "
            << *std::max_element(errors.begin(), errors.end()) << " deg\n";
}

TEST(VemTest, HighPassRemovesTiltLeakage) {
  // A 1 m/s^2 east offset (6 degrees of tilt error) appearing 2 s into a
  // north walk: with the HPF the direction stays north; without
  // high-passing, the offset's energy pulls it towards east.
  std::mt19937 rng(33);
  Vem vem;
  HorizontalWalk w;
  w.heading_deg = 0.0;
  w.swing_amp = 1.0;
  w.surge_amp = 0.3;
  w.dc_east = 1.0;
  w.dc_start_s = 2.0;
  Feed(&vem, w, 0.0, 20.0, &rng);
  const VemEstimate e = vem.Estimate();
  EXPECT_LT(AxisErrorDeg(e.heading_deg[0], 0.0), 4.0);
  // The same without HPF (cutoff ~0): biased.
  VemOptions o;
  o.hpf_cutoff_hz = 1e-4;
  Vem raw(o);
  Feed(&raw, w, 0.0, 20.0, &rng);
  EXPECT_GT(AxisErrorDeg(raw.Estimate().heading_deg[0], 0.0), 10.0);
}

TEST(VemTest, LinearityMeasuresConfidence) {
  std::mt19937 rng(34);
  Vem linear;
  HorizontalWalk w;
  w.heading_deg = 60.0;
  w.lateral_amp = 0.0;
  w.noise = 0.05;
  Feed(&linear, w, 0.0, 10.0, &rng);
  EXPECT_GT(linear.Estimate().linearity, 0.95);
  // Isotropic: a circular motion has no preferred axis.
  Vem circle;
  for (int i = 0; i < 500; ++i) {
    const double t = i * 0.02;
    circle.Add(i * 20000, 2.0 * std::cos(2 * kPi * 1.0 * t),
               2.0 * std::sin(2 * kPi * 1.0 * t));
  }
  EXPECT_LT(circle.Estimate().linearity, 0.2);
}

TEST(VemTest, FollowsTurnsAroundTheBlock) {
  // The paper's Fig. 4 routine: south, east, north, west, 12 s each.
  std::mt19937 rng(35);
  Vem vem;
  std::vector<double> errors;
  double t = 0.0;
  for (double h : {180.0, 90.0, 0.0, 270.0}) {
    HorizontalWalk w;
    w.heading_deg = h;
    Feed(&vem, w, t, 3.0, &rng);  // Settling after the turn.
    for (int k = 0; k < 18; ++k) {
      Feed(&vem, w, t + 3.0 + 0.5 * k, 0.5, &rng);
      errors.push_back(AxisErrorDeg(vem.Estimate().heading_deg[0], h));
    }
    t += 12.0;
  }
  EXPECT_LT(*std::max_element(errors.begin(), errors.end()), 5.0);
  std::cout << "[ figures ] VEM around the block (3 s settle): median "
            << Median(errors) << " deg\n";
}

TEST(VemTest, WalkThroughAttitudeInThreePlacements) {
  // A simulated phone (noisy accelerometer / gyroscope / magnetometer) in the
  // three placements: attitude -> world linear acceleration -> VEM.
  for (auto placement :
       {testing::Placement::kSwingingHand, testing::Placement::kSteadyHand,
        testing::Placement::kPocket}) {
    std::vector<double> errors;
    for (int trial = 0; trial < 6; ++trial) {
      testing::WalkerConfig c = testing::ConfigFor(placement, 100 + trial);
      const double heading = 17.0 + 61.0 * trial;
      c.headings = {{0.0, heading}};
      c.num_steps = 40;
      const testing::WalkerTrace tr = testing::GenerateWalk(c);
      AttitudeEstimator att;
      Vem vem;
      AttitudeOutput out;
      for (size_t i = 0; i < tr.accel.size(); ++i) {
        att.AddGyroscope(tr.gyro[i].t_us, tr.gyro[i].v);
        att.AddMagnetometer(tr.mag[i].t_us, tr.mag[i].v);
        att.AddAccelerometer(tr.accel[i].t_us, tr.accel[i].v, &out);
        if (!out.valid) continue;
        vem.Add(out.t_us, out.linear_acceleration_enu.x(),
                out.linear_acceleration_enu.y());
        if (out.t_us >= tr.walk_start_us + 4000000 &&
            out.t_us <= tr.walk_end_us && i % 25 == 0) {
          errors.push_back(
              AxisErrorDeg(vem.Estimate().heading_deg[0], heading));
        }
      }
    }
    const double median = Median(errors);
    std::cout << "[ figures ] VEM through attitude, placement "
              << static_cast<int>(placement) << " (0 steady, 1 swinging, "
              << "2 pocket): median " << median << " deg, max "
              << *std::max_element(errors.begin(), errors.end()) << " deg\n";
    EXPECT_LT(median, 5.0);
  }
}

TEST(VemTest, OptionsValidation) {
  VemOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.hpf_order = 0;
  EXPECT_FALSE(o.IsValid(&why));
  o = VemOptions();
  o.lpf_time_constant_s = -1.0;
  EXPECT_FALSE(o.IsValid(&why));
}

}  // namespace
}  // namespace xins::engine
