// xins-calib's logic (xins/sim/calib_report.h) on simulated recordings with
// known device errors, through the ILC writer and reader like the tool.
#include "xins/sim/calib_report.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "xins/client/ilc_trace.h"
#include "xins/sim/ilc_export.h"
#include "xins/sim/motion.h"
#include "xins/sim/sensors.h"

namespace xins::sim {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A calibration recording written as a trace and read back (what
// `xins-sim walk --static-sets N` then `xins-calib accel` does).
std::vector<engine::Vector3Sample> Recording(const StaticSetOptions& o,
                                             const DeviceErrors& d) {
  const StaticSetTruth truth = SimulateStaticSets(o);
  SensorOptions s;
  s.seed = o.seed;
  const client::Trace trace =
      ToIlcTrace(SimulateSensors(nullptr, truth.samples, {}, d, s));
  client::TraceReader reader;
  reader.Feed(client::FormatTrace(trace));
  absl::StatusOr<client::Trace> back = reader.Finish();
  EXPECT_TRUE(back.ok()) << back.status();
  std::vector<engine::Vector3Sample> out;
  for (const auto& a : back->accelerometer_uncalibrated)
    out.push_back({a.t_us(), a.v});
  return out;
}

TEST(CalibReportTest, StaticSetsRecoverTheTrueBiasAndScale) {
  for (uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE(seed);
    const DeviceErrors d = RandomDevice(100 + seed, 0.3, 0.03);
    StaticSetOptions o;
    o.seed = seed;
    o.num_sets = 12;
    const std::vector<engine::Vector3Sample> samples = Recording(o, d);
    const AccelReport r = RunAccelCalibration(samples, {});
    ASSERT_TRUE(r.ok) << r.error << " / " << r.hint;
    EXPECT_EQ(r.window_source,
              "default");  // 8-12 s holds: too short for Allan.
    EXPECT_EQ(r.window_s, 6.0);
    EXPECT_EQ(r.static_windows, 12);  // Every rest, no motion mistaken for one.
    const engine::AccelCalibration& c = r.calibration.calibration;
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(c.bias[i], d.accel.bias[i], 0.03) << i;
      EXPECT_NEAR(c.scale[i], d.accel.scale[i], 0.005) << i;
    }
    EXPECT_LT(r.calibrated.variance, r.uncalibrated.variance);
    // 38 other static sets of the same device: the calibrated magnitude
    // variance (the paper: 0.17 -> 1.06e-3).
    StaticSetOptions other = o;
    other.seed = seed + 1000;
    other.num_sets = 38;
    const std::vector<engine::Vector3Sample> test = Recording(other, d);
    engine::QuasiStaticOptions qs;
    qs.min_duration_s = r.window_s;
    const engine::QuasiStaticResult sets =
        engine::DetectQuasiStaticSets(test, qs);
    ASSERT_EQ(sets.sets.size(), 38u);
    const engine::MagnitudeStats before = engine::EvaluateMagnitudes(
        sets.sets, engine::AccelCalibration::Identity());
    const engine::MagnitudeStats after =
        engine::EvaluateMagnitudes(sets.sets, c);
    EXPECT_LT(after.variance, 1e-3);
    EXPECT_LT(after.variance, before.variance / 10);
    // The JSON the tool prints.
    const nlohmann::json j = nlohmann::json::parse(AccelReportJson(r));
    EXPECT_EQ(j["static_windows"], 12);
    EXPECT_EQ(j["window_s"], 6.0);
    EXPECT_EQ(j["bias"][0].get<double>(), c.bias[0]);
    EXPECT_EQ(j["scale"][2].get<double>(), c.scale[2]);
    EXPECT_FALSE(j.contains("error"));
  }
}

TEST(CalibReportTest, TooFewOrientationsIsRefusedWithAHint) {
  StaticSetOptions o;
  o.seed = 4;
  o.num_sets = 4;
  const AccelReport r = RunAccelCalibration(Recording(o, RandomDevice(4)), {});
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.static_windows, 4);
  EXPECT_THAT(r.hint, HasSubstr("orientations"));
  const nlohmann::json j = nlohmann::json::parse(AccelReportJson(r));
  ASSERT_TRUE(j.contains("error"));
  EXPECT_EQ(j["bias"][0], 0.0);
  EXPECT_EQ(j["scale"][0], 1.0);
  EXPECT_EQ(j["static_windows"], 4);
}

// A 160-minute static recording (the paper's experiment): white noise
// (N = sd sqrt(dt)) plus a bias instability. For white noise plus a bias
// random walk of K = sigma_b sqrt(2 / tau) (Gauss-Markov, T << tau), the
// Allan deviation's minimum is at T* = sqrt(3) N / K and the window rule
// picks about 0.38 T* (calibration.h). With the default device that is
// about 6 s -- the paper's Fig. 3 value.
TEST(CalibReportTest, AllanOnA160MinuteStaticRecordingPicksTheKnee) {
  DeviceErrors d = RandomDevice(5);
  StaticSetOptions o;
  o.seed = 5;
  o.num_sets = 1;
  o.hold_min_s = o.hold_max_s = 160 * 60;
  const StaticSetTruth truth = SimulateStaticSets(o);
  const SimRecording rec =
      SimulateSensors(nullptr, truth.samples, {}, d, SensorOptions());
  const AllanReport a = RunAllan(rec.accel_raw);
  ASSERT_TRUE(a.allan.ok) << a.allan.why;
  ASSERT_TRUE(a.window.ok) << a.window.why;
  const double dt = 1.0 / o.sample_rate_hz;
  const double n = d.accel_noise_sd * std::sqrt(dt);
  const double k =
      d.accel_bias_instability * std::sqrt(2.0 / d.accel_bias_tau_s);
  const double t_star = std::sqrt(3.0) * n / k;
  EXPECT_GT(a.window.window_s, 0.38 * t_star / 1.6);
  EXPECT_LT(a.window.window_s, 0.38 * t_star * 1.6);
  EXPECT_GT(a.window.window_s, 3.0);
  EXPECT_LT(a.window.window_s, 10.0);
  // White-noise slope at short tau: adev(1 s) ~ N / sqrt(1 s).
  for (const engine::AllanPoint& p : a.allan.points) {
    if (std::abs(p.tau_s - 1.0) < 0.05) {
      for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(p.Deviation()[i], n / d.accel.scale[i], 0.3 * n);
    }
  }
  // The JSON lines end with the summary.
  const std::string text = AllanReportJsonl(a);
  const std::string last = text.substr(text.rfind('\n', text.size() - 2) + 1);
  const nlohmann::json j = nlohmann::json::parse(last);
  EXPECT_EQ(j["chosen_window_s"].get<double>(), a.window.window_s);
  // And `accel --allan` uses that window.
  StaticSetOptions sets;
  sets.seed = 6;
  sets.hold_min_s = a.window.window_s + 3;
  sets.hold_max_s = a.window.window_s + 6;
  const AccelReport r = RunAccelCalibration(Recording(sets, d), rec.accel_raw);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.window_source, "allan-recording");
  EXPECT_EQ(r.window_s, a.window.window_s);
  EXPECT_EQ(r.static_windows, 12);
}

// Real ILC walks: short and hand-held, so few or no static windows. The
// tool must not crash and must either calibrate plausibly or refuse with a
// hint.
TEST(CalibReportTest, RealWalksAreRefusedOrCalibratedPlausibly) {
  const std::string dir = XINS_SHARED_DIR "/data/ilc20/site2/F1/traces";
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir))
    files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    SCOPED_TRACE(files[i]);
    absl::StatusOr<client::Trace> t = client::ReadTrace(files[i]);
    ASSERT_TRUE(t.ok()) << t.status();
    std::vector<engine::Vector3Sample> s;
    for (const auto& a : t->accelerometer_uncalibrated)
      s.push_back({a.t_us(), a.v});
    const AccelReport r = RunAccelCalibration(s, {});
    const nlohmann::json j = nlohmann::json::parse(AccelReportJson(r));
    if (r.ok) {
      for (int k = 0; k < 3; ++k)
        EXPECT_LT(std::abs(j["bias"][k].get<double>()), 2.0);
    } else {
      EXPECT_FALSE(r.hint.empty());
      EXPECT_TRUE(j.contains("error"));
    }
  }
}

}  // namespace
}  // namespace xins::sim
