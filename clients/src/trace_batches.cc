#include "xins/client/trace_batches.h"

#include <algorithm>
#include <map>

namespace xins::client {
namespace {

template <typename Samples, typename Add>
void Distribute(const Samples& samples, int64_t t0, int batch_ms,
                std::map<int64_t, v1::SensorBatch>* batches, Add add) {
  for (const auto& s : samples) {
    const int64_t k = (s.t_ms - t0) / batch_ms;
    add(&(*batches)[k], s);
  }
}

void SetVector3(v1::Vector3Sample* out, int64_t t_ms, const Eigen::Vector3d& v) {
  out->set_t_us(t_ms * 1000);
  out->set_x(static_cast<float>(v.x()));
  out->set_y(static_cast<float>(v.y()));
  out->set_z(static_cast<float>(v.z()));
}

}  // namespace

std::vector<v1::SensorBatch> BatchesFromTrace(const Trace& trace, const BatchOptions& options) {
  const int batch_ms = std::max(1, options.batch_ms);
  const int64_t t0 = trace.TimeRangeMs().first;
  std::map<int64_t, v1::SensorBatch> batches;
  auto add3 = [](auto field) {
    return [field](v1::SensorBatch* b, const auto& s) { SetVector3((b->*field)(), s.t_ms, s.v); };
  };
  const bool uncal = options.prefer_uncalibrated_accelerometer &&
                     !trace.accelerometer_uncalibrated.empty();
  if (uncal || trace.accelerometer.empty()) {
    Distribute(trace.accelerometer_uncalibrated, t0, batch_ms, &batches,
               [](v1::SensorBatch* b, const TraceUncalibrated& s) {
                 SetVector3(b->add_accelerometer(), s.t_ms, s.v);
                 b->set_accelerometer_uncalibrated(true);
               });
  } else {
    Distribute(trace.accelerometer, t0, batch_ms, &batches,
               add3(&v1::SensorBatch::add_accelerometer));
  }
  if (!trace.gyroscope.empty()) {
    Distribute(trace.gyroscope, t0, batch_ms, &batches, add3(&v1::SensorBatch::add_gyroscope));
  } else {
    Distribute(trace.gyroscope_uncalibrated, t0, batch_ms, &batches,
               [](v1::SensorBatch* b, const TraceUncalibrated& s) {
                 SetVector3(b->add_gyroscope(), s.t_ms, s.v);
                 b->set_gyroscope_uncalibrated(true);
               });
  }
  if (!trace.magnetic_field.empty()) {
    Distribute(trace.magnetic_field, t0, batch_ms, &batches,
               add3(&v1::SensorBatch::add_magnetometer));
  } else {
    Distribute(trace.magnetic_field_uncalibrated, t0, batch_ms, &batches,
               [](v1::SensorBatch* b, const TraceUncalibrated& s) {
                 SetVector3(b->add_magnetometer(), s.t_ms, s.v);
                 b->set_magnetometer_uncalibrated(true);
               });
  }
  Distribute(trace.rotation_vector, t0, batch_ms, &batches,
             [](v1::SensorBatch* b, const TraceRotationVector& s) {
               auto* r = b->add_rotation_vector();
               r->set_t_us(s.t_ms * 1000);
               r->set_x(static_cast<float>(s.x));
               r->set_y(static_cast<float>(s.y));
               r->set_z(static_cast<float>(s.z));
               r->set_w(static_cast<float>(s.w));
             });
  Distribute(trace.pressure, t0, batch_ms, &batches,
             [](v1::SensorBatch* b, const TracePressure& s) {
               auto* p = b->add_pressure();
               p->set_t_us(s.t_ms * 1000);
               p->set_hpa(static_cast<float>(s.hpa));
             });
  Distribute(trace.wifi, t0, batch_ms, &batches, [](v1::SensorBatch* b, const WifiScan& s) {
    auto* scan = b->add_wifi();
    scan->set_t_us(s.t_ms * 1000);
    for (const WifiEntry& e : s.entries) {
      auto* ap = scan->add_aps();
      ap->set_bssid(e.bssid);
      ap->set_ssid(e.ssid);
      ap->set_rssi_dbm(e.rssi_dbm);
      ap->set_frequency_mhz(e.frequency_mhz);
      ap->set_last_seen_us(e.last_seen_ms * 1000);
    }
  });
  Distribute(trace.beacons, t0, batch_ms, &batches,
             [](v1::SensorBatch* b, const BeaconReading& s) {
               auto* r = b->add_beacons();
               r->set_t_us(s.t_ms * 1000);
               r->set_uuid(s.uuid);
               r->set_major(static_cast<uint32_t>(std::max(0, s.major)));
               r->set_minor(static_cast<uint32_t>(std::max(0, s.minor)));
               r->set_tx_power_dbm(s.tx_power_dbm);
               r->set_rssi_dbm(s.rssi_dbm);
               r->set_distance_m(static_cast<float>(s.distance_m));
               r->set_mac(s.mac);
             });
  std::vector<v1::SensorBatch> out;
  out.reserve(batches.size());
  uint64_t seq = 0;
  for (auto& [k, b] : batches) {
    b.set_seq(++seq);
    out.push_back(std::move(b));
  }
  return out;
}

int64_t BatchEndMs(const v1::SensorBatch& b) {
  int64_t t = 0;
  auto upd = [&](const auto& samples) {
    for (const auto& s : samples) t = std::max<int64_t>(t, s.t_us() / 1000);
  };
  upd(b.accelerometer());
  upd(b.gyroscope());
  upd(b.magnetometer());
  upd(b.rotation_vector());
  upd(b.pressure());
  upd(b.wifi());
  upd(b.beacons());
  return t;
}

}  // namespace xins::client
