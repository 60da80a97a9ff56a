// A small synthetic walker for the INS engine tests (header-only, test code
// only). Known truth: step times, walking heading, phone orientation.
//
// Body frame: x forward, y left, z up. World frame: ENU. The walker's
// heading h (compass, deg) rotates body to world:
//   forward = (sin h, cos h, 0), left = (-cos h, sin h, 0), up = (0, 0, 1).
// The phone's orientation is q_enu_from_phone(t) = R_wb(h) * swing(t) * q_bp,
// q_bp the placement's phone->body rotation and swing(t) a rotation about the
// body's left axis by swing_deg * sin(pi * phase) (arm / thigh pendulum at
// the stride frequency). Linear acceleration (body frame), with phase
// phi(t) = k + (t - t_k) / (t_{k+1} - t_k) between steps k and k + 1:
//   forward: forward_amp sin(2 pi phi) + swing_amp sin(pi phi)
//   left:    lateral_amp cos(pi phi)
//   up:      impact pulses (Gaussian, sigma 40 ms) at t_k, a second one
//            double_spike_gap_s later at 0.7x when double_spike, plus
//            bounce_amp cos(2 pi phi), minus the pulses' mean (zero mean).
// With arm_length_m = L > 0 the phone also moves on the arm's pendulum: its
// position relative to the shoulder is r = L (-sin theta, 0, -cos theta) in
// the body frame, theta = swing_deg * cos(pi phi) (then the orientation swings
// with the same theta: the arm is at its extreme at the heel strike and passes
// the vertical mid-step, as in real gait), so it adds r'' = L theta'' (-cos theta, 0, sin theta) + L theta'^2 (sin
// theta, 0, cos theta): the tangential acceleration along the walking
// direction at the stride frequency and the centripetal one, largest at the
// bottom of the swing (mid-step).
// Sensors: accelerometer f = R^T (a + g up) + noise; gyroscope the mean body
// rate over each sample interval (from the orientation increment) + bias +
// noise; magnetometer R^T field + noise. Seeded std::mt19937; deterministic.
#ifndef XINS_TESTS_ENGINE_INS_SYNTHETIC_WALKER_H_
#define XINS_TESTS_ENGINE_INS_SYNTHETIC_WALKER_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "xins/engine/ins/calibration.h"
#include "xins/engine/ins/sensor_data.h"

namespace xins::engine::testing {

inline constexpr double kPi = 3.14159265358979323846;
inline double Deg2Rad(double d) { return d * kPi / 180.0; }

enum class Placement { kSteadyHand, kSwingingHand, kPocket };

struct WalkerConfig {
  double rate_hz = 50.0;
  double still_s = 2.0;  // Standing still before walking.
  int num_steps = 60;
  double step_hz = 1.8;
  double step_jitter = 0.03;  // Relative std of step intervals.
  // (time since walking started in s, heading deg) pieces; first at 0.
  std::vector<std::pair<double, double>> headings = {{0.0, 0.0}};
  double turn_s = 1.0;  // Duration of each turn.
  double still_after_s = 1.0;
  Placement placement = Placement::kSwingingHand;
  double forward_amp = 1.0;
  double swing_amp = 0.0;
  double lateral_amp = 0.3;
  double impact_amp = 3.0;
  double bounce_amp = 1.0;
  bool double_spike = false;
  double double_spike_gap_s = 0.12;
  double swing_deg = 0.0;
  double arm_length_m = 0.0;  // > 0: pendulum kinematics of the swing.
  double accel_noise = 0.05;
  double gyro_noise = 0.003;
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();
  double mag_noise = 0.3;
  Eigen::Vector3d field_enu = Eigen::Vector3d(0.0, 22.0, -42.0);  // uT.
  uint32_t seed = 1;
};

// Typical parameters per placement (the paper's three placements).
inline WalkerConfig ConfigFor(Placement p, uint32_t seed) {
  WalkerConfig c;
  c.placement = p;
  c.seed = seed;
  switch (p) {
    case Placement::kSteadyHand:
      c.forward_amp = 1.0;
      c.swing_amp = 0.0;
      c.lateral_amp = 0.3;
      c.impact_amp = 2.5;
      c.bounce_amp = 0.8;
      c.double_spike = true;
      c.swing_deg = 0.0;
      break;
    case Placement::kSwingingHand:
      c.forward_amp = 0.8;
      c.swing_amp = 3.0;
      c.lateral_amp = 0.3;
      c.impact_amp = 2.5;
      c.bounce_amp = 1.0;
      c.double_spike = false;
      c.swing_deg = 30.0;
      break;
    case Placement::kPocket:
      c.forward_amp = 2.0;
      c.swing_amp = 0.0;
      c.lateral_amp = 0.5;
      c.impact_amp = 5.0;
      c.bounce_amp = 1.2;
      c.double_spike = true;
      c.swing_deg = 20.0;
      break;
  }
  return c;
}

struct WalkerTrace {
  std::vector<Vector3Sample> accel, gyro, mag;
  std::vector<Eigen::Quaterniond> truth_q;  // Per accelerometer sample.
  std::vector<int64_t> step_us;             // True step (heel strike) times.
  std::vector<double> step_heading_deg;     // Heading at each step.
  int64_t walk_start_us = 0, walk_end_us = 0;
  // Turns take turn_s, turning the shorter way from the previous heading.
  double HeadingAt(const WalkerConfig& c, double t_walk_s) const {
    double h = c.headings.front().second;
    for (size_t i = 1; i < c.headings.size(); ++i) {
      const auto& [t0, hd] = c.headings[i];
      if (t_walk_s < t0) break;
      double d = std::fmod(hd - h + 540.0, 360.0) - 180.0;
      const double a = std::min(1.0, (t_walk_s - t0) / c.turn_s);
      h = h + a * d;
    }
    return std::fmod(h + 360.0, 360.0);
  }
};

inline Eigen::Quaterniond PhoneInBody(Placement p) {
  Eigen::Matrix3d m;  // Columns: phone x, y, z in body coordinates.
  switch (p) {
    case Placement::kSteadyHand:
      m.col(0) = Eigen::Vector3d(0, -1, 0);
      m.col(1) = Eigen::Vector3d(1, 0, 0);
      m.col(2) = Eigen::Vector3d(0, 0, 1);
      // Top of the phone tilted up by 30 degrees (rotation about body -left).
      return Eigen::Quaterniond(
                 Eigen::AngleAxisd(Deg2Rad(-30.0), Eigen::Vector3d::UnitY())) *
             Eigen::Quaterniond(m);
    case Placement::kSwingingHand:
      m.col(0) = Eigen::Vector3d(0, 0, 1);
      m.col(1) = Eigen::Vector3d(1, 0, 0);
      m.col(2) = Eigen::Vector3d(0, 1, 0);
      return Eigen::Quaterniond(m);
    case Placement::kPocket:
      m.col(0) = Eigen::Vector3d(0, -1, 0);
      m.col(1) = Eigen::Vector3d(0, 0, -1);
      m.col(2) = Eigen::Vector3d(1, 0, 0);
      return Eigen::Quaterniond(m);
  }
  return Eigen::Quaterniond::Identity();
}

inline Eigen::Quaterniond WorldFromBody(double heading_deg) {
  // Body x forward -> heading; rotation about up by (90 - h) degrees maps
  // east (x) to the heading direction.
  return Eigen::Quaterniond(
      Eigen::AngleAxisd(Deg2Rad(90.0 - heading_deg), Eigen::Vector3d::UnitZ()));
}

inline WalkerTrace GenerateWalk(const WalkerConfig& c) {
  WalkerTrace tr;
  std::mt19937 rng(c.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double g = kStandardGravity;
  const double dt = 1.0 / c.rate_hz;
  // Step times (seconds since walking started).
  std::vector<double> steps;
  double t = 0.0;
  for (int k = 0; k <= c.num_steps; ++k) {
    steps.push_back(t);
    t += (1.0 / c.step_hz) * (1.0 + c.step_jitter * n01(rng));
  }
  const double walk_s = steps.back();
  const double total_s = c.still_s + walk_s + c.still_after_s;
  const int n = static_cast<int>(total_s * c.rate_hz);
  const Eigen::Quaterniond q_bp = PhoneInBody(c.placement);
  const double sigma = 0.04;
  Eigen::Quaterniond q_prev = Eigen::Quaterniond::Identity();
  for (int i = 0; i < n; ++i) {
    const double ts = i * dt;
    const int64_t t_us = static_cast<int64_t>(std::llround(ts * 1e6));
    const double tw = ts - c.still_s;
    const bool walking = tw >= 0.0 && tw < walk_s;
    double heading = tr.HeadingAt(c, std::max(0.0, std::min(tw, walk_s)));
    Eigen::Vector3d a_body = Eigen::Vector3d::Zero();
    double swing = 0.0;
    if (walking) {
      int k = 0;
      while (k + 1 < static_cast<int>(steps.size()) && steps[k + 1] <= tw) ++k;
      const double period = steps[k + 1] - steps[k];
      const double phi = k + (tw - steps[k]) / period;
      a_body.x() = c.forward_amp * std::sin(2 * kPi * phi) +
                   c.swing_amp * std::sin(kPi * phi);
      a_body.y() = c.lateral_amp * std::cos(kPi * phi);
      double up = c.bounce_amp * std::cos(2 * kPi * phi);
      for (int j = std::max(0, k - 1); j <= k + 1 && j < c.num_steps; ++j) {
        const double d = (tw - steps[j]) / sigma;
        up += c.impact_amp * std::exp(-0.5 * d * d);
        if (c.double_spike) {
          const double d2 = (tw - steps[j] - c.double_spike_gap_s) / sigma;
          up += 0.7 * c.impact_amp * std::exp(-0.5 * d2 * d2);
        }
      }
      const double pulse_mean = c.impact_amp * sigma * std::sqrt(2 * kPi) *
                                (c.double_spike ? 1.7 : 1.0) / period;
      a_body.z() = up - pulse_mean;
      swing = Deg2Rad(c.swing_deg) * std::sin(kPi * phi);
      if (c.arm_length_m > 0.0) {
        const double amp = Deg2Rad(c.swing_deg);
        swing = amp * std::cos(kPi * phi);
        const double d1 = -amp * kPi * std::sin(kPi * phi) / period;
        const double d2 = -amp * kPi * kPi * std::cos(kPi * phi) / (period * period);
        const double L = c.arm_length_m;
        a_body += L * d2 * Eigen::Vector3d(-std::cos(swing), 0, std::sin(swing)) +
                  L * d1 * d1 * Eigen::Vector3d(std::sin(swing), 0, std::cos(swing));
      }
    }
    const Eigen::Quaterniond q_wb = WorldFromBody(heading);
    const Eigen::Quaterniond q = (q_wb *
                                  Eigen::Quaterniond(Eigen::AngleAxisd(
                                      swing, Eigen::Vector3d::UnitY())) *
                                  q_bp)
                                     .normalized();
    const Eigen::Vector3d a_world = q_wb * a_body;
    Eigen::Vector3d f =
        q.conjugate() * (a_world + g * Eigen::Vector3d::UnitZ());
    for (int a = 0; a < 3; ++a) f[a] += c.accel_noise * n01(rng);
    tr.accel.push_back({t_us, f});
    tr.truth_q.push_back(q);
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    if (i > 0) {
      const Eigen::AngleAxisd inc(q_prev.conjugate() * q);
      w = inc.axis() * inc.angle() / dt;
    }
    for (int a = 0; a < 3; ++a) w[a] += c.gyro_noise * n01(rng);
    tr.gyro.push_back({t_us, w + c.gyro_bias});
    Eigen::Vector3d m = q.conjugate() * c.field_enu;
    for (int a = 0; a < 3; ++a) m[a] += c.mag_noise * n01(rng);
    tr.mag.push_back({t_us, m});
    q_prev = q;
  }
  for (int k = 0; k < c.num_steps; ++k) {
    tr.step_us.push_back(
        static_cast<int64_t>(std::llround((c.still_s + steps[k]) * 1e6)));
    tr.step_heading_deg.push_back(tr.HeadingAt(c, steps[k]));
  }
  tr.walk_start_us = static_cast<int64_t>(c.still_s * 1e6);
  tr.walk_end_us = static_cast<int64_t>((c.still_s + walk_s) * 1e6);
  return tr;
}

// Heading difference modulo 180 degrees, in [0, 90].
inline double AxisErrorDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 180.0);
  return std::min(d, 180.0 - d);
}
// Heading difference modulo 360, in [0, 180].
inline double HeadingErrorDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return std::min(d, 360.0 - d);
}

inline double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

}  // namespace xins::engine::testing

#endif  // XINS_TESTS_ENGINE_INS_SYNTHETIC_WALKER_H_
