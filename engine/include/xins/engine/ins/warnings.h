// Warnings the INS pipeline reports about its input: samples it dropped and
// sensors it had to do without. The session goes on; a warning only says why
// the output may be degraded.
//
// WarningReason mirrors xins.v1.TrackWarning.Reason (proto/xins/v1/
// locator.proto) value for value, so the server maps it with a static_cast;
// SensorStreamName gives the proto's `stream` string. Keep both in step with
// the proto.
#ifndef XINS_ENGINE_INS_WARNINGS_H_
#define XINS_ENGINE_INS_WARNINGS_H_

#include <array>
#include <string>
#include <vector>

namespace xins::engine {

// Same numbers as xins.v1.TrackWarning.Reason.
enum class WarningReason : int {
  kUnspecified = 0,
  kNotFinite = 1,      // NaN or infinite value: sample dropped.
  kOutOfOrder = 2,     // Timestamp earlier than the stream's previous one.
  kGap = 3,            // A gap of seconds in a stream: filters reset/degrade.
  kMissingSensor = 4,  // No gyroscope / magnetometer: reduced accuracy.
  kStale = 5,          // (Not produced by the INS.)
  kOverloaded = 6,     // (Not produced by the INS.)
  kOutOfRange = 7,     // Outside the physical range of the sensor: dropped.
};
inline constexpr int kNumWarningReasons = 8;

enum class SensorStream : int {
  kAccelerometer = 0,
  kGyroscope = 1,
  kMagnetometer = 2,
  kRotationVector = 3,
  kPressure = 4,
  // Not INS streams; here so that fusion / the server can use one type.
  kWifi = 5,
  kBeacon = 6,
  kGps = 7,
  kPeer = 8,
};
inline constexpr int kNumSensorStreams = 9;

// The TrackWarning.stream strings: "accelerometer", "gyroscope",
// "magnetometer", "rotation_vector", "pressure", "wifi", "beacons", "gps",
// "peers" (the SensorBatch field names).
const char* SensorStreamName(SensorStream stream);
// "NOT_FINITE", "OUT_OF_ORDER", ...
const char* WarningReasonName(WarningReason reason);

struct Warning {
  WarningReason reason = WarningReason::kUnspecified;
  SensorStream stream = SensorStream::kAccelerometer;
  int count = 0;        // Samples affected (or 1 for a state change).
  std::string message;  // Human-readable, e.g. "no gyroscope for 2 s: ...".
};

// Aggregates warnings by (reason, stream) so that a flood of bad samples
// becomes one Warning with a count. Allocation happens only when a
// (reason, stream) slot goes from 0 to 1 (its message is stored then).
class WarningAccumulator {
 public:
  // Adds `count` to the slot; `message` is kept if the slot was empty.
  void Add(WarningReason reason, SensorStream stream, int count,
           const char* message);
  // Appends one Warning per non-empty slot to `out` (reason-major order) and
  // clears the slots.
  void Drain(std::vector<Warning>* out);
  bool empty() const { return num_nonempty_ == 0; }
  // Total count ever added for (reason, stream), not cleared by Drain.
  long long Total(WarningReason reason, SensorStream stream) const;

 private:
  struct Slot {
    int count = 0;
    long long total = 0;
    std::string message;
  };
  std::array<Slot, kNumWarningReasons * kNumSensorStreams> slots_;
  int num_nonempty_ = 0;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_WARNINGS_H_
