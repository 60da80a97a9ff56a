#include "xins/sim/venue.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "xins/engine/angles.h"
#include "xins/sim/json_text.h"

namespace xins::sim {
namespace {

constexpr double kEarthRadiusM = 6378137.0;
using ::xins::engine::kPi;

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

int CountCrossings(const Polygon& poly, const Eigen::Vector2d& a,
                   const Eigen::Vector2d& b) {
  int n = 0;
  for (size_t i = 0; i < poly.size(); ++i) {
    if (SegmentsCross(a, b, poly[i], poly[(i + 1) % poly.size()])) ++n;
  }
  return n;
}

Polygon Rect(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

std::string Ring(const Venue& venue, const Polygon& poly) {
  std::string out = "[[";
  for (size_t i = 0; i <= poly.size(); ++i) {
    const Eigen::Vector2d ll = venue.ToLonLat(poly[i % poly.size()]);
    if (i > 0) out += ", ";
    out += "[" + JsonNumber(ll.x()) + ", " + JsonNumber(ll.y()) + "]";
  }
  out += "]]";
  return out;
}

std::string Feature(const Venue& venue, const Polygon& poly,
                    const std::string& properties) {
  return "{\"type\": \"Feature\", \"properties\": " + properties +
         ", \"geometry\": {\"type\": \"Polygon\", \"coordinates\": " +
         Ring(venue, poly) + "}}";
}

}  // namespace

bool VenueOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(block_width_m > 0 && block_length_m > 0))
    return fail("block size must be > 0");
  if (!(corridor_width_m >= 0.8))
    return fail("corridor_width_m must be >= 0.8");
  if (!(annex_width_m >= 1.0)) return fail("annex_width_m must be >= 1");
  if (!(annex_length_m >= 2.0 &&
        annex_length_m <= block_length_m + 2 * corridor_width_m)) {
    return fail("annex_length_m must be in [2, outline height]");
  }
  if (num_floors < 1 || num_floors > 20)
    return fail("num_floors must be in [1, 20]");
  if (!(floor_height_m > 1.0)) return fail("floor_height_m must be > 1");
  if (aps_per_floor < 0 || aps_per_floor > 64)
    return fail("aps_per_floor must be in [0, 64]");
  if (!(std::abs(origin_lat_deg) < 85.0))
    return fail("origin_lat_deg must be in (-85, 85)");
  return true;
}

bool RssiModel::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(path_loss_exponent > 0)) return fail("path_loss_exponent must be > 0");
  if (!(wall_attenuation_db >= 0 && floor_attenuation_db >= 0)) {
    return fail("attenuations must be >= 0");
  }
  if (!(shadowing_sigma_db >= 0))
    return fail("shadowing_sigma_db must be >= 0");
  if (!std::isfinite(p0_dbm) || !std::isfinite(sensitivity_dbm)) {
    return fail("p0_dbm and sensitivity_dbm must be finite");
  }
  return true;
}

bool PointInPolygon(const Polygon& poly, const Eigen::Vector2d& p) {
  bool inside = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x()) {
      inside = !inside;
    }
  }
  return inside;
}

bool SegmentsCross(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                   const Eigen::Vector2d& c, const Eigen::Vector2d& d) {
  const Eigen::Vector2d r = b - a, s = d - c;
  const double denom = Cross(r, s);
  if (std::abs(denom) < 1e-12) return false;  // Parallel or collinear.
  const double t = Cross(c - a, s) / denom;
  const double u = Cross(c - a, r) / denom;
  constexpr double kEps = 1e-9;
  return t > kEps && t < 1 - kEps && u > kEps && u < 1 - kEps;
}

bool Venue::InsideBlock(const Eigen::Vector2d& p) const {
  return p.x() > block_min.x() && p.x() < block_max.x() &&
         p.y() > block_min.y() && p.y() < block_max.y();
}

bool Venue::IsWalkable(int floor, const Eigen::Vector2d& p) const {
  if (floor < 0 || floor >= static_cast<int>(floors.size())) return false;
  const VenueFloor& f = floors[floor];
  if (!PointInPolygon(f.outline, p)) return false;
  for (const Polygon& o : f.obstacles) {
    if (PointInPolygon(o, p)) return false;
  }
  return true;
}

bool Venue::OnStairs(int floor, const Eigen::Vector2d& p) const {
  if (floor < 0 || floor >= static_cast<int>(floors.size())) return false;
  return PointInPolygon(floors[floor].stairs, p);
}

int Venue::CountWallsCrossed(int floor, const Eigen::Vector2d& a,
                             const Eigen::Vector2d& b) const {
  if (floor < 0 || floor >= static_cast<int>(floors.size())) return 0;
  const VenueFloor& f = floors[floor];
  int n = CountCrossings(f.outline, a, b);
  for (const Polygon& o : f.obstacles) n += CountCrossings(o, a, b);
  return n;
}

Eigen::Vector2d Venue::ToLonLat(const Eigen::Vector2d& xy) const {
  const double lat0 = options.origin_lat_deg * kPi / 180.0;
  const double lon = options.origin_lon_deg +
                     xy.x() / (kEarthRadiusM * std::cos(lat0)) * 180.0 / kPi;
  const double lat =
      options.origin_lat_deg + xy.y() / kEarthRadiusM * 180.0 / kPi;
  return {lon, lat};
}

Eigen::Vector2d Venue::FromLonLat(const Eigen::Vector2d& ll) const {
  const double lat0 = options.origin_lat_deg * kPi / 180.0;
  return {(ll.x() - options.origin_lon_deg) * kPi / 180.0 * kEarthRadiusM *
              std::cos(lat0),
          (ll.y() - options.origin_lat_deg) * kPi / 180.0 * kEarthRadiusM};
}

Venue MakeRectangleVenue(const VenueOptions& o) {
  Venue v;
  v.options = o;
  const double c = o.corridor_width_m;
  const double wc = 2 * c + o.block_width_m;   // Main part, east edge.
  const double hc = 2 * c + o.block_length_m;  // North edge.
  v.width_m = wc + o.annex_width_m;
  v.height_m = hc;
  v.block_min = {c, c};
  v.block_max = {c + o.block_width_m, c + o.block_length_m};
  v.centre_sw = {c / 2, c / 2};
  v.centre_nw = {c / 2, hc - c / 2};
  v.centre_ne = {wc - c / 2, hc - c / 2};
  v.centre_se = {wc - c / 2, c / 2};
  const double ax = wc + o.annex_width_m / 2;
  v.stairs_bottom = {ax, hc - std::min(c / 2, 0.8)};
  v.stairs_top = {ax, hc - o.annex_length_m + std::min(c / 2, 0.8)};

  const Polygon outline = {{0, 0},
                           {wc, 0},
                           {wc, hc - o.annex_length_m},
                           {v.width_m, hc - o.annex_length_m},
                           {v.width_m, hc},
                           {0, hc}};
  const Polygon block =
      Rect(v.block_min.x(), v.block_min.y(), v.block_max.x(), v.block_max.y());
  const Polygon stairs = Rect(wc, hc - o.annex_length_m, v.width_m, hc);
  for (int f = 0; f < o.num_floors; ++f) {
    VenueFloor floor;
    floor.name = "F" + std::to_string(f + 1);
    floor.outline = outline;
    floor.obstacles = {block};
    floor.stairs = stairs;
    const double k = c + 1.0;
    floor.corners = {Rect(0, 0, k, k), Rect(wc - k, 0, wc, k), Rect(wc - k, hc - k, wc, hc),
                     Rect(0, hc - k, k, hc)};
    v.floors.push_back(floor);
  }

  // AP sites: the block's middle, then round the corridor and the annex.
  std::vector<Eigen::Vector2d> sites = {
      (v.block_min + v.block_max) / 2,
      {c / 2, c / 2},
      {wc - c / 2, hc - c / 2},
      {c / 2, hc * 0.6},
      {wc - c / 2, c / 2 + hc * 0.15},
      {wc + o.annex_width_m / 2, hc - o.annex_length_m / 2},
      {wc / 2, hc - c / 2},
      {wc / 2, c / 2},
  };
  const char* ssids[] = {"xins-sim", "", "XINS Guest",
                         "xins-sim", "", "Cafe Free WiFi"};
  for (int f = 0; f < o.num_floors; ++f) {
    for (int i = 0; i < o.aps_per_floor; ++i) {
      AccessPoint ap;
      ap.floor = f;
      Eigen::Vector2d p = sites[i % sites.size()];
      // Beyond the named sites, step round the centreline.
      if (i >= static_cast<int>(sites.size())) {
        const double k =
            static_cast<double>(i - sites.size() + 1) / (o.aps_per_floor + 1);
        p = {c / 2 + (wc - c) * k, (i % 2 == 0) ? c / 2 : hc - c / 2};
      }
      // Floors alternate so the APs are not stacked exactly.
      if (f % 2 == 1 && i > 0)
        p += Eigen::Vector2d(0.0, (i % 2 == 0 ? 0.3 : -0.3));
      ap.xy = p;
      ap.ssid = ssids[i % 6];
      char bssid[32];
      std::snprintf(bssid, sizeof(bssid), "02:58:49:%02x:%02x:%02x", f & 0xff,
                    i & 0xff, (f * 31 + i * 7) & 0xff);
      ap.bssid = bssid;
      ap.frequency_mhz =
          (i % 2 == 0) ? 2412 + 25 * (i % 3) : 5180 + 20 * (i % 4);
      v.aps.push_back(ap);
    }
  }
  return v;
}

std::string FloorGeoJson(const Venue& venue, int floor) {
  const VenueFloor& f = venue.floors.at(floor);
  std::string out = "{\"type\": \"FeatureCollection\", \"features\": [\n";
  out += Feature(venue, f.outline,
                 "{\"type\": \"floor\", \"floor\": " + JsonString(f.name) +
                     ", \"name\": " +
                     JsonString(venue.options.site_id + " " + f.name) + "}");
  for (size_t i = 0; i < f.obstacles.size(); ++i) {
    out += ",\n";
    out += Feature(venue, f.obstacles[i],
                   "{\"type\": \"obstacle\", \"name\": " +
                       JsonString(i == 0 ? "block 5.35 x 13.35" : "obstacle") +
                       ", \"xins:cross\": 0}");
  }
  std::string connects;
  for (size_t g = 0; g < venue.floors.size(); ++g) {
    if (static_cast<int>(g) == floor) continue;
    connects += (connects.empty() ? "" : ", ") + JsonString(venue.floors[g].name);
  }
  out += ",\n";
  out += Feature(venue, f.stairs,
                 "{\"type\": \"stairs\", \"xins:landmark\": \"stairs\", \"xins:id\": " +
                     JsonString(f.name + "/stairs") + ", \"name\": \"stairs\", \"xins:connects\": [" +
                     connects + "]}");
  const char* corner_names[] = {"sw", "se", "ne", "nw"};
  for (size_t i = 0; i < f.corners.size() && i < 4; ++i) {
    out += ",\n";
    out += Feature(venue, f.corners[i],
                   "{\"type\": \"corner\", \"xins:landmark\": \"aisle_junction\", \"xins:id\": " +
                       JsonString(f.name + "/corner-" + corner_names[i]) +
                       ", \"name\": " + JsonString(std::string("corner ") + corner_names[i]) + "}");
  }
  out += "\n]}\n";
  return out;
}

std::string FloorInfoJson(const Venue& venue) {
  return "{\n  \"map_info\": {\n    \"height\": " + JsonNumber(venue.height_m) +
         ",\n    \"width\": " + JsonNumber(venue.width_m) + "\n  }\n}\n";
}

std::string FloorApsJson(const Venue& venue, int floor) {
  std::string out =
      "{\"floor\": " + JsonString(venue.floors.at(floor).name) + ", \"aps\": [";
  bool first = true;
  for (const AccessPoint& ap : venue.aps) {
    if (ap.floor != floor) continue;
    if (!first) out += ",";
    first = false;
    out += "\n  {\"bssid\": " + JsonString(ap.bssid) +
           ", \"ssid\": " + JsonString(ap.ssid) +
           ", \"x\": " + JsonNumber(ap.xy.x()) +
           ", \"y\": " + JsonNumber(ap.xy.y()) +
           ", \"height_m\": " + JsonNumber(ap.height_m) +
           ", \"frequency_mhz\": " + std::to_string(ap.frequency_mhz) + "}";
  }
  out += "\n]}\n";
  return out;
}

double MeanRssi(const Venue& venue, const AccessPoint& ap, int floor,
                const Eigen::Vector2d& p, const RssiModel& m) {
  const double dz = (floor - ap.floor) * venue.options.floor_height_m +
                    (m.receiver_height_m - ap.height_m);
  const double d = std::sqrt((p - ap.xy).squaredNorm() + dz * dz);
  // Walls: those crossed in the plan on the receiver's floor (the AP's own
  // floor has the same layout here).
  const int walls = venue.CountWallsCrossed(floor, ap.xy, p);
  return m.p0_dbm - 10.0 * m.path_loss_exponent * std::log10(std::max(d, 1.0)) -
         m.wall_attenuation_db * walls -
         m.floor_attenuation_db * std::abs(floor - ap.floor);
}

bool SampleRssi(const Venue& venue, const AccessPoint& ap, int floor,
                const Eigen::Vector2d& p, const RssiModel& m,
                std::mt19937_64* rng, int* rssi_dbm) {
  std::normal_distribution<double> shadow(0.0, 1.0);
  const double r =
      MeanRssi(venue, ap, floor, p, m) + m.shadowing_sigma_db * shadow(*rng);
  const int rounded = static_cast<int>(std::lround(r));
  if (rounded < m.sensitivity_dbm) return false;
  *rssi_dbm = rounded;
  return true;
}

}  // namespace xins::sim
