// Tests for engine/src/x/wifi_model.cc on a seeded synthetic path-loss world
// (synthetic_wifi.h) with known truth.
#include "xins/engine/x/wifi_model.h"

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
using testing::SyntheticWorld;

std::vector<WifiFloorSpec> OneFloor(const SyntheticWorld& w) {
  WifiFloorSpec f;
  f.ordinal = 0;
  f.name = "F1";
  f.width_m = w.width;
  f.height_m = w.height;
  return {f};
}

WifiModel BuildOrDie(const SyntheticWorld& w,
                     const std::vector<Fingerprint>& fps,
                     const WifiModelOptions& o = {}) {
  WifiModel model;
  std::string why;
  EXPECT_TRUE(WifiModel::Build(OneFloor(w), fps, o, &model, &why)) << why;
  return model;
}

TEST(WifiModelTest, ReproducesTheGeneratorMeanWhereDataIsDense) {
  const SyntheticWorld world = EightApWorld();
  std::mt19937 rng(1);
  const WifiModel model = BuildOrDie(world, world.Survey(0, 2.0, 0.5, &rng));
  ASSERT_EQ(model.num_aps(0), 8);
  double sum_abs = 0.0;
  int n = 0, within3 = 0;
  for (const auto& ap : world.aps) {
    const int a = model.FindAp(0, ap.id);
    ASSERT_GE(a, 0);
    for (double y = 0.5; y < world.height; y += 1.0) {
      for (double x = 0.5; x < world.width; x += 1.0) {
        const double d = std::hypot(x - ap.x, y - ap.y);
        if (d < 4.0 || d > 20.0) continue;  // Dense, far above sensitivity.
        WifiModel::Cell c;
        ASSERT_TRUE(model.Lookup(0, a, x, y, false, &c));
        const double err = c.mean_dbm - world.MeanRssi(ap, x, y);
        sum_abs += std::abs(err);
        within3 += std::abs(err) <= 3.0;
        ++n;
      }
    }
  }
  ASSERT_GT(n, 1000);
  EXPECT_LT(sum_abs / n, 1.5);
  EXPECT_GT(static_cast<double>(within3) / n, 0.95);
}

TEST(WifiModelTest, SpreadTracksTheShadowingNoise) {
  const SyntheticWorld world = EightApWorld();
  std::mt19937 rng(2);
  const WifiModel model = BuildOrDie(world, world.Survey(0, 2.0, 0.5, &rng));
  const auto& ap = world.aps[3];
  WifiModel::Cell c;
  std::vector<double> sigmas;
  for (double x = ap.x + 5; x < ap.x + 15; x += 1.0) {
    ASSERT_TRUE(model.Lookup(0, model.FindAp(0, ap.id), x, ap.y, false, &c));
    sigmas.push_back(c.sigma_db);
  }
  std::sort(sigmas.begin(), sigmas.end());
  const double median = sigmas[sigmas.size() / 2];
  EXPECT_GT(median, 0.6 * world.shadow_sigma_db);
  EXPECT_LT(median, 1.6 * world.shadow_sigma_db);
}

TEST(WifiModelTest, HeardProbabilityFallsOffBeyondRange) {
  const SyntheticWorld world = EightApWorld();
  std::mt19937 rng(3);
  const WifiModel model = BuildOrDie(world, world.Survey(0, 2.0, 0.5, &rng));
  const auto& ap = world.aps[0];  // (5, 5).
  const int a = model.FindAp(0, ap.id);
  WifiModel::Cell c;
  model.Lookup(0, a, ap.x + 4, ap.y + 3, false, &c);
  EXPECT_GT(c.p_heard, 0.9);
  // Mean -105 dBm at 55 m: 3.75 sigma below sensitivity.
  model.Lookup(0, a, 58.0, 38.0, false, &c);
  EXPECT_LT(c.p_heard, 0.1);
  // Monotone on average along the diagonal.
  double last = 1.0;
  int decreases = 0, steps = 0;
  for (double t = 5.0; t < 50.0; t += 5.0) {
    model.Lookup(0, a, ap.x + t * 0.8, ap.y + t * 0.6, false, &c);
    decreases += c.p_heard <= last + 0.05;
    last = c.p_heard;
    ++steps;
  }
  EXPECT_EQ(decreases, steps);
}

TEST(WifiModelTest, KeepsOnlyApsWithEnoughFingerprintsAndStoresSupportOnly) {
  SyntheticWorld world = EightApWorld();
  std::mt19937 rng(4);
  std::vector<Fingerprint> fps = world.Survey(0, 2.0, 0.5, &rng);
  // A rare AP heard by two fingerprints only.
  for (int k = 0; k < 2; ++k) fps[k].scan.entries.push_back({99, -60, 2412, 0});
  WifiModelOptions o;
  o.min_fingerprints_per_ap = 3;
  const WifiModel model = BuildOrDie(world, fps, o);
  EXPECT_EQ(model.FindAp(0, 99), -1);
  EXPECT_FALSE(model.IsKnownAp(99));
  o.min_fingerprints_per_ap = 2;
  const WifiModel with_rare = BuildOrDie(world, fps, o);
  EXPECT_GE(with_rare.FindAp(0, 99), 0);
  // The rare AP's grid covers its support box only.
  const size_t full = static_cast<size_t>(model.grid_nx(0)) * model.grid_ny(0);
  EXPECT_LT(with_rare.NumStoredCells() - model.NumStoredCells(), full / 4);
  EXPECT_GT(model.MemoryBytes(), model.NumStoredCells() * 4);
}

TEST(WifiModelTest, BatchLookupsAgreeWithOneCellAtATime) {
  // LookupPackedAtCells and Lattice::AtMany (the likelihood's per-AP batches) against
  // LookupPackedAtCell and At, over cells inside, at the edge of and outside each AP's support,
  // negative ones included.
  SyntheticWorld world = EightApWorld();
  std::mt19937 rng(6);
  std::vector<Fingerprint> fps = world.Survey(0, 2.0, 0.5, &rng);
  for (int k = 0; k < 6; ++k) fps[k].scan.entries.push_back({99, -60, 2412, 0});  // a small support
  WifiModelOptions o;
  o.min_fingerprints_per_ap = 2;
  const WifiModel model = BuildOrDie(world, fps, o);
  const WifiModel::Lattice* lattice = model.LatticeOf(2.0);
  ASSERT_NE(lattice, nullptr);
  std::uniform_int_distribution<int> ci(-3, model.grid_nx(0) + 3), cj(-3, model.grid_ny(0) + 3);
  std::vector<int> is, js;
  for (int k = 0; k < 5000; ++k) is.push_back(ci(rng)), js.push_back(cj(rng));
  int stored = 0, none = 0;
  for (int ap = 0; ap < model.num_aps(0); ++ap) {
    std::vector<uint32_t> batch(is.size()), lattice_batch(is.size());
    model.LookupPackedAtCells(0, ap, is.size(), is.data(), js.data(), batch.data());
    lattice->AtMany(0, ap, is.size(), is.data(), js.data(), lattice_batch.data());
    for (size_t k = 0; k < is.size(); ++k) {
      uint32_t one = 0;
      if (!model.LookupPackedAtCell(0, ap, is[k], js[k], &one)) one = 0;
      EXPECT_EQ(batch[k], one) << ap << " " << is[k] << " " << js[k];
      EXPECT_EQ(lattice_batch[k], lattice->At(0, ap, is[k], js[k]));
      ++(one != 0 ? stored : none);
    }
  }
  EXPECT_GT(stored, 1000);
  EXPECT_GT(none, 1000);
}

TEST(WifiModelTest, StaleEntriesAreDropped) {
  const SyntheticWorld world = EightApWorld();
  std::mt19937 rng(5);
  std::vector<Fingerprint> fps = world.Survey(0, 2.0, 0.5, &rng);
  const WifiModel clean = BuildOrDie(world, fps);
  // A cached entry, 9 s old, with a value measured elsewhere.
  std::vector<Fingerprint> stale = fps;
  for (size_t k = 0; k < stale.size(); k += 3) {
    stale[k].scan.entries.push_back({world.aps[0].id, -30, 2412, 9000});
  }
  WifiModelOptions o;
  EXPECT_EQ(BuildOrDie(world, stale, o), clean);
  // With a longer max age they count and change the model.
  o.max_age_ms = 20000;
  EXPECT_NE(BuildOrDie(world, stale, o), clean);
}

TEST(WifiModelTest, RefusesBadInput) {
  const SyntheticWorld world = EightApWorld();
  std::mt19937 rng(6);
  std::vector<Fingerprint> fps = world.Survey(0, 4.0, 0.5, &rng);
  WifiModel model;
  std::string why;
  std::vector<Fingerprint> bad = fps;
  bad[3].x_m = std::nan("");
  EXPECT_FALSE(WifiModel::Build(OneFloor(world), bad, {}, &model, &why));
  EXPECT_NE(why.find("fingerprint 3"), std::string::npos) << why;
  bad = fps;
  bad[1].y_m = world.height + 30.0;
  EXPECT_FALSE(WifiModel::Build(OneFloor(world), bad, {}, &model, &why));
  EXPECT_NE(why.find("off floor"), std::string::npos) << why;
  bad = fps;
  bad[0].floor_index = 1;
  EXPECT_FALSE(WifiModel::Build(OneFloor(world), bad, {}, &model, &why));
  bad = fps;
  bad[2].scan.entries.push_back({1, std::nanf(""), 2412, 0});
  EXPECT_FALSE(WifiModel::Build(OneFloor(world), bad, {}, &model, &why));
  WifiModelOptions o;
  o.cell_size_m = 2.0;
  EXPECT_FALSE(WifiModel::Build(OneFloor(world), fps, o, &model, &why));
  std::vector<WifiFloorSpec> huge = OneFloor(world);
  huge[0].width_m = 90000.0;
  huge[0].height_m = 90000.0;
  EXPECT_FALSE(WifiModel::Build(huge, fps, {}, &model, &why));
  EXPECT_NE(why.find("max_cells_per_floor"), std::string::npos) << why;
}

TEST(WifiModelTest, SerializeRoundTripIsExact) {
  const SyntheticWorld world = EightApWorld();
  std::mt19937 rng(7);
  const WifiModel model = BuildOrDie(world, world.Survey(0, 2.0, 0.5, &rng));
  const std::string blob = model.Serialize();
  WifiModel back;
  std::string why;
  ASSERT_TRUE(WifiModel::Deserialize(blob, &back, &why)) << why;
  EXPECT_EQ(back.Serialize(), blob);
  EXPECT_EQ(back.num_aps(0), model.num_aps(0));
  EXPECT_EQ(back.MemoryBytes(), model.MemoryBytes());
  WifiModel::Cell a, b;
  for (int ap = 0; ap < model.num_aps(0); ++ap) {
    for (double y = 0.3; y < world.height; y += 3.7) {
      for (double x = 0.3; x < world.width; x += 3.1) {
        EXPECT_EQ(model.Lookup(0, ap, x, y, true, &a),
                  back.Lookup(0, ap, x, y, true, &b));
        EXPECT_EQ(a.mean_dbm, b.mean_dbm);
        EXPECT_EQ(a.sigma_db, b.sigma_db);
        EXPECT_EQ(a.p_heard, b.p_heard);
      }
    }
    EXPECT_EQ(back.MissedLogAt(0, 20, 20), model.MissedLogAt(0, 20, 20));
  }
}

TEST(WifiModelTest, RefusesTruncatedAndCorruptedBlobs) {
  const SyntheticWorld world = EightApWorld();
  std::mt19937 rng(8);
  const WifiModel model = BuildOrDie(world, world.Survey(0, 4.0, 0.5, &rng));
  const std::string blob = model.Serialize();
  WifiModel out;
  std::string why;
  for (size_t n = 0; n < blob.size(); n += 1 + n / 8) {
    EXPECT_FALSE(WifiModel::Deserialize(blob.substr(0, n), &out, &why)) << n;
  }
  EXPECT_FALSE(WifiModel::Deserialize(blob + "x", &out, &why));
  std::mt19937 flip(9);
  std::uniform_int_distribution<size_t> pos(0, blob.size() - 1);
  for (int k = 0; k < 200; ++k) {
    std::string bad = blob;
    bad[pos(flip)] ^= static_cast<char>(1 + flip() % 255);
    EXPECT_FALSE(WifiModel::Deserialize(bad, &out, &why));
  }
  // Garbage with a valid magic and checksum must be refused by validation,
  // not by the checksum; re-sign a blob whose header sizes are altered.
  auto resign = [](std::string s) {
    uint64_t h = 1469598103934665603ull;
    for (size_t k = 0; k + 8 < s.size(); ++k) {
      h = (h ^ static_cast<uint8_t>(s[k])) * 1099511628211ull;
    }
    for (int k = 0; k < 8; ++k)
      s[s.size() - 8 + k] = static_cast<char>(h >> (8 * k));
    return s;
  };
  ASSERT_TRUE(WifiModel::Deserialize(resign(blob), &out, &why)) << why;
  int refused = 0;
  for (size_t at = 4; at < std::min<size_t>(blob.size() - 8, 400); ++at) {
    std::string bad = blob;
    bad[at] = static_cast<char>(0xff);
    if (bad == blob) continue;
    WifiModel m2;
    if (!WifiModel::Deserialize(resign(bad), &m2, &why)) {
      ++refused;
    } else {
      // Accepted: it must be internally consistent and usable.
      for (int f = 0; f < m2.num_floors(); ++f) {
        WifiModel::Cell c;
        for (int a = 0; a < m2.num_aps(f); ++a)
          m2.Lookup(f, a, 10, 10, true, &c);
      }
    }
  }
  EXPECT_GT(refused, 50);
}

}  // namespace
}  // namespace xins::engine
