// Tests for engine/src/x/x_signal.cc: GPS and peer-fix likelihoods.
#include "xins/engine/x/x_signal.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "synthetic_wifi.h"

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(XSignalTest, GeoreferenceMapsMetersAndRotation) {
  Georeference geo;
  geo.origin_lat_deg = 30.0;
  geo.origin_lon_deg = 120.0;
  geo.origin_x_m = 100.0;
  geo.origin_y_m = 50.0;
  ASSERT_TRUE(geo.IsValid(nullptr));
  double x, y;
  // 0.001 degree of latitude is 111.2 m north.
  geo.ToLocal(30.001, 120.0, &x, &y);
  EXPECT_NEAR(x, 100.0, 1e-6);
  EXPECT_NEAR(y, 50.0 + 111.195, 0.01);
  // 0.001 degree of longitude at 30 N is 96.3 m east.
  geo.ToLocal(30.0, 120.001, &x, &y);
  EXPECT_NEAR(x, 100.0 + 96.297, 0.01);
  // Floor x axis pointing north (rotation +90 degrees): north becomes +x.
  geo.rotation_rad = kPi / 2;
  geo.ToLocal(30.001, 120.0, &x, &y);
  EXPECT_NEAR(x, 100.0 + 111.195, 0.01);
  EXPECT_NEAR(y, 50.0, 1e-6);
  geo.origin_lat_deg = 91.0;
  std::string why;
  EXPECT_FALSE(geo.IsValid(&why));
}

TEST(XSignalTest, GpsLikelihoodIsGaussianWithTheReportedAccuracy) {
  Georeference geo;
  geo.origin_lat_deg = 30.0;
  geo.origin_lon_deg = 120.0;
  const GpsFix fix{30.0001, 120.0, 8.0};  // 11.1 m north of the origin.
  const GpsFixLikelihood gps(geo, fix);
  EXPECT_NEAR(gps.y(), 11.12, 0.01);
  EXPECT_EQ(gps.sigma(), 8.0);
  const double at = gps.LogLikelihood(0, gps.x(), gps.y());
  EXPECT_NEAR(at, -std::log(2 * kPi * 64.0), 1e-9);
  // One sigma away: exp(-1/2) relative; same on every floor.
  EXPECT_NEAR(gps.LogLikelihood(3, gps.x() + 8.0, gps.y()) - at, -0.5, 1e-9);
  // Accuracy below the floor is clamped; NaN too.
  EXPECT_EQ(GpsFixLikelihood(geo, {30, 120, 0.5}, 3.0).sigma(), 3.0);
  EXPECT_EQ(GpsFixLikelihood(geo, {30, 120, std::nan("")}, 3.0).sigma(), 3.0);
}

TEST(XSignalTest, PeerLikelihoodCombinesSigmasAndFloors) {
  PeerFix peer;
  peer.floor = 1;
  peer.x_m = 10.0;
  peer.y_m = 20.0;
  peer.sigma_m = 3.0;
  peer.distance_m = 5.0;
  peer.distance_sigma_m = 4.0;  // sqrt(9 + 16) = 5 m combined.
  const PeerFixLikelihood lik(peer, 0.0, 0.01);
  const double ring = lik.LogLikelihood(1, 15.0, 20.0);
  EXPECT_NEAR(ring, -std::log(std::sqrt(2 * kPi) * 5.0), 1e-9);
  EXPECT_NEAR(lik.LogLikelihood(1, 10.0, 20.0) - ring, -0.5, 1e-9);  // 1 sigma.
  EXPECT_NEAR(lik.LogLikelihood(0, 15.0, 20.0) - ring, std::log(0.01), 1e-9);
  // Through the interface.
  std::vector<std::unique_ptr<XSignalLikelihood>> signals;
  signals.push_back(std::make_unique<PeerFixLikelihood>(peer));
  EXPECT_TRUE(std::isfinite(signals[0]->LogLikelihood(1, std::nan(""), 0)));
}

// The particle filter weighs a whole cloud in one call; it must give exactly
// what particle-by-particle calls give (determinism, issue 5), including for
// floors the model does not have and non-finite positions.
TEST(XSignalTest, WifiCloudLikelihoodsEqualOnePointCalls) {
  const testing::SyntheticWorld world = testing::EightApWorld();
  const std::shared_ptr<WifiModel> model = testing::SurveyedOneFloorModel(world, 3);
  ASSERT_NE(model, nullptr);
  const WifiLikelihood lik(model.get());
  std::mt19937 rng(5);
  const WifiScanLikelihood scan(&lik, world.Sample(20, 15, 0, &rng), 0.0);
  std::uniform_real_distribution<double> ux(-5, 65), uy(-5, 45);
  std::vector<int> floor;
  std::vector<double> x, y, out;
  for (int i = 0; i < 500; ++i) {
    floor.push_back(i % 17 == 0 ? 1 : (i % 23 == 0 ? -1 : 0));
    x.push_back(i % 31 == 0 ? std::nan("") : ux(rng));
    y.push_back(uy(rng));
  }
  scan.LogLikelihoods(floor, x, y, &out);
  ASSERT_EQ(out.size(), x.size());
  int informative = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(out[i], scan.LogLikelihood(floor[i], x[i], y[i])) << i;
    EXPECT_TRUE(std::isfinite(out[i]));
    informative += out[i] != 0.0;
  }
  EXPECT_GT(informative, 400);
}

// Coverage flattening (x_signal.h): surveyed only west of x = 30 m, a scan heard in the
// unsurveyed east. Raw, every eastern particle trails the western ones by far (the prior's
// "weak, rarely heard" pull); flattened, an unsurveyed particle sits `margin` below the
// cloud's best and a surveyed one keeps most of its value, exactly as the formula says.
TEST(XSignalTest, CoverageFlatteningLetsUnsurveyedParticlesBe) {
  const testing::SyntheticWorld world = testing::EightApWorld();
  std::mt19937 rng(11);
  std::vector<Fingerprint> west;
  for (const Fingerprint& fp : world.Survey(0, 2.0, 0.5, &rng)) {
    if (fp.x_m < 30.0) west.push_back(fp);
  }
  auto model = std::make_shared<WifiModel>();
  std::string why;
  ASSERT_TRUE(WifiModel::Build({{0, "F1", 60, 40}}, west, {}, model.get(), &why)) << why;
  const WifiLikelihood lik(model.get());
  const WifiScan heard = world.Sample(50, 20, 0, &rng);
  const WifiScanLikelihood raw(&lik, heard, 0.0);
  const CoverageFlattening flat{2.0, 3.0};
  ASSERT_TRUE(flat.IsValid(nullptr));
  const WifiScanLikelihood flattened(&lik, heard, 0.0, flat);
  std::vector<int> floor;
  std::vector<double> x, y, r, f;
  for (double px = 1; px < 60; px += 2) {
    for (double py = 1; py < 40; py += 2) {
      floor.push_back(0);
      x.push_back(px);
      y.push_back(py);
    }
  }
  raw.LogLikelihoods(floor, x, y, &r);
  flattened.LogLikelihoods(floor, x, y, &f);
  ASSERT_EQ(f.size(), x.size());
  const double best = *std::max_element(r.begin(), r.end());
  double best_east = -1e300, best_west = -1e300;
  int unsurveyed = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double w = model->CoverageAt(0, x[i], y[i]);
    const double c = w / (w + 2.0);
    EXPECT_NEAR(f[i], c * r[i] + (1 - c) * (best - 3.0), 1e-9) << x[i] << "," << y[i];
    EXPECT_EQ(r[i], raw.LogLikelihood(0, x[i], y[i]));
    EXPECT_EQ(flattened.LogLikelihood(0, x[i], y[i]), r[i]) << "one point: raw";
    if (x[i] > 40) {
      best_east = std::max(best_east, r[i]);
      if (w == 0.0) {
        ++unsurveyed;
        EXPECT_EQ(f[i], best - 3.0);
      }
    } else if (x[i] < 28) {
      best_west = std::max(best_west, r[i]);
    }
  }
  EXPECT_GT(unsurveyed, 50);
  EXPECT_LT(best_east, best_west - 6.0) << "raw, the survey's edge pulls";
  // Off (the default), and invalid settings, leave the values raw.
  for (const CoverageFlattening& bad : {CoverageFlattening{-1.0, 3.0},
                                        CoverageFlattening{2.0, std::nan("")}}) {
    EXPECT_FALSE(bad.IsValid(&why));
    std::vector<double> v;
    WifiScanLikelihood(&lik, heard, 0.0, bad).LogLikelihoods(floor, x, y, &v);
    EXPECT_EQ(v, r);
  }
}

}  // namespace
}  // namespace xins::engine
