// Routes across a venue's floors (issue 33; the paper's "indoor positioning and navigation
// architecture", whose map component answers GetCrossPossibility(A, B)).
//
// The graph. Each floor gets a lattice of nodes, step_m apart, at the walkable points whose
// distance to every solid wall is at least clearance_m (a door or a screen, a wall one may
// cross, needs no clearance: FloorPlan::ClearanceAt first, a lower bound, and the solid walls
// near when that is too small). A lattice point that is not clear moves within its cell, by
// up to 3/8 of a step each way, to the nearest point that is: so a corridor or a gap narrower
// than the lattice still gets its nodes wherever it runs. A node is joined to its 16 neighbours (the 8 around it and the 8 a knight's move away, so that
// lattice paths bend in 22.5 degree steps) when the segment between them keeps the clearance
// (checked every quarter meter) and crosses no solid wall. A segment that crosses walls whose
// crossing possibility is above 0 (a door, an open counter: GetCrossPossibility > 0) is
// passable and costs its length divided by that possibility; a solid wall (0) is never
// crossed. Floors are joined at their stairs, escalators and elevators (landmarks of those
// kinds): a connector on floor A whose connects_floors names floor B is joined to the nearest
// connector of the same kind on B (by its area's centroid) that names A or names no floor,
// at connector_cost_m for its kind per floor ordinal crossed. An accessible route uses
// elevators only.
//
// A query runs A* from the start's nearest visible node to the goal's, with the straight-line
// distance on the goal's floor and, on any other floor, the distance to that floor's nearest
// connector as the (consistent) heuristic. The lattice path is then pulled straight: each
// point is joined to the farthest later point it sees with the clearance kept and no wall
// crossed, so corners are cut as a walker cuts them, and a passable wall is crossed where the
// lattice crossed it. The result's first point is the start, its last the goal.
//
// Stored graphs. A map version's graph is built once, at publish, and stored with the version
// (mapstore's "routing" model): Serialize writes it, little-endian (engine/state_io.h), and
// Deserialize reads it back for the same venue, checking that it fits: the blob's format, and
// per floor the lattice (origin, step, size), the wall and landmark counts, every node on its
// lattice, every edge present from both of its ends, every connector and link naming
// landmarks of the floor's kinds. A blob of another map, or a corrupt one, is refused.
//
// Everything here is const after Build and safe to share between threads (a query keeps its
// search state per thread). The graph reads the venue's plans: the venue must outlive it.
#ifndef XINS_ENGINE_MAP_ROUTING_H_
#define XINS_ENGINE_MAP_ROUTING_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "xins/engine/map/geometry.h"
#include "xins/engine/map/landmarks.h"
#include "xins/engine/map/venue.h"

namespace xins::engine {

struct RoutingOptions {
  double step_m = 1.0;        // lattice step (m), [0.25, 5]; coarser on a floor over 16M points
  double clearance_m = 0.3;   // the least distance from a route to a wall (m), [0, 1.5]
  // The farthest a start or goal may be from its nearest node (m).
  double max_snap_m = 3.0;
  // What a connector costs per floor ordinal crossed, in meters of walking.
  double stairs_cost_m = 25.0;
  double escalator_cost_m = 15.0;
  double elevator_cost_m = 35.0;

  bool IsValid(std::string* why) const;
};

struct RouteEnd {
  int floor = -1;  // index into Venue::floors()
  Vec2 point = Vec2::Zero();
};

// One floor's part of a route: a polyline in the floor's meters, in walking order. Every leg
// but the last ends at the connector that `via` names, and the next leg starts at its peer.
struct RouteLeg {
  int floor = -1;
  std::vector<Vec2> points;
  int via_landmark = -1;  // index into that floor's landmarks, or -1 for the last leg
  LandmarkKind via_kind = LandmarkKind::kUnspecified;
  double length_m = 0.0;  // the polyline's length
};

struct Route {
  std::vector<RouteLeg> legs;
  double length_m = 0.0;  // the legs' lengths summed
  double cost_m = 0.0;    // what the search minimised: length, passable walls, connectors
};

// What a walker is told along a route. kind: "depart", "slight_left", "left", "sharp_left",
// "slight_right", "right", "sharp_right", "u_turn", "stairs", "escalator", "elevator",
// "arrive". at_m: the distance walked from the start to where it applies, the vertex
// (leg, point) of the leg's polyline. text: e.g. "Head north", "In 12 m, turn left", "In 5 m,
// take the escalator up to F3", "In 8 m, arrive".
struct RouteInstruction {
  std::string kind;
  std::string text;
  int leg = 0;
  int point = 0;
  double at_m = 0.0;
};

// The instructions of a route of `venue`: a depart, a turn at every vertex where the heading
// changes by more than 20 degrees (slight up to 60, sharp from 120, a U-turn from 160), a
// connector at the end of every leg but the last, and an arrive.
std::vector<RouteInstruction> DescribeRoute(const Route& route, const Venue& venue);

enum class RouteError {
  kOk = 0,
  kOffMap,        // a start or goal off every walkable node of its floor (or no such floor)
  kUnreachable,   // no path: a closed room, or parts of the venue no connector joins
  kNoConnector,   // the two ends' floors differ and one of them has no connector at all
};

class RoutingGraph {
 public:
  RoutingGraph() = default;

  // Builds the graph of `venue`'s floors (their plans and landmarks). Fails only on invalid
  // options; a floor with no walkable node simply has none.
  static bool Build(const Venue& venue, const RoutingOptions& options, RoutingGraph* out,
                    std::string* why);

  // The cheapest route from `from` to `to` (see the file comment); `accessible` takes
  // elevators only. On an error, *why says what and which end.
  RouteError FindRoute(const RouteEnd& from, const RouteEnd& to, bool accessible, Route* out,
                       std::string* why) const;

  // Whether `end` is on the graph: a node within max_snap_m that a straight walk reaches (what
  // FindRoute asks of both ends; kOffMap otherwise).
  bool OnGraph(const RouteEnd& end) const { return NearestNode(end) >= 0; }

  // Walking distance (route cost) from `from` to each of `goals`, in one search: +infinity for
  // an unreachable or off-map goal (for "the nearest of category C").
  std::vector<double> CostsTo(const RouteEnd& from, const std::vector<RouteEnd>& goals,
                              bool accessible) const;

  // Where a route to `area` on `floor` ends, its entrance: the node nearest to *door when a
  // door is given, else the node nearest to the area (0 m inside it), within max_snap_m of it
  // and seeing it (no solid wall between them but the area's own edge). Among the candidates,
  // only those in the largest connected part of the graph count, so an entrance is never a
  // pocket cut off from the corridors when one nearby is not. False when no node is near
  // enough.
  bool EntranceOf(int floor, const Polygon& area, const Vec2* door, Vec2* out) const;

  // See "Stored graphs" in the file comment. `why` says what does not fit.
  std::string Serialize() const;
  static bool Deserialize(std::string_view blob, const Venue& venue, RoutingGraph* out,
                          std::string* why);

  const RoutingOptions& options() const { return options_; }
  size_t num_nodes() const { return nodes_.size(); }
  size_t num_edges() const;  // lattice edges (each direction once) and connector links
  size_t MemoryBytes() const;

  // Whether the segment a-b on `floor` keeps the clearance and crosses no solid wall (what an
  // edge and a pulled segment must satisfy); *possibility gets its GetCrossPossibility.
  bool SegmentOk(int floor, const Vec2& a, const Vec2& b, double* possibility) const;

 private:
  struct FloorGrid {
    double x0 = 0.0, y0 = 0.0;  // lattice point (i, j) is at (x0 + i step, y0 + j step)
    double step = 1.0;  // options.step_m, or coarser on a huge floor
    int nx = 0, ny = 0;
    std::vector<int32_t> node_at;  // [j * nx + i] -> node, -1
    std::vector<int32_t> connectors;  // nodes of this floor's connector portals
  };
  struct Node {
    int32_t floor;
    int32_t i, j;
    uint16_t edges;   // bit k: the lattice edge to offset k (routing.cc kOffsets) exists
    uint8_t portal;   // 1: links_ holds connector links from this node
    // Where in its cell the node is, in eighths of a step from the lattice point (routing.cc
    // kNudges): a lattice point too near a wall moves to the nearest clear point of its cell.
    int8_t dx, dy;
  };
  struct Link {  // a connector between floors
    int32_t from_node, to_node;
    int32_t from_landmark, to_landmark;
    LandmarkKind kind;
    float cost_m;
  };

  // A floor's solid walls (crossing possibility 0) in buckets of 2 m or more (Of).
  struct SolidWalls {
    static constexpr double kMinBucketM = 2.0;
    static constexpr double kMaxBuckets = 1 << 20;
    static constexpr double kMaxEntries = 16 << 20;
    double bucket = kMinBucketM;
    Vec2 origin = Vec2::Zero();
    int nx = 0, ny = 0;
    std::vector<uint32_t> begin;  // CSR over buckets into walls
    std::vector<int32_t> walls;   // indices into FloorPlan::walls()
    static SolidWalls Of(const FloorPlan& plan);
    // The distance from p to the nearest solid wall, or `limit` when none is nearer.
    double DistanceAtLeast(const FloorPlan& plan, const Vec2& p, double limit) const;
  };
  // The lattice of a floor plan for `options` (origin, step and size; no nodes yet).
  static FloorGrid GridOf(const FloorPlan& plan, const RoutingOptions& options);
  // Each floor's node_at from nodes_.
  void IndexNodes();
  // What Build and Deserialize share once nodes_, edges and links_ are set: the lattice's
  // node index, the portals, the connected parts.
  void Finish();
  // Whether p is clearance_m from every solid wall.
  bool Clear(int floor, const Vec2& p) const;
  Vec2 PointOf(int32_t node) const;
  // The nearest node within max_snap_m that a straight walk from the end reaches, or -1.
  int32_t NearestNode(const RouteEnd& end) const;
  struct Search;
  void RunSearch(Search* s, const std::vector<int32_t>& goals, bool accessible) const;

  RoutingOptions options_;
  const Venue* venue_ = nullptr;
  std::vector<FloorGrid> floors_;
  std::vector<SolidWalls> solid_;  // per floor
  std::vector<Node> nodes_;
  // [node * 16 + k]: the edge's crossing possibility, 1..255 for (0, 1] (255: no wall).
  std::vector<uint8_t> edge_possibility_;
  std::vector<Link> links_;  // sorted by from_node
  // Per node, its lattice edges: adj_[adj_begin_[n] .. adj_begin_[n + 1]) (Finish).
  struct Adjacent {
    int32_t to;
    float cost_m;
  };
  std::vector<uint32_t> adj_begin_;
  std::vector<Adjacent> adj_;
  // Per node, its connected part (lattice edges and every link, whatever their kind), and per
  // part its node count.
  std::vector<int32_t> component_;
  std::vector<int32_t> component_size_;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_MAP_ROUTING_H_
