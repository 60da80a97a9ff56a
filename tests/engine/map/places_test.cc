#include "xins/engine/map/places.h"

#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

Ring Rect(double x0, double y0, double x1, double y1) {
  return {Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1)};
}

MapFeature Shop(const std::string& id, const std::string& name, const std::string& category,
                Ring outline) {
  MapFeature f;
  f.polygons.push_back(Polygon{std::move(outline), {}});
  f.id = id;
  f.name = name;
  f.category = category;
  return f;
}

Landmark Mark(const std::string& id, LandmarkKind kind, Ring area) {
  Landmark l;
  l.id = id;
  l.kind = kind;
  l.area.outer = std::move(area);
  return l;
}

// F1, a 40 x 20 hall:
//  - "cafe" (10..16 x 14..20, solid, against the top wall), its door a landmark at x 13 on
//    its bottom edge; "Corner Shop" (24..30 x 14..20, solid, no door);
//  - two toilets: "wc-near" at 34..40 x 0..4 and, closed in a box of solid wall lines (2..9 x
//    2..9, no way in), "wc-shut" at 4..6 x 4..6;
//  - a feature without an id; stairs (a landmark place, category "stairs").
// F2: an empty hall whose only place is a toilet reached by the stairs, and a feature whose id
// is also on F1 ("cafe").
// A 40 x 20 hall named `name` with `features` and `landmarks`, and stairs at 1..3 x 12..14 to
// floor `stairs_to`.
Floor Hall(const std::string& name, int ordinal, std::vector<MapFeature> features,
           std::vector<WallLine> lines, std::vector<Landmark> landmarks,
           const std::string& stairs_to) {
  FloorPlanSpec spec;
  spec.outline.push_back(Polygon{Rect(0, 0, 40, 20), {}});
  spec.features = std::move(features);
  spec.lines = std::move(lines);
  Floor f;
  f.name = name;
  f.ordinal = ordinal;
  std::string why;
  EXPECT_TRUE(FloorPlan::Build(std::move(spec), FloorPlanOptions(), &f.plan, &why)) << why;
  Landmark stairs = Mark("stairs-" + name, LandmarkKind::kStairs, Rect(1, 12, 3, 14));
  stairs.connects_floors = {stairs_to};
  landmarks.push_back(stairs);
  EXPECT_TRUE(LandmarkIndex::Build(std::move(landmarks), LandmarkIndexOptions(), &f.landmarks, &why))
      << why;
  return f;
}

Venue Mall() {
  std::vector<Floor> floors;
  floors.push_back(Hall(
      "F1", 0,
      {Shop("cafe", "Blue Cafe", "cafe", Rect(10, 14, 16, 20)),
       Shop("corner", "Corner Shop", "shop", Rect(24, 14, 30, 20)),
       Shop("wc-near", "", "toilet", Rect(34, 0, 40, 4)),
       Shop("wc-shut", "", "toilet", Rect(4, 4, 6, 6)), Shop("", "Kiosk", "", Rect(18, 6, 20, 8))},
      {WallLine{{Vec2(2, 2), Vec2(9, 2), Vec2(9, 9), Vec2(2, 9), Vec2(2, 2)}, 0.0, 9}},
      {Mark("cafe-door", LandmarkKind::kDoor, Rect(12.5, 13.5, 13.5, 14.5))}, "F2"));
  floors.push_back(Hall("F2", 1,
                        {Shop("wc-up", "", "Toilet", Rect(30, 16, 34, 20)),
                         Shop("cafe", "Upper Cafe", "cafe", Rect(20, 16, 24, 20))},
                        {}, {}, "F1"));
  return Venue("mall", 1, std::move(floors));
}

struct Fixture {
  Venue venue = Mall();
  RoutingGraph graph;
  PlaceIndex places;
  Fixture() {
    std::string why;
    EXPECT_TRUE(RoutingGraph::Build(venue, RoutingOptions(), &graph, &why)) << why;
    places = PlaceIndex::Build(venue, graph);
  }
};

const Fixture& F() {
  static const Fixture* f = new Fixture;
  return *f;
}

const Place& ById(const std::string& id) {
  const int i = F().places.FindById(id);
  EXPECT_GE(i, 0) << id;
  return F().places.places()[i >= 0 ? i : 0];
}

TEST(PlacesTest, EveryFeatureAndDeclaredLandmarkIsAPlaceWithAUniqueId) {
  // F1: 5 features, a door, stairs; F2: 2 features, stairs.
  EXPECT_EQ(F().places.places().size(), 10u);
  EXPECT_EQ(ById("F1-feature-4").name, "Kiosk");
  EXPECT_EQ(ById("cafe").floor, 0);
  EXPECT_EQ(ById("F2/cafe").name, "Upper Cafe");  // a duplicate id, qualified by its floor
  EXPECT_EQ(ById("stairs-F1").category, "stairs");  // a landmark's kind when it has no category
  EXPECT_EQ(ById("cafe-door").kind, LandmarkKind::kDoor);
  EXPECT_EQ(F().places.FindById("nowhere"), -1);
}

TEST(PlacesTest, ASolidShopIsEnteredAtItsDoorOrElseNextToIt) {
  const Place& cafe = ById("cafe");
  ASSERT_TRUE(cafe.has_entrance);
  // Just below its door at x 13, outside the shop.
  EXPECT_NEAR(cafe.entrance.x(), 13.0, 0.75);
  EXPECT_LT(cafe.entrance.y(), 14.0);
  EXPECT_GT(cafe.entrance.y(), 12.0);
  EXPECT_TRUE(F().venue.floors()[0].plan.IsWalkable(cafe.entrance));
  const Place& corner = ById("corner");
  ASSERT_TRUE(corner.has_entrance);
  EXPECT_LT(DistanceToPolygon(corner.entrance, corner.area), 1.5);
  EXPECT_TRUE(F().venue.floors()[0].plan.IsWalkable(corner.entrance));
}

TEST(PlacesTest, APlaceInAClosedRoomIsEnteredFromInsideItAndIsUnreachable) {
  const Place& shut = ById("wc-shut");
  ASSERT_TRUE(shut.has_entrance);
  // Inside the box, never through its wall.
  EXPECT_GT(shut.entrance.x(), 2.0);
  EXPECT_LT(shut.entrance.x(), 9.0);
  EXPECT_GT(shut.entrance.y(), 2.0);
  EXPECT_LT(shut.entrance.y(), 9.0);
  Route r;
  EXPECT_EQ(F().graph.FindRoute({0, Vec2(20, 12)}, {0, shut.entrance}, false, &r, nullptr),
            RouteError::kUnreachable);
}

TEST(PlacesTest, NamePrefixMatchesTheNameOrAnyWordCaseInsensitively) {
  auto names = [](const std::vector<int>& found) {
    std::vector<std::string> out;
    for (int i : found) out.push_back(F().places.places()[i].name);
    return out;
  };
  EXPECT_EQ(names(F().places.FindByNamePrefix("blue", 10)), std::vector<std::string>{"Blue Cafe"});
  EXPECT_EQ(names(F().places.FindByNamePrefix("CAF", 10)),
            (std::vector<std::string>{"Blue Cafe", "Upper Cafe"}));
  EXPECT_EQ(names(F().places.FindByNamePrefix("caf", 1)), std::vector<std::string>{"Blue Cafe"});
  EXPECT_TRUE(F().places.FindByNamePrefix("", 10).empty());
  EXPECT_TRUE(F().places.FindByNamePrefix("zzz", 10).empty());
}

TEST(PlacesTest, CategoriesAreNormalisedAndCounted) {
  std::string c;
  EXPECT_TRUE(NormalizeCategory("  Toilet ", &c));
  EXPECT_EQ(c, "toilet");
  EXPECT_TRUE(NormalizeCategory("baby_change-room2", &c));
  EXPECT_FALSE(NormalizeCategory("", &c));
  EXPECT_FALSE(NormalizeCategory("two words", &c));
  EXPECT_FALSE(NormalizeCategory(std::string(65, 'a'), &c));
  EXPECT_FALSE(NormalizeCategory("caf\xc3\xa9", &c));
  EXPECT_EQ(F().places.OfCategory("toilet").size(), 3u);  // "Toilet" on F2 too
  bool found = false;
  for (const auto& [name, n] : F().places.Categories()) {
    if (name != "toilet") continue;
    found = true;
    EXPECT_EQ(n, 3);
  }
  EXPECT_TRUE(found);
}

TEST(PlacesTest, TheNearestOfACategoryIsByWalkingAndSkipsWhatCannotBeReached) {
  // From the hall's left end: wc-shut is nearest in a straight line but closed off; wc-near
  // (F1, 30 m away) beats wc-up (upstairs, 25 m of stairs on top of the walk).
  const auto near = NearestOfCategory(F().places, F().graph, {0, Vec2(2, 16)}, "toilet", false, 5);
  ASSERT_EQ(near.size(), 2u);
  EXPECT_EQ(F().places.places()[near[0].first].id, "wc-near");
  EXPECT_EQ(F().places.places()[near[1].first].id, "wc-up");
  EXPECT_LT(near[0].second, near[1].second);
  // From upstairs, the one upstairs.
  const auto up = NearestOfCategory(F().places, F().graph, {1, Vec2(20, 5)}, "toilet", false, 1);
  ASSERT_EQ(up.size(), 1u);
  EXPECT_EQ(F().places.places()[up[0].first].id, "wc-up");
  // Accessible: no elevator joins the floors, so upstairs is out of reach from F1.
  const auto acc = NearestOfCategory(F().places, F().graph, {0, Vec2(2, 16)}, "toilet", true, 5);
  ASSERT_EQ(acc.size(), 1u);
  EXPECT_EQ(F().places.places()[acc[0].first].id, "wc-near");
  EXPECT_TRUE(NearestOfCategory(F().places, F().graph, {0, Vec2(2, 16)}, "atm", false, 5).empty());
}

}  // namespace
}  // namespace xins::engine
