// The synthetic venue of the simulator: the XINS paper's rectangle routine
// ("Evaluation of Localization using XINS": a 5.35 m x 13.35 m rectangle that
// the pedestrian walks around clockwise and counterclockwise, starting from
// its south-west corner), on two floors joined by stairs, with WiFi APs.
//
// Local frame per floor (as the ILC 2.0 data, ../shared/data/ilc20/README.md):
// metres, x east, y north, origin at the south-west corner of the floor's
// bounding box. Layout, c = corridor_width, (Bw, Bl) = block size:
//
//        0        c      c+Bw    2c+Bw     2c+Bw+annex_width = width
//   Hc   +--------------------------+-----------+   Hc = 2c + Bl = height
//        |  corridor (north)        |  stairs   |
//        |    +-------------+       |  annex    |   the annex spans
//        |    |             |       |           |   y in [Hc - annex_length,
//        Hc] |    |   block     |       +-----------+ |    | (obstacle)  | | |
//        +-------------+       | |  corridor (south)        |
//    0   +--------------------------+
//
// The floor outline (first GeoJSON feature, {"type": "floor"}) is that
// L-shaped polygon; the block is an obstacle ({"type": "obstacle"},
// "xins:cross": 0: a solid wall). The annex is the stairs region on both
// floors ({"type": "stairs"}, "xins:landmark": "stairs": a landmark joining
// the floors, walkable, not a wall), and the corridor's four corners are
// aisle-junction landmarks (the map store gives them their corridor axes,
// which the filter's turn constraint uses). Floors are
// floor_height apart. The walker's corridor centreline is the rectangle
// inset c/2 from the outline's main part.
//
// RSSI (dBm) of an AP heard at receiver position p on floor f:
//   RSSI = P0 - 10 n log10(max(d, d0) / d0) - W * walls(AP, p)
//          - F * |floor(AP) - f| + N(0, sigma^2)
// with d the 3-D distance (AP and receiver heights included), walls the
// number of wall segments (outline and obstacle edges) the straight segment
// AP -> p crosses in the plan, P0 the RSSI at d0 = 1 m, n the path-loss
// exponent, W dB per wall, F dB per floor slab (log-distance path loss with
// wall attenuation: Seidel and Rappaport's multi-wall model). A reading below
// the sensitivity is not reported (the AP is not heard).
#ifndef XINS_SIM_VENUE_H_
#define XINS_SIM_VENUE_H_

#include <random>
#include <string>
#include <vector>

#include "Eigen/Core"

namespace xins::sim {

using Polygon = std::vector<Eigen::Vector2d>;  // Closed implicitly.

struct VenueOptions {
  double block_width_m = 5.35;    // East-west (the paper's 5.35 m).
  double block_length_m = 13.35;  // North-south (the paper's 13.35 m).
  double corridor_width_m = 1.8;
  double annex_width_m = 3.0;   // Stairs annex, east of the corridor.
  double annex_length_m = 7.0;  // Along y, flush with the north edge.
  int num_floors = 2;           // "F1", "F2", ...
  double floor_height_m = 3.2;
  int aps_per_floor = 6;
  // Geographic reference of the local origin (GeoJSON output).
  double origin_lon_deg = 120.13;
  double origin_lat_deg = 30.30;
  std::string site_id = "xins-sim-rect";
  bool IsValid(std::string* why) const;
};

struct AccessPoint {
  std::string ssid;  // Some empty or with spaces, as in real scans.
  std::string bssid;
  int floor = 0;  // Index into Venue::floors.
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  double height_m = 2.5;  // Above its floor.
  int frequency_mhz = 2412;
};

struct VenueFloor {
  std::string name;  // "F1", "F2".
  Polygon outline;
  std::vector<Polygon> obstacles;  // obstacles[0] is the block.
  Polygon stairs;
  // The corridor's corners, where the routine turns: squares of side
  // corridor_width_m + 1 m in the outline's corners, SW, SE, NE, NW.
  std::vector<Polygon> corners;
};

struct Venue {
  VenueOptions options;
  double width_m = 0.0, height_m = 0.0;  // Extent of every floor.
  std::vector<VenueFloor> floors;
  std::vector<AccessPoint> aps;
  // The block: [block_min, block_max].
  Eigen::Vector2d block_min = Eigen::Vector2d::Zero();
  Eigen::Vector2d block_max = Eigen::Vector2d::Zero();
  // Corridor centreline corners: SW, NW, NE, SE (the paper's start is SW).
  Eigen::Vector2d centre_sw, centre_nw, centre_ne, centre_se;
  // Stairs flight on the annex centreline, from its north end (bottom, on
  // floor k) to its south end (top, floor k + 1).
  Eigen::Vector2d stairs_bottom, stairs_top;

  // Inside the outline and outside every obstacle (boundaries count as not
  // walkable only for obstacles' interiors).
  bool IsWalkable(int floor, const Eigen::Vector2d& p) const;
  bool InsideBlock(const Eigen::Vector2d& p) const;
  bool OnStairs(int floor, const Eigen::Vector2d& p) const;
  // Wall segments (edges of the outline and of the obstacles) that the open
  // segment a -> b properly crosses.
  int CountWallsCrossed(int floor, const Eigen::Vector2d& a,
                        const Eigen::Vector2d& b) const;
  // Local metres <-> lon/lat (equirectangular about the origin; exact
  // enough over a few tens of metres).
  Eigen::Vector2d ToLonLat(const Eigen::Vector2d& xy) const;
  Eigen::Vector2d FromLonLat(const Eigen::Vector2d& lonlat) const;
};

// Builds the venue. The APs are placed deterministically: per floor, one in
// the middle of the block (behind its walls), the others spread round the
// corridor and the annex, alternately 2.4 and 5 GHz.
Venue MakeRectangleVenue(const VenueOptions& options = VenueOptions());

// GeoJSON FeatureCollection of one floor, lon/lat: the outline first
// ({"type": "floor"}), then the block ({"type": "obstacle", "crossing": 0}),
// then the stairs ({"type": "stairs", "landmark": "stairs"}). The outline's
// bounding box maps to [0, width] x [0, height] (the ILC convention).
std::string FloorGeoJson(const Venue& venue, int floor);
// {"map_info": {"height": H, "width": W}} as ILC's floor_info.json.
std::string FloorInfoJson(const Venue& venue);
// The floor's APs as JSON (an xins-sim extra, not an ILC file):
// {"floor": "F1", "aps": [{"bssid", "ssid", "x", "y", "height_m",
//  "frequency_mhz"}...]}.
std::string FloorApsJson(const Venue& venue, int floor);

struct RssiModel {
  double p0_dbm = -40.0;               // At d0 = 1 m.
  double path_loss_exponent = 2.2;     // n.
  double wall_attenuation_db = 4.0;    // W, per wall crossed.
  double floor_attenuation_db = 15.0;  // F, per floor slab.
  double shadowing_sigma_db = 3.0;
  double sensitivity_dbm = -95.0;
  double receiver_height_m = 1.2;
  bool IsValid(std::string* why) const;
};

// The noise-free RSSI (no shadowing) of `ap` at p on `floor`.
double MeanRssi(const Venue& venue, const AccessPoint& ap, int floor,
                const Eigen::Vector2d& p, const RssiModel& model);
// One reading: mean + shadowing, rounded to whole dBm; false when below the
// sensitivity (not heard).
bool SampleRssi(const Venue& venue, const AccessPoint& ap, int floor,
                const Eigen::Vector2d& p, const RssiModel& model,
                std::mt19937_64* rng, int* rssi_dbm);

// Point in polygon (even-odd rule).
bool PointInPolygon(const Polygon& poly, const Eigen::Vector2d& p);
// Proper intersection of segments a-b and c-d (touching endpoints excluded).
bool SegmentsCross(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                   const Eigen::Vector2d& c, const Eigen::Vector2d& d);

}  // namespace xins::sim

#endif  // XINS_SIM_VENUE_H_
