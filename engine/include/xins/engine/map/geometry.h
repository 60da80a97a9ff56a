// Planar geometry shared by the map component (XINS "Indoor Map"): points,
// rings, polygons with holes, and the exact-rule predicates the floor plan and
// the landmark index are built on.
//
// Frame: meters in the floor's local frame, x east, y north (the ILC 2.0
// waypoint frame: origin at the south-west corner of the floor image).
//
// Degeneracies (a step passing exactly through a wall's vertex, along a wall,
// or starting on a wall) are resolved by one symbolic-perturbation rule used
// everywhere (SegmentsCross, PointInRing): a point lying exactly on the
// supporting line of the query counts as lying on its negative side. Because
// the sign of Orient(a, b, v) for a shared vertex v is computed once per wall
// from the same operands, the two walls meeting at v always agree on which
// side v is, so a step through v that goes from one side of the boundary to
// the other crosses exactly one of the two walls (never zero, never two), and
// a step that only grazes v crosses both or neither (it enters and leaves).
#ifndef XINS_ENGINE_MAP_GEOMETRY_H_
#define XINS_ENGINE_MAP_GEOMETRY_H_

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"

namespace xins::engine {

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;

// A closed ring given by its vertices, WITHOUT repeating the first vertex at
// the end: the closing edge back[] -> front[] is implicit. Orientation free.
using Ring = std::vector<Vec2>;

// A polygon: one outer ring and any number of holes (GeoJSON Polygon).
struct Polygon {
  Ring outer;
  std::vector<Ring> holes;
};

// Axis-aligned box. Empty when min > max.
struct Box2 {
  Vec2 min = Vec2(1.0, 1.0);
  Vec2 max = Vec2(0.0, 0.0);

  bool IsEmpty() const { return min.x() > max.x() || min.y() > max.y(); }
  void Extend(const Vec2& p);
  void Extend(const Box2& b);
  bool Contains(const Vec2& p) const {
    return p.x() >= min.x() && p.x() <= max.x() && p.y() >= min.y() &&
           p.y() <= max.y();
  }
  double Width() const { return IsEmpty() ? 0.0 : max.x() - min.x(); }
  double Height() const { return IsEmpty() ? 0.0 : max.y() - min.y(); }
};

// Twice the signed area of triangle (a, b, c): > 0 when c is left of a->b.
inline double Orient(const Vec2& a, const Vec2& b, const Vec2& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

// Whether the step a->b crosses the wall p->q under the perturbation rule in
// the file comment: crossing iff
//   [Orient(a,b,p) > 0] != [Orient(a,b,q) > 0]   and
//   [Orient(p,q,a) > 0] != [Orient(p,q,b) > 0].
// Zero-length steps never cross. A step that starts exactly on a wall and
// leaves it to the wall's positive side counts as one crossing; one leaving to
// the negative side counts none (and one ending on it mirrors that), so
// walking onto a wall and on through it gives exactly one crossing in total.
inline bool SegmentsCross(const Vec2& a, const Vec2& b, const Vec2& p,
                          const Vec2& q) {
  const bool sp = Orient(a, b, p) > 0.0;
  const bool sq = Orient(a, b, q) > 0.0;
  if (sp == sq) return false;
  const bool sa = Orient(p, q, a) > 0.0;
  const bool sb = Orient(p, q, b) > 0.0;
  return sa != sb;
}

// Signed area (m^2) of a ring by the shoelace formula: > 0 counter-clockwise.
double SignedRingArea(const Ring& ring);

// Area of a polygon: |outer| - sum |holes| (holes assumed inside, disjoint).
double PolygonArea(const Polygon& polygon);

Box2 RingBounds(const Ring& ring);

// Crossing-number point-in-ring test (ray towards +x, half-open edge rule).
// Points exactly on the boundary may go either way, consistently.
bool PointInRing(const Vec2& p, const Ring& ring);

// Inside the outer ring and outside every hole.
bool PointInPolygon(const Vec2& p, const Polygon& polygon);

// Finds two edges of `ring` that intersect other than at the vertex shared by
// consecutive edges: proper crossings, a vertex touching a non-adjacent edge,
// and collinear overlaps all count. Edge i joins vertex i to vertex i+1 (mod
// n). Returns false when the ring is simple. O(n log n + k) typical (sweep
// over x), O(n^2) worst case. With `budget` non-null, each pair test costs
// one unit; when *budget runs out the search stops, returns false and
// leaves *budget < 0 (the ring is then of unknown simplicity).
bool FindRingSelfIntersection(const Ring& ring, int* edge_i, int* edge_j,
                              int64_t* budget = nullptr);

// Checks a ring for the floor plan: at least 3 vertices, all finite, non-zero
// area. `why` (optional) says what is wrong.
bool IsUsableRing(const Ring& ring, std::string* why);

// The point of segment p->q closest to x.
Vec2 ClosestPointOnSegment(const Vec2& x, const Vec2& p, const Vec2& q);

// The distance from p to the polygon: 0 inside it, else to its nearest edge (outer ring or
// hole). *nearest (optional) gets the polygon's point nearest to p (p itself inside).
double DistanceToPolygon(const Vec2& p, const Polygon& polygon, Vec2* nearest = nullptr);

// The centroid of the outer ring's area (its vertices' mean when the area is 0).
Vec2 PolygonCentroid(const Polygon& polygon);

}  // namespace xins::engine

#endif  // XINS_ENGINE_MAP_GEOMETRY_H_
