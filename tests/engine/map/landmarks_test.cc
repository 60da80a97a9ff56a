#include "xins/engine/map/landmarks.h"

#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

Ring Rect(double x0, double y0, double x1, double y1) {
  return {Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1)};
}

Landmark Make(const std::string& id, LandmarkKind kind, Ring area) {
  Landmark l;
  l.id = id;
  l.kind = kind;
  l.area.outer = std::move(area);
  return l;
}

LandmarkIndex MustIndex(std::vector<Landmark> landmarks) {
  LandmarkIndex index;
  std::string why;
  EXPECT_TRUE(LandmarkIndex::Build(std::move(landmarks), {}, &index, &why))
      << why;
  return index;
}

TEST(LandmarksTest, KindNamesRoundTrip) {
  for (int k = 0; k <= 6; ++k) {
    const auto kind = static_cast<LandmarkKind>(k);
    LandmarkKind parsed;
    ASSERT_TRUE(LandmarkKindFromName(LandmarkKindName(kind), &parsed)) << k;
    EXPECT_EQ(parsed, kind);
  }
  LandmarkKind parsed;
  EXPECT_TRUE(LandmarkKindFromName("Lift", &parsed));
  EXPECT_EQ(parsed, LandmarkKind::kElevator);
  EXPECT_FALSE(LandmarkKindFromName("fountain", &parsed));
}

TEST(LandmarksTest, FindAtPrefersSmallestAndHandlesHoles) {
  std::vector<Landmark> ls;
  ls.push_back(Make("hall", LandmarkKind::kOther, Rect(0, 0, 30, 30)));
  ls.push_back(Make("door", LandmarkKind::kDoor, Rect(10, 10, 12, 12)));
  Landmark ring =
      Make("ring", LandmarkKind::kAisleJunction, Rect(40, 0, 50, 10));
  ring.area.holes.push_back(Rect(43, 3, 47, 7));
  ls.push_back(ring);
  const LandmarkIndex index = MustIndex(ls);
  EXPECT_EQ(index.FindAt(Vec2(11, 11)), index.FindById("door"));
  EXPECT_EQ(index.FindAt(Vec2(5, 25)), index.FindById("hall"));
  EXPECT_EQ(index.FindAt(Vec2(41, 1)), index.FindById("ring"));
  EXPECT_EQ(index.FindAt(Vec2(45, 5)), -1);  // In the hole.
  EXPECT_EQ(index.FindAt(Vec2(35, 5)), -1);
  EXPECT_EQ(index.FindAt(Vec2(-1e9, 5)), -1);
  EXPECT_EQ(index.FindAllAt(Vec2(11, 11)).size(), 2u);
  // Brute force agreement on a lattice.
  for (double x = -2; x < 52; x += 0.37) {
    for (double y = -2; y < 32; y += 0.41) {
      const std::vector<int> all = index.FindAllAt(Vec2(x, y));
      const int found = index.FindAt(Vec2(x, y));
      if (all.empty()) {
        EXPECT_EQ(found, -1);
      } else {
        int best = all[0];
        for (int i : all)
          if (index.area_m2(i) < index.area_m2(best)) best = i;
        EXPECT_EQ(found, best) << x << "," << y;
      }
    }
  }
}

TEST(LandmarksTest, BuildRejectsBadLandmarks) {
  LandmarkIndex index;
  std::string why;
  std::vector<Landmark> dup = {
      Make("a", LandmarkKind::kDoor, Rect(0, 0, 1, 1)),
      Make("a", LandmarkKind::kDoor, Rect(2, 2, 3, 3))};
  EXPECT_FALSE(LandmarkIndex::Build(dup, {}, &index, &why));
  EXPECT_NE(why.find("duplicate"), std::string::npos) << why;
  std::vector<Landmark> tiny = {
      Make("t", LandmarkKind::kDoor, {Vec2(0, 0), Vec2(1, 1)})};
  EXPECT_FALSE(LandmarkIndex::Build(tiny, {}, &index, &why));
  std::vector<Landmark> noid = {
      Make("", LandmarkKind::kDoor, Rect(0, 0, 1, 1))};
  EXPECT_FALSE(LandmarkIndex::Build(noid, {}, &index, &why));
}

TEST(LandmarksTest, GetLandmarkFollowsAlgorithm1) {
  std::vector<Landmark> ls;
  ls.push_back(
      Make("junction", LandmarkKind::kAisleJunction, Rect(0, 0, 4, 4)));
  ls.push_back(Make("stairs", LandmarkKind::kStairs, Rect(20, 0, 24, 4)));
  const LandmarkIndex index = MustIndex(ls);
  const int junction = index.FindById("junction");
  const int stairs = index.FindById("stairs");
  GetLandmarkOptions options;
  ASSERT_TRUE(options.IsValid(nullptr));
  const InsHint walking;
  InsHint climbing;
  climbing.floor_change_in_progress = true;

  // No WiFi: the map alone decides, unless WiFi is required.
  const LandmarkSupport none;
  EXPECT_EQ(GetLandmark(Vec2(2, 2), none, walking, index, options), junction);
  EXPECT_EQ(GetLandmark(Vec2(10, 2), none, walking, index, options), -1);
  GetLandmarkOptions strict = options;
  strict.require_wifi = true;
  EXPECT_EQ(GetLandmark(Vec2(2, 2), none, walking, index, strict), -1);

  // WiFi puts the user near the junction with high possibility.
  const std::vector<WifiLocationCandidate> near_junction = {
      {Vec2(5, 2), 0.9}, {Vec2(22, 2), options.wifi_threshold / 2}};
  const LandmarkSupport s =
      ComputeLandmarkSupport(near_junction, index, options);
  ASSERT_TRUE(s.have_wifi);
  EXPECT_TRUE(s.supported[junction]);
  EXPECT_FALSE(s.supported[stairs]);  // Below the threshold.
  EXPECT_EQ(GetLandmark(Vec2(2, 2), s, walking, index, options), junction);
  EXPECT_EQ(GetLandmark(Vec2(22, 2), s, walking, index, options), -1);
  // The INS says the user is changing floors: a junction contradicts that.
  EXPECT_EQ(GetLandmark(Vec2(2, 2), s, climbing, index, options), -1);

  // Candidate too far from the junction.
  GetLandmarkOptions tight = options;
  tight.support_radius_m = 0.5;
  const LandmarkSupport far =
      ComputeLandmarkSupport(near_junction, index, tight);
  EXPECT_FALSE(far.supported[junction]);
  EXPECT_EQ(GetLandmark(Vec2(2, 2), far, walking, index, tight), -1);

  // Stairs supported and climbing: consistent.
  const LandmarkSupport at_stairs =
      ComputeLandmarkSupport({{Vec2(21, 1), 0.8}}, index, options);
  EXPECT_EQ(GetLandmark(Vec2(22, 2), at_stairs, climbing, index, options),
            stairs);

  GetLandmarkOptions bad;
  bad.wifi_threshold = 2;
  EXPECT_FALSE(bad.IsValid(nullptr));
}

// Corridors 3 m wide, as one outline polygon each, in a large solid world.
FloorPlan Corridors(const Ring& outline) {
  FloorPlanSpec spec;
  spec.outline.push_back(Polygon{outline, {}});
  FloorPlan plan;
  std::string why;
  EXPECT_TRUE(FloorPlan::Build(spec, {}, &plan, &why)) << why;
  return plan;
}

TEST(LandmarksTest, DerivesJunctionsOfCorridors) {
  // A plus: two 3 m corridors crossing at (30, 30).
  const FloorPlan plus = Corridors(
      {Vec2(0, 28.5), Vec2(28.5, 28.5), Vec2(28.5, 0), Vec2(31.5, 0),
       Vec2(31.5, 28.5), Vec2(60, 28.5), Vec2(60, 31.5), Vec2(31.5, 31.5),
       Vec2(31.5, 60), Vec2(28.5, 60), Vec2(28.5, 31.5), Vec2(0, 31.5)});
  // A T: a corridor along y = 30 with a branch down at x = 30.
  const FloorPlan tee = Corridors(
      {Vec2(0, 28.5), Vec2(28.5, 28.5), Vec2(28.5, 0), Vec2(31.5, 0),
       Vec2(31.5, 28.5), Vec2(60, 28.5), Vec2(60, 31.5), Vec2(0, 31.5)});
  // A straight corridor and an L-turn: no junction.
  const FloorPlan straight =
      Corridors({Vec2(0, 28.5), Vec2(60, 28.5), Vec2(60, 31.5), Vec2(0, 31.5)});
  const FloorPlan ell =
      Corridors({Vec2(0, 28.5), Vec2(31.5, 28.5), Vec2(31.5, 60),
                 Vec2(28.5, 60), Vec2(28.5, 31.5), Vec2(0, 31.5)});
  const JunctionDerivationOptions options;
  ASSERT_TRUE(options.IsValid(nullptr));

  EXPECT_EQ(CountBranches(plus, Vec2(30, 30), options, nullptr), 4);
  EXPECT_EQ(CountBranches(tee, Vec2(30, 30), options, nullptr), 3);
  EXPECT_EQ(CountBranches(straight, Vec2(30, 30), options, nullptr), 2);
  EXPECT_EQ(CountBranches(plus, Vec2(100, 100), options, nullptr), 0);

  for (const FloorPlan* plan : {&plus, &tee}) {
    const std::vector<Landmark> found =
        DeriveCorridorJunctions(*plan, options, "f1/");
    ASSERT_EQ(found.size(), 1u);
    EXPECT_EQ(found[0].kind, LandmarkKind::kAisleJunction);
    EXPECT_TRUE(found[0].derived);
    EXPECT_EQ(found[0].id, "f1/junction-0");
    EXPECT_TRUE(PointInPolygon(Vec2(30, 30), found[0].area));
    EXPECT_FALSE(PointInPolygon(Vec2(30, 45), found[0].area));
    EXPECT_FALSE(PointInPolygon(Vec2(15, 30), found[0].area));
    // It indexes.
    LandmarkIndex index;
    std::string why;
    ASSERT_TRUE(LandmarkIndex::Build(found, {}, &index, &why)) << why;
    EXPECT_EQ(index.FindAt(Vec2(30, 30)), 0);
  }
  EXPECT_TRUE(DeriveCorridorJunctions(straight, options, "").empty());
  EXPECT_TRUE(DeriveCorridorJunctions(ell, options, "").empty());
}

// The corridors leaving a junction, as compass bearings (clockwise from north).
TEST(LandmarksTest, CorridorAxesAreTheBranchBearings) {
  const FloorPlan plus = Corridors(
      {Vec2(0, 28.5), Vec2(28.5, 28.5), Vec2(28.5, 0), Vec2(31.5, 0),
       Vec2(31.5, 28.5), Vec2(60, 28.5), Vec2(60, 31.5), Vec2(31.5, 31.5),
       Vec2(31.5, 60), Vec2(28.5, 60), Vec2(28.5, 31.5), Vec2(0, 31.5)});
  // L: from the west along y = 30, turning north at x = 30.
  const FloorPlan ell =
      Corridors({Vec2(0, 28.5), Vec2(31.5, 28.5), Vec2(31.5, 60),
                 Vec2(28.5, 60), Vec2(28.5, 31.5), Vec2(0, 31.5)});
  const JunctionDerivationOptions options;
  constexpr double kDeg = 3.14159265358979323846 / 180;
  auto expect_axes = [](const std::vector<double>& got, std::vector<double> want_deg) {
    ASSERT_EQ(got.size(), want_deg.size());
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_NEAR(got[i] / kDeg, want_deg[i], 3.0) << i;
    }
  };
  expect_axes(CorridorAxes(plus, Vec2(30, 30), options), {0, 90, 180, 270});
  expect_axes(CorridorAxes(ell, Vec2(30, 30), options), {0, 270});  // north and west
  EXPECT_TRUE(CorridorAxes(plus, Vec2(100, 100), options).empty());  // not walkable

  // FillCorridorAxes: junctions get theirs at their centre, other kinds none.
  std::vector<Landmark> landmarks(2);
  landmarks[0].kind = LandmarkKind::kAisleJunction;
  landmarks[0].area.outer = {Vec2(28, 28), Vec2(32, 28), Vec2(32, 32), Vec2(28, 32)};
  landmarks[1] = landmarks[0];
  landmarks[1].kind = LandmarkKind::kDoor;
  FillCorridorAxes(ell, options, &landmarks);
  expect_axes(landmarks[0].axes_rad, {0, 270});
  EXPECT_TRUE(landmarks[1].axes_rad.empty());
}

}  // namespace
}  // namespace xins::engine
