// The turn constraint (fusion/turn_constraint.h): turns found in the step
// yaws, and particles in an aisle junction turned onto its corridors.
#include "xins/engine/fusion/turn_constraint.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

// Feeds compass yaws in degrees; returns the turns reported, in degrees, and
// the step index of each.
std::vector<std::pair<int, double>> Turns(const std::vector<double>& yaw_deg) {
  TurnDetector d;
  std::vector<std::pair<int, double>> out;
  for (size_t i = 0; i < yaw_deg.size(); ++i) {
    double turn = 0;
    if (d.Add(yaw_deg[i] * kDeg, &turn)) out.push_back({static_cast<int>(i), turn / kDeg});
  }
  return out;
}

TEST(TurnDetectorTest, ReportsATurnOnceItSettles) {
  // Straight north, an 80 deg right turn over three steps, straight east.
  const auto t = Turns({0, 1, -1, 0, 30, 60, 80, 81, 79, 80, 80});
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].first, 7);  // the first settled step
  EXPECT_NEAR(t[0].second, 81, 1e-9);
  // Left, across north: 20 -> 270 is -110.
  const auto left = Turns({20, 20, 350, 300, 272, 270, 270});
  ASSERT_EQ(left.size(), 1u);
  EXPECT_NEAR(left[0].second, -110, 1e-9);
}

TEST(TurnDetectorTest, IgnoresWobbleAndSmallChanges) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0, 3);
  std::vector<double> wobble;
  for (int i = 0; i < 200; ++i) wobble.push_back(45 + noise(rng));
  EXPECT_TRUE(Turns(wobble).empty());
  // A 30 deg veer is not a turn; nor is a turn that comes back.
  EXPECT_TRUE(Turns({0, 0, 15, 30, 30, 30}).empty());
  EXPECT_TRUE(Turns({0, 0, 40, 70, 40, 10, 0, 0}).empty());
  // Non-finite yaws are skipped.
  TurnDetector d;
  EXPECT_FALSE(d.Add(NAN));
  EXPECT_FALSE(d.Add(0.0));
}

TEST(TurnDetectorTest, ALongTurnEndsAfterMaxSteps) {
  std::vector<double> spin;
  for (int i = 0; i < 12; ++i) spin.push_back(20.0 * i);
  const auto t = Turns(spin);
  ASSERT_FALSE(t.empty());
  EXPECT_EQ(t[0].first, 8);  // started at step 1, 8 steps later
}

// Two 3 m corridors crossing at (30, 30), with the crossing declared an aisle
// junction.
Venue PlusVenue() {
  FloorPlanSpec spec;
  spec.outline.push_back(Polygon{
      {Vec2(0, 28.5), Vec2(28.5, 28.5), Vec2(28.5, 0), Vec2(31.5, 0), Vec2(31.5, 28.5),
       Vec2(60, 28.5), Vec2(60, 31.5), Vec2(31.5, 31.5), Vec2(31.5, 60), Vec2(28.5, 60),
       Vec2(28.5, 31.5), Vec2(0, 31.5)},
      {}});
  Floor f;
  f.name = "F1";
  std::string why;
  EXPECT_TRUE(FloorPlan::Build(spec, {}, &f.plan, &why)) << why;
  std::vector<Landmark> landmarks(1);
  landmarks[0].id = "crossing";
  landmarks[0].kind = LandmarkKind::kAisleJunction;
  landmarks[0].area.outer = {Vec2(28, 28), Vec2(32, 28), Vec2(32, 32), Vec2(28, 32)};
  FillCorridorAxes(f.plan, JunctionDerivationOptions(), &landmarks);
  EXPECT_EQ(landmarks[0].axes_rad.size(), 4u);
  EXPECT_TRUE(LandmarkIndex::Build(landmarks, {}, &f.landmarks, &why)) << why;
  std::vector<Floor> floors;
  floors.push_back(std::move(f));
  return Venue("plus", 1, std::move(floors));
}

// A fixed cloud whose offsets barely move: every particle heads where the
// step's yaw says, to within a degree.
ParticleFilterOptions StillOffsets(int particles) {
  ParticleFilterOptions o;
  o.offset_known = true;
  o.initial_offset_sigma_rad = 0.01;
  o.sigma_offset_rad = 0.001;
  o.initial_particles = particles;
  o.fixed_count = true;
  return o;
}

// A step of 1 cm with the INS's yaw: the particles turn where they stand.
void TurnInPlace(ParticleFilter* pf, double yaw_deg) {
  StepInput step;
  step.length_m = 0.01;
  step.yaw_rad = yaw_deg * kDeg;
  pf->Step(step);
}

double HeadingDeg(const ParticleFilter& pf, int i) {
  double h = std::fmod((pf.last_yaw() + pf.offsets()[i]) / kDeg, 360.0);
  return h < 0 ? h + 360 : h;
}

// After an 80 deg turn at the crossing (a gyroscope 10 deg short), the
// particles there head east again; those still in the corridor to the north
// keep the INS's heading, as do the particles heading nowhere near a corridor.
TEST(TurnConstraintTest, AnEightyDegreeTurnAtAJunctionBecomesNinety) {
  const Venue venue = PlusVenue();
  const std::vector<const FloorPlan*> floors = {&venue.floors()[0].plan};
  ParticleFilter pf(floors, StillOffsets(400), 11);
  // Half at the crossing, half 15 m up the north corridor.
  ASSERT_TRUE(pf.Initialize({{0, Vec2(30, 30), 0.3, 1.0}, {0, Vec2(30, 45), 0.3, 1.0}}));
  TurnInPlace(&pf, 80);  // the INS says east-north-east
  const int moved = ConstrainTurn(venue, TurnConstraintOptions(), &pf);
  int at_crossing = 0;
  for (int i = 0; i < pf.size(); ++i) {
    const bool here = (Vec2(pf.x()[i], pf.y()[i]) - Vec2(30, 30)).norm() < 3;
    if (here) {
      ++at_crossing;
      EXPECT_NEAR(HeadingDeg(pf, i), 90, 0.5) << i;
    } else {
      EXPECT_NEAR(HeadingDeg(pf, i), 80, 3) << i;
    }
  }
  EXPECT_GT(at_crossing, 100);
  EXPECT_EQ(moved, at_crossing);

  // A heading 45 deg off every corridor is left alone.
  TurnInPlace(&pf, 45);
  EXPECT_EQ(ConstrainTurn(venue, TurnConstraintOptions(), &pf), 0);
}

// The turn is reported a step or two after the junction: a particle 1.5 m
// past it along its new heading still counts; one 6 m past does not.
TEST(TurnConstraintTest, LooksBackAlongTheNewHeading) {
  const Venue venue = PlusVenue();
  const std::vector<const FloorPlan*> floors = {&venue.floors()[0].plan};
  ParticleFilter pf(floors, StillOffsets(200), 5);
  ASSERT_TRUE(pf.Initialize({{0, Vec2(33.5, 30), 0.05, 1.0}, {0, Vec2(38, 30), 0.05, 1.0}}));
  TurnInPlace(&pf, 82);
  ConstrainTurn(venue, TurnConstraintOptions(), &pf);
  for (int i = 0; i < pf.size(); ++i) {
    const double expected = pf.x()[i] < 36 ? 90 : 82;
    EXPECT_NEAR(HeadingDeg(pf, i), expected, 3) << pf.x()[i];
  }
}

TEST(TurnConstraintOptionsTest, RejectsBadSettings) {
  EXPECT_TRUE(TurnConstraintOptions().IsValid(nullptr));
  TurnConstraintOptions o;
  o.settle_rad = 0.5;  // above start_rad
  EXPECT_FALSE(o.IsValid(nullptr));
  o = TurnConstraintOptions();
  o.max_snap_rad = 0;
  EXPECT_FALSE(o.IsValid(nullptr));
  o = TurnConstraintOptions();
  o.lookback_m = -1;
  EXPECT_FALSE(o.IsValid(nullptr));
}

}  // namespace
}  // namespace xins::engine
