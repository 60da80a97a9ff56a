// Attitude: the phone's orientation in the absolute frame (XINS "Vibration
// Energy Model": "The magnetic field measured by magnetic field sensor and the
// gravity measured by the accelerometer are both used to determine the initial
// orientation of the mobile phone. During the tracking, gyroscopic
// measurements are adopted to update the orientation.").
//
// Frames.
//  - Phone frame: Android's sensor frame (x right, y up the screen, z out of
//    the screen). Right-handed.
//  - ENU: x east, y north, z up. Right-handed; Android's TYPE_ROTATION_VECTOR
//    rotates phone -> ENU.
//  - Absolute frame of the paper: x east, y north, z DOWN (towards the
//    ground). Note this triple is left-handed, so no rotation maps the phone
//    frame onto it. We therefore keep the orientation as the proper rotation
//    q = q_enu_from_phone (the same convention as Android, so its rotation
//    vector compares directly) and express vectors in the paper's frame with
//    EnuToAbsolute (v_abs = (v_e, v_n, -v_u)). East and north, which VEM
//    uses, are identical in both.
//  - Headings are compass headings: degrees clockwise from (magnetic, or
//    true with AttitudeOptions::declination_deg) north, in [0, 360). For an
//    ENU vector (e, n): heading = atan2(e, n).
//
// Algorithm.
//  1. Initialisation (TRIAD): average the accelerometer over init_window_s
//     (at rest it reads specific force +g along "up"; during motion the
//     average over a step cycle is still gravity) and the magnetometer over
//     the same window. With u = mean(a) / |mean(a)| and m = mean(mag):
//       east = (m x u) / |m x u|,  north = u x east,
//       R_enu_from_phone = [east^T; north^T; u^T]   (rows in phone coords).
//     Without a magnetometer, north is taken along the phone's pointing
//     direction (below) and the yaw is flagged relative; the first good
//     magnetometer sample later snaps it to absolute.
//  2. Gyroscope propagation (body-rate quaternion integration, exact for a
//     rate held constant over the interval):
//       q_{k+1} = q_k * Exp(w_k dt / 2),  Exp the unit quaternion of the
//     rotation by |w| dt about w / |w| (w in the phone frame, rad/s).
//  3. Complementary corrections, each a rotation in the world frame by a
//     fraction k = 1 - exp(-dt / tau) of the measured error:
//     - tilt: a_w = R a / |R a| should be e_up; rotate by k * angle(a_w, e_up)
//       about a_w x e_up. Gated: only when | |a| - g | <= tilt_gate_mps2.
//     - yaw: the horizontal field m_w = R mag should point to heading
//       declination_deg; rotate about e_up by k * (heading(m_w) - decl).
//       Gated when the field is disturbed: |mag| outside
//       [min_field_ut, max_field_ut], or differing from the reference
//       magnitude by more than field_magnitude_tolerance (relative), or its
//       inclination (angle below the horizon) differing from the reference by
//       more than inclination_tolerance_deg. The reference (magnitude,
//       inclination) starts at the first accepted field and follows every
//       field with time constant reference_time_constant_s (so that a new,
//       steady environment is eventually accepted).
//     With a gyroscope the time constants are tilt_time_constant_s /
//     yaw_time_constant_s (seconds: the gyroscope carries the short term).
//     Without one (none yet, or none for gyro_timeout_s) the attitude runs
//     on accelerometer + magnetometer alone with the short degraded_* time
//     constants, and AttitudeOutput::degraded is set.
//
// Outputs per accelerometer sample: q, the gravity-free acceleration in ENU
// and in the paper's frame, and the pointing heading: the compass heading of
// the horizontal projection of p = R (y_phone - z_phone). For a phone held
// flat that is where the top of the screen points; held upright, where the
// back camera looks; tilted, both agree. It is undefined (heading_valid false)
// when p is within ~12 degrees of vertical.
//
// Pure and deterministic; no allocation.
#ifndef XINS_ENGINE_INS_ATTITUDE_H_
#define XINS_ENGINE_INS_ATTITUDE_H_

#include <cstdint>
#include <string>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "xins/engine/ins/calibration.h"
#include "xins/engine/ins/sensor_data.h"
#include "xins/engine/state_io.h"

namespace xins::engine {

// (e, n, u) -> (e, n, -u): ENU to the paper's absolute frame (x east,
// y north, z down), and back (the map is its own inverse).
inline Eigen::Vector3d EnuToAbsolute(const Eigen::Vector3d& v) {
  return Eigen::Vector3d(v.x(), v.y(), -v.z());
}

// Compass heading (deg clockwise from north, [0, 360)) of the ENU horizontal
// vector (east, north); 0 for the zero vector.
double HeadingDegFromEastNorth(double east, double north);
// Wraps to [0, 360) / (-180, 180].
double WrapDeg360(double deg);
double WrapDeg180(double deg);

// Android rotation vector -> unit quaternion q_enu_from_phone. Computes w when
// it is 0 (w = sqrt(1 - |xyz|^2)), normalises. False (q untouched) for
// non-finite values or a vector too far from unit length (|q| outside
// [0.9, 1.1] after filling in w).
bool RotationVectorToQuaternion(const RotationVectorSample& sample,
                                Eigen::Quaterniond* q);

// The rotation angle between two orientations, degrees in [0, 180]:
// 2 acos(|<a, b>|) for the normalised quaternions (sign-invariant).
double QuaternionAngleDeg(const Eigen::Quaterniond& a,
                          const Eigen::Quaterniond& b);

// How far an attitude is from the OS rotation vector.
struct OrientationDifference {
  double angle_deg = 0.0;  // Total rotation angle between the two.
  double tilt_deg = 0.0;   // Angle between the two "up" directions (phone
                           // frame): the part yaw cannot explain.
  // Pointing heading (ours) - pointing heading (theirs), (-180, 180]; 0 when
  // either is undefined.
  double yaw_deg = 0.0;
  bool yaw_valid = false;
};
// Both arguments are q_enu_from_phone.
OrientationDifference CompareOrientations(const Eigen::Quaterniond& ours,
                                          const Eigen::Quaterniond& theirs);

// Pointing heading of an orientation (see above); false when undefined.
bool PointingHeadingDeg(const Eigen::Quaterniond& q_enu_from_phone,
                        double* heading_deg);

// TRIAD: the orientation from one accelerometer (specific force, any
// magnitude > 0) and one magnetometer vector, both in the phone frame. False
// when either is non-finite, too short, or they are (anti)parallel within
// ~1 degree.
bool OrientationFromGravityAndField(const Eigen::Vector3d& accel,
                                    const Eigen::Vector3d& mag,
                                    Eigen::Quaterniond* q_enu_from_phone);
// Tilt only: north along the pointing direction (relative yaw 0). False for
// a non-finite or zero accel.
bool OrientationFromGravity(const Eigen::Vector3d& accel,
                            Eigen::Quaterniond* q_enu_from_phone);

struct AttitudeOptions {
  double gravity = kStandardGravity;  // m/s^2, removed from R a.
  double init_window_s = 0.5;         // Averaging before the first output.
  int min_init_samples = 5;           // Accelerometer samples in that window.
  bool tilt_correction = true;
  bool yaw_correction = true;
  double tilt_time_constant_s = 2.0;
  double yaw_time_constant_s = 5.0;
  double degraded_tilt_time_constant_s = 0.2;
  double degraded_yaw_time_constant_s = 0.5;
  double tilt_gate_mps2 = 3.0;  // | |a| - g | above this: no tilt correction.
  double min_field_ut = 10.0;
  double max_field_ut = 120.0;
  double field_magnitude_tolerance = 0.2;  // Relative to the reference.
  double inclination_tolerance_deg = 12.0;
  double reference_time_constant_s = 30.0;
  double declination_deg = 0.0;  // Added to magnetic north (east positive).
  double max_gyro_dt_s = 0.2;    // Longer gyro intervals are not integrated.
  double gyro_timeout_s = 0.5;   // No gyro for this long: degraded mode.
  bool IsValid(std::string* why) const;
};

struct AttitudeOutput {
  bool valid = false;     // False until initialised.
  bool degraded = false;  // Running without gyroscope.
  // False: yaw is relative to the initial pointing direction (no usable
  // magnetometer yet).
  bool yaw_absolute = false;
  int64_t t_us = 0;
  Eigen::Quaterniond q_enu_from_phone = Eigen::Quaterniond::Identity();
  // R a - g e_up: linear (gravity-free) acceleration, ENU, m/s^2.
  Eigen::Vector3d linear_acceleration_enu = Eigen::Vector3d::Zero();
  // The same in the paper's absolute frame (x east, y north, z down).
  Eigen::Vector3d AbsoluteAcceleration() const {
    return EnuToAbsolute(linear_acceleration_enu);
  }
  double heading_deg = 0.0;  // Pointing heading, see above.
  bool heading_valid = false;
};

class AttitudeEstimator {
 public:
  explicit AttitudeEstimator(const AttitudeOptions& options = {});

  // Samples are expected calibrated, finite and in time order per stream
  // (the pipeline filters them); non-finite ones are ignored here anyway.
  void AddGyroscope(int64_t t_us, const Eigen::Vector3d& rate_rad_s);
  void AddMagnetometer(int64_t t_us, const Eigen::Vector3d& field_ut);
  // Applies the tilt correction and fills `out` for this instant.
  void AddAccelerometer(int64_t t_us, const Eigen::Vector3d& accel_mps2,
                        AttitudeOutput* out);

  bool initialized() const { return initialized_; }
  bool yaw_absolute() const { return yaw_absolute_; }
  const Eigen::Quaterniond& orientation() const { return q_; }
  // Resets to the uninitialised state.
  void Reset();
  // Forces an orientation (e.g. tests, or a trusted external source).
  void SetOrientation(const Eigen::Quaterniond& q_enu_from_phone,
                      bool yaw_absolute);

  // The orientation's state (state_io.h): q, initialized(), yaw_absolute() and the field
  // reference. Not the per-stream times of the last samples: after LoadState the first gyroscope,
  // accelerometer and magnetometer samples start their streams afresh (none integrates or
  // corrects across the gap since the save), and an estimator saved before it initialised
  // starts its averaging window again. LoadState refuses a non-finite or non-unit q.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);

 private:
  void Initialize(int64_t t_us);
  bool GyroFresh(int64_t t_us) const;
  void RotateWorld(const Eigen::Vector3d& axis, double angle_rad);

  AttitudeOptions options_;
  bool initialized_ = false;
  bool yaw_absolute_ = false;
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
  // Initialisation accumulators.
  int64_t init_start_us_ = 0;
  int init_accel_count_ = 0;
  int init_mag_count_ = 0;
  Eigen::Vector3d init_accel_sum_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d init_mag_sum_ = Eigen::Vector3d::Zero();
  // Gyroscope.
  bool have_gyro_ = false;
  int64_t last_gyro_us_ = 0;
  // Corrections.
  bool have_accel_ = false;
  int64_t last_accel_us_ = 0;
  bool have_mag_ = false;
  int64_t last_mag_us_ = 0;
  bool have_field_reference_ = false;
  double reference_field_ut_ = 0.0;
  double reference_inclination_deg_ = 0.0;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_ATTITUDE_H_
