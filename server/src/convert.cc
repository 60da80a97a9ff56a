#include "xins/server/convert.h"

#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "xins/engine/angles.h"

namespace xins::server {
namespace {

using ::xins::engine::kPi;

template <typename Samples>
void AppendVector3(const Samples& in, std::vector<engine::Vector3Sample>* out) {
  out->reserve(in.size());
  for (const auto& s : in) {
    engine::Vector3Sample e;
    e.t_us = s.t_us();
    e.v = Eigen::Vector3d(s.x(), s.y(), s.z());
    out->push_back(e);
  }
}

}  // namespace

int ToEngineScan(const v1::WifiScan& wifi,
                 const google::protobuf::RepeatedPtrField<v1::BeaconSighting>& beacons,
                 engine::WifiScan* out) {
  int dropped = 0;
  out->t_us = wifi.t_us();
  out->entries.clear();
  out->entries.reserve(wifi.aps_size() + beacons.size());
  for (const auto& ap : wifi.aps()) {
    engine::WifiEntry e;
    if (!engine::ParseMac(ap.bssid(), &e.id) || !std::isfinite(static_cast<double>(ap.rssi_dbm()))) {
      ++dropped;
      continue;
    }
    e.rssi_dbm = static_cast<float>(ap.rssi_dbm());
    e.frequency_mhz = ap.frequency_mhz();
    const int64_t age_us = ap.last_seen_us() > 0 ? wifi.t_us() - ap.last_seen_us() : 0;
    e.age_ms = static_cast<int32_t>(std::clamp<int64_t>(age_us / 1000, 0, 1 << 30));
    out->entries.push_back(e);
  }
  for (const auto& b : beacons) {
    engine::WifiEntry e;
    e.id = engine::BeaconId(b.uuid(), b.major(), b.minor(), b.mac());
    e.rssi_dbm = static_cast<float>(b.rssi_dbm());
    e.frequency_mhz = 0;
    const int64_t age_us = b.t_us() > 0 && out->t_us > 0 ? out->t_us - b.t_us() : 0;
    e.age_ms = static_cast<int32_t>(std::clamp<int64_t>(age_us / 1000, 0, 1 << 30));
    out->entries.push_back(e);
  }
  return dropped;
}

absl::Status ToEngineBatch(const v1::SensorBatch& batch, const BatchLimits& limits,
                           engine::SensorBatchInput* out,
                           std::vector<v1::TrackWarning>* warnings) {
  struct Count {
    const char* name;
    int n;
    int max;
  };
  for (const Count& c : {Count{"accelerometer", batch.accelerometer_size(),
                               limits.max_samples_per_stream},
                         Count{"gyroscope", batch.gyroscope_size(), limits.max_samples_per_stream},
                         Count{"magnetometer", batch.magnetometer_size(),
                               limits.max_samples_per_stream},
                         Count{"rotation_vector", batch.rotation_vector_size(),
                               limits.max_samples_per_stream},
                         Count{"pressure", batch.pressure_size(), limits.max_samples_per_stream},
                         Count{"wifi", batch.wifi_size(), limits.max_wifi_scans},
                         Count{"beacons", batch.beacons_size(), limits.max_beacons}}) {
    if (c.n > c.max) {
      return absl::ResourceExhaustedError(
          absl::StrCat("batch ", batch.seq(), " has ", c.n, " ", c.name, " entries; the limit is ",
                       c.max, " per batch: send smaller batches (about 200 ms each)"));
    }
  }
  for (const auto& scan : batch.wifi()) {
    if (scan.aps_size() > limits.max_aps_per_scan) {
      return absl::ResourceExhaustedError(absl::StrCat("a WiFi scan in batch ", batch.seq(),
                                                       " has ", scan.aps_size(),
                                                       " APs; the limit is ",
                                                       limits.max_aps_per_scan));
    }
  }
  out->seq = batch.seq();
  AppendVector3(batch.accelerometer(), &out->accelerometer);
  AppendVector3(batch.gyroscope(), &out->gyroscope);
  AppendVector3(batch.magnetometer(), &out->magnetometer);
  out->accelerometer_uncalibrated = batch.accelerometer_uncalibrated();
  for (const auto& r : batch.rotation_vector()) {
    out->rotation_vector.push_back({r.t_us(), r.x(), r.y(), r.z(), r.w()});
  }
  for (const auto& p : batch.pressure()) out->pressure.push_back({p.t_us(), p.hpa()});
  int dropped = 0;
  const google::protobuf::RepeatedPtrField<v1::BeaconSighting> no_beacons;
  for (const v1::WifiScan& wifi : batch.wifi()) {
    engine::WifiScan scan;
    dropped += ToEngineScan(wifi, no_beacons, &scan);
    out->wifi.push_back(std::move(scan));
  }
  for (const v1::BeaconSighting& b : batch.beacons()) {
    engine::WifiScan sighting;
    sighting.t_us = b.t_us();
    engine::WifiEntry e;
    e.id = engine::BeaconId(b.uuid(), b.major(), b.minor(), b.mac());
    e.rssi_dbm = static_cast<float>(b.rssi_dbm());
    sighting.entries.push_back(e);
    out->beacons.push_back(std::move(sighting));
  }
  // GPS and peer fixes have no place in the engine's batch yet (a GPS fix needs the venue's
  // georeference, which the store does not hold): say so rather than drop them silently.
  for (const auto& [stream, count] : {std::pair<const char*, int>{"gps", batch.gps_size()},
                                      std::pair<const char*, int>{"peers", batch.peers_size()}}) {
    if (count == 0) continue;
    v1::TrackWarning w;
    w.set_reason(v1::TrackWarning::REASON_UNSUPPORTED);
    w.set_stream(stream);
    w.set_count(count);
    w.set_batch_seq(batch.seq());
    w.set_message(absl::StrCat(stream, " fixes are not used by this server yet and were dropped"));
    warnings->push_back(std::move(w));
  }
  if (dropped > 0) {
    v1::TrackWarning w;
    w.set_reason(v1::TrackWarning::REASON_OUT_OF_RANGE);
    w.set_stream("wifi");
    w.set_count(dropped);
    w.set_batch_seq(batch.seq());
    w.set_message("WiFi entries with a BSSID that is not a MAC address were dropped");
    warnings->push_back(std::move(w));
  }
  return absl::OkStatus();
}

engine::TrackMode ToEngineMode(v1::TrackMode mode) {
  switch (mode) {
    case v1::TRACK_MODE_PDR_WIFI: return engine::TrackMode::kPdrWifi;
    case v1::TRACK_MODE_WIFI_ONLY: return engine::TrackMode::kWifiOnly;
    case v1::TRACK_MODE_PDR_ONLY: return engine::TrackMode::kPdrOnly;
    default: return engine::TrackMode::kFull;
  }
}

void ToProtoEstimate(const engine::SessionEstimate& e, const engine::Venue& venue,
                     v1::Estimate* out) {
  out->set_t_us(e.t_us);
  if (e.floor >= 0 && e.floor < static_cast<int>(venue.floors().size())) {
    out->set_floor(venue.floors()[e.floor].name);
    out->set_floor_ordinal(venue.floors()[e.floor].ordinal);
    const engine::LandmarkIndex& landmarks = venue.floors()[e.floor].landmarks;
    if (e.landmark >= 0 && e.landmark < static_cast<int>(landmarks.size())) {
      out->set_landmark_id(landmarks.landmarks()[e.landmark].id);
    }
  }
  out->set_x_m(e.position.x());
  out->set_y_m(e.position.y());
  double heading = std::fmod(e.heading_rad * 180 / kPi, 360.0);
  if (heading < 0) heading += 360;
  out->set_heading_deg(heading);
  out->set_uncertainty_m(e.uncertainty_m);
  out->set_next_wifi_scan_delay_ms(e.next_wifi_scan_delay_ms);
  out->set_floor_confidence(static_cast<float>(e.floor_probability));
  out->set_particles(e.particles);
  auto* cal = out->mutable_calibration();
  switch (e.calibration) {
    case engine::CalibrationStateKind::kCalibrated:
      cal->set_state(v1::CalibrationState::STATE_CALIBRATED);
      for (int i = 0; i < 3; ++i) {
        cal->add_bias(e.accel_calibration.bias[i]);
        cal->add_scale(e.accel_calibration.scale[i]);
      }
      break;
    case engine::CalibrationStateKind::kCollecting:
      cal->set_state(v1::CalibrationState::STATE_COLLECTING);
      break;
    default:
      cal->set_state(v1::CalibrationState::STATE_UNCALIBRATED);
  }
  cal->set_static_sets(e.calibration_sets);
}

v1::TrackWarning ToProtoWarning(const engine::Warning& w, uint64_t batch_seq) {
  v1::TrackWarning out;
  out.set_reason(static_cast<v1::TrackWarning::Reason>(static_cast<int>(w.reason)));
  out.set_stream(engine::SensorStreamName(w.stream));
  out.set_count(w.count);
  out.set_batch_seq(batch_seq);
  out.set_message(w.message);
  return out;
}

}  // namespace xins::server
