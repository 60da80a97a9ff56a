// Turning a recorded ILC 2.0 trace into the sensor batches a phone would have streamed
// (xins-replay, tests). Waypoints and the header's floor are never sent.
#ifndef XINS_CLIENT_TRACE_BATCHES_H_
#define XINS_CLIENT_TRACE_BATCHES_H_

#include <vector>

#include "xins/client/ilc_trace.h"
#include "xins/v1/locator.pb.h"

namespace xins::client {

struct BatchOptions {
  // Each batch covers [t0 + k * batch_ms, t0 + (k + 1) * batch_ms).
  int batch_ms = 200;
  // Prefer TYPE_ACCELEROMETER_UNCALIBRATED (sent with accelerometer_uncalibrated) when present;
  // otherwise TYPE_ACCELEROMETER. Gyroscope and magnetometer: the calibrated streams, else the
  // uncalibrated ones.
  bool prefer_uncalibrated_accelerometer = false;
};

// The trace's samples in batches of options.batch_ms, numbered seq 1, 2, ... Empty windows
// are skipped (their seq is not used). WiFi scans land in the batch of their scan time, with
// each AP's last-seen time; iBeacons in the batch of their time.
std::vector<v1::SensorBatch> BatchesFromTrace(const Trace& trace, const BatchOptions& options);

// End time (ms, trace clock) of batch `b` as built above: when a real-time replay sends it.
int64_t BatchEndMs(const v1::SensorBatch& batch);

}  // namespace xins::client

#endif  // XINS_CLIENT_TRACE_BATCHES_H_
