// One floor's plan as the particle filter sees it (XINS "Indoor Map").
//
// The paper's map component gives the fusion module its constraints through
// GetCrossPossibility(A, B): "the possibility of going from A, on one side of
// a solid wall, to B, on the other side, is zero; if A and B are separated by
// a small table, the possibility may be, say, 0.5, while it is entirely
// possible to transit from A to B in a large open space". Here:
//
//   Walls.  Every edge of every ring (outer and holes) of the floor outline
//   and of every feature becomes a wall segment carrying its feature's
//   crossing possibility c in [0, 1] (0, a solid wall, by default; 0.5 a
//   table). Open polylines (WallLine) add walls that enclose nothing.
//
//   GetCrossPossibility(A, B) = prod_{walls w crossed by A->B} c_w
//   (1 when no wall is crossed). Crossing is decided by SegmentsCross
//   (geometry.h), whose perturbation rule makes a step through a vertex
//   shared by two walls of one ring count exactly once when it goes from one
//   side of the boundary to the other, and zero or two times when it only
//   grazes the vertex. Two coincident walls (two features sharing an edge)
//   are two walls and both count.
//
//   Walkable.  p is walkable iff it lies inside the floor outline (any of its
//   polygons, outside their holes) and inside no *solid* feature, a closed
//   feature whose crossing possibility is 0 (shops, pillars, voids). A feature
//   with c > 0 (a table, an open counter, a low barrier) can be entered, so
//   its interior stays walkable; its edges still cost c per crossing.
//   Overlapping features are handled per feature, not by parity.
//
// Spatial index: a uniform grid (FloorPlanOptions::cell_size_m, 1 m by
// default) over the walls' bounding box. Each wall is listed in every cell
// it touches (conservatively, with a tiny margin). A query whose bounding box
// spans at most 2 x 2 cells (a 0.7 m step on the 1 m grid, the particle
// filter's case) scans one list: the walls of the 2 x 2 block at the box's
// low corner, each listed once (a superset of the walls the step can cross,
// so exact; in map_bench's filter walk on site2 F1, 46% of the blocks are
// empty and the rest hold 3.5 walls on average). Longer steps walk the cells along A->B
// (Amanatides-Woo DDA); it tests the listed walls and returns 0 as soon as
// a solid wall is crossed. Passable walls listed in several cells are
// de-duplicated with a small stack array (no per-query stamp, no shared
// mutable state), so queries never allocate and one plan can be shared by
// all sessions' threads (all methods are const). Before any of that, a
// clearance grid (4 x 4 fine cells per cell, one byte each: a lower bound in
// centimetres of the distance from the fine cell to the nearest wall, capped
// at 1.5 m) answers 1 at once for a step a->b with |ab| < c(a) + c(b): every
// point of the step is then strictly within c(a) of a or within c(b) of b,
// inside a disc that holds no wall, so it crosses nothing and the answer is
// the same, without the wall lists.
// Measured on ILC site2 F1 (2084 walls, 1 m grid): ~25 ns CPU per 0.7 m step
// without the clearance grid, ~90 ns per 5 m one.
// Build cost is bounded on hostile input by FloorPlanOptions' caps.
//
// IsWalkable uses the same grid: each cell keeps a reference point whose
// inside/outside state per nearby feature is precomputed; p's state is that
// state flipped by the parity of that feature's edges crossed by ref->p
// (only the cell's own edges can be crossed, since both points are in it).
#ifndef XINS_ENGINE_MAP_FLOOR_PLAN_H_
#define XINS_ENGINE_MAP_FLOOR_PLAN_H_

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "xins/engine/map/geometry.h"

namespace xins::engine {

// A closed feature of the plan (a GeoJSON Polygon or MultiPolygon feature).
struct MapFeature {
  std::vector<Polygon> polygons;
  // Crossing possibility of each of its walls, in [0, 1]. 0 makes the
  // feature solid (an obstacle for IsWalkable).
  double cross_possibility = 0.0;
  std::string name;
  // Its place id and category (engine/map/places.h), "" when the map gives none.
  std::string id;
  std::string category;
  // Where it came from (e.g. the GeoJSON feature index), for messages.
  int source_index = -1;
};

// An open polyline of walls (a GeoJSON LineString): walls, no interior.
struct WallLine {
  std::vector<Vec2> points;  // >= 2 finite points.
  double cross_possibility = 0.0;
  int source_index = -1;
};

// Everything a floor plan is built from, in meters.
struct FloorPlanSpec {
  // The floor outline: the walkable region is the union of these polygons
  // (minus holes). Parts must not overlap each other. At least one.
  std::vector<Polygon> outline;
  double outline_cross_possibility = 0.0;
  int outline_source_index = 0;
  std::vector<MapFeature> features;
  std::vector<WallLine> lines;
};

struct FloorPlanOptions {
  // Grid cell edge (m). ~1 m suits 0.7 m steps: most steps touch 1-3 cells.
  double cell_size_m = 1.0;
  // Cap on grid cells; a larger floor gets a coarser grid automatically
  // (FloorPlan::cell_size_m() tells the size in use).
  int64_t max_cells = int64_t{4} << 20;
  // Caps on input size (Build fails beyond them), so that hostile input
  // cannot make Build slow or huge: wall segments, and (cell, wall) entries
  // of the index (about sum over walls of length / cell + 2).
  int64_t max_wall_segments = int64_t{2} << 20;
  int64_t max_index_entries = int64_t{16} << 20;
  // Sub-samples per cell edge used to estimate walkable_area_m2() in cells
  // that contain walls (the area is exact in wall-free cells); reduced
  // automatically so that at most ~64M samples are taken.
  int area_subsamples = 8;

  bool IsValid(std::string* why) const;
};

// One wall of the plan.
struct WallSegment {
  Vec2 a = Vec2::Zero();
  Vec2 b = Vec2::Zero();
  double cross_possibility = 0.0;
  // What it belongs to: an index into FloorPlanSpec::features (>= 0),
  // kOutline (-1) for the floor outline, or -2 - i for FloorPlanSpec::lines[i].
  int feature = 0;
  static constexpr int kOutline = -1;
  static int LineFeature(int line_index) { return -2 - line_index; }
};

class FloorPlan {
 public:
  // An empty plan: nothing walkable, no walls, every step possible.
  FloorPlan() = default;

  // Builds the plan and its index. Fails (false, `why` says where) on an
  // invalid option, an empty outline, a ring with < 3 vertices, a non-finite
  // coordinate, a zero-area ring, a crossing possibility outside [0, 1], or a
  // size cap. Rings need not be simple here (the importer checks that).
  static bool Build(FloorPlanSpec spec, const FloorPlanOptions& options,
                    FloorPlan* out, std::string* why);

  // XINS GetCrossPossibility(A, B): the product of the crossing
  // possibilities of all walls that the step a->b crosses; 1 if none, 0 if a
  // solid wall is crossed. Non-finite input gives 0. Thread-safe, no
  // allocation.
  double GetCrossPossibility(const Vec2& a, const Vec2& b) const {
    return StepIsClear(a, b) ? 1.0 : WallCrossPossibility(a, b);
  }

  // True when the clearance discs about a and b cover the step (file
  // comment): it crosses no wall, and GetCrossPossibility is 1. False may
  // still cross nothing; false for non-finite input.
  bool StepIsClear(const Vec2& a, const Vec2& b) const {
    const double clear = ClearanceAt(a) + ClearanceAt(b);  // 0 without a grid
    const double dx = b.x() - a.x(), dy = b.y() - a.y();
    return dx * dx + dy * dy < clear * clear;
  }

  // GetCrossPossibility from the wall lists alone, without the clearance
  // shortcut: the same value.
  double WallCrossPossibility(const Vec2& a, const Vec2& b) const;

  // GetCrossPossibility for n steps (ax[i], ay[i]) -> (bx[i], by[i]) on this
  // plan at once (the particle filter's wall pass, one call for the cloud):
  // out[i], the same values. In chunks, the clearance test and the step's
  // block for every step first (four at a time on a CPU with AVX2), then the
  // walls of the steps that need them.
  void CrossPossibilities(size_t n, const double* ax, const double* ay, const double* bx,
                          const double* by, double* out) const;

  // Same value by testing every wall (the reference for tests). O(walls).
  double GetCrossPossibilityBruteForce(const Vec2& a, const Vec2& b) const;

  // Inside the outline and inside no solid feature (see file comment).
  // Points exactly on a boundary may go either way. Non-finite: false.
  bool IsWalkable(const Vec2& p) const;

  // Same predicate by point-in-polygon over every feature (reference).
  bool IsWalkableBruteForce(const Vec2& p) const;

  // Samples a point uniformly over the walkable area with the caller's
  // uniform random bit generator (e.g. std::mt19937_64): a grid cell that
  // may hold walkable space is drawn uniformly, then a point uniformly in
  // it, rejected until walkable (exactly uniform). False after max_tries
  // rejections or when nothing is walkable.
  template <typename Urbg>
  bool SampleWalkablePoint(Urbg& rng, Vec2* out, int max_tries = 10000) const;

  // The nearest walkable point to p within max_distance_m (p itself when
  // walkable), nudged 1-5 cm inside the walkable side of the nearest
  // boundary. False when none is found within the distance.
  bool ProjectToWalkable(const Vec2& p, double max_distance_m, Vec2* out) const;

  // Bounding box of all walls (m).
  const Box2& bounds() const { return bounds_; }
  // Walkable area (m^2): exact in wall-free cells, sub-sampled
  // (options.area_subsamples^2 points) in cells with walls.
  double walkable_area_m2() const { return walkable_area_m2_; }
  double cell_size_m() const { return cell_; }
  int grid_width() const { return nx_; }
  int grid_height() const { return ny_; }
  const std::vector<WallSegment>& walls() const { return walls_; }
  const FloorPlanSpec& spec() const { return spec_; }
  bool empty() const { return walls_.empty(); }
  // The clearance grid's lower bound of the distance from p to the nearest
  // wall (m, at most 1.5; file comment): 0 outside the grid, where nothing is
  // walkable, or without the grid.
  double ClearanceAt(const Vec2& p) const {
    const double fx = (p.x() - origin_.x()) * inv_clearance_cell_;
    const double fy = (p.y() - origin_.y()) * inv_clearance_cell_;
    if (!(fx >= 0.0 && fy >= 0.0 && fx < clearance_nx_ && fy < clearance_ny_)) return 0.0;
    return clearance_[static_cast<size_t>(fy) * clearance_nx_ + static_cast<size_t>(fx)] *
           kClearanceUnitM;
  }

  // Uniform [0, 1) from a URBG, identical on every standard library.
  template <typename Urbg>
  static double Uniform01(Urbg& rng);

 private:
  struct Seg {
    double ax, ay, bx, by;
    double cross;
  };
  // Walkability state of one cell that has walkability edges in it.
  struct CellWalk {
    Vec2 ref;
    uint32_t entry_begin, entry_end;
  };
  // One feature's edges within a cell (feature -1 = outline).
  struct WalkEntry {
    int32_t feature;
    bool ref_inside;
    uint32_t seg_begin, seg_end;  // into walk_segs_.
  };

  struct WalkEdge;  // floor_plan.cc

  // Build's stages (floor_plan.cc), in order.
  bool BuildWalls(const FloorPlanSpec& spec, const FloorPlanOptions& options, std::string* why);
  bool BuildGrid(const FloorPlanOptions& options, std::string* why);
  bool BuildWallIndex(std::string* why);
  void BuildBlocks();
  void BuildWalkability(const FloorPlanSpec& spec);
  void BuildClearance();
  void BuildSampler(int subsamples);
  // BuildWalkability's parts.
  std::vector<WalkEdge> WalkEdges(const FloorPlanSpec& spec) const;
  std::vector<Vec2> ReferencePoints(const std::vector<WalkEdge>& edges,
                                    const std::vector<uint8_t>& has_entries) const;
  void Containment(const FloorPlanSpec& spec, const std::vector<uint8_t>& has_entries,
                   std::vector<uint8_t>* in_outline, std::vector<int32_t>* solid,
                   std::vector<std::pair<uint32_t, int32_t>>* entry_inside) const;
  template <typename Emit>
  void RasterCells(const Seg& s, Emit&& emit) const;
  Vec2 CellPoint(size_t c, double fx, double fy) const;

  int CellIndexClamped(double x, double y) const;
  bool CellWalkable(int cell, const Vec2& p) const;
  // The product of the crossing possibilities of the walls in block_segs_[first, last) that
  // a->b crosses; 0 at the first solid one (WallCrossPossibility's one-block fast path).
  double BlockListProduct(uint32_t first, uint32_t last, double ax, double ay, double bx,
                          double by) const;
  // CrossPossibilities' first pass (floor_plan.cc): one step's block, and its AVX2 form.
  bool StepBlock(double ax, double ay, double bx, double by, uint32_t* first, uint32_t* last,
                 uint8_t* general) const;
  size_t ListPendingAvx2(size_t i, size_t end, const double* ax, const double* ay,
                         const double* bx, const double* by, double* out, uint32_t* pending,
                         uint32_t* first, uint32_t* last, uint8_t* general, size_t* pm) const;
  bool TryVisitCell(int cell, const Vec2& a, const Vec2& b, double* product,
                    uint32_t* counted, int* num_counted, bool* overflow) const;

  FloorPlanSpec spec_;
  std::vector<WallSegment> walls_;
  std::vector<Seg> segs_;  // walls_ in hot-loop form, same order.
  Box2 bounds_;
  Vec2 origin_ = Vec2::Zero();
  double cell_ = 1.0;
  double inv_cell_ = 1.0;
  int nx_ = 0;
  int ny_ = 0;
  // Walls per cell (CSR): cell_begin_[c] .. cell_begin_[c + 1] in cell_segs_.
  std::vector<uint32_t> cell_begin_;
  std::vector<uint32_t> cell_segs_;
  // Walls per 2 x 2 block of cells (CSR, the block at cell (i, j) covers
  // cells i..i+1 x j..j+1), de-duplicated; empty when over the size cap.
  std::vector<uint32_t> block_begin_;
  std::vector<uint32_t> block_segs_;
  // Walkability: per cell, -1 with cell_base_walkable_, or an index into
  // cell_walk_.
  std::vector<int32_t> cell_walk_index_;
  std::vector<uint8_t> cell_base_walkable_;
  std::vector<CellWalk> cell_walk_;
  std::vector<WalkEntry> walk_entries_;
  std::vector<Seg> walk_segs_;
  // Clearance (see the file comment): per fine cell, in centimetres, a lower
  // bound of the distance from any of its points to the nearest wall, capped
  // at 1.5 m; 0 where nothing is walkable; empty beyond the size cap.
  static constexpr double kClearanceUnitM = 0.01;  // one step of clearance_
  std::vector<uint8_t> clearance_;
  int clearance_nx_ = 0;
  int clearance_ny_ = 0;
  double inv_clearance_cell_ = 0.0;
  // Cells that may hold walkable space (for the sampler).
  std::vector<int32_t> sample_cells_;
  double walkable_area_m2_ = 0.0;
};

// ---------------------------------------------------------------------------
// Template implementations.

template <typename Urbg>
double FloorPlan::Uniform01(Urbg& rng) {
  // 53 random bits from however many draws the generator needs.
  using R = typename Urbg::result_type;
  const long double range =
      static_cast<long double>(Urbg::max() - Urbg::min()) + 1.0L;
  long double value = 0.0L;
  long double scale = 1.0L;
  while (scale < 9007199254740992.0L) {  // 2^53
    value = value * range + static_cast<long double>(R(rng() - Urbg::min()));
    scale *= range;
  }
  const double u = static_cast<double>(value / scale);
  return u < 1.0 ? u : std::nextafter(1.0, 0.0);
}

template <typename Urbg>
bool FloorPlan::SampleWalkablePoint(Urbg& rng, Vec2* out, int max_tries) const {
  if (sample_cells_.empty()) return false;
  const double n = static_cast<double>(sample_cells_.size());
  for (int i = 0; i < max_tries; ++i) {
    size_t k = static_cast<size_t>(Uniform01(rng) * n);
    if (k >= sample_cells_.size()) k = sample_cells_.size() - 1;
    const int cell = sample_cells_[k];
    const int cx = cell % nx_;
    const int cy = cell / nx_;
    const Vec2 p(origin_.x() + (cx + Uniform01(rng)) * cell_,
                 origin_.y() + (cy + Uniform01(rng)) * cell_);
    if (IsWalkable(p)) {
      *out = p;
      return true;
    }
  }
  return false;
}

}  // namespace xins::engine

#endif  // XINS_ENGINE_MAP_FLOOR_PLAN_H_
