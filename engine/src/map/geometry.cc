#include "xins/engine/map/geometry.h"

#include <algorithm>
#include <limits>
#include <cmath>
#include <numeric>

namespace xins::engine {

void Box2::Extend(const Vec2& p) {
  if (IsEmpty()) {
    min = p;
    max = p;
    return;
  }
  min = min.cwiseMin(p);
  max = max.cwiseMax(p);
}

void Box2::Extend(const Box2& b) {
  if (b.IsEmpty()) return;
  Extend(b.min);
  Extend(b.max);
}

double SignedRingArea(const Ring& ring) {
  const size_t n = ring.size();
  if (n < 3) return 0.0;
  // Relative to the first vertex, for precision far from the origin.
  const Vec2& o = ring[0];
  double twice = 0.0;
  for (size_t i = 1; i + 1 < n; ++i) {
    twice += Orient(o, ring[i], ring[i + 1]);
  }
  return 0.5 * twice;
}

double PolygonArea(const Polygon& polygon) {
  double area = std::abs(SignedRingArea(polygon.outer));
  for (const Ring& hole : polygon.holes) area -= std::abs(SignedRingArea(hole));
  return area;
}

Box2 RingBounds(const Ring& ring) {
  Box2 box;
  for (const Vec2& p : ring) box.Extend(p);
  return box;
}

bool PointInRing(const Vec2& p, const Ring& ring) {
  const size_t n = ring.size();
  if (n < 3) return false;
  bool inside = false;
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Vec2& a = ring[j];
    const Vec2& b = ring[i];
    // Half-open in y: an edge counts when p.y is in [min y, max y).
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      // x of the edge at height p.y, compared without division: the sign of
      // Orient(a, b, p) relative to the edge's direction in y.
      const double o = Orient(a, b, p);
      if ((b.y() > a.y()) ? (o > 0.0) : (o < 0.0)) inside = !inside;
    }
  }
  return inside;
}

bool PointInPolygon(const Vec2& p, const Polygon& polygon) {
  if (!PointInRing(p, polygon.outer)) return false;
  for (const Ring& hole : polygon.holes) {
    if (PointInRing(p, hole)) return false;
  }
  return true;
}

namespace {

int Sign(double v) { return (v > 0.0) - (v < 0.0); }

bool OnSegment(const Vec2& p, const Vec2& q, const Vec2& x) {
  return std::min(p.x(), q.x()) <= x.x() && x.x() <= std::max(p.x(), q.x()) &&
         std::min(p.y(), q.y()) <= x.y() && x.y() <= std::max(p.y(), q.y());
}

// Closed-segment intersection (touching and collinear overlap included).
bool ClosedSegmentsIntersect(const Vec2& a, const Vec2& b, const Vec2& c,
                             const Vec2& d) {
  const int o1 = Sign(Orient(a, b, c));
  const int o2 = Sign(Orient(a, b, d));
  const int o3 = Sign(Orient(c, d, a));
  const int o4 = Sign(Orient(c, d, b));
  if (o1 != o2 && o3 != o4) return true;
  if (o1 == 0 && OnSegment(a, b, c)) return true;
  if (o2 == 0 && OnSegment(a, b, d)) return true;
  if (o3 == 0 && OnSegment(c, d, a)) return true;
  if (o4 == 0 && OnSegment(c, d, b)) return true;
  return false;
}

}  // namespace

bool FindRingSelfIntersection(const Ring& ring, int* edge_i, int* edge_j,
                              int64_t* budget) {
  const int n = static_cast<int>(ring.size());
  if (n < 3) return false;
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  auto min_x = [&](int e) {
    return std::min(ring[e].x(), ring[(e + 1) % n].x());
  };
  auto max_x = [&](int e) {
    return std::max(ring[e].x(), ring[(e + 1) % n].x());
  };
  std::sort(order.begin(), order.end(),
            [&](int l, int r) { return min_x(l) < min_x(r); });
  std::vector<int> active;
  for (int e : order) {
    const double x0 = min_x(e);
    // Drop edges that end before this one starts.
    active.erase(std::remove_if(active.begin(), active.end(),
                                [&](int f) { return max_x(f) < x0; }),
                 active.end());
    const Vec2& a = ring[e];
    const Vec2& b = ring[(e + 1) % n];
    if (budget != nullptr) {
      *budget -= static_cast<int64_t>(active.size()) + 1;
      if (*budget < 0) return false;
    }
    for (int f : active) {
      const Vec2& c = ring[f];
      const Vec2& d = ring[(f + 1) % n];
      const bool adjacent = (f + 1) % n == e || (e + 1) % n == f;
      if (adjacent) {
        // Consecutive edges share one vertex; they are bad only if they fold
        // back onto each other (collinear overlap beyond the shared vertex).
        const Vec2& shared = (f + 1) % n == e ? a : b;
        const Vec2& other_e = (f + 1) % n == e ? b : a;
        const Vec2& other_f = (f + 1) % n == e ? c : d;
        if (Orient(shared, other_e, other_f) == 0.0 &&
            (other_e - shared).dot(other_f - shared) > 0.0) {
          *edge_i = std::min(e, f);
          *edge_j = std::max(e, f);
          return true;
        }
        continue;
      }
      if (ClosedSegmentsIntersect(a, b, c, d)) {
        *edge_i = std::min(e, f);
        *edge_j = std::max(e, f);
        return true;
      }
    }
    active.push_back(e);
  }
  return false;
}

bool IsUsableRing(const Ring& ring, std::string* why) {
  if (ring.size() < 3) {
    if (why)
      *why = "ring has " + std::to_string(ring.size()) +
             " distinct vertices, needs at least 3";
    return false;
  }
  for (size_t i = 0; i < ring.size(); ++i) {
    if (!std::isfinite(ring[i].x()) || !std::isfinite(ring[i].y())) {
      if (why) *why = "vertex " + std::to_string(i) + " is not finite";
      return false;
    }
  }
  if (SignedRingArea(ring) == 0.0) {
    if (why) *why = "ring has zero area";
    return false;
  }
  return true;
}

Vec2 ClosestPointOnSegment(const Vec2& x, const Vec2& p, const Vec2& q) {
  const Vec2 d = q - p;
  const double len2 = d.squaredNorm();
  if (len2 <= 0.0) return p;
  const double t = std::clamp((x - p).dot(d) / len2, 0.0, 1.0);
  return p + t * d;
}

double DistanceToPolygon(const Vec2& p, const Polygon& polygon, Vec2* nearest) {
  if (nearest != nullptr) *nearest = p;
  if (PointInPolygon(p, polygon)) return 0.0;
  double best = std::numeric_limits<double>::infinity();
  auto ring_distance = [&](const Ring& ring) {
    for (size_t k = 0; k < ring.size(); ++k) {
      const Vec2 q = ClosestPointOnSegment(p, ring[k], ring[(k + 1) % ring.size()]);
      const double d = (q - p).norm();
      if (d < best) {
        best = d;
        if (nearest != nullptr) *nearest = q;
      }
    }
  };
  ring_distance(polygon.outer);
  for (const Ring& hole : polygon.holes) ring_distance(hole);
  return best;
}

Vec2 PolygonCentroid(const Polygon& polygon) {
  const Ring& r = polygon.outer;
  if (r.empty()) return Vec2::Zero();
  // About the first vertex, so that far-off coordinates lose no precision.
  const Vec2 o = r[0];
  double a2 = 0.0;
  Vec2 sum = Vec2::Zero();
  Vec2 mean = Vec2::Zero();
  for (size_t k = 0; k < r.size(); ++k) {
    const Vec2 p = r[k] - o, q = r[(k + 1) % r.size()] - o;
    const double c = p.x() * q.y() - q.x() * p.y();
    a2 += c;
    sum += (p + q) * c;
    mean += r[k];
  }
  if (std::abs(a2) <= 1e-12) return mean / static_cast<double>(r.size());
  return o + sum / (3.0 * a2);
}

}  // namespace xins::engine
