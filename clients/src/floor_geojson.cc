#include "xins/client/floor_geojson.h"

#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace xins::client {
namespace {

using json = nlohmann::json;
constexpr double kEarthRadiusM = 6371008.8;
constexpr double kDegToRad = M_PI / 180.0;

// properties/feature/geometry "type" when it is a string, else "".
std::string TypeOf(const json& j) {
  if (!j.is_object()) return "";
  auto it = j.find("type");
  return it != j.end() && it->is_string() ? it->get<std::string>() : "";
}

// GeoJSON positions [lon, lat, ...] of one ring or line; non-numeric ones give NaN (skipped
// when drawn).
std::vector<engine::Vec2> Positions(const json& coords) {
  std::vector<engine::Vec2> out;
  if (!coords.is_array()) return out;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const json& p : coords) {
    if (p.is_array() && p.size() >= 2 && p[0].is_number() && p[1].is_number()) {
      out.emplace_back(p[0].get<double>(), p[1].get<double>());
    } else {
      out.emplace_back(nan, nan);
    }
  }
  return out;
}

// Polygons (each a list of rings) of a Polygon / MultiPolygon geometry; empty otherwise.
std::vector<std::vector<std::vector<engine::Vec2>>> Polygons(const json& geometry) {
  std::vector<std::vector<std::vector<engine::Vec2>>> out;
  if (!geometry.is_object() || !geometry.contains("type") || !geometry.contains("coordinates")) {
    return out;
  }
  const std::string type = TypeOf(geometry);
  const json& c = geometry["coordinates"];
  if (!c.is_array()) return out;
  auto polygon = [](const json& rings) {
    std::vector<std::vector<engine::Vec2>> p;
    if (rings.is_array()) {
      for (const json& r : rings) p.push_back(Positions(r));
    }
    return p;
  };
  if (type == "Polygon") out.push_back(polygon(c));
  if (type == "MultiPolygon") {
    for (const json& p : c) out.push_back(polygon(p));
  }
  return out;
}

std::vector<std::vector<engine::Vec2>> Lines(const json& geometry) {
  std::vector<std::vector<engine::Vec2>> out;
  if (!geometry.is_object() || !geometry.contains("type") || !geometry.contains("coordinates")) {
    return out;
  }
  const json& c = geometry["coordinates"];
  if (TypeOf(geometry) == "LineString") out.push_back(Positions(c));
  if (TypeOf(geometry) == "MultiLineString" && c.is_array()) {
    for (const json& l : c) out.push_back(Positions(l));
  }
  return out;
}

}  // namespace

absl::StatusOr<PlotFloor> PlotFloorFromGeoJson(const std::string& geojson, double width_m,
                                               double height_m, const std::string& name) {
  const json root = json::parse(geojson, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return absl::InvalidArgumentError("floor GeoJSON is not JSON");
  json features = json::array();
  if (TypeOf(root) == "FeatureCollection" &&
      root.contains("features") && root["features"].is_array()) {
    features = root["features"];
  } else if (TypeOf(root) == "Feature") {
    features.push_back(root);
  }
  if (features.empty()) return absl::InvalidArgumentError("floor GeoJSON has no features");
  size_t outline = 0;
  for (size_t i = 0; i < features.size(); ++i) {
    const json& f = features[i];
    if (f.is_object() && f.contains("properties") && f["properties"].is_object() &&
        TypeOf(f["properties"]) == "floor") {
      outline = i;
      break;
    }
  }
  auto geometry = [&](size_t i) -> const json& {
    static const json kNull;
    const json& f = features[i];
    return f.is_object() && f.contains("geometry") ? f["geometry"] : kNull;
  };
  double lon_min = INFINITY, lon_max = -INFINITY, lat_min = INFINITY, lat_max = -INFINITY;
  for (const auto& poly : Polygons(geometry(outline))) {
    if (poly.empty()) continue;
    for (const engine::Vec2& p : poly[0]) {
      if (!std::isfinite(p.x()) || !std::isfinite(p.y())) continue;
      lon_min = std::min(lon_min, p.x());
      lon_max = std::max(lon_max, p.x());
      lat_min = std::min(lat_min, p.y());
      lat_max = std::max(lat_max, p.y());
    }
  }
  const double dlon = lon_max - lon_min, dlat = lat_max - lat_min;
  if (!(dlon > 0) || !(dlat > 0) || !std::isfinite(dlon) || !std::isfinite(dlat)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "floor GeoJSON: the outline (feature ", outline, ") has no polygon of positive size"));
  }
  double kx, ky;
  if (width_m > 0 && height_m > 0 && std::isfinite(width_m) && std::isfinite(height_m)) {
    kx = width_m / dlon;
    ky = height_m / dlat;
  } else {
    kx = kEarthRadiusM * std::cos(lat_min * kDegToRad) * kDegToRad;
    ky = kEarthRadiusM * kDegToRad;
  }
  auto local = [&](std::vector<engine::Vec2> line) {
    for (engine::Vec2& p : line) p = engine::Vec2((p.x() - lon_min) * kx, (p.y() - lat_min) * ky);
    return line;
  };

  PlotFloor out;
  out.name = name;
  for (size_t i = 0; i < features.size(); ++i) {
    const json& f = features[i];
    const bool landmark = f.is_object() && f.contains("properties") &&
                          f["properties"].is_object() &&
                          f["properties"].contains("xins:landmark");
    std::vector<PlotPolyline>* group =
        i == outline ? &out.outline : landmark ? &out.landmarks : &out.obstacles;
    for (const auto& poly : Polygons(geometry(i))) {
      for (const auto& ring : poly) group->push_back(local(ring));
    }
    for (const auto& line : Lines(geometry(i))) out.walls.push_back(local(line));
  }
  return out;
}

}  // namespace xins::client
