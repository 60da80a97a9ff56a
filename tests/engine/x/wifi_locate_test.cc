// Tests for engine/src/x/wifi_locate.cc: floor classification and WiFi-only
// position on a seeded synthetic two-floor world.
#include "xins/engine/x/wifi_locate.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "synthetic_wifi.h"

namespace xins::engine {
namespace {

using testing::EightApWorld;
using testing::SyntheticAp;
using testing::SyntheticWorld;

// Two floors, each with its own eight APs; each floor also hears the other
// floor's APs through the slab, 15 dB weaker.
class WifiLocateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SyntheticWorld f0 = EightApWorld(0x100), f1 = EightApWorld(0x200);
    for (SyntheticAp& ap : f1.aps) {  // Different layout upstairs.
      ap.x = 60.0 - ap.x;
      ap.y = std::fmod(ap.y + 17.0, 40.0);
    }
    f0.shadow_sigma_db = f1.shadow_sigma_db = 2.0;
    floors_[0] = f0;
    floors_[1] = f1;
    for (int f = 0; f < 2; ++f) {
      for (SyntheticAp ap : floors_[1 - f].aps) {
        ap.attenuation_db = 15.0;
        floors_[f].aps.push_back(ap);
      }
    }
    std::mt19937 rng(31);
    std::vector<Fingerprint> fps = floors_[0].Survey(0, 2.0, 0.5, &rng);
    const std::vector<Fingerprint> up = floors_[1].Survey(1, 2.0, 0.5, &rng);
    fps.insert(fps.end(), up.begin(), up.end());
    std::string why;
    ASSERT_TRUE(WifiModel::Build({{0, "F1", 60, 40}, {1, "F2", 60, 40}}, fps,
                                 {}, &model_, &why))
        << why;
  }
  SyntheticWorld floors_[2];
  WifiModel model_;
};

TEST_F(WifiLocateTest, ClassifiesTheFloor) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(32);
  std::uniform_real_distribution<double> ux(1, 59), uy(1, 39);
  int right = 0, n = 0;
  for (int k = 0; k < 100; ++k) {
    const int floor = k % 2;
    const WifiScan scan = floors_[floor].Sample(ux(rng), uy(rng), 0.0, &rng);
    const std::vector<double> p = ClassifyFloor(lik, scan, 0.0);
    ASSERT_EQ(p.size(), 2u);
    EXPECT_NEAR(p[0] + p[1], 1.0, 1e-9);
    right += (p[floor] > 0.5);
    ++n;
  }
  EXPECT_GT(static_cast<double>(right) / n, 0.95);
}

TEST_F(WifiLocateTest, LocatesFloorAndPosition) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(33);
  std::uniform_real_distribution<double> ux(3, 57), uy(3, 37);
  std::vector<double> errors;
  int floor_right = 0;
  double sigma_sum = 0.0;
  for (int k = 0; k < 60; ++k) {
    const int floor = k % 2;
    const double x = ux(rng), y = uy(rng);
    const WifiFix fix =
        Locate(lik, floors_[floor].Sample(x, y, 0.0, &rng), 0.0);
    ASSERT_TRUE(fix.valid);
    floor_right += fix.floor == floor;
    errors.push_back(std::hypot(fix.x_m - x, fix.y_m - y));
    sigma_sum += fix.sigma_m;
    EXPECT_TRUE(std::isfinite(fix.sigma_m));
    EXPECT_GE(fix.sigma_m, 1.0);
  }
  std::sort(errors.begin(), errors.end());
  double mean = 0.0;
  for (double e : errors) mean += e / errors.size();
  EXPECT_GE(floor_right, 57);
  EXPECT_LT(errors[errors.size() / 2], 3.0);
  EXPECT_LT(mean, 3.5);
  // The reported sigma is of the order of the error.
  EXPECT_GT(sigma_sum / errors.size(), 0.3 * mean);
  EXPECT_LT(sigma_sum / errors.size(), 4.0 * mean);
}

TEST_F(WifiLocateTest, LocateEachFloorMatchesTheSeparateCalls) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(34);
  std::uniform_real_distribution<double> ux(1, 59), uy(1, 39);
  int multi = 0;
  for (int k = 0; k < 40; ++k) {
    // Near the slab's leak (weak own-floor APs) some scans fit both floors.
    const WifiScan scan = floors_[k % 2].Sample(ux(rng), uy(rng), 0.0, &rng);
    const std::vector<double> p = ClassifyFloor(lik, scan, 0.0);
    const std::vector<WifiFix> fixes = LocateEachFloor(lik, scan, 0.0, 1e-6);
    size_t expected = 0;
    for (int f = 0; f < 2; ++f) expected += p[f] >= 1e-6;
    ASSERT_EQ(fixes.size(), expected);
    multi += fixes.size() > 1;
    for (const WifiFix& fix : fixes) {
      const WifiFix one = LocateOnFloor(lik, scan, fix.floor, 0.0);
      EXPECT_EQ(fix.x_m, one.x_m);
      EXPECT_EQ(fix.y_m, one.y_m);
      EXPECT_EQ(fix.sigma_m, one.sigma_m);
      EXPECT_EQ(fix.log_likelihood, one.log_likelihood);
      EXPECT_EQ(fix.floor_probabilities, p);
    }
  }
  EXPECT_GT(multi, 0) << "no scan was ambiguous enough to exercise two floors";
}

TEST_F(WifiLocateTest, ThePrescreenKeepsTheFloorAndTheFix) {
  const WifiLikelihood lik(&model_);
  WifiLocateOptions full, pre;
  full.prescreen_step_factor = 0.0;
  pre.prescreen_step_factor = 3.0;
  pre.focus_radius_m = 0.0;  // the prescreen alone (the focus: the next test)
  std::mt19937 rng(36);
  std::uniform_real_distribution<double> ux(1, 59), uy(1, 39);
  int same_floor = 0, n = 0;
  for (int k = 0; k < 60; ++k) {
    const WifiScan scan = floors_[k % 2].Sample(ux(rng), uy(rng), 0.0, &rng);
    const WifiFix a = Locate(lik, scan, 0.0, full), b = Locate(lik, scan, 0.0, pre);
    ASSERT_TRUE(a.valid && b.valid);
    ++n;
    if (a.floor != b.floor) continue;
    ++same_floor;
    // Same floor: the same coarse search, so the same fix.
    EXPECT_EQ(a.x_m, b.x_m);
    EXPECT_EQ(a.y_m, b.y_m);
  }
  EXPECT_GE(same_floor, n - 1);
}

// The focused coarse search looks near the prescreen's best points only: on
// these clean synthetic scans it finds the floor and, within a grid step or
// two, the fix of the whole-floor search, and it is no worse on average.
TEST_F(WifiLocateTest, TheFocusedSearchFindsTheWholeFloorFix) {
  const WifiLikelihood lik(&model_);
  WifiLocateOptions whole, focused;
  whole.focus_radius_m = 0.0;
  ASSERT_GT(focused.focus_radius_m, 0.0);
  std::mt19937 rng(37);
  std::uniform_real_distribution<double> ux(1, 59), uy(1, 39);
  int same_floor = 0, near = 0, n = 0;
  double err_whole = 0, err_focused = 0;
  for (int k = 0; k < 60; ++k) {
    const double x = ux(rng), y = uy(rng);
    const WifiScan scan = floors_[k % 2].Sample(x, y, 0.0, &rng);
    const WifiFix a = Locate(lik, scan, 0.0, whole), b = Locate(lik, scan, 0.0, focused);
    ASSERT_TRUE(a.valid && b.valid);
    ++n;
    if (a.floor != b.floor) continue;
    ++same_floor;
    near += std::hypot(a.x_m - b.x_m, a.y_m - b.y_m) <= 2 * whole.coarse_step_m;
    err_whole += std::hypot(a.x_m - x, a.y_m - y);
    err_focused += std::hypot(b.x_m - x, b.y_m - y);
  }
  EXPECT_GE(same_floor, n - 1);
  EXPECT_GE(near, same_floor * 9 / 10);
  EXPECT_LE(err_focused, err_whole * 1.1);
}

TEST_F(WifiLocateTest, BatchLikelihoodIsBitForBitTheOnePointOne) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(35);
  std::uniform_real_distribution<double> ux(-5, 65), uy(-5, 45);  // also off the map
  const WifiScan scan = floors_[1].Sample(20, 30, 0.0, &rng);
  for (int floor = 0; floor < 2; ++floor) {
    const PreparedScan prepared = lik.Prepare(scan, floor, 1.5);
    std::vector<double> xs, ys, batch;
    for (int i = 0; i < 500; ++i) {
      xs.push_back(ux(rng));
      ys.push_back(uy(rng));
    }
    xs.push_back(std::nan(""));
    ys.push_back(3.0);
    lik.LogProbabilities(prepared, xs, ys, &batch);
    ASSERT_EQ(batch.size(), xs.size());
    for (size_t i = 0; i < xs.size(); ++i) {
      EXPECT_EQ(batch[i], lik.LogProbabilityAt(prepared, xs[i], ys[i])) << i;
    }
  }
}

TEST_F(WifiLocateTest, EmptyOrUnknownScansGiveNoFix) {
  const WifiLikelihood lik(&model_);
  WifiScan unknown;
  unknown.entries.push_back({0xdeadbeef, -50.0f, 2412, 0});
  for (const WifiScan& scan : {WifiScan{}, unknown}) {
    const WifiFix fix = Locate(lik, scan, 0.0);
    EXPECT_FALSE(fix.valid);
    ASSERT_EQ(fix.floor_probabilities.size(), 2u);
    for (double p : fix.floor_probabilities) EXPECT_EQ(p, 0.0);
    for (double p : ClassifyFloor(lik, scan, 0.0)) EXPECT_EQ(p, 0.0);
    EXPECT_FALSE(LocateOnFloor(lik, scan, 0, 0.0).valid);
  }
  EXPECT_FALSE(LocateOnFloor(lik, unknown, 5, 0.0).valid);
}

}  // namespace
}  // namespace xins::engine
