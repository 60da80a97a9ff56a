#include "xins/engine/ins/attitude.h"

#include <algorithm>
#include <cmath>

#include "xins/engine/angles.h"

namespace xins::engine {
namespace {

constexpr double kRadToDeg = 180.0 / kPi;
constexpr double kDegToRad = kPi / 180.0;
// Phone-frame pointing vector y - z (see header).
const Eigen::Vector3d kPointingPhone(0.0, 1.0, -1.0);
// |horizontal part| / |p| below this: pointing heading undefined (~11.5 deg).
constexpr double kMinPointingHorizontal = 0.2;

bool AllFinite(const Eigen::Vector3d& v) { return v.allFinite(); }

// 1 - exp(-dt / tau), for dt >= 0; 1 when tau <= 0.
double Gain(double dt_s, double tau_s) {
  if (!(dt_s > 0.0)) return 0.0;
  if (!(tau_s > 0.0)) return 1.0;
  return 1.0 - std::exp(-dt_s / tau_s);
}

Eigen::Quaterniond FromRows(const Eigen::Vector3d& east,
                            const Eigen::Vector3d& north,
                            const Eigen::Vector3d& up) {
  Eigen::Matrix3d r;
  r.row(0) = east.transpose();
  r.row(1) = north.transpose();
  r.row(2) = up.transpose();
  Eigen::Quaterniond q(r);
  q.normalize();
  return q;
}

}  // namespace

double WrapDeg360(double deg) {
  if (!std::isfinite(deg)) return 0.0;
  double w = std::fmod(deg, 360.0);
  if (w < 0.0) w += 360.0;
  if (w >= 360.0) w -= 360.0;
  return w;
}

double WrapDeg180(double deg) {
  double w = WrapDeg360(deg);
  if (w > 180.0) w -= 360.0;
  return w;
}

double HeadingDegFromEastNorth(double east, double north) {
  if (!std::isfinite(east) || !std::isfinite(north)) return 0.0;
  if (east == 0.0 && north == 0.0) return 0.0;
  return WrapDeg360(std::atan2(east, north) * kRadToDeg);
}

bool RotationVectorToQuaternion(const RotationVectorSample& sample,
                                Eigen::Quaterniond* q) {
  if (!std::isfinite(sample.x) || !std::isfinite(sample.y) ||
      !std::isfinite(sample.z) || !std::isfinite(sample.w)) {
    return false;
  }
  double w = sample.w;
  const double xyz2 =
      sample.x * sample.x + sample.y * sample.y + sample.z * sample.z;
  if (w == 0.0) w = std::sqrt(std::max(0.0, 1.0 - xyz2));
  const double norm = std::sqrt(xyz2 + w * w);
  if (!(norm >= 0.9 && norm <= 1.1)) return false;
  *q = Eigen::Quaterniond(w / norm, sample.x / norm, sample.y / norm,
                          sample.z / norm);
  return true;
}

double QuaternionAngleDeg(const Eigen::Quaterniond& a,
                          const Eigen::Quaterniond& b) {
  const double na = a.norm(), nb = b.norm();
  if (!(na > 0.0) || !(nb > 0.0) || !std::isfinite(na) || !std::isfinite(nb)) {
    return 180.0;
  }
  const double d = std::min(1.0, std::abs(a.dot(b)) / (na * nb));
  return 2.0 * std::acos(d) * kRadToDeg;
}

bool PointingHeadingDeg(const Eigen::Quaterniond& q_enu_from_phone,
                        double* heading_deg) {
  const Eigen::Vector3d p = q_enu_from_phone * kPointingPhone;
  const double h = std::hypot(p.x(), p.y());
  if (!(h > kMinPointingHorizontal * kPointingPhone.norm())) return false;
  *heading_deg = HeadingDegFromEastNorth(p.x(), p.y());
  return true;
}

OrientationDifference CompareOrientations(const Eigen::Quaterniond& ours,
                                          const Eigen::Quaterniond& theirs) {
  OrientationDifference d;
  d.angle_deg = QuaternionAngleDeg(ours, theirs);
  // "Up" in phone coordinates: R^T e_up.
  const Eigen::Vector3d up(0.0, 0.0, 1.0);
  const Eigen::Vector3d u1 = ours.normalized().conjugate() * up;
  const Eigen::Vector3d u2 = theirs.normalized().conjugate() * up;
  d.tilt_deg = std::atan2(u1.cross(u2).norm(), u1.dot(u2)) * kRadToDeg;
  double h1 = 0.0, h2 = 0.0;
  if (PointingHeadingDeg(ours, &h1) && PointingHeadingDeg(theirs, &h2)) {
    d.yaw_deg = WrapDeg180(h1 - h2);
    d.yaw_valid = true;
  }
  return d;
}

bool OrientationFromGravityAndField(const Eigen::Vector3d& accel,
                                    const Eigen::Vector3d& mag,
                                    Eigen::Quaterniond* q_enu_from_phone) {
  if (!AllFinite(accel) || !AllFinite(mag)) return false;
  const double an = accel.norm(), mn = mag.norm();
  if (!(an > 1e-6) || !(mn > 1e-9)) return false;
  const Eigen::Vector3d up = accel / an;
  const Eigen::Vector3d m = mag / mn;
  const Eigen::Vector3d east_raw = m.cross(up);
  // sin(angle(m, up)) < ~1 degree: no horizontal field direction.
  if (!(east_raw.norm() > 0.0175)) return false;
  const Eigen::Vector3d east = east_raw.normalized();
  const Eigen::Vector3d north = up.cross(east);
  *q_enu_from_phone = FromRows(east, north, up);
  return true;
}

bool OrientationFromGravity(const Eigen::Vector3d& accel,
                            Eigen::Quaterniond* q_enu_from_phone) {
  if (!AllFinite(accel)) return false;
  const double an = accel.norm();
  if (!(an > 1e-6)) return false;
  const Eigen::Vector3d up = accel / an;
  Eigen::Vector3d p = kPointingPhone - kPointingPhone.dot(up) * up;
  if (p.norm() < kMinPointingHorizontal * kPointingPhone.norm()) {
    // y - z is near vertical, so x (orthogonal to it) is near horizontal.
    const Eigen::Vector3d x(1.0, 0.0, 0.0);
    p = x - x.dot(up) * up;
  }
  const Eigen::Vector3d north = p.normalized();
  const Eigen::Vector3d east = north.cross(up);
  *q_enu_from_phone = FromRows(east, north, up);
  return true;
}

bool AttitudeOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (!(gravity > 0.0) || !std::isfinite(gravity)) {
    return fail("gravity must be finite and > 0");
  }
  if (!(init_window_s >= 0.0) || !std::isfinite(init_window_s)) {
    return fail("init_window_s must be finite and >= 0");
  }
  if (min_init_samples < 1) return fail("min_init_samples must be >= 1");
  for (double tau : {tilt_time_constant_s, yaw_time_constant_s,
                     degraded_tilt_time_constant_s,
                     degraded_yaw_time_constant_s, reference_time_constant_s}) {
    if (!(tau > 0.0) || !std::isfinite(tau)) {
      return fail("time constants must be finite and > 0");
    }
  }
  if (!(tilt_gate_mps2 > 0.0)) return fail("tilt_gate_mps2 must be > 0");
  if (!(min_field_ut >= 0.0) || !(max_field_ut > min_field_ut)) {
    return fail("need 0 <= min_field_ut < max_field_ut");
  }
  if (!(field_magnitude_tolerance > 0.0)) {
    return fail("field_magnitude_tolerance must be > 0");
  }
  if (!(inclination_tolerance_deg > 0.0)) {
    return fail("inclination_tolerance_deg must be > 0");
  }
  if (!std::isfinite(declination_deg)) return fail("declination not finite");
  if (!(max_gyro_dt_s > 0.0) || !(gyro_timeout_s > 0.0)) {
    return fail("max_gyro_dt_s and gyro_timeout_s must be > 0");
  }
  return true;
}

AttitudeEstimator::AttitudeEstimator(const AttitudeOptions& options)
    : options_(options) {}

void AttitudeEstimator::Reset() {
  const AttitudeOptions options = options_;
  *this = AttitudeEstimator(options);
}

void AttitudeEstimator::SetOrientation(const Eigen::Quaterniond& q,
                                       bool yaw_absolute) {
  if (!q.coeffs().allFinite() || !(q.norm() > 0.0)) return;
  q_ = q.normalized();
  initialized_ = true;
  yaw_absolute_ = yaw_absolute;
}

void AttitudeEstimator::SaveState(StateWriter& w) const {
  w.Bool(initialized_);
  w.Bool(yaw_absolute_);
  for (double c : {q_.w(), q_.x(), q_.y(), q_.z()}) w.F64(c);
  w.Bool(have_field_reference_);
  w.F64(reference_field_ut_);
  w.F64(reference_inclination_deg_);
}

bool AttitudeEstimator::LoadState(StateReader& r) {
  bool initialized, yaw_absolute, have_reference;
  double q[4], field, inclination;
  if (!r.Bool(&initialized) || !r.Bool(&yaw_absolute)) return false;
  for (double& c : q) {
    if (!r.F64(&c)) return false;
  }
  if (!r.Bool(&have_reference) || !r.F64(&field) || !r.F64(&inclination)) return false;
  const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
  if (!quat.coeffs().allFinite() || std::abs(quat.norm() - 1.0) > 1e-6) {
    return r.Fail("the attitude is not a unit quaternion");
  }
  if (!std::isfinite(field) || !std::isfinite(inclination)) {
    return r.Fail("the attitude's field reference is not finite");
  }
  *this = AttitudeEstimator(options_);
  initialized_ = initialized;
  yaw_absolute_ = yaw_absolute;
  q_ = quat;
  have_field_reference_ = have_reference;
  reference_field_ut_ = field;
  reference_inclination_deg_ = inclination;
  return true;
}

bool AttitudeEstimator::GyroFresh(int64_t t_us) const {
  return have_gyro_ && 1e-6 * static_cast<double>(t_us - last_gyro_us_) <=
                           options_.gyro_timeout_s;
}

void AttitudeEstimator::RotateWorld(const Eigen::Vector3d& axis,
                                    double angle_rad) {
  const double n = axis.norm();
  if (!(n > 1e-12) || !std::isfinite(angle_rad)) return;
  q_ = Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad, axis / n)) * q_;
  q_.normalize();
}

void AttitudeEstimator::AddGyroscope(int64_t t_us,
                                     const Eigen::Vector3d& rate_rad_s) {
  if (!AllFinite(rate_rad_s)) return;
  if (have_gyro_ && initialized_) {
    const double dt = 1e-6 * static_cast<double>(t_us - last_gyro_us_);
    if (dt > 0.0 && dt <= options_.max_gyro_dt_s) {
      const double rate = rate_rad_s.norm();
      const double angle = rate * dt;
      if (angle > 0.0) {
        q_ = q_ *
             Eigen::Quaterniond(Eigen::AngleAxisd(angle, rate_rad_s / rate));
        q_.normalize();
      }
    }
  }
  have_gyro_ = true;
  last_gyro_us_ = t_us;
}

void AttitudeEstimator::AddMagnetometer(int64_t t_us,
                                        const Eigen::Vector3d& field_ut) {
  if (!AllFinite(field_ut)) return;
  const double magnitude = field_ut.norm();
  const bool in_range =
      magnitude >= options_.min_field_ut && magnitude <= options_.max_field_ut;
  if (!initialized_) {
    if (in_range) {
      init_mag_sum_ += field_ut;
      ++init_mag_count_;
    }
    return;
  }
  const double dt =
      have_mag_ ? 1e-6 * static_cast<double>(t_us - last_mag_us_) : 0.0;
  have_mag_ = true;
  last_mag_us_ = t_us;
  if (!in_range) return;

  const Eigen::Vector3d m_w = q_ * field_ut;
  const double horizontal = std::hypot(m_w.x(), m_w.y());
  if (!(horizontal > 1e-9)) return;
  const double inclination = std::atan2(-m_w.z(), horizontal) * kRadToDeg;

  if (!yaw_absolute_) {
    // First usable field after a relative start: snap to absolute.
    const double err = WrapDeg180(HeadingDegFromEastNorth(m_w.x(), m_w.y()) -
                                  options_.declination_deg);
    RotateWorld(Eigen::Vector3d::UnitZ(), err * kDegToRad);
    yaw_absolute_ = true;
    have_field_reference_ = true;
    reference_field_ut_ = magnitude;
    reference_inclination_deg_ = inclination;
    return;
  }
  if (!have_field_reference_) {
    have_field_reference_ = true;
    reference_field_ut_ = magnitude;
    reference_inclination_deg_ = inclination;
  }
  const bool undisturbed =
      std::abs(magnitude - reference_field_ut_) <=
          options_.field_magnitude_tolerance * reference_field_ut_ &&
      std::abs(inclination - reference_inclination_deg_) <=
          options_.inclination_tolerance_deg;
  // The reference follows every field slowly.
  const double kr = Gain(dt, options_.reference_time_constant_s);
  reference_field_ut_ += kr * (magnitude - reference_field_ut_);
  reference_inclination_deg_ += kr * (inclination - reference_inclination_deg_);

  if (!options_.yaw_correction || !undisturbed) return;
  const double tau = GyroFresh(t_us) ? options_.yaw_time_constant_s
                                     : options_.degraded_yaw_time_constant_s;
  const double k = Gain(std::min(dt, 1.0), tau);
  const double err = WrapDeg180(HeadingDegFromEastNorth(m_w.x(), m_w.y()) -
                                options_.declination_deg);
  RotateWorld(Eigen::Vector3d::UnitZ(), k * err * kDegToRad);
}

void AttitudeEstimator::Initialize(int64_t t_us) {
  const Eigen::Vector3d a = init_accel_sum_ / init_accel_count_;
  Eigen::Quaterniond q;
  bool absolute = false;
  if (init_mag_count_ > 0 &&
      OrientationFromGravityAndField(a, init_mag_sum_ / init_mag_count_, &q)) {
    absolute = true;
  } else if (!OrientationFromGravity(a, &q)) {
    // Degenerate average (e.g. free fall): start over.
    init_accel_count_ = 0;
    init_accel_sum_.setZero();
    init_mag_count_ = 0;
    init_mag_sum_.setZero();
    return;
  }
  q_ = q;
  initialized_ = true;
  yaw_absolute_ = absolute;
  if (absolute) {
    const Eigen::Vector3d m = init_mag_sum_ / init_mag_count_;
    const Eigen::Vector3d m_w = q_ * m;
    have_field_reference_ = true;
    reference_field_ut_ = m.norm();
    reference_inclination_deg_ =
        std::atan2(-m_w.z(), std::hypot(m_w.x(), m_w.y())) * kRadToDeg;
  }
  have_accel_ = true;
  last_accel_us_ = t_us;
}

void AttitudeEstimator::AddAccelerometer(int64_t t_us,
                                         const Eigen::Vector3d& accel_mps2,
                                         AttitudeOutput* out) {
  out->t_us = t_us;
  if (!AllFinite(accel_mps2)) {
    out->valid = initialized_;
    return;
  }
  if (!initialized_) {
    if (init_accel_count_ == 0) init_start_us_ = t_us;
    init_accel_sum_ += accel_mps2;
    ++init_accel_count_;
    if (init_accel_count_ >= options_.min_init_samples &&
        1e-6 * static_cast<double>(t_us - init_start_us_) >=
            options_.init_window_s) {
      Initialize(t_us);
    }
    if (!initialized_) {
      out->valid = false;
      out->degraded = !GyroFresh(t_us);
      out->yaw_absolute = false;
      out->heading_valid = false;
      out->linear_acceleration_enu.setZero();
      return;
    }
  } else {
    const double dt =
        have_accel_ ? 1e-6 * static_cast<double>(t_us - last_accel_us_) : 0.0;
    have_accel_ = true;
    last_accel_us_ = t_us;
    const double magnitude = accel_mps2.norm();
    if (options_.tilt_correction && magnitude > 1e-6 &&
        std::abs(magnitude - options_.gravity) <= options_.tilt_gate_mps2) {
      const double tau = GyroFresh(t_us)
                             ? options_.tilt_time_constant_s
                             : options_.degraded_tilt_time_constant_s;
      const double k = Gain(std::min(dt, 1.0), tau);
      const Eigen::Vector3d a_w = (q_ * accel_mps2) / magnitude;
      const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d axis = a_w.cross(up);
      const double angle = std::atan2(axis.norm(), a_w.dot(up));
      RotateWorld(axis, k * angle);
    }
  }
  out->valid = true;
  out->degraded = !GyroFresh(t_us);
  out->yaw_absolute = yaw_absolute_;
  out->q_enu_from_phone = q_;
  out->linear_acceleration_enu =
      q_ * accel_mps2 - options_.gravity * Eigen::Vector3d::UnitZ();
  double h = 0.0;
  out->heading_valid = PointingHeadingDeg(q_, &h);
  out->heading_deg = out->heading_valid ? h : 0.0;
}

}  // namespace xins::engine
