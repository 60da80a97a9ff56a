#include "xins/sim/sensors.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "xins/engine/angles.h"
#include "xins/sim/json_text.h"

namespace xins::sim {
namespace {

using ::xins::engine::kPi;

double Quantise(double v, double q) {
  return q > 0 ? q * std::round(v / q) : v;
}

Eigen::Vector3d Gauss3(std::normal_distribution<double>& g,
                       std::mt19937_64& rng) {
  const double x = g(rng), y = g(rng), z = g(rng);
  return {x, y, z};
}

// A smooth indoor magnetic disturbance (ENU, uT): sums of sinusoids in the
// plan with fixed wave vectors, different per floor.
Eigen::Vector3d Disturbance(const Eigen::Vector3d& p, int floor,
                            double amplitude) {
  const double k1 = 2 * kPi / 4.0, k2 = 2 * kPi / 6.5, k3 = 2 * kPi / 3.3;
  const double f = floor * 1.7;
  return amplitude *
         Eigen::Vector3d(std::sin(k1 * p.x() + f) * std::cos(k2 * p.y()),
                         std::cos(k3 * p.y() - f) * std::sin(k2 * p.x() + 0.5),
                         0.6 * std::sin(k2 * (p.x() + p.y()) + f));
}

std::string FloorName(const Venue& v, int floor) {
  if (floor >= 0 && floor < static_cast<int>(v.floors.size()))
    return v.floors[floor].name;
  return "F" + std::to_string(floor + 1);
}

std::string Quat(const Eigen::Quaterniond& q) {
  return "[" + JsonNumber(q.w()) + ", " + JsonNumber(q.x()) + ", " +
         JsonNumber(q.y()) + ", " + JsonNumber(q.z()) + "]";
}

std::string DeviceJson(const DeviceErrors& d, const SensorOptions& s) {
  return "\"brand\": " + JsonString(d.brand) +
         ", \"model\": " + JsonString(d.model) +
         ", \"accel_bias\": " + JsonArray(d.accel.bias) +
         ", \"accel_scale\": " + JsonArray(d.accel.scale) +
         ", \"accel_noise_sd\": " + JsonNumber(d.accel_noise_sd) +
         ", \"accel_bias_instability\": " +
         JsonNumber(d.accel_bias_instability) +
         ", \"gyro_bias\": " + JsonArray(d.gyro_bias) +
         ", \"gyro_noise_sd\": " + JsonNumber(d.gyro_noise_sd) +
         ", \"mag_hard_iron\": " + JsonArray(d.mag_hard_iron) +
         ", \"earth_field_enu\": " + JsonArray(EarthField(s)) +
         ", \"sensor_seed\": " + std::to_string(s.seed);
}

}  // namespace

bool SensorOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(mag_total_ut > 0 && mag_total_ut < 100))
    return fail("mag_total_ut must be in (0, 100)");
  if (!(std::abs(mag_inclination_deg) <= 90))
    return fail("|mag_inclination_deg| <= 90");
  if (!(mag_disturbance_ut >= 0))
    return fail("mag_disturbance_ut must be >= 0");
  if (pressure_every < 1) return fail("pressure_every must be >= 1");
  if (!(wifi_min_interval_s > 0 &&
        wifi_max_interval_s >= wifi_min_interval_s)) {
    return fail("need 0 < wifi_min_interval_s <= wifi_max_interval_s");
  }
  if (!(wifi_cached_p >= 0 && wifi_cached_p <= 1))
    return fail("wifi_cached_p in [0, 1]");
  return rssi.IsValid(why);
}

DeviceErrors RandomDevice(uint64_t seed, double max_bias,
                          double max_scale_error) {
  std::mt19937_64 rng(seed ^ 0x5DEECE66Dull);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  DeviceErrors d;
  for (int i = 0; i < 3; ++i) d.accel.bias[i] = max_bias * uni(rng);
  for (int i = 0; i < 3; ++i)
    d.accel.scale[i] = 1.0 + max_scale_error * uni(rng);
  for (int i = 0; i < 3; ++i) d.gyro_bias[i] = 0.02 * uni(rng);
  for (int i = 0; i < 3; ++i) d.mag_hard_iron[i] = 40.0 * uni(rng);
  return d;
}

Eigen::Vector3d EarthField(const SensorOptions& o) {
  const double inc = o.mag_inclination_deg * kPi / 180.0;
  const double dec = o.mag_declination_deg * kPi / 180.0;
  return o.mag_total_ut * Eigen::Vector3d(std::cos(inc) * std::sin(dec),
                                          std::cos(inc) * std::cos(dec),
                                          -std::sin(inc));
}

namespace {

// The inputs, random streams and carried state of one SimulateSensors call.
struct SensorSim {
  SensorSim(const Venue* v, const std::vector<MotionSample>& s, const DeviceErrors& dev,
            const SensorOptions& opts)
      : venue(v),
        samples(s),
        d(dev),
        o(opts),
        rng_acc(opts.seed * 0x9E3779B97F4A7C15ull + 1),
        rng_gyr(opts.seed * 0x9E3779B97F4A7C15ull + 2),
        rng_mag(opts.seed * 0x9E3779B97F4A7C15ull + 3),
        rng_rv(opts.seed * 0x9E3779B97F4A7C15ull + 4),
        rng_bar(opts.seed * 0x9E3779B97F4A7C15ull + 5),
        rng_wifi(opts.seed * 0x9E3779B97F4A7C15ull + 6) {}

  const Venue* venue;  // Null: no venue (no disturbance, no WiFi).
  const std::vector<MotionSample>& samples;
  const DeviceErrors& d;
  const SensorOptions& o;
  // Independent streams per sensor, so enabling one does not change another.
  std::mt19937_64 rng_acc, rng_gyr, rng_mag, rng_rv, rng_bar, rng_wifi;
  // Shared by all streams (in this order of draws), as they always were.
  std::normal_distribution<double> g{0.0, 1.0};
  std::uniform_real_distribution<double> uni{0.0, 1.0};
  // Carried from sample to sample (set by SimulateImu).
  Eigen::Vector3d gyro_estimate = Eigen::Vector3d::Zero();
  Eigen::Vector3d earth = Eigen::Vector3d::Zero();
  Eigen::Vector3d bias_walk = Eigen::Vector3d::Zero();
  double yaw_drift = 0.0;
  double pressure_offset = 0.0;
};

// The recording's device and venue fields, and its time span if there are samples.
SimRecording RecordingHeader(const Venue* venue, const std::vector<MotionSample>& samples,
                             const DeviceErrors& d) {
  SimRecording rec;
  rec.brand = d.brand;
  rec.model = d.model;
  rec.mag_hard_iron = d.mag_hard_iron;
  if (venue != nullptr) {
    rec.site_id = venue->options.site_id;
    rec.site_name = "xins simulated rectangle venue";
  }
  if (samples.empty()) return rec;
  rec.floor_name =
      venue != nullptr ? FloorName(*venue, samples.front().floor) : "F1";
  rec.start_us = samples.front().t_us;
  rec.end_us = samples.back().t_us;
  return rec;
}

// Appends sample i's accelerometer, gyroscope, magnetometer, rotation vector and barometer.
void SimulateImuSample(SensorSim& c, size_t i, SimRecording* rec) {
  const DeviceErrors& d = c.d;
  const SensorOptions& o = c.o;
  std::normal_distribution<double>& g = c.g;
  const MotionSample& m = c.samples[i];
  const int64_t t = m.t_us - m.t_us % 1000;  // ms resolution.
  const double dt =
      i > 0 ? 1e-6 * static_cast<double>(m.t_us - c.samples[i - 1].t_us) : 0.02;
  // Accelerometer, eq. (1) inverted, Gauss-Markov bias instability.
  if (d.accel_bias_tau_s > 0) {
    const double phi = std::exp(-dt / d.accel_bias_tau_s);
    c.bias_walk = phi * c.bias_walk + d.accel_bias_instability *
                                          std::sqrt(1 - phi * phi) *
                                          Gauss3(g, c.rng_acc);
  }
  Eigen::Vector3d a = d.accel.Distort(m.specific_force) + c.bias_walk +
                      d.accel_noise_sd * Gauss3(g, c.rng_acc);
  for (int k = 0; k < 3; ++k) a[k] = Quantise(a[k], d.accel_resolution);
  rec->accel_raw.push_back({t, a});
  // Gyroscope.
  rec->gyro_raw.push_back({t, m.angular_velocity + d.gyro_bias +
                                  d.gyro_noise_sd * Gauss3(g, c.rng_gyr)});
  rec->gyro_bias_estimate.push_back({t, c.gyro_estimate});
  // Magnetometer.
  Eigen::Vector3d b_enu = c.earth;
  if (c.venue != nullptr)
    b_enu += Disturbance(m.position, m.floor, o.mag_disturbance_ut);
  rec->mag_raw.push_back({t, m.phone_to_enu.conjugate() * b_enu +
                                 d.mag_hard_iron +
                                 d.mag_noise_sd * Gauss3(g, c.rng_mag)});
  // Rotation vector.
  c.yaw_drift +=
      o.rotation_vector_yaw_drift_rad_per_s * dt * (1.0 + 0.5 * g(c.rng_rv));
  const Eigen::Vector3d e = o.rotation_vector_noise_rad * Gauss3(g, c.rng_rv);
  Eigen::Quaterniond noise(Eigen::AngleAxisd(
      e.norm(), e.norm() > 0 ? Eigen::Vector3d(e.normalized())
                             : Eigen::Vector3d::UnitZ()));
  Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(
                             c.yaw_drift, Eigen::Vector3d::UnitZ())) *
                         m.phone_to_enu * noise;
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  rec->rotation_vector.push_back({t, q});
  // Barometer.
  if (static_cast<int>(i) % o.pressure_every == 0) {
    rec->pressure.push_back(
        {t, o.pressure_sea_hpa + c.pressure_offset -
                o.pressure_gradient_hpa_per_m * m.position.z() +
                o.pressure_noise_hpa * g(c.rng_bar)});
  }
}

// Draws the per-recording IMU errors, then simulates every sample's IMU and barometer.
void SimulateImu(SensorSim& c, SimRecording* rec) {
  c.gyro_estimate = c.d.gyro_bias + c.d.gyro_bias_estimate_error * Gauss3(c.g, c.rng_gyr);
  c.earth = EarthField(c.o);
  c.bias_walk = c.d.accel_bias_instability * Gauss3(c.g, c.rng_acc);
  c.yaw_drift = 0.0;
  c.pressure_offset = 0.3 * c.g(c.rng_bar);  // Weather.

  rec->accel_raw.reserve(c.samples.size());
  rec->gyro_raw.reserve(c.samples.size());
  rec->mag_raw.reserve(c.samples.size());
  rec->rotation_vector.reserve(c.samples.size());
  for (size_t i = 0; i < c.samples.size(); ++i) SimulateImuSample(c, i, rec);
}

// Simulates the WiFi scans of the venue's access points along the walk.
void SimulateWifi(SensorSim& c, SimRecording* rec) {
  const Venue* venue = c.venue;
  const SensorOptions& o = c.o;
  const std::vector<MotionSample>& samples = c.samples;
  std::uniform_real_distribution<double>& uni = c.uni;
  std::mt19937_64& rng_wifi = c.rng_wifi;
  if (venue == nullptr || !o.wifi || venue->aps.empty()) return;
  auto sample_at = [&](int64_t t_us) -> const MotionSample& {
    auto it = std::lower_bound(
        samples.begin(), samples.end(), t_us,
        [](const MotionSample& s, int64_t v) { return s.t_us < v; });
    if (it == samples.end()) return samples.back();
    return *it;
  };
  double t =
      samples.front().t_us * 1e-6 + o.wifi_min_interval_s * uni(rng_wifi);
  const double t_last = samples.back().t_us * 1e-6;
  while (t <= t_last) {
    SimWifiScan scan;
    scan.t_us = static_cast<int64_t>(std::llround(t * 1e3)) * 1000;
    const MotionSample& here = sample_at(scan.t_us);
    scan.floor = here.floor;
    for (const AccessPoint& ap : venue->aps) {
      // Cached entries were measured seconds earlier, where the walker was.
      const bool cached = uni(rng_wifi) < o.wifi_cached_p;
      const double age_s =
          cached ? 1.0 + 3.0 * uni(rng_wifi) : 0.5 * uni(rng_wifi);
      const int64_t seen_us =
          std::max(samples.front().t_us - 10000000,
                   scan.t_us - static_cast<int64_t>(age_s * 1e6));
      const MotionSample& then = sample_at(seen_us);
      int rssi = 0;
      if (!SampleRssi(*venue, ap, then.floor, then.position.head<2>(), o.rssi,
                      &rng_wifi, &rssi)) {
        continue;
      }
      scan.entries.push_back({ap.ssid, ap.bssid, rssi, ap.frequency_mhz,
                              seen_us - seen_us % 1000});
    }
    if (!scan.entries.empty()) rec->wifi.push_back(std::move(scan));
    t += o.wifi_min_interval_s +
         (o.wifi_max_interval_s - o.wifi_min_interval_s) * uni(rng_wifi);
  }
}

}  // namespace

SimRecording SimulateSensors(const Venue* venue,
                             const std::vector<MotionSample>& samples,
                             const std::vector<PathWaypoint>& waypoints,
                             const DeviceErrors& d, const SensorOptions& o) {
  SimRecording rec = RecordingHeader(venue, samples, d);
  if (samples.empty()) return rec;
  SensorSim c(venue, samples, d, o);
  SimulateImu(c, &rec);
  SimulateWifi(c, &rec);
  for (const PathWaypoint& w : waypoints) {
    rec.waypoints.push_back(
        {w.t_us - w.t_us % 1000, w.xy.x(), w.xy.y(), w.floor});
  }
  return rec;
}

std::string WalkTruthJsonl(const Venue& venue, const WalkTruth& t,
                           const DeviceErrors& d, const SensorOptions& s) {
  const WalkerParams& w = t.params;
  std::string out;
  out.reserve(t.samples.size() * 160 + 4096);
  out += "{\"kind\": \"header\", \"seed\": " + std::to_string(t.options.seed) +
         ", \"placement\": " + JsonString(PlacementName(t.options.placement)) +
         ", \"direction\": " + JsonString(DirectionName(t.options.direction)) +
         ", \"laps\": " + std::to_string(t.options.laps) +
         ", \"stairs\": " + (t.options.stairs ? "true" : "false") +
         ", \"step_length_m\": " + JsonNumber(w.step_length_m) +
         ", \"cadence_hz\": " + JsonNumber(w.cadence_hz) +
         ", \"path_length_m\": " + JsonNumber(t.path_length_m) +
         ", \"num_steps\": " + std::to_string(t.steps.size()) +
         ", \"walk_start_ms\": " + std::to_string(t.walk_start_us / 1000) +
         ", \"walk_end_ms\": " + std::to_string(t.walk_end_us / 1000) +
         ", \"stairs_start_ms\": " + std::to_string(t.stairs_start_us / 1000) +
         ", \"stairs_end_ms\": " + std::to_string(t.stairs_end_us / 1000) +
         ", \"block\": [" + JsonNumber(venue.block_min.x()) + ", " +
         JsonNumber(venue.block_min.y()) + ", " +
         JsonNumber(venue.block_max.x()) + ", " +
         JsonNumber(venue.block_max.y()) +
         "], \"walker\": {\"yaw_offset_rad\": " + JsonNumber(w.yaw_offset_rad) +
         ", \"hand_pitch_rad\": " + JsonNumber(w.hand_pitch_rad) +
         ", \"arm_amplitude_rad\": " + JsonNumber(w.arm_amplitude_rad) +
         ", \"thigh_amplitude_rad\": " + JsonNumber(w.thigh_amplitude_rad) +
         ", \"toe_heel_gap_s\": " + JsonNumber(w.toe_heel_gap_s) +
         ", \"stairs_step_length_m\": " + JsonNumber(w.stairs_step_length_m) +
         "}, " + DeviceJson(d, s) + "}\n";
  for (const MotionSample& m : t.samples) {
    out += "{\"t\": " + std::to_string(m.t_us / 1000) +
           ", \"x\": " + JsonNumber(m.position.x()) +
           ", \"y\": " + JsonNumber(m.position.y()) +
           ", \"z\": " + JsonNumber(m.position.z()) +
           ", \"floor\": " + JsonString(FloorName(venue, m.floor)) +
           ", \"heading\": " + JsonNumber(m.heading) +
           ", \"step\": " + (m.step ? "1" : "0") +
           ", \"walking\": " + (m.walking ? "1" : "0") +
           ", \"stairs\": " + (m.on_stairs ? "1" : "0") +
           ", \"q\": " + Quat(m.phone_to_enu) + "}\n";
  }
  for (const StepEvent& e : t.steps) {
    out += "{\"kind\": \"step\", \"t\": " + std::to_string(e.t_us / 1000) +
           ", \"x\": " + JsonNumber(e.xy.x()) +
           ", \"y\": " + JsonNumber(e.xy.y()) +
           ", \"floor\": " + JsonString(FloorName(venue, e.floor)) +
           ", \"length\": " + JsonNumber(e.length) +
           ", \"stairs\": " + (e.on_stairs ? "1" : "0") + "}\n";
  }
  return out;
}

std::string StaticTruthJsonl(const StaticSetTruth& t, const DeviceErrors& d,
                             const SensorOptions& s) {
  std::string out =
      "{\"kind\": \"header\", \"mode\": \"static-sets\", \"seed\": " +
      std::to_string(t.options.seed) +
      ", \"num_sets\": " + std::to_string(t.options.num_sets) +
      ", \"rests_ms\": [";
  for (size_t i = 0; i < t.rests.size(); ++i) {
    if (i > 0) out += ", ";
    out += "[" + std::to_string(t.rests[i].first / 1000) + ", " +
           std::to_string(t.rests[i].second / 1000) + "]";
  }
  out += "], " + DeviceJson(d, s) + "}\n";
  for (const MotionSample& m : t.samples) {
    out += "{\"t\": " + std::to_string(m.t_us / 1000) +
           ", \"static\": " + (m.is_static ? "1" : "0") +
           ", \"q\": " + Quat(m.phone_to_enu) + "}\n";
  }
  return out;
}

}  // namespace xins::sim
