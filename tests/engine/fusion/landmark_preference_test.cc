// Tests for engine/src/fusion/landmark_preference.cc (XINS Algorithm 2's
// p = 100% for particles in a WiFi-supported landmark), with a stub X signal.
#include "xins/engine/fusion/landmark_preference.h"

#include <memory>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

// log L = -|P - peak|^2 / 2 on every floor.
class PeakAt : public XSignalLikelihood {
 public:
  explicit PeakAt(Vec2 peak) : peak_(peak) {}
  double LogLikelihood(int, double x, double y) const override {
    return -0.5 * (Vec2(x, y) - peak_).squaredNorm();
  }

 private:
  Vec2 peak_;
};

std::shared_ptr<const Venue> VenueWithJunction() {
  std::vector<Floor> floors(2);
  floors[0].name = "F1";
  floors[1].name = "F2";
  Landmark j;
  j.id = "j";
  j.kind = LandmarkKind::kAisleJunction;
  j.area.outer = {Vec2(20, 0), Vec2(24, 0), Vec2(24, 4), Vec2(20, 4)};
  std::string why;
  EXPECT_TRUE(LandmarkIndex::Build({j}, {}, &floors[0].landmarks, &why)) << why;
  return std::make_shared<const Venue>("v", 1, std::move(floors));
}

TEST(LandmarkPreferenceTest, ParticlesInASupportedLandmarkGetTheBestValue) {
  const auto venue = VenueWithJunction();
  // The WiFi peaks 2 m from the junction's edge (supported: within 3 m); a particle inside it
  // at (23, 2) is 5 m from the peak, one outside at (14, 2) 4 m from it.
  const PeakAt wifi(Vec2(18, 2));
  const LandmarkPreference pref(&wifi, venue.get());
  const std::vector<int> floor = {0, 0, 0, 1};
  const std::vector<double> x = {18, 23, 14, 23}, y = {2, 2, 2, 2};
  std::vector<double> raw, out;
  wifi.LogLikelihoods(floor, x, y, &raw);
  pref.LogLikelihoods(floor, x, y, &out);
  ASSERT_EQ(out.size(), 4u);
  EXPECT_EQ(out[0], raw[0]);  // The best, outside the junction.
  EXPECT_EQ(out[1], raw[0]);  // In the junction: promoted to the best.
  EXPECT_LT(raw[1], raw[0] - 10);
  EXPECT_EQ(out[2], raw[2]);  // Outside: unchanged.
  EXPECT_EQ(out[3], raw[3]);  // Same place on a floor without landmarks: unchanged.
  EXPECT_EQ(pref.LogLikelihood(0, 23, 2), wifi.LogLikelihood(0, 23, 2));
}

TEST(LandmarkPreferenceTest, ALandmarkTheWifiDoesNotSupportGetsNothing) {
  const auto venue = VenueWithJunction();
  // The peak is 10 m from the junction, and nothing near it comes within exp(-x) >= 0.2 of
  // the best: the particle inside keeps its own (low) value.
  const PeakAt wifi(Vec2(10, 2));
  const LandmarkPreference pref(&wifi, venue.get());
  const std::vector<int> floor = {0, 0, 0};
  const std::vector<double> x = {10, 11, 22}, y = {2, 2, 2};
  std::vector<double> raw, out;
  wifi.LogLikelihoods(floor, x, y, &raw);
  pref.LogLikelihoods(floor, x, y, &out);
  EXPECT_EQ(out, raw);
}

}  // namespace
}  // namespace xins::engine
