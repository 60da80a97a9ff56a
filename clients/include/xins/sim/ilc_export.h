// Bridge from the simulator's data (xins_sim) to the ILC 2.0 trace type of
// xins_client, header-only so that xins_sim itself never depends on
// xins_client: include it only from targets that link both (the xins-sim
// tool, tests).
//
// Mapping: accel_raw -> TYPE_ACCELEROMETER_UNCALIBRATED (bias fields 0) and
// TYPE_ACCELEROMETER (the same values); gyro_raw -> TYPE_GYROSCOPE_
// UNCALIBRATED (bias fields = the OS estimate) and TYPE_GYROSCOPE (raw minus
// estimate); mag_raw -> TYPE_MAGNETIC_FIELD_UNCALIBRATED (bias = hard iron)
// and TYPE_MAGNETIC_FIELD (minus hard iron); rotation vectors as ILC's
// "x y z accuracy" (w >= 0 is implied); TYPE_PRESSURE; TYPE_WIFI grouped per
// scan; TYPE_WAYPOINT. All accuracies 3. Header: startTime/endTime, the site
// and the start floor, brand and model.
#ifndef XINS_SIM_ILC_EXPORT_H_
#define XINS_SIM_ILC_EXPORT_H_

#include "xins/client/ilc_trace.h"
#include "xins/sim/sensors.h"

namespace xins::sim {

inline client::Trace ToIlcTrace(const SimRecording& r) {
  client::Trace t;
  t.header.has_start_time = true;
  t.header.start_time_ms = r.start_us / 1000;
  t.header.has_end_time = true;
  t.header.end_time_ms = r.end_us / 1000 + 1;
  t.header.site_id = r.site_id;
  t.header.site_name = r.site_name;
  t.header.floor_id = r.site_id + "-" + r.floor_name;
  t.header.floor_name = r.floor_name;
  t.header.brand = r.brand;
  t.header.model = r.model;
  t.header.android_name = "sim";
  t.header.api_level = "0";
  t.header.extra_lines.push_back(
      "type:35\tname:xins-sim Accelerometer Uncalibrated");
  t.header.extra_lines.push_back("VersionName:xins-sim");
  constexpr int kAcc = 3;
  for (const auto& s : r.accel_raw) {
    t.accelerometer.push_back({s.t_us / 1000, s.v, kAcc});
    t.accelerometer_uncalibrated.push_back(
        {s.t_us / 1000, s.v, Eigen::Vector3d::Zero(), kAcc});
  }
  for (size_t i = 0; i < r.gyro_raw.size(); ++i) {
    const auto& s = r.gyro_raw[i];
    const Eigen::Vector3d b = i < r.gyro_bias_estimate.size()
                                  ? r.gyro_bias_estimate[i].v
                                  : Eigen::Vector3d::Zero();
    t.gyroscope.push_back({s.t_us / 1000, s.v - b, kAcc});
    t.gyroscope_uncalibrated.push_back({s.t_us / 1000, s.v, b, kAcc});
  }
  for (const auto& s : r.mag_raw) {
    t.magnetic_field.push_back({s.t_us / 1000, s.v - r.mag_hard_iron, kAcc});
    t.magnetic_field_uncalibrated.push_back(
        {s.t_us / 1000, s.v, r.mag_hard_iron, kAcc});
  }
  for (const auto& s : r.rotation_vector) {
    client::TraceRotationVector v;
    v.t_ms = s.t_us / 1000;
    v.x = s.q.x();
    v.y = s.q.y();
    v.z = s.q.z();
    v.w = s.q.w();
    v.has_w = false;
    v.accuracy = kAcc;
    t.rotation_vector.push_back(v);
  }
  for (const auto& p : r.pressure) t.pressure.push_back({p.t_us / 1000, p.hpa});
  for (const auto& scan : r.wifi) {
    client::WifiScan s;
    s.t_ms = scan.t_us / 1000;
    for (const auto& e : scan.entries) {
      s.entries.push_back({e.ssid, e.bssid, e.rssi_dbm, e.frequency_mhz,
                           e.last_seen_us / 1000});
    }
    t.wifi.push_back(std::move(s));
  }
  for (const auto& w : r.waypoints)
    t.waypoints.push_back({w.t_us / 1000, w.x, w.y});
  return t;
}

}  // namespace xins::sim

#endif  // XINS_SIM_ILC_EXPORT_H_
