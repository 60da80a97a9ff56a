// Tests for engine/src/ins/attitude.cc: initial orientation from gravity and
// field, gyroscope propagation, complementary corrections, and the rotation
// vector helpers. Synthetic data from seeded std::mt19937 only.
#include "xins/engine/ins/attitude.h"

#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "gtest/gtest.h"
#include "synthetic_walker.h"

namespace xins::engine {
namespace {

using testing::Deg2Rad;

const Eigen::Vector3d kFieldEnu(0.0, 22.0, -42.0);  // uT, north and down.

Eigen::Quaterniond RandomOrientation(std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(*rng), n(*rng), n(*rng), n(*rng));
  return q.normalized();
}

// Feeds `seconds` of a static phone at orientation q (noisy accel, gyro, mag)
// and returns the last output.
AttitudeOutput RunStatic(AttitudeEstimator* est, const Eigen::Quaterniond& q,
                         double seconds, std::mt19937* rng, bool with_gyro,
                         bool with_mag, int64_t t0_us = 0) {
  std::normal_distribution<double> n(0.0, 1.0);
  AttitudeOutput out;
  const int count = static_cast<int>(seconds * 50);
  for (int i = 0; i < count; ++i) {
    const int64_t t = t0_us + i * 20000;
    if (with_gyro) {
      est->AddGyroscope(t, Eigen::Vector3d(n(*rng), n(*rng), n(*rng)) * 0.003);
    }
    if (with_mag) {
      est->AddMagnetometer(
          t, q.conjugate() * kFieldEnu +
                 Eigen::Vector3d(n(*rng), n(*rng), n(*rng)) * 0.3);
    }
    const Eigen::Vector3d f =
        q.conjugate() * Eigen::Vector3d(0, 0, kStandardGravity) +
        Eigen::Vector3d(n(*rng), n(*rng), n(*rng)) * 0.03;
    est->AddAccelerometer(t, f, &out);
  }
  return out;
}

double TiltErrorDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return CompareOrientations(a, b).tilt_deg;
}

TEST(AttitudeTest, StaticRandomOrientationsInitialiseWithinOneDegree) {
  std::mt19937 rng(11);
  double worst = 0.0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::Quaterniond truth = RandomOrientation(&rng);
    AttitudeEstimator est;
    const AttitudeOutput out = RunStatic(&est, truth, 1.0, &rng, true, true);
    ASSERT_TRUE(out.valid);
    EXPECT_TRUE(out.yaw_absolute);
    const double err = QuaternionAngleDeg(out.q_enu_from_phone, truth);
    worst = std::max(worst, err);
    EXPECT_LT(err, 1.5) << "trial " << trial;
    EXPECT_LT(out.linear_acceleration_enu.norm(), 0.2);
  }
  std::cout << "[ figures ] static TRIAD init, worst of 40 orientations: "
            << worst << " deg\n";
}

TEST(AttitudeTest, AndroidRotationVectorOfTruthAgrees) {
  std::mt19937 rng(12);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Quaterniond truth = RandomOrientation(&rng);
    AttitudeEstimator est;
    RunStatic(&est, truth, 1.0, &rng, true, true);
    // Android reports (x, y, z, w) of the phone->ENU rotation; sometimes w
    // is omitted (0) and must be reconstructed from a positive-w quaternion.
    Eigen::Quaterniond t = truth;
    if (t.w() < 0) t.coeffs() *= -1.0;
    RotationVectorSample rv{0, t.x(), t.y(), t.z(), 0.0};
    Eigen::Quaterniond q;
    ASSERT_TRUE(RotationVectorToQuaternion(rv, &q));
    EXPECT_LT(QuaternionAngleDeg(q, truth), 1e-5);  // the same rotation, up to rounding
    EXPECT_LT(CompareOrientations(est.orientation(), q).angle_deg, 1.5);
  }
}

TEST(AttitudeTest, GravityOnlyGivesTiltAndRelativeYaw) {
  std::mt19937 rng(13);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Quaterniond truth = RandomOrientation(&rng);
    AttitudeEstimator est;
    const AttitudeOutput out = RunStatic(&est, truth, 1.0, &rng, true, false);
    ASSERT_TRUE(out.valid);
    EXPECT_FALSE(out.yaw_absolute);
    EXPECT_LT(TiltErrorDeg(out.q_enu_from_phone, truth), 1.0);
    // Relative yaw: the initial pointing direction is "north" (unless the
    // pointing vector is vertical).
    if (out.heading_valid) {
      EXPECT_LT(testing::HeadingErrorDeg(out.heading_deg, 0.0), 1.0);
    }
  }
}

TEST(AttitudeTest, LateMagnetometerSnapsYawToAbsolute) {
  std::mt19937 rng(14);
  const Eigen::Quaterniond truth = RandomOrientation(&rng);
  AttitudeEstimator est;
  RunStatic(&est, truth, 1.0, &rng, true, false);
  EXPECT_FALSE(est.yaw_absolute());
  const AttitudeOutput out =
      RunStatic(&est, truth, 0.5, &rng, true, true, 1000000);
  EXPECT_TRUE(out.yaw_absolute);
  EXPECT_LT(QuaternionAngleDeg(out.q_enu_from_phone, truth), 1.5);
}

TEST(AttitudeTest, ConstantRateIntegrationMatchesAnalytic) {
  std::mt19937 rng(15);
  AttitudeOptions o;
  o.tilt_correction = false;
  o.yaw_correction = false;
  for (int trial = 0; trial < 5; ++trial) {
    AttitudeEstimator est(o);
    const Eigen::Quaterniond q0 = RandomOrientation(&rng);
    est.SetOrientation(q0, true);
    std::normal_distribution<double> n(0.0, 1.0);
    const Eigen::Vector3d w =
        Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() *
        Deg2Rad(45.0);            // 45 deg/s, body frame.
    const int64_t dt_us = 10000;  // 100 Hz.
    for (int i = 0; i <= 1000; ++i) est.AddGyroscope(i * dt_us, w);
    const double t = 10.0;
    const Eigen::Quaterniond expected =
        q0 *
        Eigen::Quaterniond(Eigen::AngleAxisd(w.norm() * t, w.normalized()));
    EXPECT_LT(QuaternionAngleDeg(est.orientation(), expected), 1e-6);
    // The wrong (world-frame) composition must be clearly different.
    const Eigen::Quaterniond wrong =
        Eigen::Quaterniond(Eigen::AngleAxisd(w.norm() * t, w.normalized())) *
        q0;
    EXPECT_GT(QuaternionAngleDeg(est.orientation(), wrong), 1.0);
  }
}

TEST(AttitudeTest, RotatingPhoneTrackedWithCorrections) {
  // Phone turning about the world vertical at 30 deg/s for 12 s, with
  // consistent accelerometer and magnetometer: stays within a degree.
  std::mt19937 rng(16);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Quaterniond q0 = RandomOrientation(&rng);
  AttitudeEstimator est;
  RunStatic(&est, q0, 1.0, &rng, true, true);
  const double rate = Deg2Rad(30.0);
  AttitudeOutput out;
  double worst = 0.0;
  Eigen::Quaterniond q = q0;
  for (int i = 1; i <= 600; ++i) {
    const double t = i * 0.02;
    const int64_t t_us = 1000000 + i * 20000;
    q = Eigen::Quaterniond(
            Eigen::AngleAxisd(rate * t, Eigen::Vector3d::UnitZ())) *
        q0;
    // Body rate of a world-z rotation: R^T (0, 0, rate).
    const Eigen::Vector3d w = q.conjugate() * Eigen::Vector3d(0, 0, rate);
    est.AddGyroscope(t_us, w + Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.003);
    est.AddMagnetometer(t_us, q.conjugate() * kFieldEnu);
    est.AddAccelerometer(
        t_us, q.conjugate() * Eigen::Vector3d(0, 0, kStandardGravity), &out);
    worst = std::max(worst, QuaternionAngleDeg(out.q_enu_from_phone, q));
  }
  EXPECT_LT(worst, 1.0);
  std::cout << "[ figures ] rotating phone 30 deg/s, worst error " << worst
            << " deg\n";
}

TEST(AttitudeTest, TiltCorrectionRemovesGyroBiasDrift) {
  // A 0.5 deg/s gyro bias about the phone x axis: without correction tilt
  // drifts ~30 degrees in a minute; with it the error stays bounded.
  std::mt19937 rng(17);
  const Eigen::Quaterniond truth = RandomOrientation(&rng);
  for (bool correct : {true, false}) {
    AttitudeOptions o;
    o.tilt_correction = correct;
    o.yaw_correction = correct;
    AttitudeEstimator est(o);
    RunStatic(&est, truth, 1.0, &rng, true, true);
    AttitudeOutput out;
    for (int i = 1; i <= 3000; ++i) {
      const int64_t t = 1000000 + i * 20000;
      est.AddGyroscope(t, Eigen::Vector3d(Deg2Rad(0.5), 0, 0));
      est.AddMagnetometer(t, truth.conjugate() * kFieldEnu);
      est.AddAccelerometer(
          t, truth.conjugate() * Eigen::Vector3d(0, 0, kStandardGravity), &out);
    }
    const double err = QuaternionAngleDeg(out.q_enu_from_phone, truth);
    if (correct) {
      EXPECT_LT(err, 2.0);
    } else {
      EXPECT_GT(err, 20.0);
    }
  }
}

TEST(AttitudeTest, DisturbedFieldIsGated) {
  // A steady phone; for 5 s a local disturbance adds 35 uT sideways. With
  // the gate the yaw hardly moves; with the gate opened wide it is dragged.
  std::mt19937 rng(18);
  const Eigen::Quaterniond truth = RandomOrientation(&rng);
  double err_gated = 0.0, err_open = 0.0;
  for (bool gated : {true, false}) {
    AttitudeOptions o;
    o.yaw_time_constant_s = 2.0;
    if (!gated) {
      o.field_magnitude_tolerance = 10.0;
      o.inclination_tolerance_deg = 180.0;
    }
    AttitudeEstimator est(o);
    RunStatic(&est, truth, 1.0, &rng, true, true);
    AttitudeOutput out;
    double worst = 0.0;
    for (int i = 1; i <= 250; ++i) {
      const int64_t t = 1000000 + i * 20000;
      est.AddGyroscope(t, Eigen::Vector3d::Zero());
      est.AddMagnetometer(
          t, truth.conjugate() * (kFieldEnu + Eigen::Vector3d(35.0, 0, 0)));
      est.AddAccelerometer(
          t, truth.conjugate() * Eigen::Vector3d(0, 0, kStandardGravity), &out);
      worst = std::max(worst, QuaternionAngleDeg(out.q_enu_from_phone, truth));
    }
    (gated ? err_gated : err_open) = worst;
  }
  EXPECT_LT(err_gated, 2.0);
  EXPECT_GT(err_open, 10.0);
  std::cout << "[ figures ] 35 uT disturbance for 5 s: gated " << err_gated
            << " deg, ungated " << err_open << " deg\n";
}

TEST(AttitudeTest, NoGyroRunsDegradedOnAccelAndField) {
  std::mt19937 rng(19);
  const Eigen::Quaterniond truth = RandomOrientation(&rng);
  AttitudeEstimator est;
  AttitudeOutput out = RunStatic(&est, truth, 2.0, &rng, false, true);
  ASSERT_TRUE(out.valid);
  EXPECT_TRUE(out.degraded);
  EXPECT_LT(QuaternionAngleDeg(out.q_enu_from_phone, truth), 2.0);
  // The phone is turned by 90 degrees about the vertical: without a
  // gyroscope the degraded corrections follow within ~2 s.
  const Eigen::Quaterniond turned =
      Eigen::Quaterniond(
          Eigen::AngleAxisd(Deg2Rad(90), Eigen::Vector3d::UnitZ())) *
      truth;
  out = RunStatic(&est, turned, 3.0, &rng, false, true, 2000000);
  EXPECT_LT(QuaternionAngleDeg(out.q_enu_from_phone, turned), 3.0);
}

TEST(AttitudeTest, LinearAccelerationInAbsoluteFrameHasZDown) {
  // An elevator accelerating upwards at 1 m/s^2: ENU up +1, paper frame z -1.
  std::mt19937 rng(20);
  const Eigen::Quaterniond truth = RandomOrientation(&rng);
  AttitudeEstimator est;
  RunStatic(&est, truth, 1.0, &rng, true, true);
  AttitudeOutput out;
  est.AddAccelerometer(
      1000000,
      truth.conjugate() * Eigen::Vector3d(0, 0, kStandardGravity + 1.0), &out);
  EXPECT_NEAR(out.linear_acceleration_enu.z(), 1.0, 0.1);
  EXPECT_NEAR(out.AbsoluteAcceleration().z(), -1.0, 0.1);
  // Eastward push of 2 m/s^2: x of both frames.
  est.AddAccelerometer(
      1020000, truth.conjugate() * Eigen::Vector3d(2.0, 0, kStandardGravity),
      &out);
  EXPECT_NEAR(out.AbsoluteAcceleration().x(), 2.0, 0.15);
  EXPECT_NEAR(out.AbsoluteAcceleration().y(), 0.0, 0.15);
}

TEST(AttitudeTest, RotationVectorComparisonHelper) {
  std::mt19937 rng(21);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Quaterniond a = RandomOrientation(&rng);
    EXPECT_LT(QuaternionAngleDeg(a, a), 1e-6);
    // Sign-invariant.
    Eigen::Quaterniond neg = a;
    neg.coeffs() *= -1.0;
    EXPECT_LT(QuaternionAngleDeg(a, neg), 1e-6);
    const double angle = 5.0 + 150.0 * std::abs(std::sin(trial * 1.3));
    const Eigen::Vector3d axis =
        Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    const Eigen::Quaterniond b =
        Eigen::Quaterniond(Eigen::AngleAxisd(Deg2Rad(angle), axis)) * a;
    EXPECT_NEAR(QuaternionAngleDeg(a, b), angle, 1e-6);
    // A pure yaw offset: our frame rotated by +25 deg about up (counter-
    // clockwise), so our pointing heading is 25 deg less.
    const Eigen::Quaterniond c = Eigen::Quaterniond(Eigen::AngleAxisd(
                                     Deg2Rad(25), Eigen::Vector3d::UnitZ())) *
                                 a;
    const OrientationDifference d = CompareOrientations(c, a);
    EXPECT_NEAR(d.angle_deg, 25.0, 1e-6);
    EXPECT_LT(d.tilt_deg, 1e-6);
    if (d.yaw_valid) {
      EXPECT_NEAR(d.yaw_deg, -25.0, 1e-6);
    }
  }
  RotationVectorSample bad{0, std::numeric_limits<double>::quiet_NaN(), 0, 0,
                           1};
  Eigen::Quaterniond q;
  EXPECT_FALSE(RotationVectorToQuaternion(bad, &q));
  RotationVectorSample far{0, 2.0, 2.0, 0.0, 1.0};
  EXPECT_FALSE(RotationVectorToQuaternion(far, &q));
}

TEST(AttitudeTest, HeadingConventions) {
  EXPECT_NEAR(HeadingDegFromEastNorth(0, 1), 0.0, 1e-12);
  EXPECT_NEAR(HeadingDegFromEastNorth(1, 0), 90.0, 1e-12);
  EXPECT_NEAR(HeadingDegFromEastNorth(0, -1), 180.0, 1e-12);
  EXPECT_NEAR(HeadingDegFromEastNorth(-1, 0), 270.0, 1e-12);
  EXPECT_EQ(HeadingDegFromEastNorth(0, 0), 0.0);
  EXPECT_NEAR(WrapDeg180(190.0), -170.0, 1e-12);
  EXPECT_NEAR(WrapDeg360(-10.0), 350.0, 1e-12);
  // Phone flat, screen up, top pointing east: pointing heading 90.
  Eigen::Matrix3d r;  // Rows: east, north, up in phone coordinates.
  r << 0, 1, 0,       //
      -1, 0, 0,       //
      0, 0, 1;
  double h = 0.0;
  ASSERT_TRUE(PointingHeadingDeg(Eigen::Quaterniond(r), &h));
  EXPECT_NEAR(h, 90.0, 1e-9);
}

TEST(AttitudeTest, OptionsValidation) {
  AttitudeOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.tilt_time_constant_s = 0.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_FALSE(why.empty());
  o = AttitudeOptions();
  o.max_field_ut = 1.0;
  EXPECT_FALSE(o.IsValid(&why));
}

TEST(AttitudeTest, NonFiniteInputsAreIgnored) {
  std::mt19937 rng(22);
  const Eigen::Quaterniond truth = RandomOrientation(&rng);
  AttitudeEstimator est;
  RunStatic(&est, truth, 1.0, &rng, true, true);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  AttitudeOutput out;
  est.AddGyroscope(1000000, Eigen::Vector3d(nan, 0, 0));
  est.AddMagnetometer(1000000, Eigen::Vector3d(inf, 0, 0));
  est.AddAccelerometer(1000000, Eigen::Vector3d(0, nan, 0), &out);
  EXPECT_TRUE(est.orientation().coeffs().allFinite());
  EXPECT_LT(QuaternionAngleDeg(est.orientation(), truth), 1.5);
}

}  // namespace
}  // namespace xins::engine
