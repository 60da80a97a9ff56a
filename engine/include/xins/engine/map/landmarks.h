// Landmarks and GetLandmark (XINS "Indoor Map", "X Signals and Landmark
// Detection", Algorithm 1).
//
// "Landmarks are polygons lying on a special part of the map, such as the
// junction of two aisles. A user located within these special polygon areas
// can be identified with high confidence due to the unique properties of the
// polygon (e.g., its shape) combined with information obtained from the WiFi
// and INS components."
//
// Algorithm 1 (GetLandmark(P, WiFi, Map)), as printed:
//   S <- set of <pr, possibility>   // locations and their probability given
//                                   // the WiFi signature
//   for each item in S:
//     if possibility >= threshold:
//       if P is at some special place on the map
//          && the INS reading does not contradict it:
//         return the polygon at P
//   return null
// Read literally, the candidate's location plays no part; we make it count:
// a landmark L is *supported* by the WiFi when some candidate of S with
// possibility >= threshold lies within support_radius_m of L's polygon. Then
//   GetLandmark(P) = the landmark L containing P (smallest area first when
//   several overlap) such that L is supported (or no WiFi evidence is
//   required) and the INS does not contradict L.
// S depends on the scan only, not on P, so the support is computed once per
// scan (ComputeLandmarkSupport) and the per-particle call is one grid lookup
// plus a point-in-polygon test.
//
// Plugging in the WiFi model: x/wifi turns a scan into S (its most likely
// locations, e.g. the top-k heat-map cells with their normalized
// probability) as a std::vector<WifiLocationCandidate>. Any other X signal
// that yields located possibilities (GPS, a peer fix, an iBeacon) can
// produce candidates the same way.
//
// INS contradiction: InsHint carries what the INS knows. A floor change in
// progress contradicts every landmark that cannot change floors (not stairs,
// elevator or escalator); a detected turn contradicts nothing (turns happen
// at junctions and elsewhere) but is passed on for fusion to use.
//
// Derived corridor junctions (DeriveCorridorJunctions): on a regular lattice
// of walkable points, cast `num_rays` rays of length `probe_radius_m`; a ray
// is open when GetCrossPossibility(point, end) == 1 and its end is walkable.
// Open rays form circular runs ("branches") of at least `min_branch_rays`
// rays. The branch count of a point is the smaller of the counts at
// probe_radius_m and at probe_radius_m / 2 (the outer count alone when the
// inner circle is entirely open, a junction wider than the inner radius):
// points in a corridor near a junction see the junction's arms as spurious
// branches at the outer radius only. A point with >= 3 branches, and where
// at least
// `min_closed_fraction` of rays are blocked (so an open hall does not
// count), is a junction point. 8-connected clusters of at least
// `min_cluster_points` junction points become one landmark each: a square of
// side 2 * junction_half_size_m about the cluster's centroid (clipped to
// nothing: it is a detection area, not a wall).
#ifndef XINS_ENGINE_MAP_LANDMARKS_H_
#define XINS_ENGINE_MAP_LANDMARKS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "xins/engine/map/floor_plan.h"
#include "xins/engine/map/geometry.h"

namespace xins::engine {

// Same numbers as xins.v1.Landmark.Kind (proto/xins/v1/admin.proto).
enum class LandmarkKind : int {
  kUnspecified = 0,
  kAisleJunction = 1,
  kDoor = 2,
  kStairs = 3,
  kElevator = 4,
  kEscalator = 5,
  kOther = 6,
};

// "aisle_junction", "door", "stairs", "elevator", "escalator", "other",
// "unspecified".
const char* LandmarkKindName(LandmarkKind kind);
// Parses the names above (case-insensitive; also "junction", "stair",
// "lift"). False for anything else.
bool LandmarkKindFromName(const std::string& name, LandmarkKind* kind);
// Stairs, elevators and escalators join floors.
bool LandmarkKindChangesFloor(LandmarkKind kind);

struct Landmark {
  std::string id;  // Unique within the venue.
  LandmarkKind kind = LandmarkKind::kOther;
  std::string name;
  // Its place category (engine/map/places.h); "" stands for its kind's name.
  std::string category;
  Polygon area;  // Meters, floor frame.
  std::vector<std::string> connects_floors;
  bool derived = false;
  // Aisle junctions: the compass bearings (rad, clockwise from north, in
  // [0, 2 pi), sorted) of the corridors leaving it, from FillCorridorAxes
  // when the venue is built; the turn constraint (fusion/turn_constraint.h)
  // snaps a turn made here onto one of them. Empty for other kinds.
  std::vector<double> axes_rad;
};

struct LandmarkIndexOptions {
  double cell_size_m = 2.0;
  bool IsValid(std::string* why) const;
};

// Immutable point-in-landmark lookup over a uniform grid of landmark
// bounding boxes.
class LandmarkIndex {
 public:
  LandmarkIndex() = default;

  // Fails on an unusable polygon (< 3 vertices, non-finite, zero area) or a
  // duplicate or empty id.
  static bool Build(std::vector<Landmark> landmarks,
                    const LandmarkIndexOptions& options, LandmarkIndex* out,
                    std::string* why);

  // Index of the landmark containing p (the smallest by area when several
  // do), or -1. Thread-safe, no allocation.
  int FindAt(const Vec2& p) const;
  // Every landmark containing p, in index order (for tests and tooling).
  std::vector<int> FindAllAt(const Vec2& p) const;
  // Index by id, or -1.
  int FindById(const std::string& id) const;

  const std::vector<Landmark>& landmarks() const { return landmarks_; }
  size_t size() const { return landmarks_.size(); }
  bool empty() const { return landmarks_.empty(); }
  // Area (m^2) and bounding box per landmark.
  double area_m2(int i) const { return areas_[i]; }
  const Box2& bounds(int i) const { return boxes_[i]; }

 private:
  std::vector<Landmark> landmarks_;
  std::vector<double> areas_;
  std::vector<Box2> boxes_;
  Vec2 origin_ = Vec2::Zero();
  double inv_cell_ = 1.0;
  int nx_ = 0;
  int ny_ = 0;
  std::vector<uint32_t> cell_begin_;
  std::vector<uint32_t> cell_items_;  // Sorted by area within a cell.
};

// ---- Algorithm 1 ----------------------------------------------------------

// One item <pr, possibility> of S: a location and the possibility of the
// current WiFi signature there (from the WiFi model, in [0, 1]).
struct WifiLocationCandidate {
  Vec2 position = Vec2::Zero();
  double possibility = 0.0;
};

// What the INS says at this step.
struct InsHint {
  bool floor_change_in_progress = false;
  bool turning = false;
};

struct GetLandmarkOptions {
  // Algorithm 1's threshold on a candidate's possibility.
  double wifi_threshold = 0.2;
  // A candidate supports landmark L when within this distance of L's polygon.
  double support_radius_m = 3.0;
  // Without any WiFi evidence (empty S): false lets the map alone decide
  // (P in a landmark polygon), true returns no landmark.
  bool require_wifi = false;
  bool IsValid(std::string* why) const;
};

// Per-scan WiFi support for each landmark (support[i] != 0: landmark i is
// supported), plus whether any WiFi evidence was given at all.
struct LandmarkSupport {
  std::vector<uint8_t> supported;
  bool have_wifi = false;
};

// Evaluates S against every landmark once per scan. O(|S| * landmarks).
LandmarkSupport ComputeLandmarkSupport(
    const std::vector<WifiLocationCandidate>& candidates,
    const LandmarkIndex& landmarks, const GetLandmarkOptions& options);

// XINS Algorithm 1, GetLandmark(P, WiFi, Map): the index of the landmark at
// p that the WiFi supports and the INS does not contradict, or -1 (null).
// `support` from ComputeLandmarkSupport for the current scan (an empty
// LandmarkSupport means no WiFi evidence).
int GetLandmark(const Vec2& p, const LandmarkSupport& support,
                const InsHint& ins, const LandmarkIndex& landmarks,
                const GetLandmarkOptions& options);

// ---- Derived corridor junctions -------------------------------------------

struct JunctionDerivationOptions {
  double lattice_step_m = 1.0;  // Spacing of probe points.
  // Ray length: longer than half the widest corridor times sqrt 2 (so the
  // diagonals at a crossing are blocked), and long enough that points in a
  // corridor a few meters from a junction see no narrow spurious branch.
  double probe_radius_m = 8.0;
  int num_rays = 64;        // At most 360.
  int min_branch_rays = 2;  // A branch is at least this many adjacent rays.
  // At least this fraction of rays must be blocked: corridors, not halls.
  double min_closed_fraction = 0.25;
  // Clusters with fewer junction points are noise and dropped.
  int min_cluster_points = 2;
  // Half the side of the square landmark placed on each junction cluster.
  double junction_half_size_m = 2.0;
  // Cap on probe points (the lattice is coarsened beyond it).
  int64_t max_probes = 4 << 20;
  bool IsValid(std::string* why) const;
};

// The number of branches (see file comment) at p; 0 if p is not walkable.
// `closed_fraction` (optional) receives the fraction of blocked rays.
int CountBranches(const FloorPlan& plan, const Vec2& p,
                  const JunctionDerivationOptions& options,
                  double* closed_fraction);

// The corridors leaving p: one compass bearing per branch (file comment) of
// rays of length probe_radius_m / 2 (probe_radius_m when that circle is
// entirely open: a wide junction), sorted. A branch's middle ray is off the
// corridor's axis when p is off its centreline, so each bearing is then
// turned onto the walls: the length-weighted axial mean of the wall segments
// within probe_radius_m of p that run within 30 deg of it (kept as it is when
// there are none). Empty when p is not walkable. An L-shaped corner has two,
// a crossing four.
std::vector<double> CorridorAxes(const FloorPlan& plan, const Vec2& p,
                                 const JunctionDerivationOptions& options);

// Sets axes_rad of every aisle junction (declared or derived) to the
// CorridorAxes at the centre of its bounding box.
void FillCorridorAxes(const FloorPlan& plan, const JunctionDerivationOptions& options,
                      std::vector<Landmark>* landmarks);

// Landmarks of kind kAisleJunction, derived = true, ids
// id_prefix + "junction-" + k (k = 0, 1, ... in lattice order). Deterministic.
std::vector<Landmark> DeriveCorridorJunctions(
    const FloorPlan& plan, const JunctionDerivationOptions& options,
    const std::string& id_prefix);

}  // namespace xins::engine

#endif  // XINS_ENGINE_MAP_LANDMARKS_H_
