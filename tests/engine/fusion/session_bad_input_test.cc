// Issue 5's bad input for the session engine (engine/src/fusion/session.cc): a session with no
// WiFi, with no magnetometer, or with only WiFi; a venue with no heat maps; scans of unknown
// APs; batches out of order. None may give a non-finite estimate or leave the filter dead.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "../x/synthetic_wifi.h"
#include "xins/engine/fusion/session.h"

namespace xins::engine {
namespace {

class SessionBadInputTest : public ::testing::TestWithParam<TrackMode> {
 protected:
  void SetUp() override {
    world_ = testing::EightApWorld(0x400);
    world_.shadow_sigma_db = 1.5;
    model_ = testing::SurveyedOneFloorModel(world_, 51);
    ASSERT_NE(model_, nullptr);
  }

  std::shared_ptr<const Venue> MakeVenue(bool with_wifi) {
    std::vector<Floor> floors(1);
    floors[0].name = "F1";
    return std::make_shared<const Venue>("v", 1, std::move(floors),
                                         with_wifi ? model_ : nullptr);
  }

  // Batch k (1 s): a phone walking east at 1.2 m/s along y = 20 from x = 10, as far as the
  // streams go: `imu` (accelerometer + gyroscope), `mag`, and a scan every 2 s.
  SensorBatchInput Batch(int k, bool imu, bool mag, bool wifi) {
    SensorBatchInput b;
    b.seq = k;
    const int64_t t0 = k * 1000000LL;
    for (int j = 0; j < 50 && (imu || mag); ++j) {
      const int64_t t = t0 + j * 20000;
      const double phase = 2 * M_PI * 1.8 * t * 1e-6;  // 1.8 steps/s
      if (imu) {
        b.accelerometer.push_back({t, Eigen::Vector3d(0.3 * std::sin(phase / 2), 0.5 * std::sin(phase),
                                                      9.81 + 2.0 * std::sin(phase))});
        b.gyroscope.push_back({t, Eigen::Vector3d::Zero()});
      }
      if (mag) b.magnetometer.push_back({t, Eigen::Vector3d(0, 20, -40)});
    }
    if (wifi && k % 2 == 0) {
      WifiScan scan = world_.Sample(std::min(55.0, 10 + 1.2 * k), 20, 0.0, &rng_);
      scan.t_us = t0 + 999000;
      b.wifi.push_back(scan);
    }
    return b;
  }

  struct Outcome {
    int estimates = 0;
    bool all_finite = true;
    SessionEstimate last;
  };
  Outcome Run(std::shared_ptr<const Venue> venue, bool imu, bool mag, bool wifi,
              bool unknown_aps = false, bool shuffle = false, bool initial = false) {
    SessionOptions o;
    o.mode = GetParam();
    o.seed = 3;
    if (initial || o.mode == TrackMode::kPdrOnly) {
      InitialPosition init;
      init.position = Vec2(10, 20);
      init.sigma_m = 1.0;
      o.initial_position = init;
    }
    EXPECT_TRUE(o.IsValid(nullptr));
    SessionEngine session(std::move(venue), o);
    std::vector<SensorBatchInput> batches;
    for (int k = 1; k <= 40; ++k) {
      SensorBatchInput b = Batch(k, imu, mag, wifi);
      if (unknown_aps) {
        for (WifiScan& s : b.wifi) {
          for (WifiEntry& e : s.entries) e.id ^= 0x5a5a5a5a5a5aULL;  // APs nobody surveyed
        }
      }
      batches.push_back(std::move(b));
    }
    if (shuffle) {  // pairs swapped: every other batch goes back in time
      for (size_t k = 0; k + 1 < batches.size(); k += 2) std::swap(batches[k], batches[k + 1]);
    }
    Outcome out;
    for (const SensorBatchInput& b : batches) {
      std::vector<SessionEstimate> est;
      std::vector<Warning> warnings;
      session.Process(b, &est, &warnings);
      for (const SessionEstimate& e : est) {
        ++out.estimates;
        out.all_finite &= e.position.allFinite() && std::isfinite(e.heading_rad) &&
                          std::isfinite(e.uncertainty_m) && e.uncertainty_m >= 0;
        out.last = e;
      }
    }
    return out;
  }

  testing::SyntheticWorld world_;
  std::shared_ptr<WifiModel> model_;
  std::mt19937 rng_{52};
};

TEST_P(SessionBadInputTest, NoWifiGivesNoMadeUpEstimateUnlessStartedFromAPosition) {
  const Outcome o = Run(MakeVenue(true), true, true, false);
  EXPECT_TRUE(o.all_finite);
  if (GetParam() == TrackMode::kPdrOnly) {
    EXPECT_GT(o.estimates, 0);
  } else {
    EXPECT_EQ(o.estimates, 0);
  }
  const Outcome started = Run(MakeVenue(true), true, true, false, false, false, true);
  EXPECT_TRUE(started.all_finite);
  if (GetParam() != TrackMode::kWifiOnly) {
    EXPECT_GT(started.estimates, 0);
  }
}

TEST_P(SessionBadInputTest, NoMagnetometerStillTracks) {
  const Outcome o = Run(MakeVenue(true), true, false, true);
  EXPECT_TRUE(o.all_finite);
  EXPECT_GT(o.estimates, 0);
}

TEST_P(SessionBadInputTest, OnlyWifi) {
  const Outcome o = Run(MakeVenue(true), false, false, true);
  EXPECT_TRUE(o.all_finite);
  if (GetParam() != TrackMode::kPdrOnly) {
    EXPECT_GT(o.estimates, 0);
    EXPECT_LT((o.last.position - Vec2(std::min(55.0, 10 + 1.2 * 40), 20)).norm(), 10.0);
  }
}

TEST_P(SessionBadInputTest, AVenueWithoutHeatMaps) {
  const Outcome o = Run(MakeVenue(false), true, true, true);
  EXPECT_TRUE(o.all_finite);
  if (GetParam() != TrackMode::kPdrOnly) {
    EXPECT_EQ(o.estimates, 0);
  }
  const Outcome started = Run(MakeVenue(false), true, true, true, false, false, true);
  EXPECT_TRUE(started.all_finite);
}

TEST_P(SessionBadInputTest, ScansOfUnknownAps) {
  const Outcome o = Run(MakeVenue(true), true, true, true, /*unknown_aps=*/true);
  EXPECT_TRUE(o.all_finite);
  if (GetParam() != TrackMode::kPdrOnly) {
    EXPECT_EQ(o.estimates, 0);
  }
  // A tracking filter is not killed by them: it keeps giving estimates.
  const Outcome started = Run(MakeVenue(true), true, true, true, true, false, true);
  EXPECT_TRUE(started.all_finite);
  if (GetParam() != TrackMode::kWifiOnly) {
    EXPECT_GT(started.estimates, 20);
  }
}

TEST_P(SessionBadInputTest, BatchesOutOfOrder) {
  const Outcome o = Run(MakeVenue(true), true, true, true, false, /*shuffle=*/true);
  EXPECT_TRUE(o.all_finite);
  if (GetParam() != TrackMode::kPdrOnly) {
    EXPECT_GT(o.estimates, 0);
  }
}

INSTANTIATE_TEST_SUITE_P(Modes, SessionBadInputTest,
                         ::testing::Values(TrackMode::kFull, TrackMode::kPdrWifi,
                                           TrackMode::kWifiOnly, TrackMode::kPdrOnly));

}  // namespace
}  // namespace xins::engine
