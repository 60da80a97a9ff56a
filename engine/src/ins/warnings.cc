#include "xins/engine/ins/warnings.h"

#include <utility>

namespace xins::engine {
namespace {

int SlotIndex(WarningReason reason, SensorStream stream) {
  int r = static_cast<int>(reason);
  int s = static_cast<int>(stream);
  if (r < 0 || r >= kNumWarningReasons) r = 0;
  if (s < 0 || s >= kNumSensorStreams) s = 0;
  return r * kNumSensorStreams + s;
}

}  // namespace

const char* SensorStreamName(SensorStream stream) {
  switch (stream) {
    case SensorStream::kAccelerometer:
      return "accelerometer";
    case SensorStream::kGyroscope:
      return "gyroscope";
    case SensorStream::kMagnetometer:
      return "magnetometer";
    case SensorStream::kRotationVector:
      return "rotation_vector";
    case SensorStream::kPressure:
      return "pressure";
    case SensorStream::kWifi:
      return "wifi";
    case SensorStream::kBeacon:
      return "beacons";
    case SensorStream::kGps:
      return "gps";
    case SensorStream::kPeer:
      return "peers";
  }
  return "unknown";
}

const char* WarningReasonName(WarningReason reason) {
  switch (reason) {
    case WarningReason::kUnspecified:
      return "UNSPECIFIED";
    case WarningReason::kNotFinite:
      return "NOT_FINITE";
    case WarningReason::kOutOfOrder:
      return "OUT_OF_ORDER";
    case WarningReason::kGap:
      return "GAP";
    case WarningReason::kMissingSensor:
      return "MISSING_SENSOR";
    case WarningReason::kStale:
      return "STALE";
    case WarningReason::kOverloaded:
      return "OVERLOADED";
    case WarningReason::kOutOfRange:
      return "OUT_OF_RANGE";
  }
  return "UNSPECIFIED";
}

void WarningAccumulator::Add(WarningReason reason, SensorStream stream,
                             int count, const char* message) {
  if (count <= 0) return;
  Slot& slot = slots_[SlotIndex(reason, stream)];
  if (slot.count == 0) {
    ++num_nonempty_;
    slot.message = message == nullptr ? "" : message;
  }
  slot.count += count;
  slot.total += count;
}

void WarningAccumulator::Drain(std::vector<Warning>* out) {
  if (num_nonempty_ == 0) return;
  for (int r = 0; r < kNumWarningReasons; ++r) {
    for (int s = 0; s < kNumSensorStreams; ++s) {
      Slot& slot = slots_[r * kNumSensorStreams + s];
      if (slot.count == 0) continue;
      Warning w;
      w.reason = static_cast<WarningReason>(r);
      w.stream = static_cast<SensorStream>(s);
      w.count = slot.count;
      w.message = std::move(slot.message);
      out->push_back(std::move(w));
      slot.count = 0;
      slot.message.clear();
    }
  }
  num_nonempty_ = 0;
}

long long WarningAccumulator::Total(WarningReason reason,
                                    SensorStream stream) const {
  return slots_[SlotIndex(reason, stream)].total;
}

}  // namespace xins::engine
