#include "xins/engine/map/routing.h"

#include "xins/engine/state_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <queue>
#include <tuple>
#include <string>
#include <utility>
#include <vector>

namespace xins::engine {
namespace {

// The 16 lattice offsets: the 8 around a node, then the 8 knight's moves.
constexpr int kOffsets[16][2] = {{1, 0},  {1, 1},   {0, 1},  {-1, 1},  {-1, 0}, {-1, -1},
                                 {0, -1}, {1, -1},  {2, 1},  {1, 2},   {-1, 2}, {-2, 1},
                                 {-2, -1}, {-1, -2}, {1, -2}, {2, -1}};
// Where a node may sit in its cell, in eighths of a step from its lattice point, nearest
// first: the point itself, then 0.125 and 0.375 of a step each way (at most 0.25 step between
// neighbouring candidates, within the cell and across cells).
struct Nudge {
  int8_t dx, dy;
};
constexpr std::array<Nudge, 25> kNudges = [] {
  std::array<Nudge, 25> n{};
  constexpr int8_t kSteps[5] = {0, -1, 1, -3, 3};
  int k = 0;
  for (int8_t a : kSteps) {
    for (int8_t b : kSteps) n[k++] = {a, b};
  }
  // Nearest first (a stable insertion sort: constexpr).
  for (int i = 1; i < 25; ++i) {
    for (int j = i; j > 0 && n[j].dx * n[j].dx + n[j].dy * n[j].dy <
                                 n[j - 1].dx * n[j - 1].dx + n[j - 1].dy * n[j - 1].dy;
         --j) {
      const Nudge t = n[j];
      n[j] = n[j - 1];
      n[j - 1] = t;
    }
  }
  return n;
}();
// Edge k and edge kReverse[k] join the same two nodes.
constexpr int kReverse[16] = {4, 5, 6, 7, 0, 1, 2, 3, 12, 13, 14, 15, 8, 9, 10, 11};
// A segment's clearance is checked this often: half the clearance grid's cell, so that the
// cells of consecutive samples touch.
constexpr double kSampleM = 0.125;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxLatticePoints = 16e6;  // per floor

// "3 m", "2.5 m": d rounded to `decimals`.
std::string Meters(double d, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f m", decimals, d);
  std::string s = buf;
  // "3.0 m" -> "3 m".
  if (decimals > 0 && s.find(".0 m") == s.size() - 4) s.erase(s.size() - 4, 2);
  return s;
}

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

double ConnectorCost(const RoutingOptions& o, LandmarkKind kind) {
  switch (kind) {
    case LandmarkKind::kStairs:
      return o.stairs_cost_m;
    case LandmarkKind::kEscalator:
      return o.escalator_cost_m;
    default:
      return o.elevator_cost_m;
  }
}

bool Names(const Landmark& l, const std::string& floor) {
  return std::find(l.connects_floors.begin(), l.connects_floors.end(), floor) !=
         l.connects_floors.end();
}

}  // namespace

bool RoutingOptions::IsValid(std::string* why) const {
  if (!(step_m >= 0.25 && step_m <= 5.0)) return Fail(why, "routing step_m must be in [0.25, 5]");
  if (!(clearance_m >= 0.0 && clearance_m <= 1.5)) {
    return Fail(why, "routing clearance_m must be in [0, 1.5]");
  }
  if (!(max_snap_m > 0.0 && max_snap_m <= 50.0)) {
    return Fail(why, "routing max_snap_m must be in (0, 50]");
  }
  for (double c : {stairs_cost_m, escalator_cost_m, elevator_cost_m}) {
    if (!(c >= 0.0 && c <= 1e6)) return Fail(why, "routing connector costs must be in [0, 1e6]");
  }
  return true;
}

RoutingGraph::SolidWalls RoutingGraph::SolidWalls::Of(const FloorPlan& plan) {
  SolidWalls s;
  const Box2& b = plan.bounds();
  if (b.IsEmpty()) return s;
  s.origin = b.min;
  const auto& walls = plan.walls();
  // Each solid wall is listed in every bucket its box touches: 2 m buckets, coarser on a huge
  // floor (at most kMaxBuckets), and coarser again while the lists would exceed kMaxEntries
  // (long diagonal walls of a hostile upload).
  s.bucket = std::max(kMinBucketM, std::sqrt((b.Width() + 1.0) * (b.Height() + 1.0) / kMaxBuckets));
  auto span = [&](const WallSegment& w, int* i0, int* i1, int* j0, int* j1) {
    const Vec2 lo = w.a.cwiseMin(w.b) - s.origin, hi = w.a.cwiseMax(w.b) - s.origin;
    *i0 = std::clamp(static_cast<int>(lo.x() / s.bucket), 0, s.nx - 1);
    *i1 = std::clamp(static_cast<int>(hi.x() / s.bucket), 0, s.nx - 1);
    *j0 = std::clamp(static_cast<int>(lo.y() / s.bucket), 0, s.ny - 1);
    *j1 = std::clamp(static_cast<int>(hi.y() / s.bucket), 0, s.ny - 1);
  };
  for (;;) {
    s.nx = static_cast<int>(std::ceil(b.Width() / s.bucket)) + 1;
    s.ny = static_cast<int>(std::ceil(b.Height() / s.bucket)) + 1;
    double entries = 0.0;
    for (const WallSegment& w : walls) {
      if (w.cross_possibility > 0.0) continue;
      int i0, i1, j0, j1;
      span(w, &i0, &i1, &j0, &j1);
      entries += static_cast<double>(i1 - i0 + 1) * (j1 - j0 + 1);
    }
    if (entries <= kMaxEntries) break;
    s.bucket *= 2.0;
  }
  // Two passes into the CSR: the counts, then the walls.
  s.begin.assign(static_cast<size_t>(s.nx) * s.ny + 1, 0);
  for (const WallSegment& w : walls) {
    if (w.cross_possibility > 0.0) continue;
    int i0, i1, j0, j1;
    span(w, &i0, &i1, &j0, &j1);
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) ++s.begin[static_cast<size_t>(j) * s.nx + i + 1];
    }
  }
  for (size_t c = 1; c < s.begin.size(); ++c) s.begin[c] += s.begin[c - 1];
  s.walls.resize(s.begin.back());
  std::vector<uint32_t> fill(s.begin.begin(), s.begin.end() - 1);
  for (size_t w = 0; w < walls.size(); ++w) {
    if (walls[w].cross_possibility > 0.0) continue;
    int i0, i1, j0, j1;
    span(walls[w], &i0, &i1, &j0, &j1);
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        s.walls[fill[static_cast<size_t>(j) * s.nx + i]++] = static_cast<int32_t>(w);
      }
    }
  }
  return s;
}

double RoutingGraph::SolidWalls::DistanceAtLeast(const FloorPlan& plan, const Vec2& p,
                                                 double limit) const {
  const Vec2 q = p - origin;
  if (nx == 0 || !(q.x() > -limit && q.y() > -limit && q.x() < nx * bucket + limit &&
                   q.y() < ny * bucket + limit)) {
    return limit;
  }
  const int r = static_cast<int>(std::ceil(limit / bucket));
  const int ci = static_cast<int>(std::floor(q.x() / bucket));
  const int cj = static_cast<int>(std::floor(q.y() / bucket));
  double best = limit;
  const auto& all = plan.walls();
  for (int j = std::max(0, cj - r); j <= std::min(ny - 1, cj + r); ++j) {
    for (int i = std::max(0, ci - r); i <= std::min(nx - 1, ci + r); ++i) {
      const size_t c = static_cast<size_t>(j) * nx + i;
      for (uint32_t k = begin[c]; k < begin[c + 1]; ++k) {
        const WallSegment& w = all[walls[k]];
        best = std::min(best, (ClosestPointOnSegment(p, w.a, w.b) - p).norm());
      }
    }
  }
  return best;
}

bool RoutingGraph::Clear(int floor, const Vec2& p) const {
  const FloorPlan& plan = venue_->floors()[floor].plan;
  // The plan's clearance grid is a lower bound that counts every wall; only solid ones matter
  // here (a route goes through a door), so a point the grid finds too near is measured against
  // those exactly.
  if (plan.ClearanceAt(p) >= options_.clearance_m) return true;
  return solid_[floor].DistanceAtLeast(plan, p, options_.clearance_m) >= options_.clearance_m;
}

bool RoutingGraph::SegmentOk(int floor, const Vec2& a, const Vec2& b, double* possibility) const {
  const FloorPlan& plan = venue_->floors()[floor].plan;
  // The walls first: a segment through a solid one (most of those string pulling tries) is
  // refused by the plan's index, before any clearance sample.
  const double c = plan.GetCrossPossibility(a, b);
  if (possibility != nullptr) *possibility = c;
  if (c <= 0.0) return false;
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / kSampleM)));
  for (int k = 0; k <= n; ++k) {
    const Vec2 p = a + (b - a) * (static_cast<double>(k) / n);
    if (!Clear(floor, p)) return false;
  }
  return true;
}

Vec2 RoutingGraph::PointOf(int32_t node) const {
  const Node& n = nodes_[node];
  const FloorGrid& g = floors_[n.floor];
  return Vec2(g.x0 + (n.i + n.dx / 8.0) * g.step, g.y0 + (n.j + n.dy / 8.0) * g.step);
}

RoutingGraph::FloorGrid RoutingGraph::GridOf(const FloorPlan& plan, const RoutingOptions& options) {
  FloorGrid grid;
  const Box2& b = plan.bounds();
  if (b.IsEmpty()) return grid;
  // A huge floor (a hostile upload) gets a coarser lattice, at most kMaxLatticePoints.
  grid.step = std::max(options.step_m,
                       std::sqrt((b.Width() + 1.0) * (b.Height() + 1.0) / kMaxLatticePoints));
  grid.x0 = b.min.x() + 0.5 * grid.step;
  grid.y0 = b.min.y() + 0.5 * grid.step;
  grid.nx = std::max(0, static_cast<int>(std::floor((b.max.x() - grid.x0) / grid.step)) + 1);
  grid.ny = std::max(0, static_cast<int>(std::floor((b.max.y() - grid.y0) / grid.step)) + 1);
  return grid;
}

bool RoutingGraph::Build(const Venue& venue, const RoutingOptions& options, RoutingGraph* out,
                         std::string* why) {
  if (!options.IsValid(why)) return false;
  RoutingGraph g;
  g.options_ = options;
  g.venue_ = &venue;
  const auto& floors = venue.floors();
  for (const Floor& f : floors) {
    g.floors_.push_back(GridOf(f.plan, options));
    g.solid_.push_back(SolidWalls::Of(f.plan));
  }
  for (size_t f = 0; f < floors.size(); ++f) {
    const FloorPlan& plan = floors[f].plan;
    FloorGrid& grid = g.floors_[f];
    const double step = grid.step;
    grid.node_at.assign(static_cast<size_t>(grid.nx) * grid.ny, -1);
    for (int j = 0; j < grid.ny; ++j) {
      for (int i = 0; i < grid.nx; ++i) {
        for (const Nudge& d : kNudges) {
          const Vec2 p(grid.x0 + (i + d.dx / 8.0) * step, grid.y0 + (j + d.dy / 8.0) * step);
          if (!plan.IsWalkable(p) || !g.Clear(static_cast<int>(f), p)) continue;
          grid.node_at[static_cast<size_t>(j) * grid.nx + i] = static_cast<int32_t>(g.nodes_.size());
          g.nodes_.push_back({static_cast<int32_t>(f), i, j, 0, 0, d.dx, d.dy});
          break;
        }
      }
    }
  }
  // The lattice edges, each tested once and set in both directions.
  g.edge_possibility_.assign(g.nodes_.size() * 16, 0);
  for (size_t n = 0; n < g.nodes_.size(); ++n) {
    Node& node = g.nodes_[n];
    const FloorGrid& grid = g.floors_[node.floor];
    for (int k = 0; k < 16; ++k) {
      const int i = node.i + kOffsets[k][0], j = node.j + kOffsets[k][1];
      if (i < 0 || j < 0 || i >= grid.nx || j >= grid.ny) continue;
      const int32_t m = grid.node_at[static_cast<size_t>(j) * grid.nx + i];
      if (m < static_cast<int32_t>(n)) continue;  // none, or tested from m
      double c = 0.0;
      if (!g.SegmentOk(node.floor, g.PointOf(static_cast<int32_t>(n)), g.PointOf(m), &c)) continue;
      const uint8_t code = static_cast<uint8_t>(std::clamp(std::lround(c * 255.0), 1L, 255L));
      node.edges |= static_cast<uint16_t>(1u << k);
      g.nodes_[m].edges |= static_cast<uint16_t>(1u << kReverse[k]);
      g.edge_possibility_[n * 16 + k] = code;
      g.edge_possibility_[static_cast<size_t>(m) * 16 + kReverse[k]] = code;
    }
  }
  // Connectors: each floor-changing landmark's portal node, then the links between peers.
  struct Portal {
    int floor, landmark;
    int32_t node;
    Vec2 at;
  };
  std::vector<Portal> portals;
  for (size_t f = 0; f < floors.size(); ++f) {
    const auto& lms = floors[f].landmarks.landmarks();
    for (size_t l = 0; l < lms.size(); ++l) {
      if (!LandmarkKindChangesFloor(lms[l].kind)) continue;
      RouteEnd end{static_cast<int>(f), PolygonCentroid(lms[l].area)};
      const int32_t node = g.NearestNode(end);
      if (node < 0) continue;
      portals.push_back({static_cast<int>(f), static_cast<int>(l), node, end.point});
      g.floors_[f].connectors.push_back(node);
    }
  }
  for (const Portal& a : portals) {
    const Floor& fa = floors[a.floor];
    const Landmark& la = fa.landmarks.landmarks()[a.landmark];
    for (int fb = 0; fb < static_cast<int>(floors.size()); ++fb) {
      if (fb == a.floor || !Names(la, floors[fb].name)) continue;
      const Portal* best = nullptr;
      double best_d = kInf;
      for (const Portal& b : portals) {
        if (b.floor != fb) continue;
        const Landmark& lb = floors[fb].landmarks.landmarks()[b.landmark];
        if (lb.kind != la.kind) continue;
        if (!lb.connects_floors.empty() && !Names(lb, fa.name)) continue;
        const double d = (b.at - a.at).norm();
        if (d < best_d) best_d = d, best = &b;
      }
      if (best == nullptr) continue;
      const double ordinals = std::max(1, std::abs(floors[fb].ordinal - fa.ordinal));
      const float cost = static_cast<float>(ConnectorCost(options, la.kind) * ordinals);
      g.links_.push_back({a.node, best->node, a.landmark, best->landmark, la.kind, cost});
      g.links_.push_back({best->node, a.node, best->landmark, a.landmark, la.kind, cost});
    }
  }
  std::sort(g.links_.begin(), g.links_.end(), [](const Link& x, const Link& y) {
    return std::tie(x.from_node, x.to_node, x.from_landmark) <
           std::tie(y.from_node, y.to_node, y.from_landmark);
  });
  g.links_.erase(std::unique(g.links_.begin(), g.links_.end(),
                             [](const Link& x, const Link& y) {
                               return x.from_node == y.from_node && x.to_node == y.to_node &&
                                      x.kind == y.kind;
                             }),
                 g.links_.end());
  g.Finish();
  *out = std::move(g);
  return true;
}

void RoutingGraph::IndexNodes() {
  for (FloorGrid& grid : floors_) grid.node_at.assign(static_cast<size_t>(grid.nx) * grid.ny, -1);
  for (size_t n = 0; n < nodes_.size(); ++n) {
    FloorGrid& grid = floors_[nodes_[n].floor];
    grid.node_at[static_cast<size_t>(nodes_[n].j) * grid.nx + nodes_[n].i] = static_cast<int32_t>(n);
  }
}

void RoutingGraph::Finish() {
  IndexNodes();
  for (const Link& l : links_) nodes_[l.from_node].portal = 1;
  // The searches' adjacency: each lattice edge with its cost (its length over its crossing
  // possibility), in one array.
  adj_begin_.assign(nodes_.size() + 1, 0);
  adj_.clear();
  for (size_t n = 0; n < nodes_.size(); ++n) {
    const Node& node = nodes_[n];
    const FloorGrid& grid = floors_[node.floor];
    for (int k = 0; k < 16; ++k) {
      if (!(node.edges & (1u << k))) continue;
      const int32_t m = grid.node_at[static_cast<size_t>(node.j + kOffsets[k][1]) * grid.nx +
                                     node.i + kOffsets[k][0]];
      const double len = (PointOf(m) - PointOf(static_cast<int32_t>(n))).norm();
      adj_.push_back({m, static_cast<float>(len * 255.0 / edge_possibility_[n * 16 + k])});
    }
    adj_begin_[n + 1] = static_cast<uint32_t>(adj_.size());
  }
  // Connected parts, by a flood over the edges and links.
  component_.assign(nodes_.size(), -1);
  component_size_.clear();
  std::vector<int32_t> stack;
  for (size_t start = 0; start < nodes_.size(); ++start) {
    if (component_[start] >= 0) continue;
    const int32_t c = static_cast<int32_t>(component_size_.size());
    component_size_.push_back(0);
    component_[start] = c;
    stack.assign(1, static_cast<int32_t>(start));
    while (!stack.empty()) {
      const int32_t n = stack.back();
      stack.pop_back();
      ++component_size_[c];
      auto visit = [&](int32_t m) {
        if (component_[m] < 0) component_[m] = c, stack.push_back(m);
      };
      const Node& node = nodes_[n];
      for (uint32_t e = adj_begin_[n]; e < adj_begin_[n + 1]; ++e) visit(adj_[e].to);
      if (!node.portal) continue;
      auto it = std::lower_bound(links_.begin(), links_.end(), n,
                                 [](const Link& l, int32_t v) { return l.from_node < v; });
      for (; it != links_.end() && it->from_node == n; ++it) visit(it->to_node);
    }
  }
}

bool RoutingGraph::EntranceOf(int floor, const Polygon& area, const Vec2* door, Vec2* out) const {
  if (floor < 0 || floor >= static_cast<int>(floors_.size())) return false;
  const FloorGrid& grid = floors_[floor];
  if (grid.nx == 0) return false;
  Box2 box;
  if (door != nullptr) {
    box.Extend(*door);
  } else {
    box = RingBounds(area.outer);
  }
  if (box.IsEmpty()) return false;
  const double reach = options_.max_snap_m;
  const int i0 = std::max(0, static_cast<int>(std::floor((box.min.x() - reach - grid.x0) / grid.step)));
  const int j0 = std::max(0, static_cast<int>(std::floor((box.min.y() - reach - grid.y0) / grid.step)));
  const int i1 = std::min(grid.nx - 1, static_cast<int>(std::ceil((box.max.x() + reach - grid.x0) / grid.step)));
  const int j1 = std::min(grid.ny - 1, static_cast<int>(std::ceil((box.max.y() + reach - grid.y0) / grid.step)));
  int32_t best = -1;
  double best_d = kInf;
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const int32_t n = grid.node_at[static_cast<size_t>(j) * grid.nx + i];
      if (n < 0) continue;
      const Vec2 p = PointOf(n);
      Vec2 target = door != nullptr ? *door : p;
      const double d = door != nullptr ? (p - *door).norm() : DistanceToPolygon(p, area, &target);
      if (d > reach) continue;
      // The node must see the place: no solid wall between them but the place's own, which
      // the walk stops just short of (5 cm).
      if (d > 0.0) {
        const Vec2 near = target + (p - target) * (std::min(0.05, 0.5 * d) / d);
        if (venue_->floors()[floor].plan.GetCrossPossibility(p, near) <= 0.0) continue;
      }
      const bool larger = best >= 0 && component_size_[component_[n]] > component_size_[component_[best]];
      const bool same = best >= 0 && component_[n] == component_[best];
      if (best < 0 || larger || (same && d < best_d)) best = n, best_d = d;
    }
  }
  if (best < 0) return false;
  *out = PointOf(best);
  return true;
}

namespace {
constexpr char kGraphTag[5] = "XRG2";
// Walls and landmarks per floor, the map's fingerprint in a stored graph.
void FloorCounts(const Floor& f, uint32_t* walls, uint32_t* landmarks) {
  *walls = static_cast<uint32_t>(f.plan.walls().size());
  *landmarks = static_cast<uint32_t>(f.landmarks.size());
}
}  // namespace

std::string RoutingGraph::Serialize() const {
  StateWriter w;
  w.Tag(kGraphTag);
  for (double v : {options_.step_m, options_.clearance_m, options_.max_snap_m,
                   options_.stairs_cost_m, options_.escalator_cost_m, options_.elevator_cost_m}) {
    w.F64(v);
  }
  w.U32(static_cast<uint32_t>(floors_.size()));
  std::vector<uint32_t> per_floor(floors_.size(), 0);
  for (const Node& n : nodes_) ++per_floor[n.floor];
  for (size_t f = 0; f < floors_.size(); ++f) {
    const FloorGrid& g = floors_[f];
    uint32_t walls, landmarks;
    FloorCounts(venue_->floors()[f], &walls, &landmarks);
    w.U32(walls);
    w.U32(landmarks);
    w.F64(g.x0);
    w.F64(g.y0);
    w.F64(g.step);
    w.I32(g.nx);
    w.I32(g.ny);
    w.U32(static_cast<uint32_t>(g.connectors.size()));
    w.I32Array(g.connectors.data(), g.connectors.size());
    w.U32(per_floor[f]);
  }
  // Nodes are in floor order, and within a floor in lattice order (Build's loops).
  for (size_t n = 0; n < nodes_.size(); ++n) {
    const Node& node = nodes_[n];
    w.U32(static_cast<uint32_t>(node.j) * static_cast<uint32_t>(floors_[node.floor].nx) +
          static_cast<uint32_t>(node.i));
    w.U32(node.edges);
    w.U8(static_cast<uint8_t>(node.dx));
    w.U8(static_cast<uint8_t>(node.dy));
    for (int k = 0; k < 16; ++k) {
      if (node.edges & (1u << k)) w.U8(edge_possibility_[n * 16 + k]);
    }
  }
  w.U32(static_cast<uint32_t>(links_.size()));
  for (const Link& l : links_) {
    w.I32(l.from_node);
    w.I32(l.to_node);
    w.I32(l.from_landmark);
    w.I32(l.to_landmark);
    w.I32(static_cast<int32_t>(l.kind));
    w.F64(l.cost_m);
  }
  return w.Release();
}

bool RoutingGraph::Deserialize(std::string_view blob, const Venue& venue, RoutingGraph* out,
                               std::string* why) {
  StateReader r(blob);
  RoutingGraph g;
  g.venue_ = &venue;
  auto fail = [&](const std::string& what) {
    r.Fail(what);
    return Fail(why, "stored routing graph: " + r.error());
  };
  if (!r.Tag(kGraphTag, "routing graph")) return fail("not a routing graph of this format");
  RoutingOptions& o = g.options_;
  for (double* v : {&o.step_m, &o.clearance_m, &o.max_snap_m, &o.stairs_cost_m,
                    &o.escalator_cost_m, &o.elevator_cost_m}) {
    r.F64(v);
  }
  std::string bad;
  if (!r.ok() || !o.IsValid(&bad)) return fail("options: " + bad);
  const auto& floors = venue.floors();
  uint32_t num_floors = 0;
  if (!r.U32(&num_floors) || num_floors != floors.size()) {
    return fail("built for " + std::to_string(num_floors) + " floors, the map has " +
                std::to_string(floors.size()));
  }
  std::vector<uint32_t> per_floor(floors.size());
  for (size_t f = 0; f < floors.size(); ++f) {
    uint32_t walls, landmarks, want_walls, want_landmarks;
    FloorCounts(floors[f], &want_walls, &want_landmarks);
    FloorGrid grid;
    r.U32(&walls);
    r.U32(&landmarks);
    r.F64(&grid.x0);
    r.F64(&grid.y0);
    r.F64(&grid.step);
    r.I32(&grid.nx);
    r.I32(&grid.ny);
    const FloorGrid want = GridOf(floors[f].plan, o);
    if (!r.ok() || walls != want_walls || landmarks != want_landmarks || grid.x0 != want.x0 ||
        grid.y0 != want.y0 || grid.step != want.step || grid.nx != want.nx || grid.ny != want.ny) {
      return fail("floor " + floors[f].name + " is not the floor it was built for");
    }
    size_t n = 0;
    if (!r.Count(4, std::numeric_limits<uint32_t>::max(), &n) || !r.I32Array(n, &grid.connectors)) {
      return fail("truncated");
    }
    if (!r.U32(&per_floor[f])) return fail("truncated");
    g.floors_.push_back(std::move(grid));
    g.solid_.push_back(SolidWalls::Of(floors[f].plan));
  }
  for (size_t f = 0; f < floors.size(); ++f) {
    const FloorGrid& grid = g.floors_[f];
    const uint64_t cells = static_cast<uint64_t>(grid.nx) * static_cast<uint64_t>(grid.ny);
    if (per_floor[f] > cells || per_floor[f] > r.remaining() / 10) return fail("truncated");
    int64_t last = -1;
    for (uint32_t k = 0; k < per_floor[f]; ++k) {
      uint32_t cell = 0, edges = 0;
      uint8_t dx = 0, dy = 0;
      if (!r.U32(&cell) || !r.U32(&edges) || !r.U8(&dx) || !r.U8(&dy)) return fail("truncated");
      const auto nudge_ok = [](uint8_t v) { return static_cast<int8_t>(v) >= -3 && static_cast<int8_t>(v) <= 3; };
      if (cell >= cells || static_cast<int64_t>(cell) <= last || edges > 0xffff ||
          !nudge_ok(dx) || !nudge_ok(dy)) {
        return fail("a node off its floor's lattice");
      }
      last = cell;
      const size_t n = g.nodes_.size();
      g.nodes_.push_back({static_cast<int32_t>(f), static_cast<int32_t>(cell % grid.nx),
                          static_cast<int32_t>(cell / grid.nx), static_cast<uint16_t>(edges), 0,
                          static_cast<int8_t>(dx), static_cast<int8_t>(dy)});
      g.edge_possibility_.resize((n + 1) * 16, 0);
      for (int e = 0; e < 16; ++e) {
        if (!(edges & (1u << e))) continue;
        if (!r.U8(&g.edge_possibility_[n * 16 + e]) || g.edge_possibility_[n * 16 + e] == 0) {
          return fail("an edge without its crossing possibility");
        }
      }
    }
  }
  for (size_t f = 0; f < floors.size(); ++f) {
    for (int32_t c : g.floors_[f].connectors) {
      if (c < 0 || static_cast<size_t>(c) >= g.nodes_.size() || g.nodes_[c].floor != static_cast<int32_t>(f)) {
        return fail("a connector off its floor");
      }
    }
  }
  g.IndexNodes();  // to check the edges
  for (size_t n = 0; n < g.nodes_.size(); ++n) {
    const Node& node = g.nodes_[n];
    const FloorGrid& grid = g.floors_[node.floor];
    for (int k = 0; k < 16; ++k) {
      if (!(node.edges & (1u << k))) continue;
      const int i = node.i + kOffsets[k][0], j = node.j + kOffsets[k][1];
      const int32_t m = i < 0 || j < 0 || i >= grid.nx || j >= grid.ny
                            ? -1
                            : grid.node_at[static_cast<size_t>(j) * grid.nx + i];
      if (m < 0 || !(g.nodes_[m].edges & (1u << kReverse[k])) ||
          g.edge_possibility_[static_cast<size_t>(m) * 16 + kReverse[k]] !=
              g.edge_possibility_[n * 16 + k]) {
        return fail("an edge to no node, or one way only");
      }
    }
  }
  size_t num_links = 0;
  if (!r.Count(28, std::numeric_limits<uint32_t>::max(), &num_links)) return fail("truncated");
  for (size_t k = 0; k < num_links; ++k) {
    Link l;
    int32_t kind = 0;
    double cost = 0.0;
    r.I32(&l.from_node);
    r.I32(&l.to_node);
    r.I32(&l.from_landmark);
    r.I32(&l.to_landmark);
    r.I32(&kind);
    r.F64(&cost);
    if (!r.ok()) return fail("truncated");
    l.kind = static_cast<LandmarkKind>(kind);
    l.cost_m = static_cast<float>(cost);
    auto landmark_ok = [&](int32_t node, int32_t landmark) {
      if (node < 0 || static_cast<size_t>(node) >= g.nodes_.size()) return false;
      const LandmarkIndex& lms = floors[g.nodes_[node].floor].landmarks;
      return landmark >= 0 && static_cast<size_t>(landmark) < lms.size() &&
             lms.landmarks()[landmark].kind == l.kind;
    };
    if (!LandmarkKindChangesFloor(l.kind) || !landmark_ok(l.from_node, l.from_landmark) ||
        !landmark_ok(l.to_node, l.to_landmark) || !(cost >= 0.0 && cost <= 1e9) ||
        (!g.links_.empty() && g.links_.back().from_node > l.from_node)) {
      return fail("a link that joins no connectors of this map");
    }
    g.links_.push_back(l);
  }
  if (!r.AtEnd()) return fail("bytes after the end");
  g.Finish();
  *out = std::move(g);
  return true;
}

int32_t RoutingGraph::NearestNode(const RouteEnd& end) const {
  if (end.floor < 0 || end.floor >= static_cast<int>(floors_.size())) return -1;
  if (!std::isfinite(end.point.x()) || !std::isfinite(end.point.y())) return -1;
  const FloorGrid& grid = floors_[end.floor];
  const FloorPlan& plan = venue_->floors()[end.floor].plan;
  if (grid.nx == 0) return -1;
  const double step = grid.step;
  // Off the lattice's box by more than the snap: nothing near (and no index arithmetic on a
  // point a hostile client put at 1e300).
  const double margin = options_.max_snap_m + step;
  if (!(end.point.x() > grid.x0 - margin && end.point.x() < grid.x0 + grid.nx * step + margin &&
        end.point.y() > grid.y0 - margin && end.point.y() < grid.y0 + grid.ny * step + margin)) {
    return -1;
  }
  const int r = static_cast<int>(std::ceil(options_.max_snap_m / step));
  const int ci = static_cast<int>(std::lround((end.point.x() - grid.x0) / step));
  const int cj = static_cast<int>(std::lround((end.point.y() - grid.y0) / step));
  std::vector<std::pair<double, int32_t>> near;
  for (int j = std::max(0, cj - r); j <= std::min(grid.ny - 1, cj + r); ++j) {
    for (int i = std::max(0, ci - r); i <= std::min(grid.nx - 1, ci + r); ++i) {
      const int32_t n = grid.node_at[static_cast<size_t>(j) * grid.nx + i];
      if (n < 0) continue;
      const double d = (PointOf(n) - end.point).norm();
      if (d <= options_.max_snap_m) near.emplace_back(d, n);
    }
  }
  std::sort(near.begin(), near.end());
  for (const auto& [d, n] : near) {
    // The walk onto the lattice may pass near a wall (a start beside a shop front), but
    // crosses no solid one.
    if (plan.GetCrossPossibility(end.point, PointOf(n)) > 0.0) return n;
  }
  return -1;
}

size_t RoutingGraph::num_edges() const {
  size_t e = 0;
  for (const Node& n : nodes_) e += static_cast<size_t>(__builtin_popcount(n.edges));
  return e / 2 + links_.size() / 2;
}

size_t RoutingGraph::MemoryBytes() const {
  size_t b = sizeof(*this) + nodes_.capacity() * sizeof(Node) + edge_possibility_.capacity() +
             adj_begin_.capacity() * sizeof(uint32_t) + adj_.capacity() * sizeof(Adjacent) +
             (component_.capacity() + component_size_.capacity()) * sizeof(int32_t) +
             links_.capacity() * sizeof(Link);
  for (const FloorGrid& g : floors_) {
    b += sizeof(g) + g.node_at.capacity() * sizeof(int32_t) +
         g.connectors.capacity() * sizeof(int32_t);
  }
  for (const SolidWalls& s : solid_) {
    b += sizeof(s) + s.begin.capacity() * sizeof(uint32_t) + s.walls.capacity() * sizeof(int32_t);
  }
  return b;
}

// One search's state: cost and parents per node, valid where stamp == generation (so that a
// thread's array is reset by a counter, not rewritten, from query to query); one 16-byte record
// a node, so that relaxing an edge touches one cache line.
struct RoutingGraph::Search {
  struct Label {
    uint32_t stamp = 0;
    float g = 0.0f;
    int32_t parent = -1;
    int32_t parent_link = -1;  // the link taken into the node, or -1
  };
  std::vector<Label> label;
  uint32_t generation = 0;
  int32_t start = -1;
  int goal_floor = -1;
  Vec2 goal_xy = Vec2::Zero();
  bool single_goal = false;
  int32_t reached = -1;

  void Reset(size_t n) {
    if (label.size() != n) {
      label.assign(n, Label());
      generation = 0;
    }
    if (++generation == 0) {
      for (Label& l : label) l.stamp = 0;
      generation = 1;
    }
  }
  bool Seen(int32_t n) const { return label[n].stamp == generation; }
  float Cost(int32_t n) const {
    return Seen(n) ? label[n].g : std::numeric_limits<float>::infinity();
  }
};

void RoutingGraph::RunSearch(Search* s, const std::vector<int32_t>& goals, bool accessible) const {
  std::vector<uint8_t> is_goal;  // only for several goals
  size_t left = goals.size();
  if (!s->single_goal) {
    is_goal.assign(nodes_.size(), 0);
    for (int32_t n : goals) {
      if (n >= 0 && !is_goal[n]) is_goal[n] = 1; else if (n < 0 || is_goal[n]) --left;
    }
  }
  auto heuristic = [&](int32_t n) -> double {
    if (!s->single_goal) return 0.0;
    const Node& node = nodes_[n];
    const Vec2 p = PointOf(n);
    if (node.floor == s->goal_floor) return (p - s->goal_xy).norm();
    double h = kInf;
    for (int32_t c : floors_[node.floor].connectors) h = std::min(h, (PointOf(c) - p).norm());
    return std::isfinite(h) ? h : 0.0;
  };
  struct Entry {
    double f;  // g + h
    float g;   // the node's cost when queued: stale once the node's cost is lower
    int32_t node;
    bool operator>(const Entry& o) const { return f > o.f; }
  };
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  s->label[s->start] = {s->generation, 0.0f, -1, -1};
  open.push({heuristic(s->start), 0.0f, s->start});
  while (!open.empty() && left > 0) {
    const Entry top = open.top();
    open.pop();
    const int32_t n = top.node;
    if (top.g > s->label[n].g) continue;  // a stale entry
    const double gn = s->label[n].g;
    if (s->single_goal) {
      if (n == goals[0]) {
        s->reached = n;
        return;
      }
    } else if (is_goal[n]) {
      is_goal[n] = 0;
      --left;
    }
    const Node& node = nodes_[n];
    auto relax = [&](int32_t m, double cost, int32_t link) {
      const float gm = static_cast<float>(gn + cost);
      if (gm < s->Cost(m)) {
        s->label[m] = {s->generation, gm, n, link};
        open.push({gm + heuristic(m), gm, m});
      }
    };
    for (uint32_t e = adj_begin_[n]; e < adj_begin_[n + 1]; ++e) relax(adj_[e].to, adj_[e].cost_m, -1);
    if (node.portal) {
      auto it = std::lower_bound(links_.begin(), links_.end(), n,
                                 [](const Link& l, int32_t v) { return l.from_node < v; });
      for (; it != links_.end() && it->from_node == n; ++it) {
        if (accessible && it->kind != LandmarkKind::kElevator) continue;
        relax(it->to_node, it->cost_m, static_cast<int32_t>(it - links_.begin()));
      }
    }
  }
}

RouteError RoutingGraph::FindRoute(const RouteEnd& from, const RouteEnd& to, bool accessible,
                                   Route* out, std::string* why) const {
  *out = Route();
  auto off_map = [&](const char* which, const RouteEnd& e) {
    if (why != nullptr) {
      *why = std::string("the ") + which + " is off the walkable area" +
             (e.floor >= 0 && e.floor < static_cast<int>(floors_.size())
                  ? " of floor " + venue_->floors()[e.floor].name
                  : std::string(" (no such floor)")) +
             ": no route node within " + Meters(options_.max_snap_m, 1) +
             " that a straight walk reaches";
    }
    return RouteError::kOffMap;
  };
  const int32_t a = NearestNode(from);
  if (a < 0) return off_map("start", from);
  const int32_t b = NearestNode(to);
  if (b < 0) return off_map("goal", to);
  if (from.floor != to.floor) {
    for (const RouteEnd* e : {&from, &to}) {
      if (!floors_[e->floor].connectors.empty()) continue;
      if (why != nullptr) {
        *why = "floor " + venue_->floors()[e->floor].name +
               " has no stairs, escalator or elevator joining it to another floor (a landmark "
               "of one of those kinds, naming the floors it connects)";
      }
      return RouteError::kNoConnector;
    }
  }
  thread_local Search s;
  s.Reset(nodes_.size());
  s.start = a;
  s.single_goal = true;
  s.goal_floor = to.floor;
  s.goal_xy = PointOf(b);
  s.reached = -1;
  RunSearch(&s, {b}, accessible);
  if (s.reached < 0) {
    if (why != nullptr) {
      const bool floors_differ = from.floor != to.floor;
      *why = floors_differ
                 ? "no route from floor " + venue_->floors()[from.floor].name + " to floor " +
                       venue_->floors()[to.floor].name +
                       (accessible ? " by elevator" : std::string()) +
                       ": no connector (stairs, escalator, elevator) joins the walkable parts "
                       "of the two"
                 : "no route: the goal is closed off from the start on floor " +
                       venue_->floors()[to.floor].name;
    }
    return RouteError::kUnreachable;
  }
  // The lattice path, goal first, split into floors at the links.
  std::vector<std::vector<int32_t>> runs(1);
  std::vector<int32_t> run_links;  // the link that ends each run but the last, reversed order
  for (int32_t n = s.reached; n >= 0; n = s.label[n].parent) {
    runs.back().push_back(n);
    if (s.label[n].parent_link >= 0) {
      run_links.push_back(s.label[n].parent_link);
      runs.emplace_back();
    }
  }
  std::reverse(runs.begin(), runs.end());
  std::reverse(run_links.begin(), run_links.end());
  for (size_t r = 0; r < runs.size(); ++r) {
    std::vector<int32_t>& run = runs[r];
    std::reverse(run.begin(), run.end());
    RouteLeg leg;
    leg.floor = nodes_[run.front()].floor;
    std::vector<Vec2> pts;
    if (r == 0) pts.push_back(from.point);
    for (int32_t n : run) pts.push_back(PointOf(n));
    if (r + 1 == runs.size()) pts.push_back(to.point);
    // Pull the path straight: from each kept point, the farthest later point it sees.
    std::vector<Vec2>& kept = leg.points;
    kept.push_back(pts.front());
    size_t i = 0;
    while (i + 1 < pts.size()) {
      size_t j = i + 1;
      for (size_t k = pts.size() - 1; k > i + 1; --k) {
        // An end's own snap segment may skirt a wall; everything else keeps the clearance.
        double c = 0.0;
        if (SegmentOk(leg.floor, pts[i], pts[k], &c) && c >= 1.0) {
          j = k;
          break;
        }
      }
      kept.push_back(pts[j]);
      i = j;
    }
    if (r + 1 < runs.size()) {
      const Link& l = links_[run_links[r]];
      leg.via_landmark = l.from_landmark;
      leg.via_kind = l.kind;
      out->cost_m += l.cost_m;
    }
    for (size_t k = 1; k < kept.size(); ++k) {
      const double d = (kept[k] - kept[k - 1]).norm();
      leg.length_m += d;
      out->cost_m += d / std::max(1e-3, venue_->floors()[leg.floor].plan.GetCrossPossibility(
                                             kept[k - 1], kept[k]));
    }
    // Consecutive duplicates (a start on its node) say nothing.
    kept.erase(std::unique(kept.begin(), kept.end()), kept.end());
    out->length_m += leg.length_m;
    out->legs.push_back(std::move(leg));
  }
  return RouteError::kOk;
}

std::vector<double> RoutingGraph::CostsTo(const RouteEnd& from, const std::vector<RouteEnd>& goals,
                                          bool accessible) const {
  std::vector<double> out(goals.size(), kInf);
  const int32_t a = NearestNode(from);
  if (a < 0) return out;
  std::vector<int32_t> nodes(goals.size());
  for (size_t k = 0; k < goals.size(); ++k) nodes[k] = NearestNode(goals[k]);
  thread_local Search s;
  s.Reset(nodes_.size());
  s.start = a;
  s.single_goal = false;
  RunSearch(&s, nodes, accessible);
  for (size_t k = 0; k < goals.size(); ++k) {
    if (nodes[k] >= 0 && s.Seen(nodes[k])) out[k] = s.label[nodes[k]].g;
  }
  return out;
}

namespace {


// Compass name of the direction of v (x east, y north).
std::string Compass(const Vec2& v) {
  static const char* const kNames[8] = {"east",  "northeast", "north", "northwest",
                                        "west",  "southwest", "south", "southeast"};
  const double a = std::atan2(v.y(), v.x());  // counter-clockwise from east
  const int k = static_cast<int>(std::lround(a / (M_PI / 4.0)));
  return kNames[((k % 8) + 8) % 8];
}

}  // namespace

std::vector<RouteInstruction> DescribeRoute(const Route& route, const Venue& venue) {
  std::vector<RouteInstruction> out;
  double walked = 0.0, last_at = 0.0;
  auto add = [&](std::string kind, const std::string& action, int leg, int point) {
    RouteInstruction i;
    i.kind = std::move(kind);
    i.leg = leg;
    i.point = point;
    i.at_m = walked;
    const double ahead = walked - last_at;
    i.text = ahead >= 1.0 ? "In " + Meters(ahead, 0) + ", " + action : action;
    i.text[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(i.text[0])));
    last_at = walked;
    out.push_back(std::move(i));
  };
  for (size_t l = 0; l < route.legs.size(); ++l) {
    const std::vector<Vec2>& pts = route.legs[l].points;
    const int leg = static_cast<int>(l);
    if (l == 0) {
      Vec2 first = Vec2::Zero();
      for (size_t k = 1; k < pts.size() && first.norm() == 0.0; ++k) first = pts[k] - pts[0];
      add("depart", first.norm() > 0.0 ? "head " + Compass(first) : "start here", leg, 0);
    }
    for (size_t k = 1; k < pts.size(); ++k) {
      walked += (pts[k] - pts[k - 1]).norm();
      if (k + 1 >= pts.size()) break;
      const Vec2 in = pts[k] - pts[k - 1], next = pts[k + 1] - pts[k];
      if (in.norm() == 0.0 || next.norm() == 0.0) continue;
      const double cross = in.x() * next.y() - in.y() * next.x();
      const double turn = std::atan2(cross, in.dot(next)) * 180.0 / M_PI;  // > 0: left
      const double a = std::fabs(turn);
      if (a < 20.0) continue;
      const std::string side = turn > 0 ? "left" : "right";
      if (a >= 160.0) {
        add("u_turn", "make a U-turn", leg, static_cast<int>(k));
      } else if (a < 60.0) {
        add("slight_" + side, "bear " + side, leg, static_cast<int>(k));
      } else if (a >= 120.0) {
        add("sharp_" + side, "turn sharp " + side, leg, static_cast<int>(k));
      } else {
        add(side, "turn " + side, leg, static_cast<int>(k));
      }
    }
    const int last = static_cast<int>(pts.size()) - 1;
    if (l + 1 < route.legs.size()) {
      const Floor& here = venue.floors()[route.legs[l].floor];
      const Floor& next = venue.floors()[route.legs[l + 1].floor];
      const std::string kind = LandmarkKindName(route.legs[l].via_kind);
      const std::string way = next.ordinal > here.ordinal ? "up" : "down";
      add(kind, "take the " + kind + " " + way + " to " + next.name, leg, last);
    } else {
      add("arrive", "arrive", leg, last);
    }
  }
  return out;
}

}  // namespace xins::engine
