// Plain sensor sample types consumed by the INS pipeline (XINS "Inertial
// Navigation Systems"). Value structs in the style of Cartographer's
// sensor/imu_data.h: no behaviour, no validation; the algorithms that consume
// them skip non-finite values.
//
// Conventions:
//  - t_us: sample time in microseconds on one monotonic clock per session
//    (the server converts whatever the phone sends). Streams are expected in
//    non-decreasing time; consumers drop samples whose time goes backwards.
//  - v: the three phone-frame axes as the OS reports them (Android sensor
//    frame: x right, y up the screen, z out of the screen).
//  - Units: accelerometer m/s^2 (specific force: a phone at rest reads about
//    +g on the axis pointing up), gyroscope rad/s, magnetometer micro-tesla.
#ifndef XINS_ENGINE_INS_SENSOR_DATA_H_
#define XINS_ENGINE_INS_SENSOR_DATA_H_

#include <cstdint>

#include "Eigen/Core"

namespace xins::engine {

// One three-axis reading.
struct Vector3Sample {
  int64_t t_us = 0;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
};

// m/s^2, raw (uncalibrated) or calibrated.
using AccelerometerSample = Vector3Sample;
using GyroscopeSample = Vector3Sample;     // rad/s.
using MagnetometerSample = Vector3Sample;  // micro-tesla.

// An accelerometer and gyroscope reading taken at the same instant.
struct ImuSample {
  int64_t t_us = 0;
  Eigen::Vector3d linear_acceleration = Eigen::Vector3d::Zero();  // m/s^2.
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();     // rad/s.
};

// Android TYPE_ROTATION_VECTOR: the unit quaternion (x, y, z, w) rotating
// phone-frame vectors into east-north-up (ENU, z up). Android may omit w
// (values[3]); then w = 0 here and consumers compute
// w = sqrt(max(0, 1 - x^2 - y^2 - z^2)). See RotationVectorToQuaternion
// (attitude.h).
struct RotationVectorSample {
  int64_t t_us = 0;
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
  double w = 0.0;
};

// Barometer reading, hPa (Android TYPE_PRESSURE).
struct PressureSample {
  int64_t t_us = 0;
  double hpa = 0.0;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_SENSOR_DATA_H_
