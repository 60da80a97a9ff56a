#include "xins/engine/map/routing.h"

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

// The least distance from the segment p-q to any solid wall of the plan (a door or a screen
// may be walked through), sampled every 2 cm.
double WallDistance(const FloorPlan& plan, const Vec2& p, const Vec2& q) {
  double best = 1e9;
  const int n = std::max(1, static_cast<int>(std::ceil((q - p).norm() / 0.02)));
  for (int k = 0; k <= n; ++k) {
    const Vec2 x = p + (q - p) * (static_cast<double>(k) / n);
    for (const WallSegment& w : plan.walls()) {
      if (w.cross_possibility == 0.0) {
        best = std::min(best, (ClosestPointOnSegment(x, w.a, w.b) - x).norm());
      }
    }
  }
  return best;
}

Landmark Connector(const std::string& id, LandmarkKind kind, Ring area,
                   std::vector<std::string> connects) {
  Landmark l;
  l.id = id;
  l.kind = kind;
  l.area.outer = std::move(area);
  l.connects_floors = std::move(connects);
  return l;
}

// F1: a 40 x 20 hall. A solid wall at x = 20 from y = 0 to y = 16 (walk round its top end); a
// closed box of wall lines at 30..36 x 2..8 (walkable inside, no way in); a passable screen
// (crossing possibility 0.5) at x = 8 across the whole hall. Stairs at the hall's left end and
// an elevator at its right; F2 is an empty 40 x 20 hall with their peers; F3 is an empty hall
// that nothing joins.
Floor Hall(const std::string& name, int ordinal, bool furnished,
           std::vector<Landmark> landmarks) {
  FloorPlanSpec spec;
  spec.outline.push_back(Polygon{Rect(0, 0, 40, 20), {}});
  if (furnished) {
    spec.lines.push_back(WallLine{{Vec2(20, 0), Vec2(20, 16)}, 0.0, 1});
    spec.lines.push_back(
        WallLine{{Vec2(30, 2), Vec2(36, 2), Vec2(36, 8), Vec2(30, 8), Vec2(30, 2)}, 0.0, 2});
    spec.lines.push_back(WallLine{{Vec2(8, 0), Vec2(8, 20)}, 0.5, 3});
  }
  Floor f;
  f.name = name;
  f.ordinal = ordinal;
  f.width_m = 40;
  f.height_m = 20;
  std::string why;
  EXPECT_TRUE(FloorPlan::Build(std::move(spec), FloorPlanOptions(), &f.plan, &why)) << why;
  EXPECT_TRUE(LandmarkIndex::Build(std::move(landmarks), LandmarkIndexOptions(), &f.landmarks, &why))
      << why;
  return f;
}

Venue ThreeFloors() {
  std::vector<Floor> floors;
  floors.push_back(Hall("F1", 0, true,
                        {Connector("s1", LandmarkKind::kStairs, Rect(2, 2, 5, 5), {"F2"}),
                         Connector("e1", LandmarkKind::kElevator, Rect(37, 15, 39, 18), {"F2"})}));
  floors.push_back(Hall("F2", 1, false,
                        {Connector("s2", LandmarkKind::kStairs, Rect(2, 2, 5, 5), {"F1"}),
                         Connector("e2", LandmarkKind::kElevator, Rect(37, 15, 39, 18), {})}));
  floors.push_back(Hall("F3", 2, false, {}));
  return Venue("hall", 1, std::move(floors));
}

const Venue& TheVenue() {
  static const Venue* v = new Venue(ThreeFloors());
  return *v;
}

const RoutingGraph& Graph() {
  static const RoutingGraph* g = [] {
    auto* graph = new RoutingGraph;
    std::string why;
    EXPECT_TRUE(RoutingGraph::Build(TheVenue(), RoutingOptions(), graph, &why)) << why;
    return graph;
  }();
  return *g;
}

// Every leg's segments cross no solid wall and, but for each end's own first or last segment,
// keep the clearance (checked against the walls themselves, not the graph's grid).
void ExpectWalkable(const Route& r, const Venue& v, double clearance) {
  for (size_t l = 0; l < r.legs.size(); ++l) {
    const RouteLeg& leg = r.legs[l];
    const FloorPlan& plan = v.floors()[leg.floor].plan;
    ASSERT_GE(leg.points.size(), 2u);
    for (size_t k = 1; k < leg.points.size(); ++k) {
      const Vec2 &a = leg.points[k - 1], &b = leg.points[k];
      EXPECT_GT(plan.GetCrossPossibility(a, b), 0.0) << "leg " << l << " segment " << k;
      const bool end_segment = (l == 0 && k == 1) || (l + 1 == r.legs.size() && k + 1 == leg.points.size());
      if (!end_segment) {
        EXPECT_GE(WallDistance(plan, a, b), clearance - 0.02) << "leg " << l << " segment " << k;
      }
    }
  }
}

double PolylineLength(const Route& r) {
  double len = 0;
  for (const RouteLeg& leg : r.legs) {
    for (size_t k = 1; k < leg.points.size(); ++k) len += (leg.points[k] - leg.points[k - 1]).norm();
  }
  return len;
}

TEST(RoutingTest, GoesRoundASolidWallNearlyAsShortAsTheTrueShortestPath) {
  const RoutingGraph& g = Graph();
  Route r;
  std::string why;
  const Vec2 a(15, 3), b(25, 3);
  ASSERT_EQ(g.FindRoute({0, a}, {0, b}, false, &r, &why), RouteError::kOk) << why;
  ASSERT_EQ(r.legs.size(), 1u);
  EXPECT_EQ(r.legs[0].points.front(), a);
  EXPECT_EQ(r.legs[0].points.back(), b);
  ExpectWalkable(r, TheVenue(), g.options().clearance_m);
  EXPECT_NEAR(r.length_m, PolylineLength(r), 1e-9);
  // The shortest path with the clearance bends round the wall's end at (20, 16 + 0.3).
  const Vec2 corner(20, 16 + g.options().clearance_m);
  const double shortest = (corner - a).norm() + (b - corner).norm();
  EXPECT_GE(r.length_m, shortest - 0.05);
  EXPECT_LE(r.length_m, 1.05 * shortest);
}

TEST(RoutingTest, CrossesAPassableScreenAtItsCostAndNeverASolidWall) {
  const RoutingGraph& g = Graph();
  Route r;
  std::string why;
  ASSERT_EQ(g.FindRoute({0, Vec2(4, 10)}, {0, Vec2(12, 10)}, false, &r, &why), RouteError::kOk)
      << why;
  ExpectWalkable(r, TheVenue(), g.options().clearance_m);
  // Straight through the screen (there is no way round it): 8 m long, costing 8 m + 1 m more
  // for the metre-long lattice edge that crosses it at possibility 0.5.
  EXPECT_NEAR(r.length_m, 8.0, 0.3);
  EXPECT_GT(r.cost_m, r.length_m + 0.5);
}

TEST(RoutingTest, AClosedRoomIsUnreachableAndSaysSo) {
  const RoutingGraph& g = Graph();
  Route r;
  std::string why;
  EXPECT_EQ(g.FindRoute({0, Vec2(25, 10)}, {0, Vec2(33, 5)}, false, &r, &why),
            RouteError::kUnreachable);
  EXPECT_NE(why.find("closed off"), std::string::npos) << why;
  EXPECT_TRUE(r.legs.empty());
}

TEST(RoutingTest, AnEndOffTheWalkableAreaIsOffMap) {
  const RoutingGraph& g = Graph();
  Route r;
  std::string why;
  EXPECT_EQ(g.FindRoute({0, Vec2(-30, 10)}, {0, Vec2(25, 10)}, false, &r, &why),
            RouteError::kOffMap);
  EXPECT_NE(why.find("start"), std::string::npos) << why;
  EXPECT_EQ(g.FindRoute({0, Vec2(25, 10)}, {7, Vec2(25, 10)}, false, &r, &why),
            RouteError::kOffMap);
  EXPECT_NE(why.find("no such floor"), std::string::npos) << why;
  EXPECT_EQ(g.FindRoute({0, Vec2(NAN, 10)}, {0, Vec2(25, 10)}, false, &r, &why),
            RouteError::kOffMap);
  EXPECT_EQ(g.FindRoute({0, Vec2(1e300, -1e300)}, {0, Vec2(25, 10)}, false, &r, &why),
            RouteError::kOffMap);
  EXPECT_EQ(g.FindRoute({0, Vec2(25, 10)}, {0, Vec2(-3e9, 10)}, false, &r, &why),
            RouteError::kOffMap);
}

TEST(RoutingTest, ChangesFloorsByTheCheaperConnectorOrByElevatorWhenAccessible) {
  const RoutingGraph& g = Graph();
  Route r;
  std::string why;
  // From beside the stairs on F1 to the middle of F2: the stairs.
  ASSERT_EQ(g.FindRoute({0, Vec2(6, 6)}, {1, Vec2(20, 10)}, false, &r, &why), RouteError::kOk)
      << why;
  ASSERT_EQ(r.legs.size(), 2u);
  EXPECT_EQ(r.legs[0].floor, 0);
  EXPECT_EQ(r.legs[1].floor, 1);
  EXPECT_EQ(r.legs[0].via_kind, LandmarkKind::kStairs);
  EXPECT_EQ(r.legs[1].via_landmark, -1);
  EXPECT_EQ(r.legs[1].points.back(), Vec2(20, 10));
  ExpectWalkable(r, TheVenue(), g.options().clearance_m);
  // Accessible: the elevator at the far end, round the wall, through the screen.
  ASSERT_EQ(g.FindRoute({0, Vec2(6, 6)}, {1, Vec2(20, 10)}, true, &r, &why), RouteError::kOk)
      << why;
  ASSERT_EQ(r.legs.size(), 2u);
  EXPECT_EQ(r.legs[0].via_kind, LandmarkKind::kElevator);
  EXPECT_GT(r.length_m, 40.0);
  ExpectWalkable(r, TheVenue(), g.options().clearance_m);
}

TEST(RoutingTest, FloorsThatNoConnectorJoinsAreUnreachableAndSaySo) {
  const RoutingGraph& g = Graph();
  Route r;
  std::string why;
  EXPECT_EQ(g.FindRoute({0, Vec2(6, 6)}, {2, Vec2(20, 10)}, false, &r, &why),
            RouteError::kNoConnector);
  EXPECT_NE(why.find("floor F3 has no stairs"), std::string::npos) << why;
}

TEST(RoutingTest, CostsToRanksGoalsByWalkingNotStraightLineDistance) {
  const RoutingGraph& g = Graph();
  // From (19, 3): (21, 3) is 2 m away in a straight line but behind the wall; (12, 3) is 7 m
  // away through the screen... which costs more than its length; (33, 5) is in the closed box.
  const std::vector<double> c =
      g.CostsTo({0, Vec2(19, 3)}, {{0, Vec2(21, 3)}, {0, Vec2(16, 3)}, {0, Vec2(33, 5)}}, false);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_GT(c[0], 25.0);  // up to y = 16.3 and back down, both sides
  EXPECT_LT(c[1], 4.0);
  EXPECT_TRUE(std::isinf(c[2]));
  // The search agrees with FindRoute's cost (the lattice cost, before pulling straight).
  Route r;
  ASSERT_EQ(g.FindRoute({0, Vec2(19, 3)}, {0, Vec2(21, 3)}, false, &r, nullptr), RouteError::kOk);
  EXPECT_LE(r.length_m, c[0] + 1e-6);
}

TEST(RoutingTest, RandomRoutesOnTheHallAreAllWalkable) {
  const RoutingGraph& g = Graph();
  std::mt19937_64 rng(7);
  int routed = 0;
  for (int k = 0; k < 200; ++k) {
    RouteEnd a, b;
    a.floor = static_cast<int>(rng() % 2);
    b.floor = static_cast<int>(rng() % 2);
    ASSERT_TRUE(TheVenue().floors()[a.floor].plan.SampleWalkablePoint(rng, &a.point));
    ASSERT_TRUE(TheVenue().floors()[b.floor].plan.SampleWalkablePoint(rng, &b.point));
    Route r;
    std::string why;
    const RouteError e = g.FindRoute(a, b, false, &r, &why);
    if (e != RouteError::kOk) {
      // Only the closed box (or a point too near a wall to reach a node) may fail.
      continue;
    }
    ++routed;
    EXPECT_EQ(r.legs.front().points.front(), a.point);
    EXPECT_EQ(r.legs.back().points.back(), b.point);
    ExpectWalkable(r, TheVenue(), g.options().clearance_m);
  }
  EXPECT_GT(routed, 170);
}

TEST(RoutingTest, InstructionsDepartTurnTakeTheStairsAndArriveInOrder) {
  const RoutingGraph& g = Graph();
  Route r;
  // Round the wall's top end: north, a right turn at the corner, then south-east.
  ASSERT_EQ(g.FindRoute({0, Vec2(15, 3)}, {0, Vec2(25, 3)}, false, &r, nullptr), RouteError::kOk);
  std::vector<RouteInstruction> in = DescribeRoute(r, TheVenue());
  ASSERT_GE(in.size(), 3u);
  EXPECT_EQ(in.front().kind, "depart");
  EXPECT_EQ(in.front().text, "Head north");  // 69 degrees from east: nearer north than northeast
  EXPECT_EQ(in.back().kind, "arrive");
  EXPECT_NEAR(in.back().at_m, r.length_m, 1e-9);
  for (size_t k = 1; k < in.size(); ++k) EXPECT_GE(in[k].at_m, in[k - 1].at_m);
  bool right = false;
  for (const RouteInstruction& i : in) right = right || i.kind.find("right") != std::string::npos;
  EXPECT_TRUE(right);
  for (const RouteInstruction& i : in) EXPECT_EQ(i.kind.find("left"), std::string::npos) << i.text;
  // Upstairs: the stairs' instruction ends F1's leg and names the floor.
  ASSERT_EQ(g.FindRoute({0, Vec2(6, 6)}, {1, Vec2(20, 10)}, false, &r, nullptr), RouteError::kOk);
  in = DescribeRoute(r, TheVenue());
  const auto stairs = std::find_if(in.begin(), in.end(),
                                   [](const RouteInstruction& i) { return i.kind == "stairs"; });
  ASSERT_NE(stairs, in.end());
  EXPECT_NE(stairs->text.find("take the stairs up to F2"), std::string::npos) << stairs->text;
  EXPECT_EQ(stairs->leg, 0);
  EXPECT_EQ(stairs->point, static_cast<int>(r.legs[0].points.size()) - 1);
  EXPECT_EQ(in.back().kind, "arrive");
  EXPECT_EQ(in.back().leg, 1);
  EXPECT_EQ(in.back().text.rfind("In ", 0), 0u) << in.back().text;
}

TEST(RoutingTest, RejectsBadOptions) {
  RoutingGraph g;
  std::string why;
  RoutingOptions o;
  o.step_m = 0.0;
  EXPECT_FALSE(RoutingGraph::Build(TheVenue(), o, &g, &why));
  EXPECT_NE(why.find("step_m"), std::string::npos);
  o = RoutingOptions();
  o.clearance_m = NAN;
  EXPECT_FALSE(RoutingGraph::Build(TheVenue(), o, &g, &why));
}

}  // namespace
}  // namespace xins::engine

namespace xins::engine {
namespace {

// Two routes are the same: the same legs, points and costs.
void ExpectSameRoute(const Route& a, const Route& b) {
  ASSERT_EQ(a.legs.size(), b.legs.size());
  EXPECT_EQ(a.cost_m, b.cost_m);
  for (size_t l = 0; l < a.legs.size(); ++l) {
    EXPECT_EQ(a.legs[l].floor, b.legs[l].floor);
    EXPECT_EQ(a.legs[l].via_landmark, b.legs[l].via_landmark);
    EXPECT_EQ(a.legs[l].points, b.legs[l].points);
  }
}

TEST(RoutingStoreTest, AStoredGraphReadsBackAndRoutesExactlyAsTheBuiltOne) {
  const std::string blob = Graph().Serialize();
  RoutingGraph loaded;
  std::string why;
  ASSERT_TRUE(RoutingGraph::Deserialize(blob, TheVenue(), &loaded, &why)) << why;
  EXPECT_EQ(loaded.num_nodes(), Graph().num_nodes());
  EXPECT_EQ(loaded.num_edges(), Graph().num_edges());
  EXPECT_EQ(loaded.Serialize(), blob);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> x(0.5, 39.5), y(0.5, 19.5);
  for (int k = 0; k < 200; ++k) {
    const RouteEnd a{static_cast<int>(rng() % 2), Vec2(x(rng), y(rng))};
    const RouteEnd b{static_cast<int>(rng() % 2), Vec2(x(rng), y(rng))};
    Route built, read;
    const RouteError e1 = Graph().FindRoute(a, b, k % 3 == 0, &built, nullptr);
    const RouteError e2 = loaded.FindRoute(a, b, k % 3 == 0, &read, nullptr);
    ASSERT_EQ(e1, e2);
    if (e1 == RouteError::kOk) ExpectSameRoute(built, read);
  }
}

TEST(RoutingStoreTest, AGraphOfAnotherMapIsRefused) {
  // The same floors but F2 furnished: its walls differ.
  std::vector<Floor> floors;
  floors.push_back(Hall("F1", 0, true, {}));
  floors.push_back(Hall("F2", 1, true, {}));
  floors.push_back(Hall("F3", 2, false, {}));
  const Venue other("hall", 2, std::move(floors));
  RoutingGraph loaded;
  std::string why;
  EXPECT_FALSE(RoutingGraph::Deserialize(Graph().Serialize(), other, &loaded, &why));
  EXPECT_NE(why.find("not the floor it was built for"), std::string::npos) << why;
  // And one floor fewer.
  std::vector<Floor> two;
  two.push_back(Hall("F1", 0, true, {}));
  two.push_back(Hall("F2", 1, false, {}));
  EXPECT_FALSE(RoutingGraph::Deserialize(Graph().Serialize(), Venue("hall", 3, std::move(two)),
                                         &loaded, &why));
  EXPECT_NE(why.find("floors"), std::string::npos) << why;
}

TEST(RoutingStoreTest, ATruncatedOrDamagedGraphIsRefusedOrStillSound) {
  const std::string blob = Graph().Serialize();
  RoutingGraph loaded;
  std::string why;
  // Every truncation is refused.
  for (size_t n = 0; n < blob.size(); n += std::max<size_t>(1, blob.size() / 997)) {
    EXPECT_FALSE(RoutingGraph::Deserialize(blob.substr(0, n), TheVenue(), &loaded, &why)) << n;
  }
  // A flipped byte is refused, or makes a graph whose routes are still routes: no crash, and
  // every leg on a floor of the venue.
  std::mt19937 rng(3);
  int refused = 0;
  for (int k = 0; k < 300; ++k) {
    std::string bad = blob;
    bad[rng() % bad.size()] ^= static_cast<char>(1 + rng() % 255);
    if (!RoutingGraph::Deserialize(bad, TheVenue(), &loaded, &why)) {
      ++refused;
      continue;
    }
    Route r;
    if (loaded.FindRoute({0, Vec2(3, 10)}, {1, Vec2(30, 10)}, false, &r, nullptr) ==
        RouteError::kOk) {
      for (const RouteLeg& leg : r.legs) EXPECT_TRUE(leg.floor == 0 || leg.floor == 1);
    }
  }
  EXPECT_GT(refused, 0);
}

}  // namespace
}  // namespace xins::engine
