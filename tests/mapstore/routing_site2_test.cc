// Routes on ILC site2's 9 real floors (issue 33's must-show "every route is walkable" and
// "near-optimal routes"), with the connectors site2_venue.h declares.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <queue>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "site2_venue.h"
#include "xins/engine/map/places.h"
#include "xins/engine/map/routing.h"

namespace xins::mapstore {
namespace {

using engine::FloorPlan;
using engine::Route;
using engine::RouteEnd;
using engine::RouteError;
using engine::RoutingGraph;
using engine::Vec2;

struct Site2 {
  engine::Venue venue;
  RoutingGraph graph;
  engine::PlaceIndex places;
  std::vector<std::vector<int>> places_on;  // per floor, its places with an entrance
  double build_s = 0.0;
  double places_s = 0.0;
  std::string why;
};

const Site2& TheSite2() {
  static const Site2* s = [] {
    auto* out = new Site2;
    out->venue = testing::Site2Venue(&out->why);
    if (out->venue.floors().empty()) return out;
    const auto t0 = std::chrono::steady_clock::now();
    if (!RoutingGraph::Build(out->venue, engine::RoutingOptions(), &out->graph, &out->why)) {
      return out;
    }
    const auto t1 = std::chrono::steady_clock::now();
    out->build_s = std::chrono::duration<double>(t1 - t0).count();
    out->places = engine::PlaceIndex::Build(out->venue, out->graph);
    out->places_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    out->places_on.resize(out->venue.floors().size());
    for (size_t i = 0; i < out->places.places().size(); ++i) {
      const engine::Place& p = out->places.places()[i];
      if (p.has_entrance) out->places_on[p.floor].push_back(static_cast<int>(i));
    }
    return out;
  }();
  return *s;
}

// The least distance from segment p-q to a solid wall (sampled every 5 cm), up to `cap`.
double SolidWallDistance(const FloorPlan& plan, const Vec2& p, const Vec2& q, double cap) {
  const Vec2 lo = p.cwiseMin(q) - Vec2(cap, cap), hi = p.cwiseMax(q) + Vec2(cap, cap);
  std::vector<const engine::WallSegment*> near;
  for (const engine::WallSegment& w : plan.walls()) {
    if (w.cross_possibility > 0.0) continue;
    const Vec2 wlo = w.a.cwiseMin(w.b), whi = w.a.cwiseMax(w.b);
    if (whi.x() < lo.x() || wlo.x() > hi.x() || whi.y() < lo.y() || wlo.y() > hi.y()) continue;
    near.push_back(&w);
  }
  double best = cap;
  const int n = std::max(1, static_cast<int>(std::ceil((q - p).norm() / 0.05)));
  for (int k = 0; k <= n; ++k) {
    const Vec2 x = p + (q - p) * (static_cast<double>(k) / n);
    for (const engine::WallSegment* w : near) {
      best = std::min(best, (engine::ClosestPointOnSegment(x, w->a, w->b) - x).norm());
    }
  }
  return best;
}

// What a route must be: it starts and ends where asked, every segment stays walkable (checked
// every 10 cm), crosses no solid wall (the plan's GetCrossPossibility, and by brute force),
// and, but for the ends' own first and last segments, keeps the clearance from solid walls.
void ExpectWalkable(const Route& r, const engine::Venue& v, const RouteEnd& from,
                    const RouteEnd& to, double clearance, int* segments) {
  ASSERT_FALSE(r.legs.empty());
  EXPECT_EQ(r.legs.front().floor, from.floor);
  EXPECT_EQ(r.legs.back().floor, to.floor);
  EXPECT_LE((r.legs.front().points.front() - from.point).norm(), 2.0);
  EXPECT_LE((r.legs.back().points.back() - to.point).norm(), 2.0);
  double length = 0.0;
  for (size_t l = 0; l < r.legs.size(); ++l) {
    const engine::RouteLeg& leg = r.legs[l];
    const FloorPlan& plan = v.floors()[leg.floor].plan;
    ASSERT_GE(leg.points.size(), 1u);
    for (size_t k = 1; k < leg.points.size(); ++k) {
      const Vec2 &a = leg.points[k - 1], &b = leg.points[k];
      ++*segments;
      length += (b - a).norm();
      EXPECT_GT(plan.GetCrossPossibility(a, b), 0.0);
      EXPECT_GT(plan.GetCrossPossibilityBruteForce(a, b), 0.0);
      const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 0.1)));
      for (int s = 0; s <= n; ++s) {
        const Vec2 x = a + (b - a) * (static_cast<double>(s) / n);
        if (!plan.IsWalkable(x)) {
          ADD_FAILURE() << "floor " << v.floors()[leg.floor].name << ": (" << x.transpose()
                        << ") is not walkable";
          return;
        }
      }
      const bool end_segment =
          (l == 0 && k == 1) || (l + 1 == r.legs.size() && k + 1 == leg.points.size());
      if (!end_segment) {
        EXPECT_GE(SolidWallDistance(plan, a, b, clearance), clearance - 0.02)
            << "floor " << v.floors()[leg.floor].name << " segment (" << a.transpose()
            << ") - (" << b.transpose() << ")";
      }
    }
  }
  EXPECT_NEAR(r.length_m, length, 1e-6);
}

RouteEnd RandomEnd(const engine::Venue& v, int floor, std::mt19937_64* rng) {
  RouteEnd e;
  e.floor = floor;
  EXPECT_TRUE(v.floors()[floor].plan.SampleWalkablePoint(*rng, &e.point));
  return e;
}

// A random place of the floor (a shop, by its entrance), or a random walkable point.
RouteEnd RandomPlaceOrPoint(const Site2& s, int floor, bool place, std::mt19937_64* rng) {
  const std::vector<int>& on = s.places_on[floor];
  if (!place || on.empty()) return RandomEnd(s.venue, floor, rng);
  const engine::Place& p = s.places.places()[on[(*rng)() % on.size()]];
  return RouteEnd{p.floor, p.entrance};
}

TEST(RoutingSite2Test, AThousandRandomRoutesBetweenPointsAndPlacesAreAllWalkableHalfBetweenFloors) {
  const Site2& s = TheSite2();
  ASSERT_GT(s.graph.num_nodes(), 0u) << s.why;
  const int floors = static_cast<int>(s.venue.floors().size());
  ASSERT_EQ(floors, 9);
  std::printf("site2 graph: %zu nodes, %zu edges, %.1f MB, built in %.2f s, %.2f MB stored; "
              "%zu places (%zu with an entrance) in %.2f s\n",
              s.graph.num_nodes(), s.graph.num_edges(), s.graph.MemoryBytes() / 1e6, s.build_s,
              s.graph.Serialize().size() / 1e6, s.places.places().size(),
              [&] {
                size_t n = 0;
                for (const auto& on : s.places_on) n += on.size();
                return n;
              }(),
              s.places_s);
  std::mt19937_64 rng(33);
  int routed = 0, between = 0, off_map = 0, unreachable = 0, segments = 0;
  for (int k = 0; k < 1000; ++k) {
    const int fa = static_cast<int>(rng() % floors);
    int fb = fa;
    if (k % 2 == 1) fb = (fa + 1 + static_cast<int>(rng() % (floors - 1))) % floors;
    // Ends: points and places, each end a place half of the time.
    const RouteEnd a = RandomPlaceOrPoint(s, fa, rng() % 2 == 0, &rng);
    const RouteEnd b = RandomPlaceOrPoint(s, fb, rng() % 2 == 0, &rng);
    Route r;
    std::string why;
    const RouteError e = s.graph.FindRoute(a, b, false, &r, &why);
    if (e == RouteError::kOffMap) {
      ++off_map;
      EXPECT_FALSE(why.empty());
      continue;
    }
    if (e == RouteError::kUnreachable) {
      ++unreachable;
      EXPECT_FALSE(why.empty());
      continue;
    }
    ASSERT_EQ(e, RouteError::kOk);
    ++routed;
    if (fa != fb) {
      ++between;
      EXPECT_GE(r.legs.size(), 2u);
    }
    ExpectWalkable(r, s.venue, a, b, s.graph.options().clearance_m, &segments);
    if (::testing::Test::HasFailure()) return;
  }
  std::printf("routed %d of 1000 (%d between floors), %d segments checked; %d ends off the "
              "lattice (nearer a wall than the clearance, 3 m round), %d unreachable\n",
              routed, between, segments, off_map, unreachable);
  // A random walkable point is now and then in a pocket closed off from the corridors, or
  // squeezed between walls too close for the clearance; nearly all are not.
  EXPECT_GE(routed, 950);
  EXPECT_GE(between, 470);
}

// The reference: A* on a 0.25 m lattice with 16 neighbours, under the graph's own rule
// (RoutingGraph::SegmentOk: the clearance and no wall crossed) for its points and edges, from
// the lattice point nearest each end. Its points' validity is computed once per floor.
struct FineLattice {
  double step = 0.25;
  Vec2 origin = Vec2::Zero();
  int nx = 0, ny = 0;
  std::vector<uint8_t> valid;
  Vec2 At(int i, int j) const { return origin + Vec2((i + 0.5) * step, (j + 0.5) * step); }
};

const FineLattice& FineOf(const Site2& s, int floor) {
  static std::vector<std::unique_ptr<FineLattice>> cache(16);
  std::unique_ptr<FineLattice>& f = cache[floor];
  if (!f) {
    f = std::make_unique<FineLattice>();
    const engine::Floor& fl = s.venue.floors()[floor];
    f->nx = static_cast<int>(fl.width_m / f->step);
    f->ny = static_cast<int>(fl.height_m / f->step);
    f->valid.assign(static_cast<size_t>(f->nx) * f->ny, 0);
    for (int j = 0; j < f->ny; ++j) {
      for (int i = 0; i < f->nx; ++i) {
        const Vec2 p = f->At(i, j);
        f->valid[static_cast<size_t>(j) * f->nx + i] =
            fl.plan.IsWalkable(p) && s.graph.SegmentOk(floor, p, p, nullptr);
      }
    }
  }
  return *f;
}

double FineShortestPath(const Site2& s, int floor, const Vec2& a, const Vec2& b) {
  const FloorPlan& plan = s.venue.floors()[floor].plan;
  const FineLattice& fine = FineOf(s, floor);
  const int nx = fine.nx, ny = fine.ny;
  auto nearest = [&](const Vec2& p, int* ci, int* cj) {
    double best = 1e9;
    const int i0 = static_cast<int>((p.x() - fine.origin.x()) / fine.step);
    const int j0 = static_cast<int>((p.y() - fine.origin.y()) / fine.step);
    for (int j = std::max(0, j0 - 12); j <= std::min(ny - 1, j0 + 12); ++j) {
      for (int i = std::max(0, i0 - 12); i <= std::min(nx - 1, i0 + 12); ++i) {
        if (!fine.valid[static_cast<size_t>(j) * nx + i]) continue;
        if (plan.GetCrossPossibility(p, fine.At(i, j)) <= 0.0) continue;
        const double d = (fine.At(i, j) - p).norm();
        if (d < best) best = d, *ci = i, *cj = j;
      }
    }
    return best;
  };
  int si = 0, sj = 0, gi = 0, gj = 0;
  const double snap = nearest(a, &si, &sj) + nearest(b, &gi, &gj);
  if (snap > 1e8) return -1.0;
  static const int off[16][2] = {{1, 0}, {1, 1}, {0, 1}, {-1, 1}, {-1, 0}, {-1, -1}, {0, -1}, {1, -1},
                                 {2, 1}, {1, 2}, {-1, 2}, {-2, 1}, {-2, -1}, {-1, -2}, {1, -2}, {2, -1}};
  std::vector<double> g(static_cast<size_t>(nx) * ny, std::numeric_limits<double>::infinity());
  std::vector<uint8_t> closed(g.size(), 0);
  using E = std::pair<double, int>;
  std::priority_queue<E, std::vector<E>, std::greater<E>> open;
  const Vec2 goal = fine.At(gi, gj);
  const int start = sj * nx + si;
  g[start] = 0;
  open.emplace((fine.At(si, sj) - goal).norm(), start);
  while (!open.empty()) {
    const int c = open.top().second;
    open.pop();
    if (closed[c]) continue;
    closed[c] = 1;
    const int i = c % nx, j = c / nx;
    if (i == gi && j == gj) return g[c] + snap;
    for (const auto& o : off) {
      const int ni = i + o[0], nj = j + o[1];
      if (ni < 0 || nj < 0 || ni >= nx || nj >= ny) continue;
      const int m = nj * nx + ni;
      if (!fine.valid[m] || closed[m]) continue;
      const double gm = g[c] + fine.step * std::hypot(o[0], o[1]);
      if (gm >= g[m]) continue;
      double possibility = 0.0;
      if (!s.graph.SegmentOk(floor, fine.At(i, j), fine.At(ni, nj), &possibility) ||
          possibility < 1.0) {
        continue;
      }
      g[m] = gm;
      open.emplace(gm + (fine.At(ni, nj) - goal).norm(), m);
    }
  }
  return -1.0;
}

TEST(RoutingSite2Test, RoutesAreWithinFivePercentOfTheShortestPathOnAQuarterMeterGrid) {
  const Site2& s = TheSite2();
  ASSERT_GT(s.graph.num_nodes(), 0u) << s.why;
  std::mt19937_64 rng(5);
  int compared = 0;
  double worst = 0.0;
  for (int k = 0; k < 40 && compared < 6; ++k) {
    const int floor = static_cast<int>(rng() % s.venue.floors().size());
    const RouteEnd a = RandomEnd(s.venue, floor, &rng), b = RandomEnd(s.venue, floor, &rng);
    if ((a.point - b.point).norm() < 30.0) continue;  // long routes, with corners to cut
    Route r;
    if (s.graph.FindRoute(a, b, false, &r, nullptr) != RouteError::kOk) continue;
    const double fine = FineShortestPath(s, floor, a.point, b.point);
    ASSERT_GT(fine, 0.0) << "the fine grid finds no path where the route graph found one";
    const double ratio = r.length_m / fine;
    std::printf("floor %s: route %.1f m, fine-grid shortest %.1f m, ratio %.3f\n",
                s.venue.floors()[floor].name.c_str(), r.length_m, fine, ratio);
    EXPECT_LE(ratio, 1.05);
    worst = std::max(worst, ratio);
    ++compared;
  }
  EXPECT_EQ(compared, 6);
  std::printf("worst ratio %.3f over %d routes\n", worst, compared);
}

TEST(RoutingSite2Test, AccessibleRoutesTakeOnlyElevators) {
  const Site2& s = TheSite2();
  ASSERT_GT(s.graph.num_nodes(), 0u) << s.why;
  std::mt19937_64 rng(9);
  int checked = 0;
  for (int k = 0; k < 50 && checked < 20; ++k) {
    const RouteEnd a = RandomEnd(s.venue, 0, &rng), b = RandomEnd(s.venue, 8, &rng);
    Route r;
    if (s.graph.FindRoute(a, b, true, &r, nullptr) != RouteError::kOk) continue;
    ++checked;
    ASSERT_GE(r.legs.size(), 2u);
    for (size_t l = 0; l + 1 < r.legs.size(); ++l) {
      EXPECT_EQ(r.legs[l].via_kind, engine::LandmarkKind::kElevator);
    }
  }
  EXPECT_EQ(checked, 20);
}

}  // namespace
}  // namespace xins::mapstore
