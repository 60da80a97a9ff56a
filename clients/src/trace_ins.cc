#include "xins/client/trace_ins.h"

#include <algorithm>
#include <vector>

namespace xins::client {

void RunInsOnTrace(const Trace& trace, engine::InsPipeline* ins) {
  enum Kind { kAccel, kGyro, kMag, kRot };
  struct Item {
    int64_t t_ms;
    Kind kind;
    size_t i;
  };
  std::vector<TraceVector3> accel_from_uncal;
  const std::vector<TraceVector3>* accel = &trace.accelerometer;
  if (accel->empty()) {
    for (const auto& s : trace.accelerometer_uncalibrated) accel_from_uncal.push_back({s.t_ms, s.v});
    accel = &accel_from_uncal;
  }
  std::vector<Item> items;
  items.reserve(accel->size() + trace.gyroscope.size() + trace.magnetic_field.size() +
                trace.rotation_vector.size());
  auto add = [&items](const auto& v, Kind kind) {
    for (size_t i = 0; i < v.size(); ++i) items.push_back({v[i].t_ms, kind, i});
  };
  add(*accel, kAccel);
  add(trace.gyroscope, kGyro);
  add(trace.magnetic_field, kMag);
  add(trace.rotation_vector, kRot);
  std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    return a.t_ms != b.t_ms ? a.t_ms < b.t_ms : a.kind < b.kind;
  });
  for (const Item& it : items) {
    switch (it.kind) {
      case kAccel: ins->AddAccelerometer({(*accel)[it.i].t_us(), (*accel)[it.i].v}); break;
      case kGyro: ins->AddGyroscope({trace.gyroscope[it.i].t_us(), trace.gyroscope[it.i].v}); break;
      case kMag:
        ins->AddMagnetometer({trace.magnetic_field[it.i].t_us(), trace.magnetic_field[it.i].v});
        break;
      case kRot: {
        const TraceRotationVector& r = trace.rotation_vector[it.i];
        ins->AddRotationVector({r.t_us(), r.x, r.y, r.z, r.w});
        break;
      }
    }
  }
  ins->Finish();
}

}  // namespace xins::client
