// ParticleFilter on the paper's routine: laps of a corridor around a
// 5.35 m x 13.35 m block, with simulated INS steps and a noisy position fix
// standing in for WiFi. Truth is known exactly.
#include "xins/engine/fusion/particle_filter.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include <gtest/gtest.h>

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kCorridor = 2.0;
constexpr double kBlockW = 5.35, kBlockH = 13.35;

FloorPlan CorridorPlan() {
  FloorPlanSpec spec;
  const double w = kBlockW + 2 * kCorridor, h = kBlockH + 2 * kCorridor;
  Polygon outline;
  outline.outer = {Vec2(0, 0), Vec2(w, 0), Vec2(w, h), Vec2(0, h)};
  spec.outline.push_back(outline);
  MapFeature block;
  Polygon b;
  b.outer = {Vec2(kCorridor, kCorridor), Vec2(kCorridor + kBlockW, kCorridor),
             Vec2(kCorridor + kBlockW, kCorridor + kBlockH), Vec2(kCorridor, kCorridor + kBlockH)};
  block.polygons.push_back(b);
  spec.features.push_back(block);
  FloorPlan plan;
  std::string why;
  EXPECT_TRUE(FloorPlan::Build(spec, FloorPlanOptions(), &plan, &why)) << why;
  return plan;
}

// A walker on the corridor centreline, clockwise seen from above (north up):
// start at the south-west corner going north.
struct Walker {
  std::vector<Vec2> corners;
  double step = 0.7;
  Walker() {
    const double c = kCorridor / 2, w = kBlockW + 2 * kCorridor, h = kBlockH + 2 * kCorridor;
    corners = {Vec2(c, c), Vec2(c, h - c), Vec2(w - c, h - c), Vec2(w - c, c)};
  }
  // Truth positions and headings (compass, rad) for `laps` laps.
  void Path(int laps, std::vector<Vec2>* pos, std::vector<double>* heading) const {
    Vec2 p = corners[0];
    pos->push_back(p);
    for (int lap = 0; lap < laps; ++lap) {
      for (int k = 0; k < 4; ++k) {
        const Vec2 target = corners[(k + 1) % 4];
        while ((target - p).norm() > 1e-9) {
          Vec2 d = target - p;
          const double len = std::min(step, d.norm());
          const double h = std::atan2(d.x(), d.y());
          p += len * Vec2(std::sin(h), std::cos(h));
          pos->push_back(p);
          heading->push_back(h);
        }
      }
    }
  }
};

class GaussianFix : public XSignalLikelihood {
 public:
  // correlated: the fix declares a walk-correlated error, as WiFi does (x_signal.h).
  GaussianFix(Vec2 c, double sigma, bool correlated = false)
      : c_(c), sigma_(sigma), correlated_(correlated) {}
  double LogLikelihood(int floor, double x, double y) const override {
    return -0.5 * (Vec2(x, y) - c_).squaredNorm() / (sigma_ * sigma_);
  }
  bool CorrelatedAlongWalk() const override { return correlated_; }

 private:
  Vec2 c_;
  double sigma_;
  bool correlated_;
};

struct RunResult {
  double rms_error = 0;
  double final_heading_error_deg = 0;
  double fix_rms_error = 0;
  int final_particles = 0;
  int max_particles_seen = 0;
  bool all_walkable = true;
  std::vector<Vec2> estimates;
};

// Runs laps with INS noise: yaw = truth + yaw_bias + noise; length noise; a
// fix every `fix_every` steps with `fix_sigma` error.
// fix_bias: an error every fix of the run shares (a survey's error along a walk); the fixes then
// declare it (GaussianFix's correlated).
RunResult RunLaps(const FloorPlan& plan, ParticleFilterOptions options, uint64_t seed, int laps,
              double phone_offset, int fix_every = 4, double fix_sigma = 4.0,
              Vec2 fix_bias = Vec2::Zero(), double* mean_bias_x = nullptr) {
  const bool correlated = fix_bias != Vec2::Zero();
  std::vector<const FloorPlan*> floors = {&plan};
  ParticleFilter pf(floors, options, seed);
  Walker walker;
  std::vector<Vec2> truth;
  std::vector<double> heading;
  walker.Path(laps, &truth, &heading);
  std::mt19937_64 rng(seed + 1000);
  std::normal_distribution<double> n01(0, 1);
  EXPECT_TRUE(pf.Initialize({{0, truth[0] + Vec2(1.5, -1.0), 4.0, 1.0}}));
  RunResult r;
  double se = 0, fse = 0;
  int fixes = 0;
  for (size_t k = 0; k < heading.size(); ++k) {
    StepInput s;
    s.length_m = walker.step * 1.08 * (1 + 0.05 * n01(rng));  // the INS model is 8% long
    // The phone points `phone_offset` away from the walking direction.
    s.yaw_rad = heading[k] - phone_offset + 0.05 * n01(rng);
    s.vem_axis_rad = std::fmod(heading[k] + 0.08 * n01(rng) + 2 * kPi, kPi);
    s.vem_confidence = 1.0;
    pf.Step(s);
    if (k % fix_every == 0) {
      const Vec2 fix = truth[k + 1] + fix_bias + fix_sigma * Vec2(n01(rng), n01(rng));
      fse += (fix - truth[k + 1]).squaredNorm();
      ++fixes;
      pf.DiffuseBias(2.0);
      pf.Observe(GaussianFix(fix, fix_sigma, correlated), 1.0,
                 {{0, fix, fix_sigma, 1.0, correlated}});
    }
    const FilterEstimate e = pf.Estimate();
    EXPECT_TRUE(e.valid);
    r.estimates.push_back(e.position);
    se += (e.position - truth[k + 1]).squaredNorm();
    r.max_particles_seen = std::max(r.max_particles_seen, pf.size());
    for (int i = 0; i < pf.size(); ++i) {
      if (!plan.IsWalkable(Vec2(pf.x()[i], pf.y()[i]))) r.all_walkable = false;
    }
    double dh = std::fabs(std::remainder(e.heading_rad - heading[k], 2 * kPi));
    r.final_heading_error_deg = dh * 180 / kPi;
  }
  r.rms_error = std::sqrt(se / heading.size());
  r.fix_rms_error = std::sqrt(fse / fixes);
  if (mean_bias_x != nullptr) {
    double sw = 0, sb = 0;
    for (int i = 0; i < pf.size() && !pf.bias_x().empty(); ++i) {
      sw += pf.weights()[i];
      sb += pf.weights()[i] * pf.bias_x()[i];
    }
    *mean_bias_x = sw > 0 ? sb / sw : 0.0;
  }
  r.final_particles = pf.size();
  return r;
}

TEST(ParticleFilterTest, TracksTheCorridorLapsBetterThanTheFixes) {
  const FloorPlan plan = CorridorPlan();
  // One run's RMS swings with rounding (seed 3: 1.31 m built by gcc, 2.39 m by clang, as a
  // resampling decision flips), so the absolute bound is on the mean over the seeds.
  double rms_sum = 0;
  const std::vector<uint64_t> seeds = {1, 2, 3};
  for (uint64_t seed : seeds) {
    ParticleFilterOptions o;
    o.offset_known = true;  // phone held flat, pointing where the user walks
    const RunResult r = RunLaps(plan, o, seed, 3, 0.0);
    std::printf("seed %d: filter RMS %.2f m, fixes RMS %.2f m, %d particles at the end\n",
                static_cast<int>(seed), r.rms_error, r.fix_rms_error, r.final_particles);
    EXPECT_LT(r.rms_error, 0.5 * r.fix_rms_error) << "seed " << seed;
    EXPECT_TRUE(r.all_walkable) << "a particle is inside the block or outside the outline";
    rms_sum += r.rms_error;
  }
  EXPECT_LT(rms_sum / seeds.size(), 1.5);
}

// Fixes that all err 3 m east (the walk-correlated part of WiFi's error) pull a filter that takes
// them as independent off the corridor's centreline; with the bias state (wifi_bias_sigma_m) the
// particles learn the shared error instead, and the track stays on the walker.
TEST(ParticleFilterTest, TheBiasStateAbsorbsAFixErrorSharedAlongTheWalk) {
  const FloorPlan plan = CorridorPlan();
  double off = 0, on = 0, learnt = 0;
  const std::vector<uint64_t> seeds = {1, 2, 3, 4};
  for (uint64_t seed : seeds) {
    ParticleFilterOptions o;
    o.offset_known = true;
    const Vec2 shared(3.0, 0.0);
    off += RunLaps(plan, o, seed, 3, 0.0, 2, 1.5, shared).rms_error;
    o.wifi_bias_sigma_m = 4.0;
    o.wifi_bias_time_s = 120.0;
    double bias_x = 0;
    on += RunLaps(plan, o, seed, 3, 0.0, 2, 1.5, shared, &bias_x).rms_error;
    learnt += bias_x;
  }
  const double k = 1.0 / seeds.size();
  std::printf("[ figures ] RMS without the bias state %.2f m, with it %.2f m; learnt bias %.2f m\n",
              k * off, k * on, k * learnt);
  EXPECT_LT(on, 0.7 * off);
  EXPECT_GT(k * learnt, 1.5);
}

TEST(ParticleFilterTest, LearnsAnUnknownPhoneOffsetAndResolvesVemAmbiguity) {
  // One run in twenty, for any build and offset, loses the lap for a while (RMS > 2.5 m) when
  // its resampling draws go the wrong way: the bounds are on the mean over seeds and on the
  // share of runs that end facing the right way.
  const FloorPlan plan = CorridorPlan();
  const std::vector<uint64_t> seeds = {1, 2, 3, 4, 5, 6};
  for (double offset_deg : {0.0, 90.0, 180.0, -60.0}) {
    double rms_sum = 0;
    int facing_right = 0;
    for (uint64_t seed : seeds) {
      ParticleFilterOptions o;
      o.offset_known = false;
      const RunResult r = RunLaps(plan, o, seed, 3, offset_deg * kPi / 180);
      std::printf("offset %.0f deg, seed %d: RMS %.2f m, final heading error %.1f deg\n",
                  offset_deg, static_cast<int>(seed), r.rms_error, r.final_heading_error_deg);
      rms_sum += r.rms_error;
      facing_right += r.final_heading_error_deg < 20.0;
    }
    EXPECT_LT(rms_sum / seeds.size(), 2.0) << "offset " << offset_deg;
    EXPECT_GE(facing_right, static_cast<int>(seeds.size()) - 1) << "offset " << offset_deg;
  }
}

TEST(ParticleFilterTest, WallsHelp) {
  const FloorPlan plan = CorridorPlan();
  double with = 0, without = 0;
  for (uint64_t seed : {11, 12, 13, 14}) {
    ParticleFilterOptions o;
    o.offset_known = true;
    with += RunLaps(plan, o, seed, 2, 0.0, 8, 6.0).rms_error;
    o.use_walls = false;
    without += RunLaps(plan, o, seed, 2, 0.0, 8, 6.0).rms_error;
  }
  EXPECT_LT(with, without);
}

TEST(ParticleFilterTest, KldAdaptsTheParticleCountWithinBounds) {
  const FloorPlan plan = CorridorPlan();
  ParticleFilterOptions o;
  o.offset_known = true;
  o.min_particles = 100;
  o.initial_particles = 4000;
  o.max_particles = 4000;
  const RunResult kld = RunLaps(plan, o, 5, 2, 0.0);
  EXPECT_LT(kld.final_particles, 4000);
  EXPECT_GE(kld.final_particles, 100);
  EXPECT_LE(kld.max_particles_seen, 4000);
  o.fixed_count = true;
  o.initial_particles = 1000;
  const RunResult fixed = RunLaps(plan, o, 5, 2, 0.0);
  EXPECT_EQ(fixed.final_particles, 1000);
}

// A likelihood of x alone: a Gaussian of 1 m about x = 4.
struct XGaussian : XSignalLikelihood {
  double LogLikelihood(int, double x, double) const override {
    return -0.5 * (x - 4.0) * (x - 4.0);
  }
};

TEST(ParticleFilterTest, ResamplingIsSystematic) {
  // After a correction that forces resampling, a fixed-count cloud of n holds each particle
  // floor(n w) or ceil(n w) times (systematic sampling; independent draws would give a particle
  // of n w = 0.5 three copies now and then, and drop some of n w = 1.5).
  const FloorPlan plan = CorridorPlan();
  ParticleFilterOptions o;
  o.fixed_count = true;
  o.min_particles = o.initial_particles = o.max_particles = 2000;
  ParticleFilter filter({&plan}, o, 3);
  PositionHypothesis h;
  h.position = Vec2(1.0, 8.0);
  h.sigma_m = 3.0;
  ASSERT_TRUE(filter.Initialize({h}));
  const size_t n = static_cast<size_t>(filter.size());
  ASSERT_EQ(n, 2000u);
  const std::vector<double> x0 = filter.x(), y0 = filter.y();
  std::vector<double> w(n);
  double total = 0;
  for (size_t i = 0; i < n; ++i) total += w[i] = std::exp(XGaussian().LogLikelihood(0, x0[i], 0));
  filter.Observe(XGaussian(), 1.0);
  ASSERT_EQ(static_cast<size_t>(filter.size()), n);
  std::map<std::pair<double, double>, int> copies;
  for (size_t i = 0; i < n; ++i) ++copies[{filter.x()[i], filter.y()[i]}];
  int checked = 0, several = 0;
  for (size_t i = 0; i < n; ++i) {
    const double expected = n * w[i] / total;
    const auto it = copies.find({x0[i], y0[i]});
    const int c = it == copies.end() ? 0 : it->second;
    EXPECT_GE(c, std::floor(expected - 1e-6)) << i << " expected " << expected;
    EXPECT_LE(c, std::ceil(expected + 1e-6)) << i << " expected " << expected;
    ++checked;
    several += c >= 2;
  }
  EXPECT_EQ(checked, 2000);
  EXPECT_GT(several, 100);  // the correction did resample
}

TEST(ParticleFilterTest, DeterministicGivenTheSeed) {
  const FloorPlan plan = CorridorPlan();
  ParticleFilterOptions o;
  const RunResult a = RunLaps(plan, o, 42, 1, 0.0);
  const RunResult b = RunLaps(plan, o, 42, 1, 0.0);
  const RunResult c = RunLaps(plan, o, 43, 1, 0.0);
  ASSERT_EQ(a.estimates.size(), b.estimates.size());
  bool differs = false;
  for (size_t i = 0; i < a.estimates.size(); ++i) {
    EXPECT_EQ(a.estimates[i], b.estimates[i]);
    differs |= a.estimates[i] != c.estimates[i];
  }
  EXPECT_TRUE(differs);
}

TEST(ParticleFilterTest, AStepIntoAWallForEveryParticleIsUndone) {
  const FloorPlan plan = CorridorPlan();
  std::vector<const FloorPlan*> floors = {&plan};
  ParticleFilterOptions o;
  o.offset_known = true;
  o.initial_offset_sigma_rad = 0;
  o.sigma_heading_rad = 0;
  ParticleFilter pf(floors, o, 1);
  // All particles at the west corridor's centre; a 3 m step east crosses the block wall.
  ASSERT_TRUE(pf.Initialize({{0, Vec2(1.0, 8.0), 0.05, 1.0}}));
  const std::vector<double> x0 = pf.x();
  StepInput s;
  s.length_m = 3.0;
  s.yaw_rad = kPi / 2;
  pf.Step(s);
  EXPECT_TRUE(pf.collapsed());
  EXPECT_EQ(pf.x(), x0);
  s.yaw_rad = 0;  // north, along the corridor: fine again
  s.length_m = 0.7;
  pf.Step(s);
  EXPECT_FALSE(pf.collapsed());
}

TEST(ParticleFilterTest, ParticlesThatHitASolidWallStayWithNoWeight) {
  // Algorithm 3's w = p_wall w for the particles of one step, some into the block's wall: with
  // wall_crossing_floor 0 they keep their place and lose all weight, the others move the step;
  // with a floor of 0.1 they move too, at a tenth of the others' weight.
  const FloorPlan plan = CorridorPlan();
  std::vector<const FloorPlan*> floors = {&plan};
  for (double wall_floor : {0.0, 0.1}) {
    ParticleFilterOptions o;
    o.offset_known = true;
    o.initial_offset_sigma_rad = 0;
    o.sigma_heading_rad = o.sigma_offset_rad = 0;
    o.sigma_length_frac = o.sigma_scale = o.initial_scale_sigma = 0;
    o.resample_ess_fraction = 0;  // keep the cloud as it is, to look at it
    o.wall_crossing_floor = wall_floor;
    ParticleFilter pf(floors, o, 3);
    // Across the west corridor (x in [0, 2]); 0.9 m east takes those east of 1.1 into the block.
    ASSERT_TRUE(pf.Initialize({{0, Vec2(1.0, 8.0), 0.4, 1.0}}));
    const std::vector<double> x0 = pf.x(), y0 = pf.y();
    StepInput s;
    s.length_m = 0.9;
    s.yaw_rad = kPi / 2;
    pf.Step(s);
    ASSERT_FALSE(pf.collapsed());
    int hit = 0, free = 0;
    double hit_w = -1, free_w = -1;
    for (int i = 0; i < pf.size(); ++i) {
      EXPECT_EQ(pf.y()[i], y0[i]);
      const bool crosses = x0[i] + 0.9 > kCorridor;
      if (crosses && wall_floor == 0) {
        EXPECT_EQ(pf.x()[i], x0[i]) << i;
        EXPECT_EQ(pf.weights()[i], 0.0) << i;
      } else {
        EXPECT_NEAR(pf.x()[i], x0[i] + 0.9, 1e-9) << i;
        double& w = crosses ? hit_w : free_w;
        if (w < 0) w = pf.weights()[i];
        EXPECT_DOUBLE_EQ(pf.weights()[i], w) << i;
      }
      hit += crosses;
      free += !crosses;
    }
    EXPECT_GT(hit, 100);
    EXPECT_GT(free, 100);
    if (wall_floor > 0) {
      EXPECT_NEAR(hit_w / free_w, wall_floor, 1e-12);
    }
  }
}

TEST(ParticleFilterTest, RecoversWhenInitialisedInTheWrongPlace) {
  const FloorPlan plan = CorridorPlan();
  std::vector<const FloorPlan*> floors = {&plan};
  ParticleFilterOptions o;
  o.offset_known = true;
  ParticleFilter pf(floors, o, 3);
  const Vec2 truth(1.0, 8.0);
  ASSERT_TRUE(pf.Initialize({{0, Vec2(8.3, 16.3), 0.5, 1.0}}));  // the opposite corner
  for (int k = 0; k < 5; ++k) pf.Observe(GaussianFix(truth, 2.0), 1.0, {{0, truth, 2.0, 1.0}});
  EXPECT_LT((pf.Estimate().position - truth).norm(), 2.0);
}

// A cloud split by the block, in the corridor's two arms either side of a corner (west arm
// and south arm of the south-west corner, as a walker's first scans there place it), has its
// weighted mean inside the block: the estimate is then the local mode, in the corridor.
TEST(ParticleFilterTest, AnEstimateInsideTheBlockMovesToTheCloudsMode) {
  const FloorPlan plan = CorridorPlan();
  std::vector<const FloorPlan*> floors = {&plan};
  const Vec2 west(1.0, 6.0), south(5.0, 1.0);
  for (bool mode : {false, true}) {
    ParticleFilterOptions o;
    o.mode_if_mean_unwalkable = mode;
    ParticleFilter pf(floors, o, 5);
    ASSERT_TRUE(pf.Initialize({{0, west, 0.4, 1.5}, {0, south, 0.4, 1.0}}));
    const FilterEstimate e = pf.Estimate();
    ASSERT_TRUE(e.valid);
    const Vec2 mean = (1.5 * west + south) / 2.5;  // about the particles' mean
    ASSERT_FALSE(plan.IsWalkable(mean));
    if (!mode) {
      EXPECT_LT((e.position - mean).norm(), 0.3) << e.position.transpose();
      EXPECT_FALSE(plan.IsWalkable(e.position));
      continue;
    }
    EXPECT_TRUE(plan.IsWalkable(e.position)) << e.position.transpose();
    EXPECT_LT((e.position - west).norm(), 1.0) << "the heavier arm: " << e.position.transpose();
    // The uncertainty is the RMS distance from the estimate, so it grew by the offset.
    EXPECT_GT(e.uncertainty_m, (e.position - mean).norm());
  }
}

// On a floor without a plan nothing is walkable by the plan's test, and there is no wall to be
// in: the estimate stays the weighted mean.
TEST(ParticleFilterTest, WithoutAPlanTheEstimateIsTheMean) {
  const FloorPlan none;
  std::vector<const FloorPlan*> floors = {&none};
  ParticleFilter pf(floors, ParticleFilterOptions(), 5);
  ASSERT_TRUE(pf.Initialize({{0, Vec2(1.0, 6.0), 0.4, 1.5}, {0, Vec2(5.0, 1.0), 0.4, 1.0}}));
  const FilterEstimate e = pf.Estimate();
  ASSERT_TRUE(e.valid);
  EXPECT_LT((e.position - Vec2(2.6, 4.0)).norm(), 0.3) << e.position.transpose();
}

// Two places a scan fits: the tracked one (A) and another (B), the peak, whose fit is
// better by `advantage` nats.
class TwoPlaces : public XSignalLikelihood {
 public:
  TwoPlaces(Vec2 a, Vec2 b, double advantage) : a_(a), b_(b), advantage_(advantage) {}
  double LogLikelihood(int, double x, double y) const override {
    const Vec2 p(x, y);
    return std::max(-0.5 * (p - a_).squaredNorm(), advantage_ - 0.5 * (p - b_).squaredNorm());
  }

 private:
  Vec2 a_, b_;
  double advantage_;
};

// The weight within 2 m of B (on floor b_floor) after one scan that fits B 3.5 nats better than
// the cloud at A on floor 0 (more than recovery_margin, so particles are re-seeded at B).
double WeightNearBAfterOneScan(double recovery_penalty, int b_floor = 0) {
  const FloorPlan plan = CorridorPlan();
  std::vector<const FloorPlan*> floors = {&plan, &plan};
  ParticleFilterOptions o;
  o.offset_known = true;
  o.recovery_penalty = recovery_penalty;
  ParticleFilter pf(floors, o, 5);
  const Vec2 a(1.0, 8.0), b(8.3, 16.3);
  EXPECT_TRUE(pf.Initialize({{0, a, 0.3, 1.0}}));
  pf.Observe(TwoPlaces(a, b, 3.5), 1.0, {{b_floor, b, 0.5, 1.0}});
  double near_b = 0;
  for (int i = 0; i < pf.size(); ++i) {
    if (pf.floors()[i] == b_floor && (Vec2(pf.x()[i], pf.y()[i]) - b).norm() < 2.0) {
      near_b += pf.weights()[i];
    }
  }
  return near_b;
}

TEST(ParticleFilterTest, ReseededParticlesMustOutFitTheCloudByThePenalty) {
  // Weighed like the cloud, the re-seeded 30% take nearly all the weight (0.3 e^3.5 against
  // 0.7); with the default penalty of 3 nats, 0.3 e^0.5 against 0.7: under half.
  EXPECT_GT(WeightNearBAfterOneScan(0.0), 0.85);
  const double with_penalty = WeightNearBAfterOneScan(ParticleFilterOptions().recovery_penalty);
  EXPECT_GT(with_penalty, 0.2);  // still there, for the next scans to confirm
  EXPECT_LT(with_penalty, 0.5);
  // The same place on the floor above starts recovery_floor_penalty (6 nats) further down.
  EXPECT_LT(WeightNearBAfterOneScan(ParticleFilterOptions().recovery_penalty, 1), 0.01);
  EXPECT_GT(WeightNearBAfterOneScan(0.0, 1), 0.02);  // even without the same-floor penalty
}

TEST(ParticleFilterTest, ChangeFloorMovesParticlesToTheNextOrdinal) {
  const FloorPlan plan = CorridorPlan();
  std::vector<const FloorPlan*> floors = {&plan, &plan};
  ParticleFilter pf(floors, ParticleFilterOptions(), 3);
  ASSERT_TRUE(pf.Initialize({{0, Vec2(1.0, 8.0), 0.5, 1.0}}));
  EXPECT_EQ(pf.Estimate().floor, 0);
  pf.ChangeFloor({-1, 0}, +1);  // floor 0 is B1, floor 1 is F1
  EXPECT_EQ(pf.Estimate().floor, 1);
  pf.ChangeFloor({-1, 0}, +1);  // no F2: particles stay
  EXPECT_EQ(pf.Estimate().floor, 1);
}

TEST(ParticleFilterTest, IgnoresNonFiniteInput) {
  const FloorPlan plan = CorridorPlan();
  std::vector<const FloorPlan*> floors = {&plan};
  ParticleFilter pf(floors, ParticleFilterOptions(), 3);
  EXPECT_FALSE(pf.Initialize({{0, Vec2(NAN, 1), 1.0, 1.0}}));
  ASSERT_TRUE(pf.Initialize({{0, Vec2(1.0, 8.0), 0.5, 1.0}}));
  StepInput s;
  s.length_m = NAN;
  pf.Step(s);
  s.length_m = 0.7;
  s.yaw_rad = INFINITY;
  pf.Step(s);
  const FilterEstimate e = pf.Estimate();
  EXPECT_TRUE(std::isfinite(e.position.x()) && std::isfinite(e.position.y()));
}

TEST(ParticleFilterOptionsTest, RejectsBadSettings) {
  std::string why;
  ParticleFilterOptions o;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.max_particles = o.min_particles - 1;
  EXPECT_FALSE(o.IsValid(&why));
  o = ParticleFilterOptions();
  o.kld_epsilon = 0;
  EXPECT_FALSE(o.IsValid(&why));
  o = ParticleFilterOptions();
  o.sigma_heading_rad = NAN;
  EXPECT_FALSE(o.IsValid(&why));
  o = ParticleFilterOptions();
  o.sigma_offset_rad = 7.0;  // more than a turn per step: SinCos's range is not meant for it
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("2 pi"), std::string::npos) << why;
  o = ParticleFilterOptions();
  o.recovery_penalty = NAN;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("recovery_penalty"), std::string::npos) << why;
  o = ParticleFilterOptions();
  o.recovery_floor_penalty = -1;
  EXPECT_FALSE(o.IsValid(&why));
}

}  // namespace
}  // namespace xins::engine
