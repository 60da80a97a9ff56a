// The simulator's sensors: from kinematic truth (motion.h) to what a phone
// records, as plain data mirroring an ILC 2.0 trace (ilc_export.h turns it
// into an xins::client::Trace for the writer). Seeded and deterministic.
//
// Error models (per device, drawn by RandomDevice or set by hand):
//  - Accelerometer, XINS eq. (1): a_c = S (a_raw - b - V). The simulator
//    inverts it: a_raw = S^-1 f + b + V with f the true specific force
//    (engine AccelCalibration::Distort), V = white noise (accel_noise_sd per
//    axis) plus a bias instability (first-order Gauss-Markov, correlation
//    time accel_bias_tau_s, stationary sd accel_bias_instability), quantised
//    to accel_resolution. TYPE_ACCELEROMETER_UNCALIBRATED carries a_raw with
//    bias fields 0, and TYPE_ACCELEROMETER the same values: like the ILC
//    phones (bias fields 0.0), the OS applies no accelerometer calibration.
//  - Gyroscope: w_raw = w + b_g + white noise. TYPE_GYROSCOPE_UNCALIBRATED
//    carries w_raw with the OS's bias estimate (b_g + estimate error) in the
//    bias fields; TYPE_GYROSCOPE = w_raw - estimate.
//  - Magnetometer: B_phone = R^T B_enu + d(p) + hard iron + noise, with
//    Earth's field B_enu = F (cos I sin D, cos I cos D, -sin I) (F total
//    intensity, I inclination positive downwards, D declination east of
//    north), d(p) an indoor disturbance smooth in position (amplitude
//    mag_disturbance_ut, wavelength ~4 m, in ENU). TYPE_MAGNETIC_FIELD_
//    UNCALIBRATED = B_phone (hard iron included) with the hard iron in the
//    bias fields; TYPE_MAGNETIC_FIELD = B_phone - hard iron.
//  - Rotation vector: the true phone->ENU quaternion, perturbed by a small
//    rotation (rotation_vector_noise_rad) and a slowly drifting yaw error
//    (rotation_vector_yaw_drift_rad_per_s), w >= 0.
//  - Barometer: p = p0 - pressure_gradient_hpa_per_m * z + noise (hPa),
//    every pressure_every-th sample. 0.12 hPa/m is the standard atmosphere
//    gradient near sea level (dp/dz = -rho g = -1.2 kg/m^3 * 9.81).
//  - WiFi: a scan every U(wifi_min_interval_s, wifi_max_interval_s); each AP
//    heard (venue.h's RssiModel, sensitivity) is one entry whose last_seen is
//    the scan time minus U(0, 0.5) s, or with probability wifi_cached_p a
//    cached result 1-4 s old (measured at the walker's position then).
// Timestamps: every sensor on one 50 Hz clock (the truth samples' times),
// written as unix ms.
#ifndef XINS_SIM_SENSORS_H_
#define XINS_SIM_SENSORS_H_

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "xins/engine/ins/calibration.h"
#include "xins/engine/ins/sensor_data.h"
#include "xins/sim/motion.h"
#include "xins/sim/venue.h"

namespace xins::sim {

struct DeviceErrors {
  std::string brand = "XINS", model = "SimPhone";
  // True accelerometer calibration: a_c = S (a_raw - b).
  engine::AccelCalibration accel;
  double accel_noise_sd = 0.03;           // m/s^2 per axis, per sample.
  double accel_bias_instability = 0.005;  // m/s^2, Gauss-Markov sd.
  double accel_bias_tau_s = 300.0;
  double accel_resolution = 0.0023956299;  // m/s^2 (the ILC phone's BMI160).
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();  // rad/s.
  double gyro_noise_sd = 0.004;                         // rad/s per sample.
  double gyro_bias_estimate_error = 0.002;              // rad/s, sd per axis.
  Eigen::Vector3d mag_hard_iron = Eigen::Vector3d::Zero();  // uT.
  double mag_noise_sd = 0.4;                                // uT.
};

// A random device: bias uniform in +-max_bias per axis, scale uniform in
// [1 - max_scale_error, 1 + max_scale_error], gyro bias +-0.02 rad/s, hard
// iron +-40 uT.
DeviceErrors RandomDevice(uint64_t seed, double max_bias = 0.3,
                          double max_scale_error = 0.03);

struct SensorOptions {
  uint64_t seed = 1;
  // Earth's field.
  double mag_total_ut = 45.0;
  double mag_inclination_deg = 60.0;
  double mag_declination_deg = -5.0;
  double mag_disturbance_ut = 4.0;
  double rotation_vector_noise_rad = 0.01;
  double rotation_vector_yaw_drift_rad_per_s = 0.0005;
  double pressure_sea_hpa = 1013.25;  // At z = 0 (floor 0).
  double pressure_gradient_hpa_per_m = 0.12;
  double pressure_noise_hpa = 0.02;
  int pressure_every = 5;  // 10 Hz at 50 Hz.
  bool wifi = true;
  double wifi_min_interval_s = 2.0, wifi_max_interval_s = 4.0;
  double wifi_cached_p = 0.1;
  RssiModel rssi;
  bool IsValid(std::string* why) const;
};

struct SimWifiEntry {
  std::string ssid, bssid;
  int rssi_dbm = 0;
  int frequency_mhz = 0;
  int64_t last_seen_us = 0;
};
struct SimWifiScan {
  int64_t t_us = 0;
  int floor = 0;  // The receiver's true floor (truth, not written).
  std::vector<SimWifiEntry> entries;
};
struct SimRotationVector {
  int64_t t_us = 0;
  Eigen::Quaterniond q =
      Eigen::Quaterniond::Identity();  // phone -> ENU, w >= 0.
};
struct SimPressure {
  int64_t t_us = 0;
  double hpa = 0;
};
struct SimWaypoint {
  int64_t t_us = 0;
  double x = 0, y = 0;
  int floor = 0;
};

// Everything a phone records, plus header fields. Times are unix us
// (multiples of 1000: the ILC format has ms resolution).
struct SimRecording {
  std::string site_id, site_name, floor_name;
  std::string brand, model;
  int64_t start_us = 0, end_us = 0;
  std::vector<engine::Vector3Sample>
      accel_raw;  // Uncalibrated, eq. (1) distorted.
  std::vector<engine::Vector3Sample> gyro_raw;
  std::vector<engine::Vector3Sample> gyro_bias_estimate;
  std::vector<engine::Vector3Sample> mag_raw;  // Hard iron included.
  Eigen::Vector3d mag_hard_iron = Eigen::Vector3d::Zero();
  std::vector<SimRotationVector> rotation_vector;
  std::vector<SimPressure> pressure;
  std::vector<SimWifiScan> wifi;
  std::vector<SimWaypoint> waypoints;
};

// Simulates the sensors along `samples`. `venue` may be null (no WiFi, no
// magnetic disturbance map: calibration recordings); waypoints are copied.
SimRecording SimulateSensors(const Venue* venue,
                             const std::vector<MotionSample>& samples,
                             const std::vector<PathWaypoint>& waypoints,
                             const DeviceErrors& device,
                             const SensorOptions& options);

// Earth's field in ENU, uT.
Eigen::Vector3d EarthField(const SensorOptions& options);

// Truth file, JSON lines: first a header object
//   {"kind": "header", "seed", "placement", "direction", "laps", "stairs",
//    "step_length_m", "cadence_hz", "path_length_m", "num_steps",
//    "accel_bias": [3], "accel_scale": [3] (a_c = S (a_raw - b)),
//    "gyro_bias": [3], "mag_hard_iron": [3], "walker": {...}, ...}
// then one object per sample
//   {"t": unix_ms, "x", "y", "z", "floor": "F1", "heading": rad (CCW from
//    east), "step": 0|1, "walking": 0|1, "stairs": 0|1,
//    "q": [w, x, y, z] (phone -> ENU)}
// then one {"kind": "step", "t", "x", "y", "floor", "length", "stairs"} per
// step.
std::string WalkTruthJsonl(const Venue& venue, const WalkTruth& truth,
                           const DeviceErrors& device,
                           const SensorOptions& sensors);
// The same for a calibration recording: header (with the sets' intervals),
// then per-sample {"t", "static": 0|1, "q": [...]}.
std::string StaticTruthJsonl(const StaticSetTruth& truth,
                             const DeviceErrors& device,
                             const SensorOptions& sensors);

}  // namespace xins::sim

#endif  // XINS_SIM_SENSORS_H_
