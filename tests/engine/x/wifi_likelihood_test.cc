// Tests for engine/src/x/wifi_likelihood.cc (XINS Algorithm 2) on a seeded
// synthetic path-loss world with known truth.
#include "xins/engine/x/wifi_likelihood.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "gtest/gtest.h"
#include "synthetic_wifi.h"
#include "xins/engine/x/wifi_model.h"

namespace xins::engine {
namespace {

using testing::EightApWorld;
using testing::SyntheticWorld;

class WifiLikelihoodTest : public ::testing::Test {
 protected:
  void SetUp() override {
    world_ = EightApWorld();
    // 2 dB shadowing: a single scan then pins the position to ~2-3 m (with
    // 4 dB even the true generator's likelihood is off by ~3-4 m).
    world_.shadow_sigma_db = 2.0;
    std::mt19937 rng(11);
    WifiFloorSpec f{0, "F1", world_.width, world_.height};
    std::string why;
    ASSERT_TRUE(WifiModel::Build({f}, world_.Survey(0, 2.0, 0.5, &rng), {},
                                 &model_, &why))
        << why;
  }

  // Grid argmax (1 m) of the tempered log-likelihood.
  void Argmax(const WifiLikelihood& lik, const PreparedScan& p, double* bx,
              double* by) const {
    double best = -1e300;
    for (double y = 0.5; y < world_.height; y += 1.0) {
      for (double x = 0.5; x < world_.width; x += 1.0) {
        const double ll = lik.LogProbabilityAt(p, x, y);
        if (ll > best) {
          best = ll;
          *bx = x;
          *by = y;
        }
      }
    }
  }

  // The fixture's survey on a 0.3 m grid (a cell size that does not divide 1 m).
  void BuildFineModel(std::mt19937* rng, WifiModel* out) const {
    WifiModelOptions fine;
    fine.cell_size_m = 0.3;
    std::string why;
    ASSERT_TRUE(WifiModel::Build({{0, "F1", world_.width, world_.height}},
                                 world_.Survey(0, 2.0, 0.5, rng), fine, out, &why))
        << why;
  }

  SyntheticWorld world_;
  WifiModel model_;
};

TEST_F(WifiLikelihoodTest, PeaksNearTheTruePosition) {
  for (auto density : {WifiLikelihoodOptions::Density::kStudentT,
                       WifiLikelihoodOptions::Density::kGaussian}) {
    WifiLikelihoodOptions o;
    o.density = density;
    const WifiLikelihood lik(&model_, o);
    std::mt19937 rng(12);
    std::uniform_real_distribution<double> ux(3.0, world_.width - 3.0);
    std::uniform_real_distribution<double> uy(3.0, world_.height - 3.0);
    std::vector<double> errors;
    for (int k = 0; k < 40; ++k) {
      const double x = ux(rng), y = uy(rng);
      const PreparedScan p =
          lik.Prepare(world_.Sample(x, y, 0.0, &rng), 0, 0.0);
      double bx = -1, by = -1;
      Argmax(lik, p, &bx, &by);
      errors.push_back(std::hypot(bx - x, by - y));
    }
    std::sort(errors.begin(), errors.end());
    const double median = errors[errors.size() / 2];
    double mean = 0.0;
    for (double e : errors) mean += e / errors.size();
    EXPECT_LT(median, 3.0) << static_cast<int>(density);
    EXPECT_LT(mean, 3.5) << static_cast<int>(density);
  }
}

TEST_F(WifiLikelihoodTest, UnknownApsDoNotChangeTheResult) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(13);
  const WifiScan scan = world_.Sample(20.0, 15.0, 0.0, &rng);
  WifiScan noisy = scan;
  for (int k = 0; k < 20; ++k) {
    noisy.entries.push_back({0xabcdef000000ull + k, -40.0f - k, 5180, 0});
  }
  const PreparedScan a = lik.Prepare(scan, 0, 0.0);
  const PreparedScan b = lik.Prepare(noisy, 0, 0.0);
  EXPECT_EQ(a.n_terms, b.n_terms);
  for (double y = 1; y < world_.height; y += 4.3) {
    for (double x = 1; x < world_.width; x += 3.9) {
      EXPECT_EQ(lik.LogProbabilityAt(a, x, y), lik.LogProbabilityAt(b, x, y));
    }
  }
}

TEST_F(WifiLikelihoodTest, EmptyScansAndBadPositionsStayFinite) {
  const WifiLikelihood lik(&model_);
  const PreparedScan empty = lik.Prepare(WifiScan{}, 0, 0.0);
  EXPECT_EQ(empty.n_terms, 0);
  EXPECT_EQ(lik.LogProbabilityAt(empty, 10, 10), 0.0);
  EXPECT_EQ(lik.GetWiFiProbabilityAt(0, 10, 10, WifiScan{}, 0.0), 1.0);
  std::mt19937 rng(14);
  const PreparedScan p = lik.Prepare(world_.Sample(10, 10, 0.0, &rng), 0, 0.0);
  for (double v : {std::nan(""), 1e300, -1e300, -5.0, 1e9}) {
    EXPECT_TRUE(std::isfinite(lik.LogProbabilityAt(p, v, 10))) << v;
    EXPECT_TRUE(std::isfinite(lik.LogProbabilityAt(p, 10, v))) << v;
  }
  const PreparedScan bad_floor =
      lik.Prepare(world_.Sample(10, 10, 0, &rng), 7, 0);
  EXPECT_EQ(lik.LogProbabilityAt(bad_floor, 10, 10), 0.0);
  WifiScan nan_scan;
  nan_scan.entries.push_back({world_.aps[0].id, std::nanf(""), 2412, 0});
  EXPECT_EQ(lik.Prepare(nan_scan, 0, 0.0).n_terms, 0);
}

TEST_F(WifiLikelihoodTest, TemperingScalesButKeepsTheArgmax) {
  WifiLikelihoodOptions raw;
  raw.normalize_by_ap_count = false;
  WifiLikelihoodOptions tempered;
  tempered.effective_aps = 2.0;
  const WifiLikelihood a(&model_, raw), b(&model_, tempered);
  std::mt19937 rng(15);
  const WifiScan scan = world_.Sample(30, 20, 0.0, &rng);
  const PreparedScan pa = a.Prepare(scan, 0, 0.0), pb = b.Prepare(scan, 0, 0.0);
  ASSERT_GT(pa.n_terms, 2);
  EXPECT_DOUBLE_EQ(pb.scale, 2.0 / pa.n_terms);
  const double da =
      a.LogProbabilityAt(pa, 30, 20) - a.LogProbabilityAt(pa, 10, 35);
  const double db =
      b.LogProbabilityAt(pb, 30, 20) - b.LogProbabilityAt(pb, 10, 35);
  EXPECT_GT(da, 0.0);
  EXPECT_NEAR(db, da * pb.scale, 1e-9 * std::abs(da));
  double ax, ay, bx, by;
  Argmax(a, pa, &ax, &ay);
  Argmax(b, pb, &bx, &by);
  EXPECT_EQ(ax, bx);
  EXPECT_EQ(ay, by);
}

TEST_F(WifiLikelihoodTest, MissingStrongApsAreEvidence) {
  WifiLikelihoodOptions with, without;
  without.use_missed_aps = false;
  const WifiLikelihood a(&model_, with), b(&model_, without);
  // Only the AP at (5, 5) heard at -75 dBm (about 10 m away): on its own
  // this fits a ring around it; the missing APs rule out places where
  // another AP would be strong, e.g. (30, 6) right under AP 2.
  WifiScan scan;
  scan.entries.push_back({world_.aps[0].id, -75.0f, 2412, 0});
  const PreparedScan pa = a.Prepare(scan, 0, 0.0), pb = b.Prepare(scan, 0, 0.0);
  const double at_ap2 = a.RawLogProbabilityAt(pa, 30.0, 6.0) -
                        b.RawLogProbabilityAt(pb, 30.0, 6.0);
  EXPECT_LT(at_ap2, std::log(0.2));
}

// The missed-AP term, written out the slow way (the file comment of
// wifi_likelihood.h): every AP of the floor that the scan did not hear and
// whose nearest cell is stored with p_heard >= 0.5 and mean >= -80 dBm costs
// log max(1 - p_heard, 0.05). The likelihood gets it from the model's per-cell
// sum minus the heard APs' share; both must agree at every point.
TEST_F(WifiLikelihoodTest, MissedApTermMatchesTheDefinition) {
  WifiLikelihoodOptions with, without;
  without.use_missed_aps = false;
  const WifiLikelihood a(&model_, with), b(&model_, without);
  std::mt19937 rng(21);
  int points_with_penalty = 0;
  for (int k = 0; k < 6; ++k) {
    WifiScan scan = world_.Sample(6.0 + 7.0 * k, 8.0 + 4.0 * k, 0.0, &rng);
    // Hear only half the APs, so that both heard and missed ones are strong.
    scan.entries.resize(scan.entries.size() / 2);
    const PreparedScan pa = a.Prepare(scan, 0, 0.0), pb = b.Prepare(scan, 0, 0.0);
    std::vector<double> xs, ys, batch;
    for (double y = -1.5; y < world_.height + 2; y += 1.3) {
      for (double x = -1.5; x < world_.width + 2; x += 1.7) {
        double expected = 0.0;
        for (int ap = 0; ap < model_.num_aps(0); ++ap) {
          if (pa.heard_mask[ap]) continue;
          WifiModel::Cell c;
          if (!model_.Lookup(0, ap, x, y, false, &c)) continue;
          if (c.p_heard < 0.5f || c.mean_dbm < -80.0f) continue;
          expected += std::log(std::max(1.0 - c.p_heard, 0.05));
        }
        points_with_penalty += expected < 0.0;
        const double got = a.RawLogProbabilityAt(pa, x, y) - b.RawLogProbabilityAt(pb, x, y);
        EXPECT_NEAR(got, expected, 1e-4) << "at " << x << ", " << y;
        xs.push_back(x);
        ys.push_back(y);
      }
    }
    a.LogProbabilities(pa, xs, ys, &batch);
    for (size_t i = 0; i < xs.size(); ++i) {
      EXPECT_EQ(batch[i], a.LogProbabilityAt(pa, xs[i], ys[i]));
    }
  }
  EXPECT_GT(points_with_penalty, 100);
}

// One heard AP, written out: log max(p, p_min) + the Student-t log density of
// the residual (with std::log1p), floored at min_term_log, plus the missed
// APs. The likelihood's table and series shortcuts must give the same values.
TEST_F(WifiLikelihoodTest, HeardTermMatchesTheFormula) {
  WifiLikelihoodOptions o;
  o.use_missed_aps = false;
  o.normalize_by_ap_count = false;
  const WifiLikelihood lik(&model_, o);
  const double nu = o.student_nu;
  const double norm = std::lgamma(0.5 * (nu + 1)) - std::lgamma(0.5 * nu) - 0.5 * std::log(nu * M_PI);
  int stored = 0;
  for (float rssi = -99.0f; rssi <= -20.0f; rssi += 3.7f) {
    WifiScan scan;
    scan.entries.push_back({world_.aps[3].id, rssi, 2412, 0});
    const PreparedScan p = lik.Prepare(scan, 0, 0.0);
    ASSERT_EQ(p.heard.size(), 1u);
    for (double y = 0.5; y < world_.height; y += 2.9) {
      for (double x = 0.5; x < world_.width; x += 3.3) {
        WifiModel::Cell c;
        stored += model_.Lookup(0, p.heard[0].ap, x, y, false, &c);
        const double z = (static_cast<double>(rssi) - c.mean_dbm) / c.sigma_db;
        const double t = std::log(std::max<double>(c.p_heard, o.min_p_heard)) + norm -
                         std::log(c.sigma_db) - 0.5 * (nu + 1) * std::log1p(z * z / nu);
        EXPECT_NEAR(lik.RawLogProbabilityAt(p, x, y), std::max(t, o.min_term_log), 1e-6)
            << x << ", " << y << " rssi " << rssi;
      }
    }
  }
  EXPECT_GT(stored, 100);
}

TEST_F(WifiLikelihoodTest, TransitPossibilityFollowsAlgorithm2) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(16);
  const PreparedScan sa = lik.Prepare(world_.Sample(20, 20, 0, &rng), 0, 0.0);
  const PreparedScan sb = lik.Prepare(world_.Sample(21, 20, 0, &rng), 0, 0.0);
  const double la = lik.LogProbabilityAt(sa, 20, 20);
  const double lb = lik.LogProbabilityAt(sb, 21, 20);
  EXPECT_DOUBLE_EQ(
      lik.LogWiFiTransitPossibility(20, 20, &sa, false, 21, 20, &sb, false),
      la + lb);
  // A point covered by a landmark contributes p = 100 %.
  EXPECT_DOUBLE_EQ(
      lik.LogWiFiTransitPossibility(20, 20, &sa, true, 21, 20, &sb, false), lb);
  EXPECT_DOUBLE_EQ(
      lik.LogWiFiTransitPossibility(20, 20, &sa, false, 21, 20, &sb, true), la);
  EXPECT_EQ(lik.GetWiFiTransitPossibility(20, 20, &sa, true, 21, 20, &sb, true),
            1.0);
  EXPECT_EQ(lik.GetWiFiTransitPossibility(20, 20, nullptr, false, 21, 20,
                                          nullptr, false),
            1.0);
  EXPECT_NEAR(
      lik.GetWiFiTransitPossibility(20, 20, &sa, false, 21, 20, &sb, false),
      std::exp(la) * std::exp(lb), 1e-12 * std::exp(la + lb) + 1e-300);
}

// LogProbabilities shares one evaluation between the points of a cell (nearest-cell lookups);
// every value must still be bit-for-bit the one-point call's, for a tight cloud (dozens of points
// per cell), points on cell edges, all over the floor (inside and outside the APs' supports),
// off the grid and not finite, on 1 m and 0.3 m grids, with
// bilinear lookups (no sharing), and for the batch terms' other paths (wifi_terms.h): the
// Gaussian density, a Student nu without a kernel table (below 1), and residuals beyond the
// table (a device offset of -150 dB puts every heard RSSI far above the maps).
TEST_F(WifiLikelihoodTest, BatchOverACloudEqualsOnePointCalls) {
  std::mt19937 rng(23);
  WifiModel fine_model;
  ASSERT_NO_FATAL_FAILURE(BuildFineModel(&rng, &fine_model));
  std::normal_distribution<double> spread(0.0, 1.0);
  std::vector<double> xs, ys;
  for (int i = 0; i < 3000; ++i) {
    xs.push_back(25.0 + spread(rng));
    ys.push_back(15.0 + spread(rng));
  }
  for (int k = 0; k < 40; ++k) {  // cell edges of both grids
    xs.push_back(0.3 * k);
    ys.push_back(1.0 * k / 2);
  }
  for (double y = 0.7; y < world_.height; y += 2.5) {  // the whole floor: outside APs' supports
    for (double x = 0.7; x < world_.width; x += 2.5) {
      xs.push_back(x);
      ys.push_back(y);
    }
  }
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  for (auto [x, y] : std::vector<std::pair<double, double>>{
           {-3, 2}, {world_.width + 5, 10}, {10, -0.01}, {10, world_.height}, {nan, 3}, {inf, 3},
           {3, -inf}, {1e300, 1e300}}) {
    xs.push_back(x);
    ys.push_back(y);
  }
  WifiLikelihoodOptions bilinear, gaussian, no_table;
  bilinear.bilinear = true;
  gaussian.density = WifiLikelihoodOptions::Density::kGaussian;
  no_table.student_nu = 0.5;
  const WifiScan scan = world_.Sample(25, 15, 0.0, &rng);
  int checked = 0;
  for (const WifiModel* model : {&model_, &fine_model}) {
    for (const WifiLikelihoodOptions& o : {WifiLikelihoodOptions(), bilinear, gaussian, no_table}) {
      for (double offset_db : {0.0, -150.0}) {
        const WifiLikelihood lik(model, o);
        const PreparedScan p = lik.Prepare(scan, 0, offset_db);
        ASSERT_GT(p.n_terms, 3);
        std::vector<double> batch;
        lik.LogProbabilities(p, xs, ys, &batch);
        ASSERT_EQ(batch.size(), xs.size());
        for (size_t i = 0; i < xs.size(); ++i) {
          ASSERT_EQ(batch[i], lik.LogProbabilityAt(p, xs[i], ys[i]))
              << xs[i] << ", " << ys[i] << " offset " << offset_db;
          ++checked;
        }
      }
    }
  }
  EXPECT_EQ(checked, 16 * static_cast<int>(xs.size()));
}

// The WiFi search's coarse grids read the heat maps from the model's lattice copies
// (WifiModel::LatticeOf); the values must be bit-for-bit LogProbabilities' at the same points,
// for lattice steps that do and do not divide the cell size, on 1 m and 0.3 m grids.
TEST_F(WifiLikelihoodTest, LatticeValuesEqualTheLookups) {
  std::mt19937 rng(29);
  WifiModel fine_model;
  ASSERT_NO_FATAL_FAILURE(BuildFineModel(&rng, &fine_model));
  const WifiScan scan = world_.Sample(20, 12, 0.0, &rng);
  const size_t bytes_before = model_.MemoryBytes();
  int checked = 0, stored = 0;
  for (const WifiModel* model : {&model_, &fine_model}) {
    const WifiLikelihood lik(model);
    const PreparedScan p = lik.Prepare(scan, 0, 0.0);
    ASSERT_GT(p.n_terms, 3);
    for (double step : {3.0, 9.0, 2.7, 0.5}) {
      const WifiModel::Lattice* lattice = model->LatticeOf(step);
      ASSERT_NE(lattice, nullptr);
      EXPECT_EQ(model->LatticeOf(step), lattice);  // built once
      std::vector<int> is, js;
      std::vector<double> xs, ys;
      for (int j = -1; (j + 0.5) * step < world_.height + step; ++j) {
        for (int i = -1; (i + 0.5) * step < world_.width + step; ++i) {
          is.push_back(i);
          js.push_back(j);
          xs.push_back((i + 0.5) * step);
          ys.push_back((j + 0.5) * step);
          for (int ap = 0; ap < model->num_aps(0); ++ap) {
            uint32_t packed = 0;
            const bool in = model->LookupPacked(0, ap, xs.back(), ys.back(), &packed);
            ASSERT_EQ(lattice->At(0, ap, i, j), in ? packed : 0u) << step << " " << i << "," << j;
            stored += in;
          }
        }
      }
      std::vector<double> from_lattice, from_lookups;
      lik.LatticeLogProbabilities(p, *lattice, is, js, &from_lattice);
      lik.LogProbabilities(p, xs, ys, &from_lookups, /*nearest_cell=*/true);
      ASSERT_EQ(from_lattice.size(), xs.size());
      for (size_t k = 0; k < xs.size(); ++k) {
        ASSERT_EQ(from_lattice[k], from_lookups[k]) << step << ": " << xs[k] << ", " << ys[k];
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 1000);
  EXPECT_GT(stored, 1000);
  EXPECT_GT(model_.MemoryBytes(), bytes_before);  // the lattices count
  for (int k = 0; k < WifiModel::kMaxLattices; ++k) model_.LatticeOf(100.0 + k);
  EXPECT_EQ(model_.LatticeOf(500.0), nullptr);  // bounded: the caller falls back to lookups
  EXPECT_EQ(model_.LatticeOf(-1.0), nullptr);
}

TEST_F(WifiLikelihoodTest, OffsetIsRemovedBeforeComparing) {
  const WifiLikelihood lik(&model_);
  std::mt19937 rng(17);
  const WifiScan plain = world_.Sample(25, 15, 0.0, &rng);
  WifiScan shifted = plain;
  for (WifiEntry& e : shifted.entries) e.rssi_dbm += 6.0f;
  const PreparedScan a = lik.Prepare(plain, 0, 0.0);
  const PreparedScan b = lik.Prepare(shifted, 0, 6.0);
  const PreparedScan c = lik.Prepare(shifted, 0, 0.0);
  EXPECT_NEAR(lik.LogProbabilityAt(a, 25, 15), lik.LogProbabilityAt(b, 25, 15),
              1e-4);
  EXPECT_GT(lik.RawLogProbabilityAt(b, 25, 15),
            lik.RawLogProbabilityAt(c, 25, 15));
}

}  // namespace
}  // namespace xins::engine
