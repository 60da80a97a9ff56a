// The resumable state of a session (SessionEngine::SaveState / RestoreState, fusion/session.h)
// and of its parts (the particle filter, the reader and writer of state_io.h), on a synthetic
// walk (tests/engine/ins/synthetic_walker.h) through a walled floor with synthetic WiFi
// (tests/engine/x/synthetic_wifi.h).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "../ins/synthetic_walker.h"
#include "../x/synthetic_wifi.h"
#include "gtest/gtest.h"
#include "xins/engine/angles.h"
#include "xins/engine/fusion/particle_filter.h"
#include "xins/engine/fusion/session.h"
#include "xins/engine/state_io.h"

namespace xins::engine {
namespace {

// ---- state_io.h ------------------------------------------------------------------------------

TEST(StateIoTest, ValuesRoundTripBitForBitLittleEndian) {
  StateWriter w;
  w.Tag("ABCD");
  w.U8(0xfe);
  w.Bool(true);
  w.U32(0x01020304u);
  w.I32(-5);
  w.U64(0x0102030405060708ull);
  w.I64(std::numeric_limits<int64_t>::min());
  const double nan_with_payload = [] {
    uint64_t bits = 0x7ff8000000001234ull;
    double d;
    std::memcpy(&d, &bits, 8);
    return d;
  }();
  const double values[] = {-0.0, 0.1, 1e-310, nan_with_payload,
                           std::numeric_limits<double>::infinity()};
  for (double d : values) w.F64(d);
  w.F64Vector({1.5, -2.5});
  const std::string& b = w.bytes();
  EXPECT_EQ(b.substr(0, 4), "ABCD");
  EXPECT_EQ(static_cast<unsigned char>(b[6]), 0x04) << "u32 is little-endian";
  EXPECT_EQ(static_cast<unsigned char>(b[9]), 0x01);

  StateReader r(b);
  uint8_t u8;
  bool flag;
  uint32_t u32;
  int32_t i32;
  uint64_t u64;
  int64_t i64;
  ASSERT_TRUE(r.Tag("ABCD", "test"));
  ASSERT_TRUE(r.U8(&u8) && r.Bool(&flag) && r.U32(&u32) && r.I32(&i32) && r.U64(&u64) &&
              r.I64(&i64));
  EXPECT_EQ(u8, 0xfe);
  EXPECT_TRUE(flag);
  EXPECT_EQ(u32, 0x01020304u);
  EXPECT_EQ(i32, -5);
  EXPECT_EQ(u64, 0x0102030405060708ull);
  EXPECT_EQ(i64, std::numeric_limits<int64_t>::min());
  for (double want : values) {
    double got;
    ASSERT_TRUE(r.F64(&got));
    EXPECT_EQ(std::memcmp(&got, &want, 8), 0) << want;
  }
  std::vector<double> v;
  ASSERT_TRUE(r.F64Vector(&v));
  EXPECT_EQ(v, (std::vector<double>{1.5, -2.5}));
  EXPECT_TRUE(r.AtEnd());
  EXPECT_TRUE(r.ok());
}

TEST(StateIoTest, TheReaderFailsCleanly) {
  {  // Truncated: the output is left alone, and every later read fails too.
    StateWriter w;
    w.U32(7);
    StateReader r(std::string_view(w.bytes()).substr(0, 3));
    uint32_t x = 42;
    EXPECT_FALSE(r.U32(&x));
    EXPECT_EQ(x, 42u);
    EXPECT_FALSE(r.ok());
    EXPECT_NE(r.error().find("truncated"), std::string::npos) << r.error();
    uint8_t b = 9;
    EXPECT_FALSE(r.U8(&b));
    EXPECT_EQ(b, 9);
  }
  {  // A count that the remaining bytes cannot hold allocates nothing.
    StateWriter w;
    w.U32(0xffffffffu);
    w.F64(1.0);
    StateReader r(w.bytes());
    std::vector<double> v;
    EXPECT_FALSE(r.F64Vector(&v));
    EXPECT_TRUE(v.empty());
    EXPECT_EQ(v.capacity(), 0u);
    EXPECT_NE(r.error().find("truncated"), std::string::npos) << r.error();
  }
  {  // A wrong tag names the section; a bool of 2 is refused.
    StateWriter w;
    w.Tag("WXYZ");
    StateReader r(w.bytes());
    EXPECT_FALSE(r.Tag("ABCD", "particle filter"));
    EXPECT_NE(r.error().find("particle filter"), std::string::npos) << r.error();
    StateWriter w2;
    w2.U8(2);
    StateReader r2(w2.bytes());
    bool flag;
    EXPECT_FALSE(r2.Bool(&flag));
  }
}

// ---- ParticleFilter ----------------------------------------------------------------------------

class GaussianFix : public XSignalLikelihood {
 public:
  GaussianFix(Vec2 c, double sigma) : c_(c), sigma_(sigma) {}
  double LogLikelihood(int floor, double x, double y) const override {
    return -0.5 * (Vec2(x, y) - c_).squaredNorm() / (sigma_ * sigma_);
  }
  bool CorrelatedAlongWalk() const override { return true; }

 private:
  Vec2 c_;
  double sigma_;
};

// A 40 m x 30 m floor with a 20 m x 10 m block in its middle.
FloorPlan BlockPlan(double w = 40, double h = 30) {
  FloorPlanSpec spec;
  Polygon outline;
  outline.outer = {Vec2(0, 0), Vec2(w, 0), Vec2(w, h), Vec2(0, h)};
  spec.outline.push_back(outline);
  MapFeature block;
  Polygon b;
  b.outer = {Vec2(w / 2 - 10, h / 2 - 5), Vec2(w / 2 + 10, h / 2 - 5), Vec2(w / 2 + 10, h / 2 + 5),
             Vec2(w / 2 - 10, h / 2 + 5)};
  block.polygons.push_back(b);
  spec.features.push_back(block);
  FloorPlan plan;
  std::string why;
  EXPECT_TRUE(FloorPlan::Build(spec, FloorPlanOptions(), &plan, &why)) << why;
  return plan;
}

// Step k of a walk east along the block's south corridor (and its fix every 3rd step).
void Drive(ParticleFilter* pf, int k, std::mt19937_64* rng) {
  std::normal_distribution<double> n01(0, 1);
  StepInput s;
  s.t_us = 1000000LL * k;
  s.length_m = 0.7 * (1 + 0.05 * n01(*rng));
  s.yaw_rad = 0.5 * kPi + 0.05 * n01(*rng);
  s.vem_axis_rad = 0.5 * kPi;
  s.vem_confidence = 0.8;
  pf->Step(s);
  if (k % 3 == 0) {
    const Vec2 fix(3.0 + 0.7 * k + 2 * n01(*rng), 5.0 + 2 * n01(*rng));
    pf->DiffuseBias(2.0);
    pf->Observe(GaussianFix(fix, 4.0), 1.0, {{0, fix, 4.0, 1.0, true}});
  }
}

void ExpectSameCloud(const ParticleFilter& a, const ParticleFilter& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.x(), b.x());
  EXPECT_EQ(a.y(), b.y());
  EXPECT_EQ(a.weights(), b.weights());
  EXPECT_EQ(a.offsets(), b.offsets());
  EXPECT_EQ(a.floors(), b.floors());
  EXPECT_EQ(a.bias_x(), b.bias_x());
  EXPECT_EQ(a.bias_y(), b.bias_y());
  EXPECT_EQ(a.last_yaw(), b.last_yaw());
  EXPECT_EQ(a.collapsed(), b.collapsed());
  const FilterEstimate ea = a.Estimate(), eb = b.Estimate();
  EXPECT_EQ(ea.position, eb.position);
  EXPECT_EQ(ea.mean_scale, eb.mean_scale);
}

// A filter loaded from a saved one (built with another seed) continues exactly like it: every
// particle and the random numbers, with the WiFi bias on and off.
TEST(ParticleFilterStateTest, ALoadedFilterContinuesExactlyLikeTheSavedOne) {
  const FloorPlan plan = BlockPlan();
  const std::vector<const FloorPlan*> floors = {&plan};
  for (double bias_sigma : {0.0, 3.0}) {
    ParticleFilterOptions o;
    o.wifi_bias_sigma_m = bias_sigma;
    ParticleFilter a(floors, o, 11);
    ASSERT_TRUE(a.Initialize({{0, Vec2(3, 5), 3.0, 1.0, true}}));
    std::mt19937_64 rng(5);
    for (int k = 1; k <= 20; ++k) Drive(&a, k, &rng);
    StateWriter w;
    a.SaveState(w);
    ParticleFilter b(floors, o, 999);
    StateReader r(w.bytes());
    ASSERT_TRUE(b.LoadState(r)) << r.error();
    EXPECT_TRUE(r.AtEnd());
    ExpectSameCloud(a, b);
    std::mt19937_64 rng_b = rng;
    for (int k = 21; k <= 40; ++k) {
      Drive(&a, k, &rng);
      Drive(&b, k, &rng_b);
    }
    ExpectSameCloud(a, b);
    StateWriter wa, wb;
    a.SaveState(wa);
    b.SaveState(wb);
    EXPECT_EQ(wa.bytes(), wb.bytes()) << "bias sigma " << bias_sigma;
  }
}

// A filter state whose particle floors or bias do not fit the loading filter is refused, and
// leaves that filter as it was.
TEST(ParticleFilterStateTest, AStateThatDoesNotFitIsRefused) {
  const FloorPlan plan = BlockPlan();
  const std::vector<const FloorPlan*> one = {&plan}, two = {&plan, &plan};
  ParticleFilterOptions o;
  ParticleFilter a(two, o, 1);
  ASSERT_TRUE(a.Initialize({{1, Vec2(3, 5), 2.0, 1.0}}));
  StateWriter w;
  a.SaveState(w);
  ParticleFilter b(one, o, 2);
  ASSERT_TRUE(b.Initialize({{0, Vec2(30, 25), 2.0, 1.0}}));
  const std::vector<double> x_before = b.x();
  StateReader r(w.bytes());
  EXPECT_FALSE(b.LoadState(r));
  EXPECT_NE(r.error().find("floor"), std::string::npos) << r.error();
  EXPECT_EQ(b.x(), x_before);

  ParticleFilterOptions biased = o;
  biased.wifi_bias_sigma_m = 2.0;
  ParticleFilter c(two, biased, 3);
  StateReader r2(w.bytes());
  EXPECT_FALSE(c.LoadState(r2));
  EXPECT_NE(r2.error().find("bias"), std::string::npos) << r2.error();
  EXPECT_FALSE(c.initialized());
}

// ---- SessionEngine ---------------------------------------------------------------------------

constexpr double kWidth = 60, kHeight = 40;

// Floor "F<n>": the 60 m x 40 m frame of synthetic_wifi.h, walled by its outline and a
// 24 m x 12 m block in the middle ([18, 42] x [14, 26]).
Floor WalledFloor(int n) {
  Floor f;
  f.name = "F" + std::to_string(n + 1);
  f.ordinal = n;
  f.width_m = kWidth;
  f.height_m = kHeight;
  f.plan = BlockPlan(kWidth, kHeight);
  return f;
}

// `floors` walled floors with the heat maps of `world` surveyed on each.
std::shared_ptr<const Venue> MakeVenue(const testing::SyntheticWorld& world, int floors) {
  std::vector<WifiFloorSpec> specs;
  std::vector<Fingerprint> fps;
  std::mt19937 rng(41);
  std::vector<Floor> fl;
  for (int n = 0; n < floors; ++n) {
    specs.push_back({n, "F" + std::to_string(n + 1), kWidth, kHeight});
    const std::vector<Fingerprint> f = world.Survey(n, 2.0, 0.5, &rng);
    fps.insert(fps.end(), f.begin(), f.end());
    fl.push_back(WalledFloor(n));
  }
  auto model = std::make_shared<WifiModel>();
  std::string why;
  EXPECT_TRUE(WifiModel::Build(specs, fps, {}, model.get(), &why)) << why;
  return std::make_shared<const Venue>("v", 1, std::move(fl), model);
}

// A walk round the block: 60 steps east along y = 6 from (6, 6), 40 north, 40 west; one batch a
// second of the phone's IMU, a WiFi scan at the end of every other one (heard where the walker
// is, stepping 0.7 m).
std::vector<SensorBatchInput> WalkBatches(const testing::SyntheticWorld& world) {
  testing::WalkerConfig c = testing::ConfigFor(testing::Placement::kSteadyHand, 3);
  const double leg_s = 1.0 / c.step_hz;
  c.num_steps = 140;
  c.headings = {{0.0, 90.0}, {60 * leg_s, 0.0}, {100 * leg_s, 270.0}};
  const testing::WalkerTrace tr = testing::GenerateWalk(c);
  std::vector<Vec2> at = {Vec2(6, 6)};  // at[k]: where step k starts
  for (double h : tr.step_heading_deg) {
    const double r = testing::Deg2Rad(h);
    at.push_back(at.back() + 0.7 * Vec2(std::sin(r), std::cos(r)));
  }
  auto truth = [&](int64_t t) {
    if (t <= tr.step_us.front()) return at.front();
    for (size_t k = 0; k + 1 < tr.step_us.size(); ++k) {
      if (t < tr.step_us[k + 1]) {
        const double f = double(t - tr.step_us[k]) / double(tr.step_us[k + 1] - tr.step_us[k]);
        return Vec2(at[k] + f * (at[k + 1] - at[k]));
      }
    }
    return at.back();
  };
  std::mt19937 rng(17);
  std::vector<SensorBatchInput> out;
  const int64_t end_us = tr.accel.back().t_us;
  size_t i = 0;
  for (int k = 0; 1000000LL * k <= end_us; ++k) {
    SensorBatchInput b;
    b.seq = k;
    const int64_t until = 1000000LL * (k + 1);
    for (; i < tr.accel.size() && tr.accel[i].t_us < until; ++i) {
      b.accelerometer.push_back(tr.accel[i]);
      b.gyroscope.push_back(tr.gyro[i]);
      b.magnetometer.push_back(tr.mag[i]);
    }
    if (k % 2 == 1) {
      const int64_t t = until - 1000;
      const Vec2 p = truth(t);
      b.wifi.push_back(world.Sample(p.x(), p.y(), 0.0, &rng, t));
    }
    out.push_back(std::move(b));
  }
  return out;
}

struct Trace {
  std::vector<SessionEstimate> estimates;
  std::vector<SessionEstimate> last_of_batch;  // each batch's last estimate
};

void Feed(SessionEngine* s, const std::vector<SensorBatchInput>& batches, size_t from, size_t to,
          Trace* run) {
  std::vector<Warning> warnings;
  for (size_t k = from; k < to; ++k) {
    std::vector<SessionEstimate> est;
    s->Process(batches[k], &est, &warnings);
    for (const SessionEstimate& e : est) {
      EXPECT_TRUE(e.position.allFinite());
      run->estimates.push_back(e);
    }
    if (!est.empty()) run->last_of_batch.push_back(est.back());
  }
}

class SessionStateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    world_ = testing::EightApWorld(0x500);
    world_.shadow_sigma_db = 2.0;
    venue_ = MakeVenue(world_, 1);
    batches_ = WalkBatches(world_);
    ASSERT_GT(batches_.size(), 70u);
    mid_ = 40;  // 38 s into the walk: on the north leg, after the first turn
    options_.mode = TrackMode::kFull;
    options_.seed = 7;
  }

  // What another replica may have for the device: another walker scale, RSSI offset and
  // calibration (the session's own are in its state).
  SessionOptions OtherDevice() const {
    SessionOptions o = options_;
    o.device.walker_scale = 1.2;
    o.device.walker_scale_steps = 500;
    o.device.rssi_offset_db = 6.0;
    o.device.rssi_offset_weight = 20.0;
    AccelCalibration cal;
    cal.bias = Eigen::Vector3d(0.1, -0.1, 0.05);
    o.device.calibration = cal;
    return o;
  }

  testing::SyntheticWorld world_;
  std::shared_ptr<const Venue> venue_;
  std::vector<SensorBatchInput> batches_;
  size_t mid_ = 0;
  SessionOptions options_;
};

void ExpectSameEstimates(const std::vector<SessionEstimate>& a,
                         const std::vector<SessionEstimate>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].t_us, b[i].t_us) << i;
    EXPECT_EQ(a[i].floor, b[i].floor) << i;
    EXPECT_LE((a[i].position - b[i].position).norm(), 1e-9) << i;
    EXPECT_EQ(a[i].heading_rad, b[i].heading_rad) << i;
    EXPECT_EQ(a[i].uncertainty_m, b[i].uncertainty_m) << i;
    EXPECT_EQ(a[i].particles, b[i].particles) << i;
    EXPECT_EQ(a[i].next_wifi_scan_delay_ms, b[i].next_wifi_scan_delay_ms) << i;
  }
}

// The state is complete: an engine restored from it (here one built for a device with another
// prior) continues exactly like the engine that saved it once that one restarts its INS buffers
// the same way (it restores its own state). Saving a restored state gives the same bytes.
TEST_F(SessionStateTest, ARestoredEngineContinuesExactlyLikeTheOneThatSavedIt) {
  SessionEngine a(venue_, options_);
  Trace before;
  Feed(&a, batches_, 0, mid_, &before);
  ASSERT_FALSE(before.estimates.empty());
  ASSERT_GT(before.estimates.back().particles, 0);
  const std::string state = a.SaveState();
  std::cout << "[ figures ] full-mode state mid-walk: " << state.size() << " bytes, "
            << before.estimates.back().particles << " particles\n";
  std::string why;
  ASSERT_TRUE(a.RestoreState(state, &why)) << why;
  EXPECT_EQ(a.SaveState(), state);
  SessionEngine b(venue_, OtherDevice());
  ASSERT_TRUE(b.RestoreState(state, &why)) << why;
  EXPECT_EQ(b.SaveState(), state);

  Trace ra, rb;
  Feed(&a, batches_, mid_, batches_.size(), &ra);
  Feed(&b, batches_, mid_, batches_.size(), &rb);
  ASSERT_GT(ra.estimates.size(), 50u);
  ExpectSameEstimates(ra.estimates, rb.estimates);
  EXPECT_EQ(a.SaveState(), b.SaveState());
  a.FinishCalibration();
  b.FinishCalibration();
  const SessionSummary sa = a.Summary(), sb = b.Summary();
  EXPECT_EQ(sa.walker_scale, sb.walker_scale);
  EXPECT_EQ(sa.walker_scale_steps, sb.walker_scale_steps);
  EXPECT_EQ(sa.steps, sb.steps);
  EXPECT_EQ(sa.rssi_offset_db, sb.rssi_offset_db);
  EXPECT_EQ(sa.rssi_offset_weight, sb.rssi_offset_weight);
  EXPECT_EQ(sa.calibration.has_value(), sb.calibration.has_value());
  EXPECT_EQ(sa.calibration_sets.size(), sb.calibration_sets.size());
  // What the session learnt before the checkpoint is carried over: the prior it started from
  // (the default device), not the restoring engine's.
  EXPECT_FALSE(sb.calibration.has_value());
  EXPECT_GT(sb.steps, 60);
}

// Against the engine that never stopped: the restored one restarts its step detector, VEM and
// attitude bookkeeping, so its estimates differ a little from then on, within the cloud's spread.
TEST_F(SessionStateTest, ARestoredEngineStaysWithTheUninterruptedOne) {
  SessionEngine a(venue_, options_);
  Trace before;
  Feed(&a, batches_, 0, mid_, &before);
  const std::string state = a.SaveState();
  SessionEngine b(venue_, OtherDevice());
  std::string why;
  ASSERT_TRUE(b.RestoreState(state, &why)) << why;
  // Right after the restore, before the INS matters, the two report the same: a batch of one
  // barometer sample reports the filter's mean moved along the last step (session.h, "Time
  // alignment"), which is mid-step here.
  SensorBatchInput probe;
  probe.pressure.push_back({batches_[mid_ - 1].accelerometer.back().t_us + 1000, 1013.0});
  Trace pa, pb;
  Feed(&a, {probe}, 0, 1, &pa);
  Feed(&b, {probe}, 0, 1, &pb);
  ExpectSameEstimates(pa.estimates, pb.estimates);

  Trace ra, rb;
  Feed(&a, batches_, mid_, batches_.size(), &ra);
  Feed(&b, batches_, mid_, batches_.size(), &rb);
  ASSERT_EQ(ra.last_of_batch.size(), rb.last_of_batch.size());
  ASSERT_GT(ra.last_of_batch.size(), 30u);
  std::vector<double> gaps;
  for (size_t k = 0; k < ra.last_of_batch.size(); ++k) {
    EXPECT_EQ(ra.last_of_batch[k].t_us, rb.last_of_batch[k].t_us);
    EXPECT_EQ(ra.last_of_batch[k].floor, rb.last_of_batch[k].floor);
    gaps.push_back((ra.last_of_batch[k].position - rb.last_of_batch[k].position).norm());
  }
  const double median = testing::Median(gaps);
  const double final_gap = gaps.back();
  std::cout << "[ figures ] restored vs uninterrupted, per batch: median " << median << " m, max "
            << *std::max_element(gaps.begin(), gaps.end()) << " m, final " << final_gap
            << " m over " << gaps.size() << " batches\n";
  EXPECT_LT(median, 1.5);
  EXPECT_LT(final_gap, 2.0);
}

// A phone at rest takes no step, so its INS, which restarts on a restore, moves nothing: the
// restored engine reports exactly what the uninterrupted one does, scan for scan. That needs
// the whole filter and its random numbers, the RSSI offset, the scan times that drive the WiFi
// bias (a trusted start with the bias on) and the recovery checks (a start from WiFi).
TEST_F(SessionStateTest, AtRestARestoredEngineReportsExactlyWhatTheUninterruptedOneDoes) {
  for (bool trusted_start : {false, true}) {
    SessionOptions o = options_;
    o.recovery_check_interval_s = 3.0;
    if (trusted_start) {
      o.initial_position = InitialPosition{0, Vec2(10, 6), 1.0, std::nullopt};
      o.trusted_start_wifi_bias_sigma_m = 2.0;
    }
    std::mt19937 rng(23);
    std::vector<SensorBatchInput> batches;
    for (int k = 0; k < 40; ++k) {
      SensorBatchInput b;
      for (int j = 0; j < 50; ++j) {
        const int64_t t = 1000000LL * k + 20000 * j;
        b.accelerometer.push_back({t, Eigen::Vector3d(0, 0, 9.81)});
        b.gyroscope.push_back({t, Eigen::Vector3d::Zero()});
        b.magnetometer.push_back({t, Eigen::Vector3d(0, 20, -40)});
      }
      const int64_t t = 1000000LL * k + 999000;
      // Heard at (10, 6), then at (40, 6) from 25 s: a recovery check must catch it.
      b.wifi.push_back(world_.Sample(k < 25 ? 10.0 : 40.0, 6.0, 0.0, &rng, t));
      batches.push_back(std::move(b));
    }
    SessionEngine a(venue_, o);
    Trace ignored;
    Feed(&a, batches, 0, 17, &ignored);
    const std::string state = a.SaveState();
    SessionOptions other = o;
    other.device = OtherDevice().device;
    SessionEngine b(venue_, other);
    std::string why;
    ASSERT_TRUE(b.RestoreState(state, &why)) << why;
    Trace ra, rb;
    Feed(&a, batches, 17, batches.size(), &ra);
    Feed(&b, batches, 17, batches.size(), &rb);
    ASSERT_EQ(ra.estimates.size(), 23u);
    ExpectSameEstimates(ra.estimates, rb.estimates);
    EXPECT_EQ(a.Summary().rssi_offset_db, b.Summary().rssi_offset_db);
    if (!trusted_start) {
      EXPECT_LT((ra.estimates.back().position - Vec2(40, 6)).norm(), 5.0) << "did not recover";
    }
  }
}

// The input contract holds across a restore: a batch from before the save (a client resending
// what the old replica had answered) is dropped as out of order, and changes no estimate.
TEST_F(SessionStateTest, SamplesFromBeforeTheSaveAreDroppedAfterARestore) {
  SessionEngine a(venue_, options_);
  Trace ignored;
  Feed(&a, batches_, 0, mid_, &ignored);
  const std::string state = a.SaveState();
  SessionEngine b(venue_, options_), c(venue_, options_);
  std::string why;
  ASSERT_TRUE(b.RestoreState(state, &why)) << why;
  ASSERT_TRUE(c.RestoreState(state, &why)) << why;
  std::vector<SessionEstimate> est;
  std::vector<Warning> warnings;
  // The batch before the save, but its last samples: a sample at the time of the last one
  // consumed is taken (ins_pipeline.h's input contract), with or without a restore.
  SensorBatchInput old = batches_[mid_ - 1];
  ASSERT_FALSE(old.wifi.empty());
  old.accelerometer.pop_back();
  old.gyroscope.pop_back();
  old.magnetometer.pop_back();
  b.Process(old, &est, &warnings);
  int accel_dropped = 0, wifi_dropped = 0;
  for (const Warning& w : warnings) {
    if (w.reason != WarningReason::kOutOfOrder) continue;
    if (w.stream == SensorStream::kAccelerometer) accel_dropped += w.count;
    if (w.stream == SensorStream::kWifi) wifi_dropped += w.count;
  }
  EXPECT_EQ(accel_dropped, static_cast<int>(old.accelerometer.size()));
  EXPECT_EQ(wifi_dropped, 1);
  Trace rb, rc;
  Feed(&b, batches_, mid_, batches_.size(), &rb);
  Feed(&c, batches_, mid_, batches_.size(), &rc);
  ExpectSameEstimates(rb.estimates, rc.estimates);
}

// Refused: every truncation of a real state (a sample of the prefix lengths), a wrong magic, a
// wrong version, trailing bytes, another mode and a venue with another floor count. Each says
// why, and leaves the engine as it was: it goes on exactly like an engine that was not asked.
TEST_F(SessionStateTest, StatesThatDoNotFitAreRefusedAndChangeNothing) {
  SessionEngine a(venue_, options_);
  Trace ignored;
  Feed(&a, batches_, 0, mid_, &ignored);
  const std::string state = a.SaveState();
  SessionEngine b(venue_, options_), control(venue_, options_);
  Feed(&b, batches_, 0, 10, &ignored);
  Feed(&control, batches_, 0, 10, &ignored);
  const std::string b_before = b.SaveState();

  auto refuse = [&](std::string_view bytes, const char* want, SessionEngine* engine) {
    std::string why;
    const std::string before = engine->SaveState();
    EXPECT_FALSE(engine->RestoreState(bytes, &why)) << "accepted " << bytes.size() << " bytes";
    EXPECT_FALSE(why.empty());
    if (want != nullptr) {
      EXPECT_NE(why.find(want), std::string::npos) << why;
    }
    EXPECT_EQ(engine->SaveState(), before) << "a refused state changed the engine";
    return why;
  };
  std::vector<size_t> lengths;
  for (size_t n = 0; n < state.size(); n += n < 1024 ? 1 : 61) lengths.push_back(n);
  for (size_t n = state.size() > 64 ? state.size() - 64 : 0; n < state.size(); ++n) {
    lengths.push_back(n);
  }
  int truncated = 0;
  for (size_t n : lengths) {
    truncated += refuse(std::string_view(state).substr(0, n), nullptr, &b).find("truncated") !=
                 std::string::npos;
  }
  EXPECT_GT(truncated, static_cast<int>(lengths.size()) * 9 / 10);
  std::string example;
  EXPECT_FALSE(b.RestoreState(std::string_view(state).substr(0, state.size() / 2), &example));
  std::cout << "[ figures ] " << lengths.size() << " truncations refused (" << truncated
            << " as truncated); e.g. \"" << example << "\"\n";

  std::string bad = state;
  bad[0] ^= 0x20;
  refuse(bad, "magic", &b);
  bad = state;
  bad[4] = 2;  // the version's low byte
  refuse(bad, "version", &b);
  bad[4] = 0;
  refuse(bad, "version", &b);
  refuse(state + std::string(1, '\0'), "trailing", &b);

  SessionOptions other_mode = options_;
  other_mode.mode = TrackMode::kPdrWifi;
  SessionEngine pdr_wifi(venue_, other_mode);
  refuse(state, "mode", &pdr_wifi);

  SessionEngine two_floors(MakeVenue(world_, 2), options_);
  const std::string why = refuse(state, "floor", &two_floors);
  std::cout << "[ figures ] on a venue of 2 floors: \"" << why << "\"\n";
  Trace on_two;
  Feed(&two_floors, batches_, 0, 20, &on_two);
  EXPECT_FALSE(on_two.estimates.empty()) << "the engine stopped working after a refusal";

  // b was asked all that and refused; it goes on like the control, which was not asked.
  EXPECT_EQ(b.SaveState(), b_before);
  Trace rb, rc;
  Feed(&b, batches_, 10, batches_.size(), &rb);
  Feed(&control, batches_, 10, batches_.size(), &rc);
  ASSERT_GT(rb.estimates.size(), 50u);
  ExpectSameEstimates(rb.estimates, rc.estimates);
}

// A state with bytes changed at random is refused or taken, never read out of bounds (run it
// under the sanitizers: make test-sanitize); an engine that took one keeps processing.
TEST_F(SessionStateTest, CorruptedStatesDoNotBreakTheEngine) {
  SessionEngine a(venue_, options_);
  Trace ignored;
  Feed(&a, batches_, 0, mid_, &ignored);
  const std::string state = a.SaveState();
  std::mt19937 rng(99);
  int taken = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string bad = state;
    const int flips = 1 + trial % 4;
    for (int f = 0; f < flips; ++f) {
      // Mostly in the first kilobyte (the counts, flags and small parts), sometimes anywhere.
      const size_t at = trial % 3 == 0 ? rng() % bad.size() : rng() % 1024;
      bad[at] = static_cast<char>(rng());
    }
    SessionEngine b(venue_, options_);
    std::string why;
    if (!b.RestoreState(bad, &why)) {
      EXPECT_FALSE(why.empty());
      continue;
    }
    ++taken;
    std::vector<SessionEstimate> est;
    std::vector<Warning> warnings;
    for (size_t k = mid_; k < mid_ + 3; ++k) b.Process(batches_[k], &est, &warnings);
  }
  std::cout << "[ figures ] 300 corrupted states: " << taken << " taken\n";
}

// A wifi_only session's state carries its last fix (and RSSI offset): restored, it reports
// that fix before any scan, and then exactly what the original reports.
TEST_F(SessionStateTest, AWifiOnlyStateRoundTrips) {
  SessionOptions o = options_;
  o.mode = TrackMode::kWifiOnly;
  SessionEngine a(venue_, o);
  Trace before;
  Feed(&a, batches_, 0, mid_, &before);
  ASSERT_FALSE(before.estimates.empty());
  const std::string state = a.SaveState();
  std::cout << "[ figures ] wifi_only state: " << state.size() << " bytes\n";
  SessionOptions other = OtherDevice();
  other.mode = TrackMode::kWifiOnly;
  SessionEngine b(venue_, other);
  std::string why;
  ASSERT_TRUE(b.RestoreState(state, &why)) << why;
  EXPECT_EQ(b.SaveState(), state);

  // A batch without a scan: the estimate is the last fix.
  SensorBatchInput imu_only = batches_[mid_];
  imu_only.wifi.clear();
  std::vector<SessionEstimate> eb;
  std::vector<Warning> warnings;
  b.Process(imu_only, &eb, &warnings);
  ASSERT_EQ(eb.size(), 1u);
  EXPECT_EQ(eb[0].position, before.estimates.back().position);
  EXPECT_EQ(eb[0].floor, before.estimates.back().floor);
  EXPECT_EQ(eb[0].uncertainty_m, before.estimates.back().uncertainty_m);

  // Then the same as the original, scan for scan (WiFi is all a wifi_only estimate uses).
  SessionEngine c(venue_, other);
  ASSERT_TRUE(c.RestoreState(state, &why)) << why;
  Trace ra, rc;
  Feed(&a, batches_, mid_, batches_.size(), &ra);
  Feed(&c, batches_, mid_, batches_.size(), &rc);
  ASSERT_GT(ra.estimates.size(), 20u);
  ExpectSameEstimates(ra.estimates, rc.estimates);
  EXPECT_EQ(a.Summary().rssi_offset_db, c.Summary().rssi_offset_db);

  // A wifi_only state does not fit a full-mode engine.
  SessionEngine full(venue_, options_);
  EXPECT_FALSE(full.RestoreState(state, &why));
  EXPECT_NE(why.find("mode"), std::string::npos) << why;
}

}  // namespace
}  // namespace xins::engine
