// Tests for engine/src/fusion/session.cc: the reported position's time
// alignment within a step (session.h, "Time alignment"), on a synthetic walk
// with known step times (tests/engine/ins/synthetic_walker.h).
#include "xins/engine/fusion/session.h"

#include <cmath>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "../ins/synthetic_walker.h"
#include "../x/synthetic_wifi.h"
#include "gtest/gtest.h"

namespace xins::engine {
namespace {

// The walk's inertial samples through `session` in batches of 10 samples; its estimates.
std::vector<SessionEstimate> Feed(SessionEngine* session, const testing::WalkerTrace& tr) {
  std::vector<SessionEstimate> est;
  std::vector<Warning> warnings;
  for (size_t i = 0; i < tr.accel.size(); i += 10) {
    SensorBatchInput b;
    for (size_t j = i; j < std::min(i + 10, tr.accel.size()); ++j) {
      b.accelerometer.push_back(tr.accel[j]);
      b.gyroscope.push_back(tr.gyro[j]);
      b.magnetometer.push_back(tr.mag[j]);
    }
    session->Process(b, &est, &warnings);
  }
  return est;
}

// `o` as a pdr_only session from a known start at (0, 0) facing north (offset known: all
// particles walk where the phone points).
SessionOptions FromTheOrigin(SessionOptions o) {
  o.mode = TrackMode::kPdrOnly;
  o.initial_position = InitialPosition{0, Vec2(0, 0), 0.05, 0.0};
  return o;
}

// The walk's inertial samples through one session FromTheOrigin(o).
std::vector<SessionEstimate> RunWalk(std::shared_ptr<const Venue> venue, SessionOptions o,
                                     const testing::WalkerTrace& tr) {
  SessionEngine session(std::move(venue), FromTheOrigin(std::move(o)));
  return Feed(&session, tr);
}

// A walk of `steps` steps north, the phone in a steady hand.
testing::WalkerTrace NorthWalk(int seed, int steps) {
  testing::WalkerConfig c = testing::ConfigFor(testing::Placement::kSteadyHand, seed);
  c.headings = {{0.0, 0.0}};
  c.num_steps = steps;
  return testing::GenerateWalk(c);
}

// A venue of one floor, F1, without a plan.
std::shared_ptr<const Venue> PlainVenue() {
  std::vector<Floor> floors(1);
  floors[0].name = "F1";
  return std::make_shared<const Venue>("v", 1, std::move(floors));
}

// Options whose steps are the INS's lengths exactly: no length noise, one scale for all.
SessionOptions ExactLengths() {
  SessionOptions o;
  o.filter.sigma_length_frac = 0.0;
  o.filter.initial_scale_sigma = 0.0;
  o.filter.sigma_scale = 0.0;
  return o;
}

// Mean and RMS of (estimate's distance walked north) - (the distance the
// detected steps cover by the estimate's time, the walk's true progress
// measured in the INS's own step lengths), over estimates well inside the walk.
struct Lag {
  double mean = 0, rms = 0;
  int n = 0;
};

Lag RunNorth(bool align) {
  constexpr int kSteps = 60;
  const testing::WalkerTrace tr = NorthWalk(5, kSteps);
  SessionOptions o = ExactLengths();
  o.align_steps = align;
  const std::vector<SessionEstimate> est = RunWalk(PlainVenue(), o, tr);
  // True progress in steps at t: strikes passed + fraction of the current step.
  auto progress = [&](int64_t t) {
    for (size_t k = 0; k + 1 < tr.step_us.size(); ++k) {
      if (t < tr.step_us[k + 1]) {
        return k + std::max(0.0, double(t - tr.step_us[k]) /
                                     double(tr.step_us[k + 1] - tr.step_us[k]));
      }
    }
    return double(tr.step_us.size());
  };
  // The INS step length: the final distance over the steps taken.
  const double step_m = est.back().position.norm() / kSteps;
  Lag lag;
  double s1 = 0, s2 = 0;
  for (const SessionEstimate& e : est) {
    if (e.t_us < tr.walk_start_us + 3000000 || e.t_us > tr.walk_end_us - 1000000) continue;
    const double d = e.position.y() - step_m * progress(e.t_us);
    s1 += d;
    s2 += d * d;
    ++lag.n;
  }
  lag.mean = s1 / lag.n;
  lag.rms = std::sqrt(s2 / lag.n);
  return lag;
}

// Each estimate names the landmark it lies in (Algorithm 1 with the map alone): a walk north
// from (0, 0) crosses a junction polygon over y in [10, 14].
TEST(SessionTest, EstimatesNameTheLandmarkTheyAreIn) {
  const testing::WalkerTrace tr = NorthWalk(6, 40);
  std::vector<Floor> floors(1);
  floors[0].name = "F1";
  Landmark junction;
  junction.id = "j1";
  junction.kind = LandmarkKind::kAisleJunction;
  junction.area.outer = {Vec2(-5, 10), Vec2(5, 10), Vec2(5, 14), Vec2(-5, 14)};
  std::string why;
  ASSERT_TRUE(LandmarkIndex::Build({junction}, {}, &floors[0].landmarks, &why)) << why;
  auto venue = std::make_shared<const Venue>("v", 1, std::move(floors));
  const SessionOptions o;
  const std::vector<SessionEstimate> est = RunWalk(venue, o, tr);
  ASSERT_GT(est.back().position.y(), 16.0) << "the walk must cross the junction";
  int inside = 0, outside = 0;
  for (const SessionEstimate& e : est) {
    const bool in = std::abs(e.position.x()) < 5 && e.position.y() > 10 && e.position.y() < 14;
    EXPECT_EQ(e.landmark, in ? 0 : -1) << e.position.transpose();
    (in ? inside : outside) += 1;
  }
  EXPECT_GT(inside, 0);
  EXPECT_GT(outside, 0);
}

// A stored walker scale multiplies the INS's step lengths; the session reports the scale pooled
// with its own steps, their count capped at kMaxWalkerScaleSteps.
TEST(SessionTest, AStoredWalkerScaleLengthensTheSteps) {
  constexpr int kSteps = 40;
  const testing::WalkerTrace tr = NorthWalk(5, kSteps);
  const std::shared_ptr<const Venue> venue = PlainVenue();
  SessionOptions o = ExactLengths();
  o.stored_scale_sigma = 0.0;
  const double plain = RunWalk(venue, o, tr).back().position.y();
  ASSERT_GT(plain, 15.0);
  o.device.walker_scale = 1.25;
  o.device.walker_scale_steps = 300;
  EXPECT_NEAR(RunWalk(venue, o, tr).back().position.y() / plain, 1.25, 0.01);

  // The pooled scale: no spread, so this session's own is the stored one.
  for (double stored_steps : {300.0, 1e6}) {
    o.device.walker_scale_steps = stored_steps;
    SessionEngine session(venue, FromTheOrigin(o));
    EXPECT_EQ(session.Summary().walker_scale_fresh_steps, 0);
    Feed(&session, tr);
    const SessionSummary summary = session.Summary();
    EXPECT_NEAR(summary.walker_scale_fresh_steps, kSteps, 2);
    EXPECT_NEAR(summary.walker_scale, 1.25, 1e-9);
    EXPECT_EQ(summary.walker_scale_steps,
              std::min(stored_steps + summary.walker_scale_fresh_steps, kMaxWalkerScaleSteps));
  }

  // Refused: a scale that is not a positive finite number.
  for (double bad : {0.0, -1.0, std::nan("")}) {
    o.device.walker_scale = bad;
    EXPECT_FALSE(o.IsValid(nullptr)) << bad;
  }
}

TEST(SessionTest, PositionsFollowTheWalkerThroughEachStep) {
  const Lag raw = RunNorth(false), aligned = RunNorth(true);
  ASSERT_GT(aligned.n, 100);
  // Unaligned, the mean jumps a whole step at each confirmation and then
  // waits: its error against the walker's progress is a sawtooth.
  EXPECT_GT(raw.rms, 0.25);
  EXPECT_LT(std::fabs(aligned.mean), 0.12);
  EXPECT_LT(aligned.rms, 0.6 * raw.rms);
  std::cout << "[ figures ] along-track error vs progress, m: unaligned mean " << raw.mean
            << " rms " << raw.rms << ", aligned mean " << aligned.mean << " rms "
            << aligned.rms << "\n";
}

}  // namespace
}  // namespace xins::engine

namespace xins::engine {
namespace {

// SessionOptions::recovery_check_interval_s: a confident filter that has lost the walker (its
// scans suddenly come from 40 m away) recovers at the next scan when it checks every scan, and
// only once the interval has passed when it checks less often.
class RecoveryCheckTest : public ::testing::Test {
 protected:
  void SetUp() override {
    world_ = testing::EightApWorld(0x300);
    world_.shadow_sigma_db = 1.0;
    auto model = testing::SurveyedOneFloorModel(world_, 41);
    ASSERT_NE(model, nullptr);
    std::vector<Floor> floors(1);
    floors[0].name = "F1";
    venue_ = std::make_shared<const Venue>("v", 1, std::move(floors), model);
  }

  // Phone at rest; scans every second, heard at (10, 10) until 5 s, then at (50, 30).
  // Returns the estimates' distance to (50, 30) at 6.5 s and at 45 s.
  // trusted_start_sigma_m 0: the start (0.5 m) does not exempt the session from the checks.
  std::pair<double, double> Run(double interval_s, double trusted_start_sigma_m = 0.0) {
    SessionOptions o;
    o.mode = TrackMode::kPdrWifi;
    o.recovery_check_interval_s = interval_s;
    o.trusted_start_sigma_m = trusted_start_sigma_m;
    InitialPosition init;
    init.position = Vec2(10, 10);
    init.sigma_m = 0.5;
    o.initial_position = init;
    SessionEngine session(venue_, o);
    std::mt19937 rng(42);
    std::vector<SessionEstimate> est;
    std::vector<Warning> warnings;
    double at_6 = -1, at_45 = -1;
    for (int k = 1; k <= 45; ++k) {
      const bool moved = k > 5;
      const SensorBatchInput b =
          RestingBatch(k * 1000000LL, &rng, moved ? Vec2(50, 30) : Vec2(10, 10));
      est.clear();
      session.Process(b, &est, &warnings);
      if (est.empty()) continue;
      const double d = (est.back().position - Vec2(50, 30)).norm();
      if (k == 7) at_6 = d;
      if (k == 45) at_45 = d;
    }
    return {at_6, at_45};
  }

  // One second of the phone at rest ending at t_us; with `rng`, a scan at t_us heard at
  // `heard_at`.
  SensorBatchInput RestingBatch(int64_t t_us, std::mt19937* rng = nullptr,
                                Vec2 heard_at = Vec2(10, 10)) {
    SensorBatchInput b;
    for (int j = 0; j < 50; ++j) {
      const int64_t ts = t_us - 1000000 + j * 20000;
      b.accelerometer.push_back({ts, Eigen::Vector3d(0, 0, 9.81)});
      b.gyroscope.push_back({ts, Eigen::Vector3d::Zero()});
      b.magnetometer.push_back({ts, Eigen::Vector3d(0, 20, -40)});
    }
    if (rng != nullptr) {
      b.wifi.push_back(world_.Sample(heard_at.x(), heard_at.y(), 0.0, rng));
      b.wifi.back().t_us = t_us;
    }
    return b;
  }

  testing::SyntheticWorld world_;
  std::shared_ptr<const Venue> venue_;
  std::mt19937 rng_{7};
};

TEST_F(RecoveryCheckTest, CheckingEveryScanRecoversAtOnce) {
  const auto [at_6, at_45] = Run(0.0);
  EXPECT_LT(at_6, 6.0);
  EXPECT_LT(at_45, 6.0);
}

TEST_F(RecoveryCheckTest, ASparseCheckRecoversOnceTheIntervalHasPassed) {
  const auto [at_6, at_45] = Run(30.0);
  EXPECT_GT(at_6, 30.0) << "recovered before the interval passed";
  EXPECT_LT(at_45, 6.0) << "did not recover at the next check";
}

// A session started from a known position (the default trusted_start_sigma_m, 10 m, against
// the start's 0.5 m) believes its start over scans that say otherwise: no re-seed, however
// often it would check. (The phone is at rest, so no step moves it either.)
TEST_F(RecoveryCheckTest, AKnownStartIsNotReseededFromWifi) {
  const auto [at_6, at_45] = Run(0.0, SessionOptions().trusted_start_sigma_m);
  EXPECT_GT(at_6, 30.0);
  EXPECT_GT(at_45, 30.0);
}

// SessionEngine::MaySearch names the batches that run the all-floor search: a scan that
// initialises the filter or meets a recovery check, every scan in wifi_only, none without a
// scan, none in pdr_only, and none for a known start.
TEST_F(RecoveryCheckTest, MaySearchNamesTheScansThatSearch) {
  std::vector<SessionEstimate> est;
  std::vector<Warning> warnings;
  {
    SessionOptions o;
    o.mode = TrackMode::kPdrWifi;
    o.recovery_check_interval_s = 30.0;
    SessionEngine session(venue_, o);  // no start: the first scan initialises the filter
    EXPECT_FALSE(session.MaySearch(RestingBatch(1000000)));
    session.Process(RestingBatch(1000000), &est, &warnings);
    EXPECT_TRUE(session.MaySearch(RestingBatch(2000000, &rng_)));
    session.Process(RestingBatch(2000000, &rng_), &est, &warnings);  // initialised
    EXPECT_TRUE(session.MaySearch(RestingBatch(3000000, &rng_)));  // the first check
    session.Process(RestingBatch(3000000, &rng_), &est, &warnings);
    for (int64_t t = 4; t < 32; ++t) {
      session.Process(RestingBatch(t * 1000000, &rng_), &est, &warnings);
    }
    ASSERT_FALSE(est.empty());
    ASSERT_LT(est.back().uncertainty_m, o.recovery_check_uncertainty_m);
    EXPECT_FALSE(session.MaySearch(RestingBatch(32000000, &rng_)));  // 29 s after the check
    EXPECT_FALSE(session.MaySearch(RestingBatch(33000000)));
    EXPECT_TRUE(session.MaySearch(RestingBatch(33000000, &rng_)));  // 30 s after it
  }
  for (TrackMode mode : {TrackMode::kWifiOnly, TrackMode::kPdrOnly, TrackMode::kPdrWifi}) {
    SessionOptions o;
    o.mode = mode;
    InitialPosition init;  // a known start (trusted_start_sigma_m's default)
    init.position = Vec2(10, 10);
    init.sigma_m = 0.5;
    o.initial_position = init;
    SessionEngine session(venue_, o);
    EXPECT_EQ(session.MaySearch(RestingBatch(1000000, &rng_)), mode == TrackMode::kWifiOnly)
        << static_cast<int>(mode);
  }
}

}  // namespace
}  // namespace xins::engine

namespace xins::engine {
namespace {

// A walk with iBeacon sightings and no WiFi scan (the beacons heard at (10, 10), one sighting a
// transmitter, every second from 1 s) gets estimates, near the beacons' place, within 3 s of
// its first sighting, in the filter's modes and in wifi_only.
TEST_F(RecoveryCheckTest, ABeaconOnlyWalkGetsEstimates) {
  for (TrackMode mode : {TrackMode::kFull, TrackMode::kWifiOnly}) {
    SessionOptions o;
    o.mode = mode;
    SessionEngine session(venue_, o);
    std::vector<SessionEstimate> est;
    std::vector<Warning> warnings;
    int64_t first_estimate_us = -1;
    for (int k = 1; k <= 10; ++k) {
      SensorBatchInput b = RestingBatch(k * 1000000LL);
      const WifiScan heard = world_.Sample(10.0, 10.0, 0.0, &rng_);
      for (const WifiEntry& e : heard.entries) {
        WifiScan sighting;
        sighting.t_us = k * 1000000LL - 500000;
        sighting.entries.push_back(e);
        b.beacons.push_back(sighting);
      }
      session.Process(b, &est, &warnings);
      if (first_estimate_us < 0 && !est.empty()) first_estimate_us = est.front().t_us;
    }
    ASSERT_FALSE(est.empty()) << "mode " << static_cast<int>(mode);
    EXPECT_LE(first_estimate_us - 500000, 3000000) << "mode " << static_cast<int>(mode);
    EXPECT_LT((est.back().position - Vec2(10, 10)).norm(), 5.0)
        << "mode " << static_cast<int>(mode);
  }
}

}  // namespace
}  // namespace xins::engine
