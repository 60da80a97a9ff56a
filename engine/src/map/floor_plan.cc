#include "xins/engine/map/floor_plan.h"

#include "../kernel_clones.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace xins::engine {

namespace {

// Margin (in cells) by which a wall is inflated when listed in cells, so
// that rounding in the DDA can never miss a wall's cell.
constexpr double kRasterEpsCells = 1e-6;
// Passable walls de-duplicated on the stack per query; beyond this many
// distinct passable crossings a query falls back to the brute-force scan.
constexpr int kMaxCounted = 16;
// Clearance grid (see the header): kClearanceSub x kClearanceSub fine cells
// per index cell, each holding in whole centimetres how far every point of it
// is from the nearest wall, capped at kClearanceCapM; not built beyond
// kMaxClearanceCells fine cells or kMaxClearanceWork distance evaluations
// (a plan dense with walls, where it would not help anyway).
constexpr int kClearanceSub = 4;
constexpr double kClearanceCapM = 1.5;
constexpr size_t kMaxClearanceCells = size_t{16} << 20;
constexpr size_t kMaxClearanceWork = size_t{64} << 20;
// Reference offsets within a cell (fractions of its side) at which walkability is decided;
// "generic" so that they rarely fall on axis-aligned walls. The first is the default.
constexpr double kRefOffsets[][2] = {
    {0.5137, 0.4871}, {0.3119, 0.7243}, {0.7331, 0.2617},
    {0.2053, 0.2291}, {0.8219, 0.8087}, {0.4447, 0.9011}};

bool Finite(const Vec2& p) {
  return std::isfinite(p.x()) && std::isfinite(p.y());
}

bool ValidCross(double c) { return std::isfinite(c) && c >= 0.0 && c <= 1.0; }

bool CheckPolygon(const Polygon& polygon, const std::string& where,
                  std::string* why) {
  std::string reason;
  if (!IsUsableRing(polygon.outer, &reason)) {
    if (why) *why = where + ", outer ring: " + reason;
    return false;
  }
  for (size_t h = 0; h < polygon.holes.size(); ++h) {
    if (!IsUsableRing(polygon.holes[h], &reason)) {
      if (why) *why = where + ", hole " + std::to_string(h) + ": " + reason;
      return false;
    }
  }
  return true;
}

template <typename F>
void ForEachRing(const Polygon& polygon, F&& f) {
  f(polygon.outer);
  for (const Ring& hole : polygon.holes) f(hole);
}

bool InsideAny(const Vec2& p, const std::vector<Polygon>& polygons) {
  for (const Polygon& polygon : polygons) {
    if (PointInPolygon(p, polygon)) return true;
  }
  return false;
}

}  // namespace

bool FloorPlanOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!std::isfinite(cell_size_m) || cell_size_m < 0.05 || cell_size_m > 100.0)
    return fail("cell_size_m must be in [0.05, 100]");
  if (max_cells < 1 || max_cells > (int64_t{1} << 28))
    return fail("max_cells must be in [1, 2^28]");
  if (max_wall_segments < 1 || max_wall_segments > (int64_t{1} << 26))
    return fail("max_wall_segments must be in [1, 2^26]");
  if (max_index_entries < 1 || max_index_entries > (int64_t{1} << 30))
    return fail("max_index_entries must be in [1, 2^30]");
  if (area_subsamples < 1 || area_subsamples > 64)
    return fail("area_subsamples must be in [1, 64]");
  return true;
}

namespace {

// The spec's outline, features and lines, checked before anything is built.
bool CheckSpec(const FloorPlanSpec& spec, std::string* why) {
  auto fail = [why](std::string m) {
    if (why) *why = std::move(m);
    return false;
  };
  if (spec.outline.empty()) return fail("the floor outline has no polygon");
  if (!ValidCross(spec.outline_cross_possibility))
    return fail("outline crossing possibility must be in [0, 1]");
  for (size_t i = 0; i < spec.outline.size(); ++i) {
    if (!CheckPolygon(spec.outline[i], "outline polygon " + std::to_string(i),
                      why))
      return false;
  }
  for (size_t f = 0; f < spec.features.size(); ++f) {
    const MapFeature& feature = spec.features[f];
    const std::string where = "feature " + std::to_string(f) + " (source " +
                              std::to_string(feature.source_index) + ")";
    if (!ValidCross(feature.cross_possibility))
      return fail(where + ": crossing possibility must be in [0, 1]");
    if (feature.polygons.empty()) return fail(where + ": no polygon");
    for (size_t i = 0; i < feature.polygons.size(); ++i) {
      if (!CheckPolygon(feature.polygons[i],
                        where + ", polygon " + std::to_string(i), why))
        return false;
    }
  }
  for (size_t l = 0; l < spec.lines.size(); ++l) {
    const WallLine& line = spec.lines[l];
    const std::string where = "line " + std::to_string(l);
    if (!ValidCross(line.cross_possibility))
      return fail(where + ": crossing possibility must be in [0, 1]");
    if (line.points.size() < 2) return fail(where + ": needs >= 2 points");
    for (const Vec2& p : line.points) {
      if (!Finite(p)) return fail(where + ": non-finite point");
    }
  }
  return true;
}

}  // namespace

bool FloorPlan::Build(FloorPlanSpec spec, const FloorPlanOptions& options,
                      FloorPlan* out, std::string* why) {
  std::string reason;
  if (!options.IsValid(&reason)) {
    if (why) *why = "options: " + reason;
    return false;
  }
  if (!CheckSpec(spec, why)) return false;
  FloorPlan plan;
  if (!plan.BuildWalls(spec, options, why) || !plan.BuildGrid(options, why) ||
      !plan.BuildWallIndex(why)) {
    return false;
  }
  plan.BuildBlocks();
  plan.BuildWalkability(spec);
  plan.BuildClearance();
  plan.BuildSampler(options.area_subsamples);
  plan.spec_ = std::move(spec);
  *out = std::move(plan);
  return true;
}

// The wall segments of the outline, the features and the lines, and the plan's bounds.
bool FloorPlan::BuildWalls(const FloorPlanSpec& spec, const FloorPlanOptions& options,
                           std::string* why) {
  auto fail = [why](std::string m) {
    if (why) *why = std::move(m);
    return false;
  };
  int64_t total = 0;
  auto count_ring = [&total](const Ring& r) { total += r.size(); };
  for (const Polygon& p : spec.outline) ForEachRing(p, count_ring);
  for (const MapFeature& f : spec.features)
    for (const Polygon& p : f.polygons) ForEachRing(p, count_ring);
  for (const WallLine& l : spec.lines) total += l.points.size() - 1;
  if (total > options.max_wall_segments)
    return fail("too many wall segments: " + std::to_string(total) + " > " +
                std::to_string(options.max_wall_segments));
  walls_.reserve(total);
  auto add_wall = [this](const Vec2& a, const Vec2& b, double c, int f) {
    if (a == b) return;  // Zero-length edges never cross anything.
    walls_.push_back(WallSegment{a, b, c, f});
  };
  auto add_ring = [&](const Ring& r, double c, int f) {
    for (size_t i = 0; i < r.size(); ++i)
      add_wall(r[i], r[(i + 1) % r.size()], c, f);
  };
  for (const Polygon& p : spec.outline)
    ForEachRing(p, [&](const Ring& r) {
      add_ring(r, spec.outline_cross_possibility, WallSegment::kOutline);
    });
  for (size_t f = 0; f < spec.features.size(); ++f)
    for (const Polygon& p : spec.features[f].polygons)
      ForEachRing(p, [&](const Ring& r) {
        add_ring(r, spec.features[f].cross_possibility, static_cast<int>(f));
      });
  for (size_t l = 0; l < spec.lines.size(); ++l) {
    const WallLine& line = spec.lines[l];
    for (size_t i = 0; i + 1 < line.points.size(); ++i)
      add_wall(line.points[i], line.points[i + 1], line.cross_possibility,
               WallSegment::LineFeature(static_cast<int>(l)));
  }
  segs_.reserve(walls_.size());
  for (const WallSegment& w : walls_) {
    segs_.push_back(
        Seg{w.a.x(), w.a.y(), w.b.x(), w.b.y(), w.cross_possibility});
    bounds_.Extend(w.a);
    bounds_.Extend(w.b);
  }
  for (const Polygon& p : spec.outline)
    bounds_.Extend(RingBounds(p.outer));
  return true;
}

// The index grid over the bounds (coarser while it would exceed max_cells), and a check that
// the index it implies stays within max_index_entries.
bool FloorPlan::BuildGrid(const FloorPlanOptions& options, std::string* why) {
  auto fail = [why](std::string m) {
    if (why) *why = std::move(m);
    return false;
  };
  double cell = options.cell_size_m;
  const double w = bounds_.Width();
  const double h = bounds_.Height();
  if (!std::isfinite(w) || !std::isfinite(h))
    return fail("the plan's extent is not finite");
  for (;;) {
    const double cx = std::ceil(w / cell) + 2.0;
    const double cy = std::ceil(h / cell) + 2.0;
    if (cx * cy <= static_cast<double>(options.max_cells) && cx < 1 << 30 &&
        cy < 1 << 30)
      break;
    cell *= 1.25;
  }
  cell_ = cell;
  inv_cell_ = 1.0 / cell;
  nx_ = static_cast<int>(std::ceil(w / cell)) + 2;
  ny_ = static_cast<int>(std::ceil(h / cell)) + 2;
  origin_ = bounds_.min - Vec2(cell, cell);

  // Index size estimate first (each wall touches about |dx| + |dy| + 2
  // cells), so that hostile input fails fast instead of filling memory.
  {
    double entries = 0.0;
    for (const Seg& g : segs_)
      entries +=
          (std::abs(g.bx - g.ax) + std::abs(g.by - g.ay)) * inv_cell_ +
          3.0;
    if (entries > static_cast<double>(options.max_index_entries))
      return fail("the floor plan is too complex for the index (about " +
                  std::to_string(static_cast<int64_t>(entries)) +
                  " cell entries, the limit is " +
                  std::to_string(options.max_index_entries) + ")");
  }
  return true;
}

// Lists the cells whose eps-inflated box the segment touches, column by column (cost
// proportional to the cells touched).
template <typename Emit>
void FloorPlan::RasterCells(const Seg& s, Emit&& emit) const {
  const int nx = nx_;
  const int ny = ny_;
  const double eps = kRasterEpsCells;
  double ax = (s.ax - origin_.x()) * inv_cell_;
  double ay = (s.ay - origin_.y()) * inv_cell_;
  double bx = (s.bx - origin_.x()) * inv_cell_;
  double by = (s.by - origin_.y()) * inv_cell_;
  if (ax > bx) {
    std::swap(ax, bx);
    std::swap(ay, by);
  }
  const double dx = bx - ax;
  const double dy = by - ay;
  const int x0 =
      std::clamp(static_cast<int>(std::floor(ax - eps)), 0, nx - 1);
  const int x1 =
      std::clamp(static_cast<int>(std::floor(bx + eps)), 0, nx - 1);
  for (int x = x0; x <= x1; ++x) {
    // The part of the segment over column [x - eps, x + 1 + eps].
    const double lo = std::max(ax, x - eps);
    const double hi = std::min(bx, x + 1 + eps);
    double ylo, yhi;
    if (dx <= 0.0 || lo > hi) {
      ylo = std::min(ay, by);
      yhi = std::max(ay, by);
    } else {
      const double y_at_lo = ay + dy * ((lo - ax) / dx);
      const double y_at_hi = ay + dy * ((hi - ax) / dx);
      ylo = std::min(y_at_lo, y_at_hi);
      yhi = std::max(y_at_lo, y_at_hi);
    }
    const int y0 =
        std::clamp(static_cast<int>(std::floor(ylo - eps)), 0, ny - 1);
    const int y1 =
        std::clamp(static_cast<int>(std::floor(yhi + eps)), 0, ny - 1);
    for (int y = y0; y <= y1; ++y) emit(static_cast<uint32_t>(y * nx + x));
  }
}

// Walls per cell (cell_begin_, cell_segs_).
bool FloorPlan::BuildWallIndex(std::string* why) {
  const size_t num_cells = static_cast<size_t>(nx_) * ny_;
  std::vector<std::pair<uint32_t, uint32_t>> pairs;  // (cell, seg)
  pairs.reserve(segs_.size() * 3);
  for (uint32_t i = 0; i < segs_.size(); ++i)
    RasterCells(segs_[i], [&](uint32_t c) { pairs.emplace_back(c, i); });
  if (pairs.size() > (size_t{1} << 31))
  {
    if (why) *why = "the wall index would be too large";
    return false;
  }
  std::sort(pairs.begin(), pairs.end());
  cell_begin_.assign(num_cells + 1, 0);
  cell_segs_.resize(pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    cell_begin_[pairs[k].first + 1]++;
    cell_segs_[k] = pairs[k].second;
  }
  for (size_t c = 0; c < num_cells; ++c)
    cell_begin_[c + 1] += cell_begin_[c];
  return true;
}

// 2 x 2 blocks: the walls of cells (i..i+1, j..j+1), each listed once, for
// the query's fast path. At most 4 ids per index entry; skipped (the fast
// path then scans the cells) beyond kMaxBlockEntries.
void FloorPlan::BuildBlocks() {
  const int nx = nx_;
  const int ny = ny_;
  const size_t num_cells = static_cast<size_t>(nx) * ny;
  constexpr size_t kMaxBlockEntries = size_t{16} << 20;
  block_begin_.assign(num_cells + 1, 0);
  std::vector<uint32_t> ids;
  for (int j = 0; j < ny && !block_begin_.empty(); ++j) {
    for (int i = 0; i < nx; ++i) {
      ids.clear();
      for (int dj = 0; dj < 2 && j + dj < ny; ++dj) {
        for (int di = 0; di < 2 && i + di < nx; ++di) {
          const size_t c = static_cast<size_t>(j + dj) * nx + (i + di);
          ids.insert(ids.end(), cell_segs_.begin() + cell_begin_[c],
                     cell_segs_.begin() + cell_begin_[c + 1]);
        }
      }
      std::sort(ids.begin(), ids.end());
      ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
      block_segs_.insert(block_segs_.end(), ids.begin(), ids.end());
      if (block_segs_.size() > kMaxBlockEntries) {
        block_begin_.clear();
        std::vector<uint32_t>().swap(block_segs_);
        break;
      }
      block_begin_[static_cast<size_t>(j) * nx + i + 1] =
          static_cast<uint32_t>(block_segs_.size());
    }
  }
  block_segs_.shrink_to_fit();
}

// (cell, feature, wall) of every edge of the outline and of the solid features, by cell, then
// feature, then wall: the edges that decide walkability within a cell.
struct FloorPlan::WalkEdge {
  uint32_t cell;
  int32_t feature;
  uint32_t seg;
};

std::vector<FloorPlan::WalkEdge> FloorPlan::WalkEdges(const FloorPlanSpec& spec) const {
  std::vector<WalkEdge> edges;
  for (uint32_t i = 0; i < walls_.size(); ++i) {
    const WallSegment& wall = walls_[i];
    const bool relevant =
        wall.feature == WallSegment::kOutline ||
        (wall.feature >= 0 &&
         spec.features[wall.feature].cross_possibility == 0.0);
    if (!relevant) continue;
    RasterCells(segs_[i], [&](uint32_t c) {
      edges.push_back({c, wall.feature, i});
    });
  }
  std::sort(edges.begin(), edges.end(),
            [](const WalkEdge& l, const WalkEdge& r) {
              if (l.cell != r.cell) return l.cell < r.cell;
              if (l.feature != r.feature) return l.feature < r.feature;
              return l.seg < r.seg;
            });
  return edges;
}

// The point at fractions (fx, fy) of cell c.
Vec2 FloorPlan::CellPoint(size_t c, double fx, double fy) const {
  const int x = static_cast<int>(c % nx_);
  const int y = static_cast<int>(c / nx_);
  return Vec2(origin_.x() + (x + fx) * cell_, origin_.y() + (y + fy) * cell_);
}

// Per cell, the point at which walkability is decided: the first of kRefOffsets at least
// 1e-6 cells from every edge in the cell (the default offset where the cell has none).
std::vector<Vec2> FloorPlan::ReferencePoints(const std::vector<WalkEdge>& edges,
                                             const std::vector<uint8_t>& has_entries) const {
  const size_t num_cells = static_cast<size_t>(nx_) * ny_;
  std::vector<Vec2> ref(num_cells);
  size_t k = 0;
  for (size_t c = 0; c < num_cells; ++c) {
    ref[c] = CellPoint(c, kRefOffsets[0][0], kRefOffsets[0][1]);
    if (!has_entries[c]) continue;
    while (k < edges.size() && edges[k].cell < c) ++k;
    size_t end = k;
    while (end < edges.size() && edges[end].cell == c) ++end;
    // The first offset at least 1e-6 cells from every edge in the cell.
    double best_d = -1.0;
    for (const auto& off : kRefOffsets) {
      const Vec2 r = CellPoint(c, off[0], off[1]);
      double d = 1e300;
      for (size_t j = k; j < end; ++j) {
        const WallSegment& wall = walls_[edges[j].seg];
        d = std::min(d,
                     (ClosestPointOnSegment(r, wall.a, wall.b) - r).norm());
      }
      if (d > best_d) {
        best_d = d;
        ref[c] = r;
      }
      if (d > 1e-6 * cell_) break;
    }
    k = end;
  }
  return ref;
}

// Containment of each cell's default point (offset kRefOffsets[0]) by the
// outline and by solid features, by scanline: per feature and cell row,
// the x where its edges cross the row's y (half-open rule in y), sorted;
// a cell is inside when an odd number of them lie left of its point. Row
// ranges are filled through difference arrays, so the cost is the number
// of (edge, row) crossings plus the grid size, whatever the features'
// sizes. Features with no edge in a cell contain all of it or none.
void FloorPlan::Containment(const FloorPlanSpec& spec, const std::vector<uint8_t>& has_entries,
                            std::vector<uint8_t>* in_outline, std::vector<int32_t>* solid,
                            std::vector<std::pair<uint32_t, int32_t>>* entry_inside) const {
  const int nx = nx_;
  const int ny = ny_;
  const size_t num_cells = static_cast<size_t>(nx) * ny;
  const double row_offset = kRefOffsets[0][1];
  const double col_offset = kRefOffsets[0][0];
  auto row_y = [this, row_offset](int row) {
    return origin_.y() + (row + row_offset) * cell_;
  };
  auto col_x = [this, col_offset](int col) {
    return origin_.x() + (col + col_offset) * cell_;
  };
  // Appends (row, x) for every row whose y the edge a-b crosses.
  auto edge_rows = [&](const Vec2& a, const Vec2& b,
                       std::vector<std::pair<int, double>>* out) {
    if (a.y() == b.y()) return;
    const double ylo = std::min(a.y(), b.y());
    const double yhi = std::max(a.y(), b.y());
    int r0 = static_cast<int>(std::floor(
                 (ylo - origin_.y()) * inv_cell_ - row_offset)) -
             1;
    int r1 = static_cast<int>(std::floor(
                 (yhi - origin_.y()) * inv_cell_ - row_offset)) +
             1;
    r0 = std::max(r0, 0);
    r1 = std::min(r1, ny - 1);
    for (int r = r0; r <= r1; ++r) {
      const double y = row_y(r);
      if ((a.y() > y) != (b.y() > y)) {
        out->emplace_back(
            r, a.x() + (y - a.y()) * (b.x() - a.x()) / (b.y() - a.y()));
      }
    }
  };
  // First column whose point lies strictly right of x.
  auto first_col_right_of = [&](double x) {
    int c = static_cast<int>(
        std::floor((x - origin_.x()) * inv_cell_ - col_offset));
    c = std::clamp(c, 0, nx);
    while (c > 0 && col_x(c - 1) > x) --c;
    while (c < nx && !(col_x(c) > x)) ++c;
    return c;
  };
  // diff[row * (nx + 1) + col] accumulates +1/-1 for one "layer".
  std::vector<int32_t> outline_diff(static_cast<size_t>(ny) * (nx + 1), 0);
  std::vector<int32_t> solid_diff(static_cast<size_t>(ny) * (nx + 1), 0);
  // For cells with walkability edges: which (cell, solid feature) pairs the
  // scanline counted as inside at the default point.
  std::vector<std::pair<uint32_t, int32_t>>& entry_cell_inside = *entry_inside;
  entry_cell_inside.clear();
  std::vector<std::pair<int, double>> crossings;
  auto fill = [&](const std::vector<Polygon>& polygons, int feature,
                  std::vector<int32_t>* diff) {
    crossings.clear();
    for (const Polygon& p : polygons)
      ForEachRing(p, [&](const Ring& r) {
        for (size_t i = 0; i < r.size(); ++i)
          edge_rows(r[i], r[(i + 1) % r.size()], &crossings);
      });
    std::sort(crossings.begin(), crossings.end());
    for (size_t k = 0; k + 1 < crossings.size();) {
      const int row = crossings[k].first;
      size_t end = k;
      while (end < crossings.size() && crossings[end].first == row) ++end;
      for (size_t j = k; j + 1 < end; j += 2) {
        const int lo = first_col_right_of(crossings[j].second);
        const int hi = first_col_right_of(crossings[j + 1].second);
        if (lo >= hi) continue;
        (*diff)[static_cast<size_t>(row) * (nx + 1) + lo] += 1;
        (*diff)[static_cast<size_t>(row) * (nx + 1) + hi] -= 1;
        if (feature >= 0) {
          for (int col = lo; col < hi; ++col) {
            const uint32_t c = static_cast<uint32_t>(row * nx + col);
            if (has_entries[c]) entry_cell_inside.emplace_back(c, feature);
          }
        }
      }
      k = end;
    }
  };
  fill(spec.outline, -1, &outline_diff);
  for (size_t f = 0; f < spec.features.size(); ++f) {
    if (spec.features[f].cross_possibility == 0.0) {
      fill(spec.features[f].polygons, static_cast<int>(f), &solid_diff);
    }
  }
  std::sort(entry_cell_inside.begin(), entry_cell_inside.end());
  std::vector<uint8_t>& outline_inside = *in_outline;
  std::vector<int32_t>& solid_count = *solid;
  outline_inside.assign(num_cells, 0);
  solid_count.assign(num_cells, 0);
  for (int row = 0; row < ny; ++row) {
    int32_t o = 0, sc = 0;
    for (int col = 0; col < nx; ++col) {
      o += outline_diff[static_cast<size_t>(row) * (nx + 1) + col];
      sc += solid_diff[static_cast<size_t>(row) * (nx + 1) + col];
      outline_inside[static_cast<size_t>(row) * nx + col] = (o % 2) != 0;
      solid_count[static_cast<size_t>(row) * nx + col] = sc;
    }
  }
}

// Walkability per cell: cells without walkability edges are walkable or not as a whole
// (inside the outline and no solid feature); the others keep their edges (cell_walk_).
void FloorPlan::BuildWalkability(const FloorPlanSpec& spec) {
  const size_t num_cells = static_cast<size_t>(nx_) * ny_;
  auto polygons_of = [&spec](int f) -> const std::vector<Polygon>& {
    return f < 0 ? spec.outline : spec.features[f].polygons;
  };
  const std::vector<WalkEdge> edges = WalkEdges(spec);
  std::vector<uint8_t> has_entries(num_cells, 0);
  for (const WalkEdge& e : edges) has_entries[e.cell] = 1;
  const std::vector<Vec2> ref = ReferencePoints(edges, has_entries);
  std::vector<uint8_t> outline_inside;
  std::vector<int32_t> solid_count;
  std::vector<std::pair<uint32_t, int32_t>> entry_cell_inside;
  Containment(spec, has_entries, &outline_inside, &solid_count, &entry_cell_inside);
  cell_walk_index_.assign(num_cells, -1);
  cell_base_walkable_.assign(num_cells, 0);
  for (size_t k = 0; k < edges.size();) {
    const uint32_t c = edges[k].cell;
    CellWalk cw;
    cw.ref = ref[c];
    cw.entry_begin = static_cast<uint32_t>(walk_entries_.size());
    bool outline_local = false;
    // Local solid features the scanline counted at the default point.
    int local_solid_counted = 0;
    while (k < edges.size() && edges[k].cell == c) {
      const int32_t f = edges[k].feature;
      WalkEntry e;
      e.feature = f;
      e.ref_inside = InsideAny(cw.ref, polygons_of(f));
      e.seg_begin = static_cast<uint32_t>(walk_segs_.size());
      while (k < edges.size() && edges[k].cell == c &&
             edges[k].feature == f) {
        walk_segs_.push_back(segs_[edges[k].seg]);
        ++k;
      }
      e.seg_end = static_cast<uint32_t>(walk_segs_.size());
      if (f < 0) outline_local = true;
      if (f >= 0 &&
          std::binary_search(entry_cell_inside.begin(), entry_cell_inside.end(),
                             std::make_pair(c, f)))
        ++local_solid_counted;
      walk_entries_.push_back(e);
    }
    cw.entry_end = static_cast<uint32_t>(walk_entries_.size());
    cell_walk_index_[c] = static_cast<int32_t>(cell_walk_.size());
    cell_walk_.push_back(cw);
    cell_base_walkable_[c] = (outline_local || outline_inside[c]) &&
                                  solid_count[c] - local_solid_counted == 0;
  }
  for (size_t c = 0; c < num_cells; ++c) {
    if (cell_walk_index_[c] < 0)
      cell_base_walkable_[c] = outline_inside[c] && solid_count[c] == 0;
  }
}

// Clearance: a lower bound of the distance to the nearest wall.
// Only where walkable space may be (elsewhere 0: no shortcut). A wall
// within kClearanceCapM + half a fine cell's diagonal of a fine cell's
// centre is listed in an index cell within r cells of the centre's.
void FloorPlan::BuildClearance() {
  const int nx = nx_;
  const int ny = ny_;
  const size_t num_cells = static_cast<size_t>(nx) * ny;
  const double cell = cell_;
  if (num_cells * kClearanceSub * kClearanceSub > kMaxClearanceCells) return;
  const int fnx = nx * kClearanceSub;
  clearance_nx_ = fnx;
  clearance_ny_ = ny * kClearanceSub;
  inv_clearance_cell_ = inv_cell_ * kClearanceSub;
  clearance_.assign(num_cells * kClearanceSub * kClearanceSub, 0);
  const double fine = cell / kClearanceSub;
  const double half_diag = fine * std::sqrt(0.5);
  const int r = static_cast<int>(std::ceil((kClearanceCapM + half_diag) / cell));
  std::vector<uint32_t> ids;
  size_t work = 0;
  for (int j = 0; j < ny && !clearance_.empty(); ++j) {
    for (int i = 0; i < nx; ++i) {
      const size_t c = static_cast<size_t>(j) * nx + i;
      if (!cell_base_walkable_[c]) continue;
      ids.clear();
      for (int y = std::max(0, j - r); y <= std::min(ny - 1, j + r); ++y) {
        for (int x = std::max(0, i - r); x <= std::min(nx - 1, i + r); ++x) {
          const size_t n = static_cast<size_t>(y) * nx + x;
          ids.insert(ids.end(), cell_segs_.begin() + cell_begin_[n],
                     cell_segs_.begin() + cell_begin_[n + 1]);
        }
      }
      std::sort(ids.begin(), ids.end());
      ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
      work += ids.size() * kClearanceSub * kClearanceSub;
      if (work > kMaxClearanceWork) {  // no grid: ClearanceAt answers 0
        std::vector<uint8_t>().swap(clearance_);
        clearance_nx_ = clearance_ny_ = 0;
        break;
      }
      for (int fj = 0; fj < kClearanceSub; ++fj) {
        for (int fi = 0; fi < kClearanceSub; ++fi) {
          const Vec2 p = CellPoint(c, (fi + 0.5) / kClearanceSub, (fj + 0.5) / kClearanceSub);
          double d2 = std::numeric_limits<double>::infinity();
          for (uint32_t id : ids) {
            const WallSegment& w = walls_[id];
            d2 = std::min(d2, (ClosestPointOnSegment(p, w.a, w.b) - p).squaredNorm());
          }
          const double clear = std::min(std::sqrt(d2) - half_diag, kClearanceCapM);
          clearance_[static_cast<size_t>(j * kClearanceSub + fj) * fnx +
                          i * kClearanceSub + fi] =
              clear > 0.0 ? static_cast<uint8_t>(std::floor(clear / kClearanceUnitM)) : 0;
        }
      }
    }
  }
}

// The cells the sampler draws from, and the walkable area (cells with edges measured at
// subsamples x subsamples points, fewer on a very large plan).
void FloorPlan::BuildSampler(int subsamples) {
  const size_t num_cells = static_cast<size_t>(nx_) * ny_;
  const double cell = cell_;
  int m = subsamples;
  while (m > 1 && static_cast<double>(cell_walk_.size()) * m * m > 64e6)
    --m;
  double area = 0.0;
  for (size_t c = 0; c < num_cells; ++c) {
    if (!cell_base_walkable_[c]) continue;
    sample_cells_.push_back(static_cast<int32_t>(c));
    if (cell_walk_index_[c] < 0) {
      area += cell * cell;
      continue;
    }
    int hits = 0;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j)
        hits += CellWalkable(static_cast<int>(c),
                                  CellPoint(c, (i + 0.5) / m, (j + 0.5) / m));
    area += cell * cell * hits / (m * m);
  }
  walkable_area_m2_ = area;
}

int FloorPlan::CellIndexClamped(double x, double y) const {
  const int cx = std::clamp(
      static_cast<int>(std::floor((x - origin_.x()) * inv_cell_)), 0, nx_ - 1);
  const int cy = std::clamp(
      static_cast<int>(std::floor((y - origin_.y()) * inv_cell_)), 0, ny_ - 1);
  return cy * nx_ + cx;
}

namespace {

// Whether segments a-b and p-q cross (strictly), for the grid queries: all
// four orientation tests, combined with & and no early exit. Whether a step
// and a nearby wall's line straddle each other is a coin toss, a mispredicted
// branch, while "they cross" is rare.
inline bool SegCross(double ax, double ay, double bx, double by, double px,
                     double py, double qx, double qy) {
  const double ux = bx - ax, uy = by - ay;
  const double vx = qx - px, vy = qy - py;
  const bool sp = ux * (py - ay) - uy * (px - ax) > 0.0;
  const bool sq = ux * (qy - ay) - uy * (qx - ax) > 0.0;
  const bool sa = vx * (ay - py) - vy * (ax - px) > 0.0;
  const bool sb = vx * (by - py) - vy * (bx - px) > 0.0;
  return (sp != sq) & (sa != sb);
}

#ifdef XINS_KERNEL_AVX2
// The clearance grid's fields, broadcast for ClearanceAt4.
struct ClearanceGrid4 {
  __m256d ox, oy, inv, dnx, dny;
  __m128i nx;
  __m256d unit;
  const uint8_t* bytes;
};

// FloorPlan::ClearanceAt at four points, the same operations per lane (off the grid: 0, and no
// byte read; in it the cell index is below 2^31, the grid being capped at kMaxClearanceCells).
__attribute__((target("avx2"), always_inline)) inline __m256d ClearanceAt4(
    const ClearanceGrid4& g, __m256d x, __m256d y) {
  const __m256d fx = _mm256_mul_pd(_mm256_sub_pd(x, g.ox), g.inv);
  const __m256d fy = _mm256_mul_pd(_mm256_sub_pd(y, g.oy), g.inv);
  const __m256d zero = _mm256_setzero_pd();
  const __m256d in = _mm256_and_pd(
      _mm256_and_pd(_mm256_cmp_pd(fx, zero, _CMP_GE_OQ), _mm256_cmp_pd(fy, zero, _CMP_GE_OQ)),
      _mm256_and_pd(_mm256_cmp_pd(fx, g.dnx, _CMP_LT_OQ), _mm256_cmp_pd(fy, g.dny, _CMP_LT_OQ)));
  const __m128i cx = _mm256_cvttpd_epi32(_mm256_and_pd(in, fx));
  const __m128i cy = _mm256_cvttpd_epi32(_mm256_and_pd(in, fy));
  alignas(16) int32_t cell[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(cell), _mm_add_epi32(_mm_mullo_epi32(cy, g.nx), cx));
  const int inside = _mm256_movemask_pd(in);
  const __m128i bytes = _mm_setr_epi32(
      inside & 1 ? g.bytes[cell[0]] : 0, inside & 2 ? g.bytes[cell[1]] : 0,
      inside & 4 ? g.bytes[cell[2]] : 0, inside & 8 ? g.bytes[cell[3]] : 0);
  return _mm256_mul_pd(_mm256_cvtepi32_pd(bytes), g.unit);
}
#endif

}  // namespace

bool FloorPlan::CellWalkable(int cell, const Vec2& p) const {
  const int32_t idx = cell_walk_index_[cell];
  if (idx < 0 || !cell_base_walkable_[cell]) return cell_base_walkable_[cell];
  const CellWalk& cw = cell_walk_[idx];
  for (uint32_t e = cw.entry_begin; e < cw.entry_end; ++e) {
    const WalkEntry& entry = walk_entries_[e];
    bool inside = entry.ref_inside;
    for (uint32_t s = entry.seg_begin; s < entry.seg_end; ++s) {
      const Seg& g = walk_segs_[s];
      if (SegCross(cw.ref.x(), cw.ref.y(), p.x(), p.y(), g.ax, g.ay, g.bx,
                   g.by))
        inside = !inside;
    }
    if (entry.feature < 0 ? !inside : inside) return false;
  }
  return true;
}

bool FloorPlan::IsWalkable(const Vec2& p) const {
  if (!Finite(p) || nx_ == 0) return false;
  const double fx = (p.x() - origin_.x()) * inv_cell_;
  const double fy = (p.y() - origin_.y()) * inv_cell_;
  if (!(fx >= 0.0 && fy >= 0.0 && fx < nx_ && fy < ny_)) return false;
  const int cell = static_cast<int>(fy) * nx_ + static_cast<int>(fx);
  return CellWalkable(cell, p);
}

bool FloorPlan::IsWalkableBruteForce(const Vec2& p) const {
  if (!Finite(p)) return false;
  if (!InsideAny(p, spec_.outline)) return false;
  for (const MapFeature& f : spec_.features) {
    if (f.cross_possibility == 0.0 && InsideAny(p, f.polygons)) return false;
  }
  return true;
}

double FloorPlan::GetCrossPossibilityBruteForce(const Vec2& a,
                                                const Vec2& b) const {
  if (!Finite(a) || !Finite(b)) return 0.0;
  double product = 1.0;
  for (const Seg& s : segs_) {
    if (SegCross(a.x(), a.y(), b.x(), b.y(), s.ax, s.ay, s.bx, s.by))
      product *= s.cross;
  }
  return product;
}

inline bool FloorPlan::TryVisitCell(int cell, const Vec2& a, const Vec2& b,
                                    double* product, uint32_t* counted,
                                    int* num_counted, bool* overflow) const {
  const uint32_t end = cell_begin_[cell + 1];
  for (uint32_t k = cell_begin_[cell]; k < end; ++k) {
    const uint32_t id = cell_segs_[k];
    const Seg& s = segs_[id];
    if (!SegCross(a.x(), a.y(), b.x(), b.y(), s.ax, s.ay, s.bx, s.by)) continue;
    if (s.cross == 0.0) {
      *product = 0.0;
      return false;
    }
    bool seen = false;
    for (int i = 0; i < *num_counted; ++i) {
      if (counted[i] == id) {
        seen = true;
        break;
      }
    }
    if (seen) continue;
    if (*num_counted == kMaxCounted) {
      *overflow = true;
      return false;
    }
    counted[(*num_counted)++] = id;
    *product *= s.cross;
  }
  return true;
}

inline double FloorPlan::BlockListProduct(uint32_t first, uint32_t last, double ax, double ay,
                                          double bx, double by) const {
  double product = 1.0;
  for (uint32_t k = first; k < last; ++k) {
    const Seg& s = segs_[block_segs_[k]];
    if (!SegCross(ax, ay, bx, by, s.ax, s.ay, s.bx, s.by)) continue;
    if (s.cross == 0.0) return 0.0;
    product *= s.cross;
  }
  return product;
}

// A step's one-block fast path, WallCrossPossibility's and CrossPossibilities' first pass (in
// the grid, false for non-finite; a != b; within one 2 x 2 block; the block lists built):
// *first and *last its block's list, *general when the step takes WallCrossPossibility's other
// paths instead. True when the step needs its walls read (those paths, or a block that lists a
// wall: half the blocks a filter's step meets hold none).
inline bool FloorPlan::StepBlock(double ax, double ay, double bx, double by, uint32_t* first,
                                 uint32_t* last, uint8_t* general) const {
  const double ox = origin_.x(), oy = origin_.y(), inv = inv_cell_;
  const double x0 = (ax - ox) * inv, y0 = (ay - oy) * inv;
  const double x1 = (bx - ox) * inv, y1 = (by - oy) * inv;
  const bool blocks = !block_begin_.empty();
  const double dnx = nx_, dny = ny_;
  const bool in_grid = blocks & ((ax != bx) | (ay != by)) & (x0 >= 0.0) & (y0 >= 0.0) &
                       (x1 >= 0.0) & (y1 >= 0.0) & (x0 < dnx) & (x1 < dnx) & (y0 < dny) &
                       (y1 < dny);
  const int cax = static_cast<int>(in_grid ? x0 : 0.0), cay = static_cast<int>(in_grid ? y0 : 0.0);
  const int cbx = static_cast<int>(in_grid ? x1 : 0.0), cby = static_cast<int>(in_grid ? y1 : 0.0);
  const int cx0 = std::min(cax, cbx), cy0 = std::min(cay, cby);
  const bool fast = in_grid & (std::max(cax, cbx) - cx0 <= 1) & (std::max(cay, cby) - cy0 <= 1);
  const size_t c = static_cast<size_t>(cy0) * nx_ + cx0;  // 0 when not in the grid
  *first = blocks ? block_begin_[c] : 0;
  *last = blocks ? block_begin_[c + 1] : 0;
  *general = !fast;
  return !fast | (*first != *last);
}

#ifdef XINS_KERNEL_AVX2
// CrossPossibilities' first pass four steps at a time, for steps [i, end) of a chunk: StepIsClear
// and StepBlock's operations on each lane (the clearance cells' bytes and the blocks' list
// bounds read lane by lane); the steps that need the second pass listed at pending + *pm. Returns
// the first step it did not take (the rest of end - i modulo 4).
__attribute__((target("avx2"))) size_t FloorPlan::ListPendingAvx2(
    size_t i, size_t end, const double* __restrict ax, const double* __restrict ay,
    const double* __restrict bx, const double* __restrict by, double* __restrict out,
    uint32_t* __restrict pending, uint32_t* __restrict first, uint32_t* __restrict last,
    uint8_t* __restrict general, size_t* pm_io) const {
  const ClearanceGrid4 g{_mm256_set1_pd(origin_.x()),    _mm256_set1_pd(origin_.y()),
                         _mm256_set1_pd(inv_clearance_cell_), _mm256_set1_pd(clearance_nx_),
                         _mm256_set1_pd(clearance_ny_),     _mm_set1_epi32(clearance_nx_),
                         _mm256_set1_pd(kClearanceUnitM),   clearance_.data()};
  const __m256d ox = _mm256_set1_pd(origin_.x()), oy = _mm256_set1_pd(origin_.y());
  const __m256d inv = _mm256_set1_pd(inv_cell_);
  const __m256d zero = _mm256_setzero_pd();
  const __m256d dnx = _mm256_set1_pd(nx_), dny = _mm256_set1_pd(ny_);
  const __m128i nx = _mm_set1_epi32(nx_), one = _mm_set1_epi32(1);
  const bool blocks = !block_begin_.empty();
  const int has_blocks = blocks ? 0xf : 0;
  const uint32_t* const begin = block_begin_.data();
  const __m256d ones = _mm256_set1_pd(1.0);
  size_t pm = *pm_io;
  for (; i + 4 <= end; i += 4) {
    const __m256d xa = _mm256_loadu_pd(ax + i), ya = _mm256_loadu_pd(ay + i);
    const __m256d xb = _mm256_loadu_pd(bx + i), yb = _mm256_loadu_pd(by + i);
    _mm256_storeu_pd(out + i, ones);
    // StepIsClear.
    const __m256d clear = _mm256_add_pd(ClearanceAt4(g, xa, ya), ClearanceAt4(g, xb, yb));
    const __m256d dx = _mm256_sub_pd(xb, xa), dy = _mm256_sub_pd(yb, ya);
    const __m256d len2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
    const int unclear =
        _mm256_movemask_pd(_mm256_cmp_pd(len2, _mm256_mul_pd(clear, clear), _CMP_LT_OQ)) ^ 0xf;
    if (unclear == 0) continue;
    // StepBlock.
    const __m256d x0 = _mm256_mul_pd(_mm256_sub_pd(xa, ox), inv);
    const __m256d y0 = _mm256_mul_pd(_mm256_sub_pd(ya, oy), inv);
    const __m256d x1 = _mm256_mul_pd(_mm256_sub_pd(xb, ox), inv);
    const __m256d y1 = _mm256_mul_pd(_mm256_sub_pd(yb, oy), inv);
    const __m256d moved = _mm256_or_pd(_mm256_cmp_pd(xa, xb, _CMP_NEQ_UQ),
                                       _mm256_cmp_pd(ya, yb, _CMP_NEQ_UQ));
    const __m256d low = _mm256_and_pd(
        _mm256_and_pd(_mm256_cmp_pd(x0, zero, _CMP_GE_OQ), _mm256_cmp_pd(y0, zero, _CMP_GE_OQ)),
        _mm256_and_pd(_mm256_cmp_pd(x1, zero, _CMP_GE_OQ), _mm256_cmp_pd(y1, zero, _CMP_GE_OQ)));
    const __m256d high = _mm256_and_pd(
        _mm256_and_pd(_mm256_cmp_pd(x0, dnx, _CMP_LT_OQ), _mm256_cmp_pd(x1, dnx, _CMP_LT_OQ)),
        _mm256_and_pd(_mm256_cmp_pd(y0, dny, _CMP_LT_OQ), _mm256_cmp_pd(y1, dny, _CMP_LT_OQ)));
    const __m256d in = _mm256_and_pd(moved, _mm256_and_pd(low, high));
    const int in_grid = _mm256_movemask_pd(in) & has_blocks;
    const __m128i cax = _mm256_cvttpd_epi32(_mm256_and_pd(in, x0));
    const __m128i cay = _mm256_cvttpd_epi32(_mm256_and_pd(in, y0));
    const __m128i cbx = _mm256_cvttpd_epi32(_mm256_and_pd(in, x1));
    const __m128i cby = _mm256_cvttpd_epi32(_mm256_and_pd(in, y1));
    const __m128i cx0 = _mm_min_epi32(cax, cbx), cy0 = _mm_min_epi32(cay, cby);
    const __m128i span_x = _mm_sub_epi32(_mm_max_epi32(cax, cbx), cx0);
    const __m128i span_y = _mm_sub_epi32(_mm_max_epi32(cay, cby), cy0);
    const __m128i wide = _mm_or_si128(_mm_cmpgt_epi32(span_x, one), _mm_cmpgt_epi32(span_y, one));
    const int fast = in_grid & ~_mm_movemask_ps(_mm_castsi128_ps(wide));
    alignas(16) int32_t cell[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(cell), _mm_add_epi32(_mm_mullo_epi32(cy0, nx), cx0));
    for (int j = 0; j < 4; ++j) {
      const uint32_t b = blocks ? begin[cell[j]] : 0, e = blocks ? begin[cell[j] + 1] : 0;
      const bool is_fast = (fast >> j) & 1;
      pending[pm] = static_cast<uint32_t>(i + j);
      first[pm] = b;
      last[pm] = e;
      general[pm] = !is_fast;
      pm += ((unclear >> j) & 1) & (!is_fast | (b != e));
    }
  }
  *pm_io = pm;
  return i;
}
#endif

void FloorPlan::CrossPossibilities(size_t n, const double* __restrict ax,
                                   const double* __restrict ay, const double* __restrict bx,
                                   const double* __restrict by, double* __restrict out) const {
  // In chunks, two passes: without a branch, each step's clearance test and block (or none: the
  // general path), the steps that clear or meet an empty block answered at once (1) and the
  // rest listed; then the walls of those.
  constexpr size_t kChunk = 256;
  uint32_t pending[kChunk], first[kChunk], last[kChunk];
  uint8_t general[kChunk];
  for (size_t i0 = 0; i0 < n; i0 += kChunk) {
    const size_t end = std::min(n, i0 + kChunk);
    size_t pm = 0, i = i0;
#ifdef XINS_KERNEL_AVX2
    if (CpuHasAvx2()) {
      i = ListPendingAvx2(i0, end, ax, ay, bx, by, out, pending, first, last, general, &pm);
    }
#endif
    for (; i < end; ++i) {
      out[i] = 1.0;
      const bool clear = StepIsClear(Vec2(ax[i], ay[i]), Vec2(bx[i], by[i]));
      pending[pm] = static_cast<uint32_t>(i);
      const bool walls = StepBlock(ax[i], ay[i], bx[i], by[i], &first[pm], &last[pm], &general[pm]);
      pm += !clear & walls;
    }
    for (size_t q = 0; q < pm; ++q) {
      const size_t k = pending[q];
      out[k] = general[q] ? WallCrossPossibility(Vec2(ax[k], ay[k]), Vec2(bx[k], by[k]))
                          : BlockListProduct(first[q], last[q], ax[k], ay[k], bx[k], by[k]);
    }
  }
}

double FloorPlan::WallCrossPossibility(const Vec2& a, const Vec2& b) const {
  if (!Finite(a) || !Finite(b)) return 0.0;
  if (nx_ == 0 || a == b) return 1.0;
  {  // The particle filter's usual case: a step within one 2 x 2 block, one list of its walls.
    uint32_t first, last;
    uint8_t general;
    StepBlock(a.x(), a.y(), b.x(), b.y(), &first, &last, &general);
    if (!general) return BlockListProduct(first, last, a.x(), a.y(), b.x(), b.y());
  }
  const double x0 = (a.x() - origin_.x()) * inv_cell_;
  const double y0 = (a.y() - origin_.y()) * inv_cell_;
  const double x1 = (b.x() - origin_.x()) * inv_cell_;
  const double y1 = (b.y() - origin_.y()) * inv_cell_;
  double product = 1.0;
  uint32_t counted[kMaxCounted];
  int num_counted = 0;
  bool overflow = false;
  auto visit = [&](int cx, int cy) {
    return TryVisitCell(cy * nx_ + cx, a, b, &product, counted, &num_counted,
                        &overflow);
  };
  // Without the block lists (beyond their size cap), the same short steps: a step inside the
  // grid spanning at most 2 x 2 cells. Scanning the cells of its bounding box (a superset of
  // the cells it touches) is exact: every wall that the step crosses is listed in a cell the
  // step touches.
  if (x0 >= 0.0 && y0 >= 0.0 && x1 >= 0.0 && y1 >= 0.0 && x0 < nx_ &&
      x1 < nx_ && y0 < ny_ && y1 < ny_) {
    const int ax = static_cast<int>(x0), ay = static_cast<int>(y0);
    const int bx = static_cast<int>(x1), by = static_cast<int>(y1);
    const int cx0 = std::min(ax, bx), cx1 = std::max(ax, bx);
    const int cy0 = std::min(ay, by), cy1 = std::max(ay, by);
    if (cx1 - cx0 <= 1 && cy1 - cy0 <= 1) {
      for (int cy = cy0; cy <= cy1; ++cy) {
        for (int cx = cx0; cx <= cx1; ++cx) {
          if (!visit(cx, cy))
            return overflow ? GetCrossPossibilityBruteForce(a, b) : 0.0;
        }
      }
      return product;
    }
  }
  // General case: clip the line to the grid [0,nx] x [0,ny] (Liang-Barsky;
  // no wall lies outside it), then walk its cells (Amanatides-Woo DDA).
  const double dx = x1 - x0;
  const double dy = y1 - y0;
  double t0 = 0.0, t1 = 1.0;
  auto clip = [&t0, &t1](double p, double q) {
    // p * t <= q
    if (p == 0.0) return q >= 0.0;
    const double r = q / p;
    if (p < 0.0) {
      if (r > t1) return false;
      if (r > t0) t0 = r;
    } else {
      if (r < t0) return false;
      if (r < t1) t1 = r;
    }
    return true;
  };
  if (!clip(-dx, x0) || !clip(dx, nx_ - x0) || !clip(-dy, y0) ||
      !clip(dy, ny_ - y0))
    return 1.0;
  int ix = std::clamp(static_cast<int>(std::floor(x0 + t0 * dx)), 0, nx_ - 1);
  int iy = std::clamp(static_cast<int>(std::floor(y0 + t0 * dy)), 0, ny_ - 1);
  const int ex =
      std::clamp(static_cast<int>(std::floor(x0 + t1 * dx)), 0, nx_ - 1);
  const int ey =
      std::clamp(static_cast<int>(std::floor(y0 + t1 * dy)), 0, ny_ - 1);

  if (ix == ex && iy == ey) {
    if (!visit(ix, iy))
      return overflow ? GetCrossPossibilityBruteForce(a, b) : 0.0;
    return product;
  }
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const int step_x = dx > 0.0 ? 1 : -1;
  const int step_y = dy > 0.0 ? 1 : -1;
  double tmax_x = dx != 0.0 ? ((ix + (dx > 0.0)) - x0) / dx : kInf;
  double tmax_y = dy != 0.0 ? ((iy + (dy > 0.0)) - y0) / dy : kInf;
  const double tdelta_x = dx != 0.0 ? std::abs(1.0 / dx) : kInf;
  const double tdelta_y = dy != 0.0 ? std::abs(1.0 / dy) : kInf;
  int budget = std::abs(ex - ix) + std::abs(ey - iy) + 2;
  bool reached_end = false;
  while (budget-- > 0) {
    if (!visit(ix, iy))
      return overflow ? GetCrossPossibilityBruteForce(a, b) : 0.0;
    if (ix == ex && iy == ey) {
      reached_end = true;
      break;
    }
    if (tmax_x < tmax_y) {
      ix += step_x;
      tmax_x += tdelta_x;
    } else {
      iy += step_y;
      tmax_y += tdelta_y;
    }
    if (ix < 0 || iy < 0 || ix >= nx_ || iy >= ny_) break;
  }
  if (!reached_end && !visit(ex, ey))
    return overflow ? GetCrossPossibilityBruteForce(a, b) : 0.0;
  return product;
}

bool FloorPlan::ProjectToWalkable(const Vec2& p, double max_distance_m,
                                  Vec2* out) const {
  if (!Finite(p) || nx_ == 0 || !(max_distance_m >= 0.0)) return false;
  if (IsWalkable(p)) {
    *out = p;
    return true;
  }
  struct Candidate {
    double d;
    Vec2 q;
    uint32_t seg;
  };
  std::vector<Candidate> candidates;
  const double r = std::min(max_distance_m, 1e6);
  const int x0 = std::clamp(
      static_cast<int>(std::floor((p.x() - r - origin_.x()) * inv_cell_)), 0,
      nx_ - 1);
  const int x1 = std::clamp(
      static_cast<int>(std::floor((p.x() + r - origin_.x()) * inv_cell_)), 0,
      nx_ - 1);
  const int y0 = std::clamp(
      static_cast<int>(std::floor((p.y() - r - origin_.y()) * inv_cell_)), 0,
      ny_ - 1);
  const int y1 = std::clamp(
      static_cast<int>(std::floor((p.y() + r - origin_.y()) * inv_cell_)), 0,
      ny_ - 1);
  auto consider = [&](uint32_t id) {
    const WallSegment& w = walls_[id];
    const Vec2 q = ClosestPointOnSegment(p, w.a, w.b);
    const double d = (q - p).norm();
    if (d <= r) candidates.push_back({d, q, id});
  };
  const int64_t box_cells = int64_t{x1 - x0 + 1} * (y1 - y0 + 1);
  if (box_cells > static_cast<int64_t>(walls_.size())) {
    for (uint32_t id = 0; id < walls_.size(); ++id) consider(id);
  } else {
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const int c = y * nx_ + x;
        for (uint32_t k = cell_begin_[c]; k < cell_begin_[c + 1]; ++k)
          consider(cell_segs_[k]);
      }
  }
  // Nearest first (ties by segment id), popped from a heap: the first candidate nearly always
  // gives a walkable point, so sorting them all was wasted work.
  const auto farther = [](const Candidate& l, const Candidate& r) {
    return r.d < l.d || (l.d == r.d && r.seg < l.seg);
  };
  std::make_heap(candidates.begin(), candidates.end(), farther);
  static constexpr double kNudges[] = {0.01, 0.03, 0.05};
  uint32_t last = UINT32_MAX;
  while (!candidates.empty()) {
    std::pop_heap(candidates.begin(), candidates.end(), farther);
    const Candidate c = candidates.back();
    candidates.pop_back();
    if (c.seg == last) continue;
    last = c.seg;
    const WallSegment& w = walls_[c.seg];
    Vec2 along = c.q - p;
    const Vec2 t = (w.b - w.a).normalized();
    const Vec2 normal(-t.y(), t.x());
    if (along.norm() > 0.0) along.normalize();
    for (double nudge : kNudges) {
      for (const Vec2& dir : {along, normal, Vec2(-normal)}) {
        if (dir.squaredNorm() == 0.0) continue;
        const Vec2 q = c.q + nudge * dir;
        if (IsWalkable(q)) {
          *out = q;
          return true;
        }
      }
    }
  }
  return false;
}

}  // namespace xins::engine
