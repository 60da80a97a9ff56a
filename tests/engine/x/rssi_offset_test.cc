// Tests for engine/src/x/rssi_offset.cc: a device reporting +6 dB more than
// the survey phone, on a seeded synthetic path-loss world.
#include "xins/engine/x/rssi_offset.h"

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "synthetic_wifi.h"
#include "xins/engine/x/wifi_locate.h"

namespace xins::engine {
namespace {

using testing::EightApWorld;
using testing::SyntheticWorld;

class RssiOffsetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    world_ = EightApWorld();
    std::mt19937 rng(21);
    WifiFloorSpec f{0, "F1", world_.width, world_.height};
    std::string why;
    ASSERT_TRUE(WifiModel::Build({f}, world_.Survey(0, 2.0, 0.5, &rng), {},
                                 &model_, &why))
        << why;
  }
  SyntheticWorld world_;
  WifiModel model_;
};

TEST_F(RssiOffsetTest, RecoversADeviceOffsetAtKnownPositions) {
  for (double truth : {6.0, -5.0}) {
    RssiOffsetEstimator est;
    std::mt19937 rng(22);
    std::uniform_real_distribution<double> ux(3, 57), uy(3, 37);
    int accepted = 0;
    for (int k = 0; k < 30; ++k) {
      const double x = ux(rng), y = uy(rng);
      accepted += est.Update(model_, 0, x, y, world_.Sample(x, y, truth, &rng));
    }
    EXPECT_GT(accepted, 20);
    EXPECT_NEAR(est.offset_db(), truth, 1.5);
  }
}

TEST_F(RssiOffsetTest, RecoversItAtWifiOnlyEstimates) {
  // The estimate is where WiFi alone (with the current offset) puts us.
  const WifiLikelihood lik(&model_);
  RssiOffsetEstimator est;
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> ux(3, 57), uy(3, 37);
  for (int k = 0; k < 30; ++k) {
    const WifiScan scan = world_.Sample(ux(rng), uy(rng), 6.0, &rng);
    const WifiFix fix = LocateOnFloor(lik, scan, 0, est.offset_db());
    ASSERT_TRUE(fix.valid);
    est.Update(model_, 0, fix.x_m, fix.y_m, scan);
  }
  EXPECT_NEAR(est.offset_db(), 6.0, 1.5);
}

TEST_F(RssiOffsetTest, GridSearchFindsTheOffset) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(24);
  std::vector<Eigen::Vector2d> cells;
  for (double y = 0.5; y < 40; y += 2) {
    for (double x = 0.5; x < 60; x += 2) cells.emplace_back(x, y);
  }
  double sum = 0.0;
  const int n = 10;
  for (int k = 0; k < n; ++k) {
    const WifiScan scan = world_.Sample(10 + 4 * k, 12 + 2 * k, 6.0, &rng);
    sum += EstimateOffsetByGridSearch(lik, scan, 0, cells, -15, 15, 0.5);
  }
  EXPECT_NEAR(sum / n, 6.0, 2.0);
}

TEST_F(RssiOffsetTest, StateRestoresAndBadInputIsIgnored) {
  RssiOffsetEstimator est;
  est.Reset(4.0, 10.0);
  EXPECT_EQ(est.offset_db(), 4.0);
  EXPECT_EQ(est.weight(), 10.0);
  EXPECT_FALSE(est.Update(model_, 0, 10, 10, WifiScan{}));
  EXPECT_FALSE(est.Update(model_, 3, 10, 10, WifiScan{}));
  std::mt19937 rng(25);
  EXPECT_FALSE(
      est.Update(model_, 0, std::nan(""), 10, world_.Sample(10, 10, 0, &rng)));
  EXPECT_EQ(est.offset_db(), 4.0);
  est.Reset(std::nan(""), std::nan(""));
  EXPECT_TRUE(std::isfinite(est.offset_db()));
}

}  // namespace
}  // namespace xins::engine
