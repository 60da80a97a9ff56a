// Per-IMU-sample cost of the INS pipeline (XINS "Tracking mobile devices users
// with INS"): one iteration = one accelerometer + gyroscope + magnetometer
// sample at 50 Hz of a synthetic swinging-hand walk (attitude, VEM, steps,
// floor-change energy). Reported as ns per IMU sample (the iteration time).
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "Eigen/Geometry"
#include "benchmark/benchmark.h"
#include "xins/engine/ins/ins_pipeline.h"

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Trace {
  std::vector<Vector3Sample> accel, gyro, mag;
};

// 60 s of walking north-east at 1.8 Hz, phone tilted, with noise.
Trace MakeTrace() {
  Trace tr;
  std::mt19937 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Quaterniond q = Eigen::Quaterniond(
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Vector3d fwd(std::sin(0.8), std::cos(0.8), 0.0);
  const Eigen::Vector3d field(0.0, 22.0, -42.0);
  for (int i = 0; i < 3000; ++i) {
    const double t = i * 0.02;
    const int64_t t_us = static_cast<int64_t>(i) * 20000;
    const double f = 1.8;
    Eigen::Vector3d a =
        fwd * (2.5 * std::sin(kPi * f * t) + 0.8 * std::sin(2 * kPi * f * t));
    a.z() += 2.0 * std::cos(2 * kPi * f * t);
    const Eigen::Vector3d spec =
        q.conjugate() * (a + Eigen::Vector3d(0, 0, 9.80665));
    tr.accel.push_back(
        {t_us, spec + 0.05 * Eigen::Vector3d(n(rng), n(rng), n(rng))});
    tr.gyro.push_back({t_us, 0.003 * Eigen::Vector3d(n(rng), n(rng), n(rng))});
    tr.mag.push_back({t_us, q.conjugate() * field +
                                0.3 * Eigen::Vector3d(n(rng), n(rng), n(rng))});
  }
  return tr;
}

void BM_InsPipelinePerImuSample(benchmark::State& state) {
  const Trace tr = MakeTrace();
  InsPipeline pipeline;
  InsOutput out;
  size_t i = 0;
  int64_t offset = 0;
  const int64_t span = tr.accel.back().t_us + 20000;
  for (auto _ : state) {
    pipeline.AddGyroscope({tr.gyro[i].t_us + offset, tr.gyro[i].v});
    pipeline.AddMagnetometer({tr.mag[i].t_us + offset, tr.mag[i].v});
    pipeline.AddAccelerometer({tr.accel[i].t_us + offset, tr.accel[i].v});
    if (++i == tr.accel.size()) {
      i = 0;
      offset += span;
    }
    if (i % 10 == 0) pipeline.TakeOutput(&out);  // 200 ms batches.
    benchmark::DoNotOptimize(out.steps.data());
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["steps"] = static_cast<double>(pipeline.stats().steps);
}
BENCHMARK(BM_InsPipelinePerImuSample);

}  // namespace
}  // namespace xins::engine
