#include "xins/engine/map/floor_plan.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

Ring Rect(double x0, double y0, double x1, double y1) {
  return {Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1)};
}

MapFeature Feature(Ring outer, double cross) {
  MapFeature f;
  f.polygons.push_back(Polygon{std::move(outer), {}});
  f.cross_possibility = cross;
  return f;
}

FloorPlan MustBuild(FloorPlanSpec spec, FloorPlanOptions options = {}) {
  FloorPlan plan;
  std::string why;
  EXPECT_TRUE(FloorPlan::Build(std::move(spec), options, &plan, &why)) << why;
  return plan;
}

// A 20 x 10 room.
FloorPlanSpec Room() {
  FloorPlanSpec spec;
  spec.outline.push_back(Polygon{Rect(0, 0, 20, 10), {}});
  return spec;
}

TEST(FloorPlanTest, SolidWallIsZeroOpenSpaceIsOne) {
  FloorPlanSpec spec = Room();
  // A solid pillar in the middle.
  spec.features.push_back(Feature(Rect(9, 4, 11, 6), 0.0));
  const FloorPlan plan = MustBuild(spec);
  // Out through the outline wall.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(19.5, 5.2), Vec2(20.4, 5.3)), 0.0);
  // Into the pillar.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(8.6, 5.1), Vec2(9.3, 5.2)), 0.0);
  // Along the corridor below the pillar, a long step over many cells.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(0.5, 2.1), Vec2(19.5, 2.7)), 1.0);
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(3.3, 3.3), Vec2(3.9, 3.7)), 1.0);
  // Zero-length step.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(9.5, 5), Vec2(9.5, 5)), 1.0);
  // Entirely outside the plan's grid.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(-100, -100), Vec2(-90, -95)), 1.0);
  // Non-finite input.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(NAN, 1), Vec2(2, 2)), 0.0);
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(1, 1), Vec2(INFINITY, 2)), 0.0);
}

// The room with a solid wall line at x = 10 and, off the grid's alignment, a passable one at
// y = 6.37.
FloorPlanSpec RoomWithTwoWalls() {
  FloorPlanSpec spec = Room();
  spec.lines.push_back(WallLine{{Vec2(10, 1), Vec2(10, 9)}, 0.0, 0});
  spec.lines.push_back(WallLine{{Vec2(12, 6.37), Vec2(19, 6.37)}, 0.5, 1});
  return spec;
}

TEST(FloorPlanTest, TheClearanceShortcutNeverHidesANearWall) {
  // A wall line at x = 10 (and, off-grid-aligned, one at y = 6.37) in the room: steps that stop
  // just short of a wall and steps that reach just past it, from starts at every distance up to
  // the 1.5 m cap and beyond, in every fine cell's position. The shortcut answers 1 only for steps
  // shorter than a lower bound of the start's distance to the walls, so it agrees with the walls.
  const FloorPlan plan = MustBuild(RoomWithTwoWalls());
  // The grid's clearance is a lower bound of the distance to the nearest wall, and a tight one
  // (within a fine cell's diagonal and the centimetre rounding) below the 1.5 m cap.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> ux(0.01, 19.99), uy(0.01, 9.99);
  int open_space = 0;
  for (int k = 0; k < 20000; ++k) {
    const Vec2 p(ux(rng), uy(rng));
    double d = 1e300;
    for (const WallSegment& w : plan.walls())
      d = std::min(d, (ClosestPointOnSegment(p, w.a, w.b) - p).norm());
    const double c = plan.ClearanceAt(p);
    EXPECT_LE(c, d) << p.transpose();
    EXPECT_GE(c, std::min(d, 1.5) - 0.25 * std::sqrt(2.0) - 0.011) << p.transpose();
    open_space += c >= 1.0;
  }
  EXPECT_GT(open_space, 5000);
  EXPECT_EQ(plan.ClearanceAt(Vec2(-5, 3)), 0.0);  // off the grid
  int short_of = 0, past = 0;
  for (double x = 7.0; x < 10.0; x += 0.0371) {
    for (double y = 2.0; y < 8.0; y += 0.4137) {
      const double d = 10.0 - x;
      EXPECT_EQ(plan.GetCrossPossibility(Vec2(x, y), Vec2(x + d - 1e-9, y)), 1.0) << x;
      EXPECT_EQ(plan.GetCrossPossibility(Vec2(x, y), Vec2(x + d + 1e-9, y)), 0.0) << x;
      ++short_of, ++past;
    }
  }
  for (double y = 4.0; y < 6.37; y += 0.0293) {
    const double d = 6.37 - y;
    EXPECT_EQ(plan.GetCrossPossibility(Vec2(15.3, y), Vec2(15.3, y + d + 1e-9)), 0.5) << y;
    EXPECT_EQ(plan.GetCrossPossibility(Vec2(15.3, y), Vec2(15.3, y + d - 1e-9)), 1.0) << y;
  }
  EXPECT_GT(short_of + past, 1000);
  // Far from every wall, long steps are still checked against the walls.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(5, 5), Vec2(11, 5)), 0.0);
  // StepIsClear (the discs about both ends) only clears steps that cross nothing, and it
  // clears steps longer than their start's clearance, where the end's disc is needed.
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), length(0, 3);
  int cleared = 0, cleared_by_the_end = 0;
  for (int k = 0; k < 50000; ++k) {
    const Vec2 a(ux(rng), uy(rng));
    const double l = length(rng), t = angle(rng);
    const Vec2 b = a + l * Vec2(std::cos(t), std::sin(t));
    if (!plan.StepIsClear(a, b)) continue;
    ++cleared;
    cleared_by_the_end += l >= plan.ClearanceAt(a);
    EXPECT_EQ(plan.GetCrossPossibilityBruteForce(a, b), 1.0) << a.transpose() << " " << l;
    EXPECT_EQ(plan.WallCrossPossibility(a, b), 1.0) << a.transpose() << " " << l;
  }
  EXPECT_GT(cleared, 5000);
  EXPECT_GT(cleared_by_the_end, 1000);
  EXPECT_FALSE(plan.StepIsClear(Vec2(NAN, 5), Vec2(5, 5)));
  EXPECT_FALSE(plan.StepIsClear(Vec2(5, 5), Vec2(5, INFINITY)));
}

TEST(FloorPlanTest, CrossPossibilitiesAgreeWithOneStepAtATime) {
  // The filter's batch form (the first pass four steps at a time on a CPU with AVX2): the same
  // bits as GetCrossPossibility for every step: short steps (one block), long ones, steps off
  // the grid and far off it, zero steps and non-finite ones, across a solid wall and a
  // passable one, clear by the clearance grid or not; a count that is neither a multiple of 4
  // nor of the chunk.
  const FloorPlan plan = MustBuild(RoomWithTwoWalls());
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> ux(-1, 21), uy(-1, 11), step(-1, 1), far(-8, 8);
  std::vector<double> ax, ay, bx, by;
  for (uint32_t i = 0; i < 20003; ++i) {
    ax.push_back(i % 89 == 0 ? NAN : i % 83 == 0 ? 1e300 : i % 79 == 0 ? -INFINITY : ux(rng));
    ay.push_back(uy(rng));
    const bool long_step = i % 5 == 0;
    bx.push_back(std::isfinite(ax.back()) ? ax.back() + (long_step ? far(rng) : step(rng)) : 3.0);
    by.push_back(ay.back() + (long_step ? far(rng) : step(rng)));
    if (i % 101 == 0) by.back() = NAN;
    if (i % 73 == 0) by.back() = -3e9;
    if (i % 103 == 0) bx.back() = ax.back(), by.back() = ay.back();
  }
  std::vector<double> out(ax.size(), -7.0);
  plan.CrossPossibilities(ax.size(), ax.data(), ay.data(), bx.data(), by.data(), out.data());
  int solid = 0, passable = 0, clear = 0;
  for (uint32_t i = 0; i < ax.size(); ++i) {
    const Vec2 a(ax[i], ay[i]), b(bx[i], by[i]);
    const double one = plan.GetCrossPossibility(a, b);
    ASSERT_EQ(out[i], one) << i;
    solid += one == 0.0;
    passable += one > 0.0 && one < 1.0;
    clear += plan.StepIsClear(a, b);
  }
  EXPECT_GT(solid, 1000);  // every kind occurs
  EXPECT_GT(passable, 100);
  EXPECT_GT(clear, 1000);
  EXPECT_LT(clear, static_cast<int>(ax.size()) - 5000);
}

TEST(FloorPlanTest, TablesMultiply) {
  const double c = 0.5;
  FloorPlanSpec spec = Room();
  spec.features.push_back(Feature(Rect(4, 4, 6, 6), c));
  spec.features.push_back(Feature(Rect(8, 4, 10, 6), c));
  WallLine counter;  // A one-wall "table" (open polyline).
  counter.points = {Vec2(14, 3), Vec2(14, 7)};
  counter.cross_possibility = c;
  spec.lines.push_back(counter);
  WallLine counter2 = counter;
  counter2.points = {Vec2(16, 3), Vec2(16, 7)};
  spec.lines.push_back(counter2);
  const FloorPlan plan = MustBuild(spec);
  // Onto one table: one wall of possibility c.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(3.4, 5.1), Vec2(4.3, 5.2)), c);
  // Over one line table.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(13.6, 5), Vec2(14.3, 5.1)), c);
  // Over two line tables: c * c.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(13.6, 5), Vec2(16.5, 5.1)),
                   c * c);
  // Right over a polygon table: in and out, c * c.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(3.5, 5), Vec2(6.5, 5.1)),
                   c * c);
  // Over both polygon tables: four walls.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(3.5, 5), Vec2(10.5, 5.1)),
                   c * c * c * c);
  // A passable table's interior is walkable; the room around it too.
  EXPECT_TRUE(plan.IsWalkable(Vec2(5, 5)));
  EXPECT_TRUE(plan.IsWalkable(Vec2(3, 5)));
}

TEST(FloorPlanTest, StepThroughSharedVertexCountsOnce) {
  const double c = 0.5;
  FloorPlanSpec spec = Room();
  // A diamond table: the vertices lie exactly on the steps below.
  spec.features.push_back(
      Feature({Vec2(5, 3), Vec2(7, 5), Vec2(5, 7), Vec2(3, 5)}, c));
  // A solid diamond.
  spec.features.push_back(
      Feature({Vec2(15, 3), Vec2(17, 5), Vec2(15, 7), Vec2(13, 5)}, 0.0));
  const FloorPlan plan = MustBuild(spec);
  // Into the table exactly through its bottom vertex: one wall.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(5, 1), Vec2(5, 4)), c);
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(5, 4), Vec2(5, 1)), c);
  // Straight through, bottom vertex to top vertex: in once, out once.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(5, 1), Vec2(5, 9)), c * c);
  // Through the left and right vertices.
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(Vec2(1, 5), Vec2(9, 5)), c * c);
  // Grazing a vertex only: both walls or neither, never exactly one.
  const double graze = plan.GetCrossPossibility(Vec2(1, 3), Vec2(9, 3));
  EXPECT_TRUE(graze == 1.0 || graze == c * c) << graze;
  // The solid diamond does not leak through its vertices.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(15, 1), Vec2(15, 4)), 0.0);
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(11, 5), Vec2(14, 5)), 0.0);
  // Nor does the outline leak at its corner.
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(19, 9), Vec2(21, 11)), 0.0);
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(1, 1), Vec2(-1, -1)), 0.0);
  // Steps ending on a wall and going on: exactly one crossing in total.
  const double first = plan.GetCrossPossibility(Vec2(4, 2), Vec2(4, 4));
  const double second = plan.GetCrossPossibility(Vec2(4, 4), Vec2(4, 5));
  EXPECT_DOUBLE_EQ(first * second, c);
}

TEST(FloorPlanTest, WalkabilityWithHoles) {
  FloorPlanSpec spec;
  // Outline with an atrium (hole).
  spec.outline.push_back(Polygon{Rect(0, 0, 30, 20), {Rect(2, 2, 6, 6)}});
  // A solid shop with a courtyard (hole): the courtyard is walkable.
  MapFeature shop;
  shop.polygons.push_back(
      Polygon{Rect(10, 10, 20, 18), {Rect(13, 12, 17, 16)}});
  spec.features.push_back(shop);
  // Two overlapping solid kiosks: their overlap is not walkable either.
  spec.features.push_back(Feature(Rect(22, 2, 26, 6), 0.0));
  spec.features.push_back(Feature(Rect(24, 4, 28, 8), 0.0));
  const FloorPlan plan = MustBuild(spec);
  struct Case {
    Vec2 p;
    bool walkable;
  };
  const Case cases[] = {
      {Vec2(1, 1), true},    {Vec2(4, 4), false},   // atrium
      {Vec2(11, 11), false}, {Vec2(15, 14), true},  // courtyard
      {Vec2(23, 3), false},  {Vec2(25, 5), false},  // overlap
      {Vec2(27, 7), false},  {Vec2(27, 3), true},
      {Vec2(-1, 5), false},  {Vec2(31, 5), false},  // outside
      {Vec2(15, 19), true},  {Vec2(1e9, 5), false},
  };
  for (const Case& k : cases) {
    EXPECT_EQ(plan.IsWalkable(k.p), k.walkable) << k.p.transpose();
    EXPECT_EQ(plan.IsWalkableBruteForce(k.p), k.walkable) << k.p.transpose();
  }
  EXPECT_FALSE(plan.IsWalkable(Vec2(NAN, 1)));
  // Area: outline - atrium - shop ring - union of the kiosks.
  const double expected = 30 * 20 - 4 * 4 - (10 * 8 - 4 * 4) - (16 + 16 - 4);
  EXPECT_NEAR(plan.walkable_area_m2(), expected, 1.0);
}

// Random star-shaped polygons; sometimes on integer coordinates so that
// walls lie on cell boundaries and steps pass through vertices.
Ring RandomStar(std::mt19937_64& rng, Vec2 center, double radius, bool snap) {
  std::uniform_real_distribution<double> u(0.3, 1.0);
  std::uniform_int_distribution<int> nv(3, 12);
  const int n = nv(rng);
  Ring ring;
  for (int i = 0; i < n; ++i) {
    const double angle = 2 * M_PI * (i + 0.5 * u(rng)) / n;
    Vec2 p = center + radius * u(rng) * Vec2(std::cos(angle), std::sin(angle));
    if (snap) p = Vec2(std::round(p.x()), std::round(p.y()));
    if (!ring.empty() && ring.back() == p) continue;
    ring.push_back(p);
  }
  if (ring.size() >= 2 && ring.front() == ring.back()) ring.pop_back();
  return ring;
}

void CheckAgainstBruteForce(bool snap, uint64_t seed) {
  std::mt19937_64 rng(seed);
  FloorPlanSpec spec;
  spec.outline.push_back(Polygon{Rect(0, 0, 60, 40), {Rect(40, 25, 50, 35)}});
  const double crosses[] = {0.0, 0.5, 0.8, 0.3};
  std::uniform_real_distribution<double> ux(2, 58), uy(2, 38);
  while (spec.features.size() < 60) {
    Ring r = RandomStar(rng, Vec2(ux(rng), uy(rng)), 4.0, snap);
    std::string why;
    if (!IsUsableRing(r, &why)) continue;
    int i, j;
    if (FindRingSelfIntersection(r, &i, &j)) continue;
    spec.features.push_back(Feature(r, crosses[spec.features.size() % 4]));
  }
  FloorPlanOptions options;
  options.cell_size_m = 1.0;
  const FloorPlan plan = MustBuild(spec, options);
  std::vector<Vec2> vertices;
  for (const WallSegment& w : plan.walls()) vertices.push_back(w.a);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI);
  std::uniform_real_distribution<double> unit(0, 1);
  std::uniform_int_distribution<size_t> pick(0, vertices.size() - 1);
  int mismatches = 0, zero = 0, one = 0, between = 0;
  for (int k = 0; k < 100000; ++k) {
    Vec2 a(ux(rng) - 4, uy(rng) - 4);
    Vec2 b;
    const int kind = k % 5;
    if (kind < 2) {  // A step.
      b = a + 0.7 * Vec2(std::cos(angle(rng)), std::sin(angle(rng)));
    } else if (kind == 2) {  // A long segment.
      b = Vec2(ux(rng) * 1.2 - 6, uy(rng) * 1.2 - 4);
    } else if (kind == 3) {  // Through (or to) a vertex.
      const Vec2 v = vertices[pick(rng)];
      b = v + unit(rng) * (v - a);
    } else {  // Integer endpoints: axis-parallel and vertex-hitting cases.
      a = Vec2(std::round(a.x()), std::round(a.y()));
      b = a +
          Vec2(std::round(6 * unit(rng) - 3), std::round(6 * unit(rng) - 3));
    }
    const double grid = plan.GetCrossPossibility(a, b);
    const double brute = plan.GetCrossPossibilityBruteForce(a, b);
    if (std::abs(grid - brute) > 1e-12) ++mismatches;
    if (brute == 0.0)
      ++zero;
    else if (brute == 1.0)
      ++one;
    else
      ++between;
  }
  EXPECT_EQ(mismatches, 0);
  // The sample exercises all three outcomes.
  EXPECT_GT(zero, 1000);
  EXPECT_GT(one, 1000);
  EXPECT_GT(between, 1000);
  int walk_mismatches = 0, walkable = 0, on_wall = 0;
  for (int k = 0; k < 100000; ++k) {
    Vec2 p(unit(rng) * 64 - 2, unit(rng) * 44 - 2);
    if (k % 4 == 0)
      p = Vec2(std::round(p.x() * 2) / 2, std::round(p.y() * 2) / 2);
    // Points exactly on a wall may go either way (documented); skip them.
    double d = 1e300;
    for (const WallSegment& wall : plan.walls())
      d = std::min(d, (ClosestPointOnSegment(p, wall.a, wall.b) - p).norm());
    if (d < 1e-9) {
      ++on_wall;
      continue;
    }
    const bool w = plan.IsWalkable(p);
    walkable += w;
    if (w != plan.IsWalkableBruteForce(p)) ++walk_mismatches;
  }
  EXPECT_EQ(walk_mismatches, 0);
  EXPECT_LT(on_wall, 10000);
  EXPECT_GT(walkable, 10000);
  EXPECT_LT(walkable, 90000);
}

TEST(FloorPlanTest, GridAgreesWithBruteForceOnRandomPolygons) {
  CheckAgainstBruteForce(/*snap=*/false, 7);
}

TEST(FloorPlanTest, GridAgreesWithBruteForceOnGridAlignedPolygons) {
  CheckAgainstBruteForce(/*snap=*/true, 11);
}

TEST(FloorPlanTest, SamplerIsUniformOverWalkableArea) {
  FloorPlanSpec spec = Room();
  spec.features.push_back(Feature(Rect(5, 0, 15, 8), 0.0));  // A big block.
  const FloorPlan plan = MustBuild(spec);
  const double total = plan.walkable_area_m2();
  EXPECT_NEAR(total, 200 - 80, 0.5);
  std::mt19937_64 rng(3);
  const int n = 20000;
  int left = 0;
  for (int i = 0; i < n; ++i) {
    Vec2 p;
    ASSERT_TRUE(plan.SampleWalkablePoint(rng, &p));
    ASSERT_TRUE(plan.IsWalkableBruteForce(p)) << p.transpose();
    left += p.x() < 5;
  }
  // The left strip holds 5 * 10 of the 120 m^2.
  const double expected = 50.0 / 120.0;
  const double sigma = std::sqrt(expected * (1 - expected) / n);
  EXPECT_NEAR(static_cast<double>(left) / n, expected, 4 * sigma);
  // Same seed, same points.
  std::mt19937_64 r1(5), r2(5);
  Vec2 p1, p2;
  ASSERT_TRUE(plan.SampleWalkablePoint(r1, &p1));
  ASSERT_TRUE(plan.SampleWalkablePoint(r2, &p2));
  EXPECT_EQ(p1, p2);
  // Nothing walkable: false.
  FloorPlan empty;
  EXPECT_FALSE(empty.SampleWalkablePoint(rng, &p1));
}

TEST(FloorPlanTest, ProjectToWalkable) {
  FloorPlanSpec spec = Room();
  spec.features.push_back(Feature(Rect(8, 3, 12, 7), 0.0));
  const FloorPlan plan = MustBuild(spec);
  Vec2 q;
  ASSERT_TRUE(plan.ProjectToWalkable(Vec2(8.4, 5), 3.0, &q));
  EXPECT_TRUE(plan.IsWalkable(q));
  EXPECT_NEAR((q - Vec2(8.4, 5)).norm(), 0.4, 0.06);
  ASSERT_TRUE(plan.ProjectToWalkable(Vec2(20.5, 5), 3.0, &q));
  EXPECT_TRUE(plan.IsWalkable(q));
  EXPECT_LT(q.x(), 20.0);
  ASSERT_TRUE(plan.ProjectToWalkable(Vec2(1, 1), 3.0, &q));
  EXPECT_EQ(q, Vec2(1, 1));
  EXPECT_FALSE(plan.ProjectToWalkable(Vec2(10, 5), 1.0, &q));  // 2 m deep.
  EXPECT_FALSE(plan.ProjectToWalkable(Vec2(40, 5), 3.0, &q));
}

TEST(FloorPlanTest, BuildRejectsBadInput) {
  FloorPlan plan;
  std::string why;
  EXPECT_FALSE(FloorPlan::Build(FloorPlanSpec{}, {}, &plan, &why));
  EXPECT_NE(why.find("outline"), std::string::npos) << why;

  FloorPlanSpec spec = Room();
  spec.features.push_back(Feature({Vec2(1, 1), Vec2(2, 2)}, 0.0));
  EXPECT_FALSE(FloorPlan::Build(spec, {}, &plan, &why));
  EXPECT_NE(why.find("feature 0"), std::string::npos) << why;

  spec = Room();
  spec.features.push_back(Feature(Rect(1, 1, 2, 2), 1.5));
  EXPECT_FALSE(FloorPlan::Build(spec, {}, &plan, &why));
  EXPECT_NE(why.find("[0, 1]"), std::string::npos) << why;

  spec = Room();
  spec.features.push_back(Feature({Vec2(1, 1), Vec2(NAN, 2), Vec2(3, 1)}, 0.0));
  EXPECT_FALSE(FloorPlan::Build(spec, {}, &plan, &why));
  EXPECT_NE(why.find("finite"), std::string::npos) << why;

  FloorPlanOptions bad;
  bad.cell_size_m = 0;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_FALSE(FloorPlan::Build(Room(), bad, &plan, &why));

  // Too many walls for the cap.
  FloorPlanOptions small;
  small.max_wall_segments = 3;
  EXPECT_FALSE(FloorPlan::Build(Room(), small, &plan, &why));
  EXPECT_NE(why.find("too many"), std::string::npos) << why;

  // Too large an index (long walls on a fine grid).
  FloorPlanOptions tight;
  tight.max_index_entries = 50;
  EXPECT_FALSE(FloorPlan::Build(Room(), tight, &plan, &why));
  EXPECT_NE(why.find("too complex"), std::string::npos) << why;
  tight.max_index_entries = 200;
  EXPECT_TRUE(FloorPlan::Build(Room(), tight, &plan, &why)) << why;
}

TEST(FloorPlanTest, HugeFloorGetsCoarserGrid) {
  FloorPlanSpec spec;
  spec.outline.push_back(Polygon{Rect(0, 0, 5000, 5000), {}});
  FloorPlanOptions options;
  options.max_cells = 10000;
  const FloorPlan plan = MustBuild(spec, options);
  EXPECT_LE(int64_t{plan.grid_width()} * plan.grid_height(), options.max_cells);
  EXPECT_GT(plan.cell_size_m(), options.cell_size_m);
  EXPECT_TRUE(plan.IsWalkable(Vec2(2500, 2500)));
  EXPECT_EQ(plan.GetCrossPossibility(Vec2(4999, 10), Vec2(5001, 10)), 0.0);
}

TEST(GeometryTest, SelfIntersection) {
  int i = -1, j = -1;
  EXPECT_FALSE(FindRingSelfIntersection(Rect(0, 0, 1, 1), &i, &j));
  // A bow tie.
  const Ring bow = {Vec2(0, 0), Vec2(2, 2), Vec2(2, 0), Vec2(0, 2)};
  EXPECT_TRUE(FindRingSelfIntersection(bow, &i, &j));
  EXPECT_EQ(i, 0);
  EXPECT_EQ(j, 2);
  // A vertex touching a non-adjacent edge.
  const Ring touch = {Vec2(0, 0), Vec2(4, 0), Vec2(4, 4), Vec2(2, 0.0),
                      Vec2(0, 4)};
  EXPECT_TRUE(FindRingSelfIntersection(touch, &i, &j));
  // A spike folding back along its own edge.
  const Ring spike = {Vec2(0, 0), Vec2(4, 0), Vec2(2, 0), Vec2(2, 3)};
  EXPECT_TRUE(FindRingSelfIntersection(spike, &i, &j));
  EXPECT_DOUBLE_EQ(SignedRingArea(Rect(0, 0, 2, 3)), 6.0);
  EXPECT_DOUBLE_EQ(
      SignedRingArea({Vec2(0, 0), Vec2(0, 3), Vec2(2, 3), Vec2(2, 0)}), -6.0);
}

}  // namespace
}  // namespace xins::engine
