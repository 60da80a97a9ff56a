// Protobuf <-> engine types for Locator: the thin-adapter half of the Track and
// Locate handlers. Batches are checked against the limits here, before any
// engine work: structural problems fail the call, bad samples become warnings
// (the engine drops NaN, out-of-order and out-of-range samples itself).
#ifndef XINS_SERVER_CONVERT_H_
#define XINS_SERVER_CONVERT_H_

#include <vector>

#include "absl/status/status.h"
#include "xins/engine/fusion/session.h"
#include "xins/v1/locator.pb.h"

namespace xins::server {

struct BatchLimits {
  int max_samples_per_stream = 2000;  // ~40 s of 50 Hz samples
  int max_wifi_scans = 16;
  int max_aps_per_scan = 2000;
  int max_beacons = 512;
};

// RESOURCE_EXHAUSTED over a limit (the message names it); otherwise OK, with
// per-entry problems (unparseable BSSIDs, ...) appended to `warnings`.
absl::Status ToEngineBatch(const v1::SensorBatch& batch, const BatchLimits& limits,
                           engine::SensorBatchInput* out,
                           std::vector<v1::TrackWarning>* warnings);

// A WiFi scan plus iBeacon sightings as one engine scan (beacons get BeaconId
// ids). Returns the number of entries dropped as unparseable.
int ToEngineScan(const v1::WifiScan& wifi, const google::protobuf::RepeatedPtrField<
                                               v1::BeaconSighting>& beacons,
                 engine::WifiScan* out);

engine::TrackMode ToEngineMode(v1::TrackMode mode);

void ToProtoEstimate(const engine::SessionEstimate& e, const engine::Venue& venue,
                     v1::Estimate* out);

v1::TrackWarning ToProtoWarning(const engine::Warning& w, uint64_t batch_seq);

}  // namespace xins::server

#endif  // XINS_SERVER_CONVERT_H_
