#include "xins/mapstore/geojson.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"
#include "xins/engine/map/places.h"

namespace xins::mapstore {

namespace {

using json = nlohmann::json;
using LonLat = std::array<double, 2>;
using RawRing = std::vector<LonLat>;  // Open: no closing duplicate.

constexpr double kEarthRadiusM = 6371008.8;
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

absl::Status Invalid(const std::string& message) {
  return absl::InvalidArgumentError(message);
}

std::string Num(double v) { return absl::StrCat(v); }

// Nesting depth of arrays/objects outside strings; false beyond max_depth.
bool CheckDepth(const std::string& s, int max_depth, size_t* where) {
  int depth = 0;
  bool in_string = false;
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (in_string) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) {
        *where = i;
        return false;
      }
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return true;
}

absl::StatusOr<json> ParseJson(const std::string& text,
                               const ImportOptions& options, const char* what) {
  if (text.size() > options.max_bytes)
    return Invalid(absl::StrCat(what, " is ", text.size(),
                                " bytes, more than the limit of ",
                                options.max_bytes));
  size_t where = 0;
  if (!CheckDepth(text, options.max_nesting_depth, &where))
    return Invalid(absl::StrCat(what, " nests deeper than ",
                                options.max_nesting_depth, " levels (at byte ",
                                where, ")"));
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    return Invalid(absl::StrCat(what, " is not valid JSON (byte ", e.byte,
                                "): ", e.what()));
  } catch (const std::exception& e) {
    return Invalid(absl::StrCat(what, " is not valid JSON: ", e.what()));
  }
}

const json* Member(const json& object, const char* key) {
  if (!object.is_object()) return nullptr;
  auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

std::string TypeName(const json& j) { return j.type_name(); }

// Parses GeoJSON geometry coordinates under a shared vertex budget.
class CoordinateParser {
 public:
  CoordinateParser(const ImportOptions& options, ImportStats* stats)
      : options_(options), stats_(stats) {}

  absl::Status Position(const json& j, const std::string& where, LonLat* out) {
    if (!j.is_array() || j.size() < 2)
      return Invalid(
          absl::StrCat(where, ": a position must be an array of ",
                       "[longitude, latitude], got ",
                       j.is_array() ? "a shorter array" : TypeName(j)));
    if (j.size() > 4)
      return Invalid(absl::StrCat(where, ": a position has at most 4 numbers"));
    for (size_t k = 0; k < j.size(); ++k) {
      if (!j[k].is_number())
        return Invalid(absl::StrCat(where, ": coordinate ", k,
                                    " is not a number (", TypeName(j[k]), ")"));
    }
    const double lon = j[0].get<double>();
    const double lat = j[1].get<double>();
    if (!std::isfinite(lon) || !std::isfinite(lat))
      return Invalid(absl::StrCat(where, ": non-finite coordinate"));
    if (lon < -180.0 || lon > 180.0)
      return Invalid(absl::StrCat(where, ": longitude ", Num(lon),
                                  " is outside [-180, 180]"));
    if (lat < -90.0 || lat > 90.0)
      return Invalid(absl::StrCat(where, ": latitude ", Num(lat),
                                  " is outside [-90, 90]"));
    *out = {lon, lat};
    return absl::OkStatus();
  }

  // A linear ring: >= 4 positions, first == last; returned open and without
  // consecutive duplicates.
  absl::Status Ring(const json& j, const std::string& where, RawRing* out) {
    if (!j.is_array())
      return Invalid(
          absl::StrCat(where, ": a ring must be an array, got ", TypeName(j)));
    if (j.size() > static_cast<size_t>(options_.max_ring_vertices) + 1)
      return Invalid(absl::StrCat(where, ": ring has ", j.size(),
                                  " positions, more than the limit of ",
                                  options_.max_ring_vertices));
    if (j.size() < 4)
      return Invalid(absl::StrCat(
          where, ": ring has ", j.size(),
          " positions; a closed ring needs at least 4 (3 distinct and the "
          "first repeated at the end)"));
    RawRing ring;
    ring.reserve(j.size());
    for (size_t k = 0; k < j.size(); ++k) {
      LonLat p;
      absl::Status s =
          Position(j[k], absl::StrCat(where, ", position ", k), &p);
      if (!s.ok()) return s;
      ring.push_back(p);
    }
    if (ring.front() != ring.back())
      return Invalid(absl::StrCat(
          where, ": ring is not closed: the first position (", Num(ring[0][0]),
          ", ", Num(ring[0][1]), ") differs from the last (",
          Num(ring.back()[0]), ", ", Num(ring.back()[1]), ")"));
    ring.pop_back();
    Dedupe(&ring, /*closed=*/true);
    if (ring.size() < 3)
      return Invalid(absl::StrCat(where, ": ring has ", ring.size(),
                                  " distinct vertices, needs at least 3"));
    absl::Status s = Count(ring.size(), where);
    if (!s.ok()) return s;
    *out = std::move(ring);
    return absl::OkStatus();
  }

  absl::Status Polygon(const json& j, const std::string& where,
                       std::vector<RawRing>* out) {
    if (!j.is_array())
      return Invalid(absl::StrCat(where, ": polygon coordinates must be an ",
                                  "array of rings, got ", TypeName(j)));
    if (j.empty()) return Invalid(absl::StrCat(where, ": polygon has no ring"));
    if (j.size() > static_cast<size_t>(options_.max_rings_per_polygon))
      return Invalid(absl::StrCat(where, ": polygon has ", j.size(),
                                  " rings, more than the limit of ",
                                  options_.max_rings_per_polygon));
    out->clear();
    for (size_t r = 0; r < j.size(); ++r) {
      RawRing ring;
      const std::string ring_where =
          r == 0 ? absl::StrCat(where, ", ring 0 (outer)")
                 : absl::StrCat(where, ", ring ", r, " (hole ", r - 1, ")");
      absl::Status s = Ring(j[r], ring_where, &ring);
      if (!s.ok()) return s;
      out->push_back(std::move(ring));
    }
    return absl::OkStatus();
  }

  absl::Status Line(const json& j, const std::string& where, RawRing* out) {
    if (!j.is_array())
      return Invalid(
          absl::StrCat(where, ": a line must be an array, got ", TypeName(j)));
    if (j.size() > static_cast<size_t>(options_.max_ring_vertices))
      return Invalid(absl::StrCat(where, ": line has ", j.size(),
                                  " positions, more than the limit of ",
                                  options_.max_ring_vertices));
    RawRing line;
    for (size_t k = 0; k < j.size(); ++k) {
      LonLat p;
      absl::Status s =
          Position(j[k], absl::StrCat(where, ", position ", k), &p);
      if (!s.ok()) return s;
      line.push_back(p);
    }
    Dedupe(&line, /*closed=*/false);
    if (line.size() < 2)
      return Invalid(absl::StrCat(where, ": line has ", line.size(),
                                  " distinct positions, needs at least 2"));
    absl::Status s = Count(line.size(), where);
    if (!s.ok()) return s;
    *out = std::move(line);
    return absl::OkStatus();
  }

 private:
  void Dedupe(RawRing* ring, bool closed) {
    const size_t before = ring->size();
    ring->erase(std::unique(ring->begin(), ring->end()), ring->end());
    while (closed && ring->size() > 1 && ring->front() == ring->back())
      ring->pop_back();
    stats_->duplicate_vertices_removed += before - ring->size();
  }

  absl::Status Count(size_t n, const std::string& where) {
    vertices_ += static_cast<int64_t>(n);
    if (vertices_ > options_.max_vertices)
      return Invalid(absl::StrCat(where, ": more than ", options_.max_vertices,
                                  " vertices in total"));
    return absl::OkStatus();
  }

  const ImportOptions& options_;
  ImportStats* stats_;
  int64_t vertices_ = 0;
};

// One parsed feature, still in lon/lat.
struct RawFeature {
  enum class Kind { kPolygons, kLines, kSkip };
  int index = 0;
  std::string label;       // "feature 3 (id 42)"
  std::string feature_id;  // The feature's "id", as text ("" if none).
  Kind kind = Kind::kSkip;
  std::vector<std::vector<RawRing>> polygons;
  std::vector<RawRing> lines;
  double cross = 0.0;
  bool landmark = false;
  engine::LandmarkKind landmark_kind = engine::LandmarkKind::kOther;
  std::string xins_id;   // properties "xins:id" ("" if none)
  std::string name;
  std::string category;  // properties "xins:category", lower case ("" if none)
  std::vector<std::string> connects;
  bool floor_type = false;
};

std::string IdText(const json& id) {
  std::string s;
  if (id.is_string()) {
    s = id.get<std::string>();
  } else if (id.is_number_integer() || id.is_number_unsigned()) {
    s = id.dump();
  } else {
    return "";
  }
  if (s.size() > 64) s = s.substr(0, 64) + "...";
  return s;
}

absl::Status ParseGeometry(const json& geometry, const std::string& where,
                           CoordinateParser* parser, RawFeature* f,
                           ImportStats* stats) {
  const json* type = Member(geometry, "type");
  if (type == nullptr || !type->is_string())
    return Invalid(absl::StrCat(where, ": geometry has no string \"type\""));
  const std::string t = type->get<std::string>();
  if (t == "Point" || t == "MultiPoint" || t == "GeometryCollection") {
    f->kind = RawFeature::Kind::kSkip;
    stats->warnings.push_back(
        absl::StrCat(where, ": ", t, " geometry skipped"));
    return absl::OkStatus();
  }
  const json* coords = Member(geometry, "coordinates");
  if (coords == nullptr || !coords->is_array())
    return Invalid(absl::StrCat(where, ": ", t,
                                " geometry needs a \"coordinates\" array"));
  if (t == "Polygon") {
    f->kind = RawFeature::Kind::kPolygons;
    f->polygons.emplace_back();
    return parser->Polygon(*coords, absl::StrCat(where, ", polygon 0"),
                           &f->polygons.back());
  }
  if (t == "MultiPolygon") {
    f->kind = RawFeature::Kind::kPolygons;
    if (coords->empty())
      return Invalid(absl::StrCat(where, ": MultiPolygon has no polygon"));
    for (size_t i = 0; i < coords->size(); ++i) {
      f->polygons.emplace_back();
      absl::Status s =
          parser->Polygon((*coords)[i], absl::StrCat(where, ", polygon ", i),
                          &f->polygons.back());
      if (!s.ok()) return s;
    }
    return absl::OkStatus();
  }
  if (t == "LineString") {
    f->kind = RawFeature::Kind::kLines;
    f->lines.emplace_back();
    return parser->Line(*coords, absl::StrCat(where, ", line 0"),
                        &f->lines.back());
  }
  if (t == "MultiLineString") {
    f->kind = RawFeature::Kind::kLines;
    if (coords->empty())
      return Invalid(absl::StrCat(where, ": MultiLineString has no line"));
    for (size_t i = 0; i < coords->size(); ++i) {
      f->lines.emplace_back();
      absl::Status s = parser->Line(
          (*coords)[i], absl::StrCat(where, ", line ", i), &f->lines.back());
      if (!s.ok()) return s;
    }
    return absl::OkStatus();
  }
  return Invalid(absl::StrCat(where, ": unknown geometry type \"", t, "\""));
}

// Place properties (xins:id, xins:category) that are not well formed fail the import when
// `strict` (an upload), and are dropped with a warning otherwise (stored content, which older
// importers accepted with them ignored).
absl::Status ParseProperties(const json* properties, const std::string& where, bool strict,
                             RawFeature* f, ImportStats* stats) {
  if (properties == nullptr || properties->is_null()) return absl::OkStatus();
  if (!properties->is_object())
    return Invalid(absl::StrCat(where, ": \"properties\" must be an object ",
                                "or null, got ", TypeName(*properties)));
  if (const json* type = Member(*properties, "type");
      type != nullptr && type->is_string() &&
      type->get<std::string>() == "floor")
    f->floor_type = true;
  if (const json* cross = Member(*properties, "xins:cross"); cross != nullptr) {
    if (!cross->is_number())
      return Invalid(absl::StrCat(where, ": \"xins:cross\" must be a number ",
                                  "in [0, 1], got ", TypeName(*cross)));
    const double c = cross->get<double>();
    if (!std::isfinite(c) || c < 0.0 || c > 1.0)
      return Invalid(absl::StrCat(where, ": \"xins:cross\" is ", Num(c),
                                  ", outside [0, 1]"));
    f->cross = c;
  }
  if (const json* name = Member(*properties, "name");
      name != nullptr && name->is_string()) {
    f->name = name->get<std::string>();
    if (f->name.size() > 256) f->name.resize(256);
  }
  auto place_property = [&](std::string message) {
    if (strict) return Invalid(std::move(message));
    stats->warnings.push_back(absl::StrCat(message, "; ignored"));
    return absl::OkStatus();
  };
  if (const json* id = Member(*properties, "xins:id"); id != nullptr) {
    f->xins_id = IdText(*id);
    if (f->xins_id.empty() || f->xins_id.size() > 128) {
      f->xins_id.clear();
      if (absl::Status st = place_property(absl::StrCat(
              where, ": \"xins:id\" must be a non-empty string (at most 128 bytes) or an integer"));
          !st.ok()) {
        return st;
      }
    }
  }
  if (const json* category = Member(*properties, "xins:category");
      category != nullptr) {
    if (!category->is_string() || !engine::NormalizeCategory(
                                      category->get<std::string>(), &f->category)) {
      f->category.clear();
      if (absl::Status st = place_property(absl::StrCat(
              where, ": \"xins:category\" must be a word of 1 to 64 letters, digits, ",
              "'_' or '-' (e.g. \"toilet\"), got ",
              category->dump(-1, ' ', true, json::error_handler_t::replace).substr(0, 80)));
          !st.ok()) {
        return st;
      }
    }
  }
  if (const json* kind = Member(*properties, "xins:landmark");
      kind != nullptr) {
    if (!kind->is_string() || !engine::LandmarkKindFromName(
                                  kind->get<std::string>(), &f->landmark_kind))
      return Invalid(absl::StrCat(
          where, ": \"xins:landmark\" must be one of aisle_junction, door, ",
          "stairs, elevator, escalator, other; got ",
          kind->dump(-1, ' ', true, json::error_handler_t::replace)
              .substr(0, 80)));
    f->landmark = true;
    if (const json* connects = Member(*properties, "xins:connects");
        connects != nullptr) {
      if (!connects->is_array() || connects->size() > 256)
        return Invalid(absl::StrCat(where, ": \"xins:connects\" must be an ",
                                    "array of at most 256 floor names"));
      for (const json& floor : *connects) {
        if (!floor.is_string() || floor.get<std::string>().empty() ||
            floor.get<std::string>().size() > 64)
          return Invalid(absl::StrCat(where, ": \"xins:connects\" holds a ",
                                      "value that is not a floor name"));
        f->connects.push_back(floor.get<std::string>());
      }
    }
  }
  return absl::OkStatus();
}

absl::Status ParseFeature(const json& feature, int index, bool strict_places,
                          CoordinateParser* parser, RawFeature* f,
                          ImportStats* stats) {
  f->index = index;
  f->label = absl::StrCat("feature ", index);
  if (!feature.is_object())
    return Invalid(
        absl::StrCat(f->label, ": must be an object, got ", TypeName(feature)));
  if (const json* id = Member(feature, "id"); id != nullptr) {
    f->feature_id = IdText(*id);
    if (!f->feature_id.empty())
      absl::StrAppend(&f->label, " (id ", f->feature_id, ")");
  }
  if (const json* type = Member(feature, "type");
      type == nullptr || !type->is_string() ||
      type->get<std::string>() != "Feature")
    return Invalid(absl::StrCat(f->label, ": \"type\" must be \"Feature\""));
  absl::Status s =
      ParseProperties(Member(feature, "properties"), f->label, strict_places, f, stats);
  if (!s.ok()) return s;
  const json* geometry = Member(feature, "geometry");
  if (geometry == nullptr || geometry->is_null()) {
    f->kind = RawFeature::Kind::kSkip;
    stats->warnings.push_back(absl::StrCat(f->label, ": no geometry, skipped"));
    return absl::OkStatus();
  }
  if (!geometry->is_object())
    return Invalid(absl::StrCat(f->label, ": \"geometry\" must be an object ",
                                "or null, got ", TypeName(*geometry)));
  return ParseGeometry(*geometry, f->label, parser, f, stats);
}

engine::Ring ToLocalRing(const RawRing& ring, const GeoTransform& t) {
  engine::Ring out;
  out.reserve(ring.size());
  for (const LonLat& p : ring) out.push_back(t.ToLocal(p[0], p[1]));
  return out;
}

// Converts and checks one polygon (usable rings, simple rings).
absl::Status ToLocalPolygon(const std::vector<RawRing>& rings,
                            const GeoTransform& t, const std::string& where,
                            int64_t* budget, engine::Polygon* out) {
  out->outer = ToLocalRing(rings[0], t);
  out->holes.clear();
  for (size_t r = 1; r < rings.size(); ++r)
    out->holes.push_back(ToLocalRing(rings[r], t));
  for (size_t r = 0; r < rings.size(); ++r) {
    const engine::Ring& ring = r == 0 ? out->outer : out->holes[r - 1];
    const std::string ring_where =
        r == 0 ? absl::StrCat(where, ", ring 0 (outer)")
               : absl::StrCat(where, ", ring ", r, " (hole ", r - 1, ")");
    int i = -1, j = -1;
    if (engine::FindRingSelfIntersection(ring, &i, &j, budget))
      return Invalid(absl::StrCat(ring_where, ": ring self-intersects (edges ",
                                  i, " and ", j, ")"));
    if (*budget < 0)
      return Invalid(absl::StrCat(ring_where, ": too complex to check for ",
                                  "self-intersection within the limit"));
    std::string why;
    if (!engine::IsUsableRing(ring, &why))
      return Invalid(absl::StrCat(ring_where, ": ", why));
  }
  return absl::OkStatus();
}

// The GeoJSON's features (a FeatureCollection, or one Feature), each parsed into its kind,
// rings and properties; the counts in *stats.
absl::StatusOr<std::vector<RawFeature>> ParseFeatures(const std::string& geojson,
                                                      const ImportOptions& options,
                                                      ImportStats* stats_out) {
  ImportStats& stats = *stats_out;
  absl::StatusOr<json> parsed = ParseJson(geojson, options, "GeoJSON");
  if (!parsed.ok()) return parsed.status();
  const json& root = *parsed;
  if (!root.is_object())
    return Invalid(absl::StrCat("GeoJSON must be an object (a ",
                                "FeatureCollection), got ", TypeName(root)));
  const json* type = Member(root, "type");
  if (type == nullptr || !type->is_string())
    return Invalid("GeoJSON has no string \"type\"");
  json single;
  const json* features = nullptr;
  if (type->get<std::string>() == "FeatureCollection") {
    features = Member(root, "features");
    if (features == nullptr || !features->is_array())
      return Invalid("FeatureCollection needs a \"features\" array");
  } else if (type->get<std::string>() == "Feature") {
    single = json::array({root});
    features = &single;
  } else {
    return Invalid(absl::StrCat("GeoJSON \"type\" must be FeatureCollection ",
                                "or Feature, got \"",
                                type->get<std::string>().substr(0, 64), "\""));
  }
  if (features->empty()) return Invalid("FeatureCollection has no features");
  if (features->size() > static_cast<size_t>(options.max_features))
    return Invalid(absl::StrCat("FeatureCollection has ", features->size(),
                                " features, more than the limit of ",
                                options.max_features));
  stats.features = static_cast<int>(features->size());
  CoordinateParser parser(options, &stats);
  std::vector<RawFeature> raw(features->size());
  for (size_t i = 0; i < features->size(); ++i) {
    absl::Status s = ParseFeature((*features)[i], static_cast<int>(i), options.strict_places,
                                  &parser, &raw[i], &stats);
    if (!s.ok()) return s;
  }
  return raw;
}

// The bounding box of the floor outline, in degrees.
struct OutlineBox {
  double lon_min = 0.0, lat_min = 0.0, dlon = 0.0, dlat = 0.0;
};

// The floor outline: the first feature typed "floor", else the first; it must be a polygon
// with a non-empty bounding box (*box).
absl::StatusOr<int> FindOutline(const std::vector<RawFeature>& raw, ImportStats* stats,
                                OutlineBox* box) {
  int outline = 0;
  for (const RawFeature& f : raw) {
    if (f.floor_type) {
      outline = f.index;
      break;
    }
  }
  const RawFeature& outline_feature = raw[outline];
  stats->outline_feature = outline;
  if (outline_feature.kind != RawFeature::Kind::kPolygons)
    return Invalid(absl::StrCat("the floor outline (", outline_feature.label,
                                ") must be a Polygon or MultiPolygon"));
  if (outline_feature.landmark)
    return Invalid(absl::StrCat("the floor outline (", outline_feature.label,
                                ") cannot be a landmark"));
  double lon_min = 1e300, lon_max = -1e300, lat_min = 1e300, lat_max = -1e300;
  for (const auto& polygon : outline_feature.polygons) {
    for (const LonLat& p : polygon[0]) {
      lon_min = std::min(lon_min, p[0]);
      lon_max = std::max(lon_max, p[0]);
      lat_min = std::min(lat_min, p[1]);
      lat_max = std::max(lat_max, p[1]);
    }
  }
  box->lon_min = lon_min;
  box->lat_min = lat_min;
  box->dlon = lon_max - lon_min;
  box->dlat = lat_max - lat_min;
  if (!(box->dlon > 0.0) || !(box->dlat > 0.0))
    return Invalid(absl::StrCat("the floor outline (", outline_feature.label,
                                ") has an empty bounding box"));
  return outline;
}

// The floor frame: the outline's bounding box onto [0, W] x [0, H] of the given extent, or the
// geodesic scale about its south-west corner without one; the floor's size in *stats.
absl::Status SetFrame(const OutlineBox& box, std::optional<Extent> extent,
                      const ImportOptions& options, GeoTransform* transform,
                      ImportStats* stats_out) {
  GeoTransform& t = *transform;
  ImportStats& stats = *stats_out;
  t.lon0 = box.lon_min;
  t.lat0 = box.lat_min;
  const double geo_lon =
      kEarthRadiusM * std::cos(box.lat_min * kDegToRad) * kDegToRad;
  const double geo_lat = kEarthRadiusM * kDegToRad;
  if (extent.has_value()) {
    const double w = extent->width_m, h = extent->height_m;
    if (!std::isfinite(w) || !std::isfinite(h) || w <= 0.0 || h <= 0.0)
      return Invalid(absl::StrCat("the extent must be finite and positive, ",
                                  "got ", Num(w), " x ", Num(h)));
    if (w > options.max_floor_size_m || h > options.max_floor_size_m)
      return Invalid(absl::StrCat("the extent ", Num(w), " x ", Num(h),
                                  " m exceeds the limit of ",
                                  Num(options.max_floor_size_m), " m"));
    t.meters_per_deg_lon = w / box.dlon;
    t.meters_per_deg_lat = h / box.dlat;
    if (geo_lon > 0.0) {
      const double fx = t.meters_per_deg_lon / geo_lon - 1.0;
      const double fy = t.meters_per_deg_lat / geo_lat - 1.0;
      if (std::abs(fx) > options.scale_warning_fraction ||
          std::abs(fy) > options.scale_warning_fraction)
        stats.warnings.push_back(
            absl::StrCat("the extent's scale differs from the geodesic one by ",
                         Num(std::round(fx * 1000) / 10), "% in x and ",
                         Num(std::round(fy * 1000) / 10), "% in y"));
    }
    stats.width_m = w;
    stats.height_m = h;
  } else {
    t.meters_per_deg_lon = geo_lon;
    t.meters_per_deg_lat = geo_lat;
    stats.width_m = box.dlon * geo_lon;
    stats.height_m = box.dlat * geo_lat;
    if (!(stats.width_m > 0.0) || !(stats.height_m > 0.0))
      return Invalid("the floor outline is degenerate after projection");
    if (stats.width_m > options.max_floor_size_m ||
        stats.height_m > options.max_floor_size_m)
      return Invalid(
          absl::StrCat("the floor outline spans ", Num(stats.width_m), " x ",
                       Num(stats.height_m), " m, more than the limit of ",
                       Num(options.max_floor_size_m), " m"));
  }
  return absl::OkStatus();
}

// Every feature lies within max_floor_size_m of the floor frame's origin.
absl::Status CheckNearFloor(const std::vector<RawFeature>& raw, const GeoTransform& t,
                            const ImportOptions& options) {
  const double margin = options.max_floor_size_m;
  for (const RawFeature& f : raw) {
    auto check = [&](const RawRing& ring) -> absl::Status {
      for (const LonLat& p : ring) {
        const engine::Vec2 q = t.ToLocal(p[0], p[1]);
        if (!(std::abs(q.x()) <= margin && std::abs(q.y()) <= margin))
          return Invalid(absl::StrCat(
              f.label, ": lies ",
              Num(std::round(std::max(std::abs(q.x()), std::abs(q.y())))),
              " m from the floor, more than the limit of ", Num(margin),
              " m"));
      }
      return absl::OkStatus();
    };
    for (const auto& polygon : f.polygons)
      for (const RawRing& ring : polygon) {
        absl::Status s = check(ring);
        if (!s.ok()) return s;
      }
    for (const RawRing& line : f.lines) {
      absl::Status s = check(line);
      if (!s.ok()) return s;
    }
  }
  return absl::OkStatus();
}

// The features in floor meters: the outline, lines and closed features into the floor plan's
// spec, landmark features into *landmarks; counts in *stats.
absl::Status ConvertFeatures(const std::vector<RawFeature>& raw, int outline,
                             const GeoTransform& t, const ImportOptions& options,
                             engine::FloorPlanSpec* spec, std::vector<engine::Landmark>* landmarks,
                             ImportStats* stats_out) {
  ImportStats& stats = *stats_out;
  const RawFeature& outline_feature = raw[outline];
  spec->outline_cross_possibility = outline_feature.cross;
  spec->outline_source_index = outline;
  int64_t budget = options.max_intersection_tests;
  for (const RawFeature& f : raw) {
    if (f.kind == RawFeature::Kind::kSkip) {
      ++stats.skipped_features;
      continue;
    }
    if (f.kind == RawFeature::Kind::kLines) {
      if (f.landmark)
        return Invalid(absl::StrCat(f.label, ": a landmark must be a Polygon"));
      ++stats.line_features;
      for (const RawRing& line : f.lines) {
        engine::WallLine wl;
        wl.points = ToLocalRing(line, t);
        wl.cross_possibility = f.cross;
        wl.source_index = f.index;
        stats.vertices += static_cast<int64_t>(wl.points.size());
        spec->lines.push_back(std::move(wl));
      }
      continue;
    }
    std::vector<engine::Polygon> polygons(f.polygons.size());
    for (size_t i = 0; i < f.polygons.size(); ++i) {
      absl::Status s = ToLocalPolygon(f.polygons[i], t,
                                      absl::StrCat(f.label, ", polygon ", i),
                                      &budget, &polygons[i]);
      if (!s.ok()) return s;
      stats.polygons += 1;
      stats.rings += static_cast<int>(f.polygons[i].size());
      stats.holes += static_cast<int>(f.polygons[i].size()) - 1;
      for (const RawRing& ring : f.polygons[i])
        stats.vertices += static_cast<int64_t>(ring.size());
    }
    if (f.index == outline) {
      spec->outline = std::move(polygons);
      for (const engine::Polygon& p : spec->outline)
        stats.outline_area_m2 += engine::PolygonArea(p);
      continue;
    }
    if (f.landmark) {
      if (polygons.size() != 1)
        return Invalid(absl::StrCat(f.label, ": a landmark must be one ",
                                    "polygon, got ", polygons.size()));
      ++stats.landmark_features;
      engine::Landmark l;
      l.id = !f.xins_id.empty()      ? f.xins_id
             : !f.feature_id.empty() ? f.feature_id
                                     : absl::StrCat("landmark-", f.index);
      l.category = f.category;
      l.kind = f.landmark_kind;
      l.name = f.name;
      l.area = std::move(polygons[0]);
      l.connects_floors = f.connects;
      landmarks->push_back(std::move(l));
      continue;
    }
    ++stats.closed_features;
    if (f.cross == 0.0) ++stats.solid_features;
    engine::MapFeature mf;
    mf.polygons = std::move(polygons);
    mf.cross_possibility = f.cross;
    mf.name = f.name;
    mf.id = !f.xins_id.empty() ? f.xins_id : f.feature_id;
    mf.category = f.category;
    mf.source_index = f.index;
    spec->features.push_back(std::move(mf));
  }
  return absl::OkStatus();
}

absl::StatusOr<ImportedFloor> ImportImpl(const std::string& geojson,
                                         std::optional<Extent> extent,
                                         const ImportOptions& options) {
  std::string why;
  if (!options.IsValid(&why))
    return Invalid(absl::StrCat("import options: ", why));
  ImportedFloor result;
  ImportStats& stats = result.stats;
  absl::StatusOr<std::vector<RawFeature>> parsed = ParseFeatures(geojson, options, &stats);
  if (!parsed.ok()) return parsed.status();
  const std::vector<RawFeature>& raw = *parsed;
  OutlineBox box;
  absl::StatusOr<int> outline = FindOutline(raw, &stats, &box);
  if (!outline.ok()) return outline.status();
  if (absl::Status st = SetFrame(box, extent, options, &result.transform, &stats); !st.ok())
    return st;
  if (absl::Status st = CheckNearFloor(raw, result.transform, options); !st.ok()) return st;
  engine::FloorPlanSpec spec;
  if (absl::Status st = ConvertFeatures(raw, *outline, result.transform, options, &spec,
                                        &result.landmarks, &stats);
      !st.ok())
    return st;

  if (!engine::FloorPlan::Build(std::move(spec), options.plan, &result.plan,
                                &why))
    return Invalid(absl::StrCat("floor plan: ", why));
  stats.wall_segments = static_cast<int64_t>(result.plan.walls().size());
  stats.walkable_area_m2 = result.plan.walkable_area_m2();

  if (options.derive_junctions) {
    std::vector<engine::Landmark> derived = engine::DeriveCorridorJunctions(
        result.plan, options.junctions, options.derived_id_prefix);
    for (engine::Landmark& l : derived)
      result.landmarks.push_back(std::move(l));
  }
  // Validates the landmarks (ids unique, polygons usable).
  engine::LandmarkIndex index;
  if (!engine::LandmarkIndex::Build(result.landmarks, {}, &index, &why))
    return Invalid(absl::StrCat("landmarks: ", why));
  return result;
}

}  // namespace

bool ImportOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (max_bytes < 1) return fail("max_bytes must be >= 1");
  if (max_nesting_depth < 4 || max_nesting_depth > 1000)
    return fail("max_nesting_depth must be in [4, 1000]");
  if (max_features < 1) return fail("max_features must be >= 1");
  if (max_vertices < 3) return fail("max_vertices must be >= 3");
  if (max_ring_vertices < 3) return fail("max_ring_vertices must be >= 3");
  if (max_rings_per_polygon < 1)
    return fail("max_rings_per_polygon must be >= 1");
  if (!std::isfinite(max_floor_size_m) || max_floor_size_m <= 0.0)
    return fail("max_floor_size_m must be finite and > 0");
  if (max_intersection_tests < 1)
    return fail("max_intersection_tests must be >= 1");
  if (!std::isfinite(scale_warning_fraction) || scale_warning_fraction < 0.0)
    return fail("scale_warning_fraction must be finite and >= 0");
  std::string inner;
  if (!plan.IsValid(&inner)) {
    if (why) *why = "plan: " + inner;
    return false;
  }
  if (derive_junctions && !junctions.IsValid(&inner)) {
    if (why) *why = "junctions: " + inner;
    return false;
  }
  return true;
}

absl::StatusOr<Extent> ParseFloorInfoJson(const std::string& text) {
  ImportOptions options;
  options.max_bytes = 1 << 20;
  absl::StatusOr<json> parsed = ParseJson(text, options, "floor_info.json");
  if (!parsed.ok()) return parsed.status();
  const json* info = Member(*parsed, "map_info");
  if (info == nullptr || !info->is_object())
    return Invalid("floor_info.json needs a \"map_info\" object");
  const json* w = Member(*info, "width");
  const json* h = Member(*info, "height");
  if (w == nullptr || h == nullptr || !w->is_number() || !h->is_number())
    return Invalid("floor_info.json map_info needs numbers width and height");
  Extent e{w->get<double>(), h->get<double>()};
  if (!std::isfinite(e.width_m) || !std::isfinite(e.height_m) ||
      e.width_m <= 0.0 || e.height_m <= 0.0)
    return Invalid("floor_info.json width and height must be finite and > 0");
  return e;
}

absl::StatusOr<ImportedFloor> ImportFloorGeoJson(const std::string& geojson,
                                                 std::optional<Extent> extent,
                                                 const ImportOptions& options) {
  try {
    return ImportImpl(geojson, extent, options);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("out of memory importing GeoJSON");
  } catch (const std::exception& e) {
    return Invalid(absl::StrCat("malformed GeoJSON: ", e.what()));
  }
}

absl::StatusOr<engine::Polygon> ParsePolygonGeoJson(
    const std::string& geojson, const GeoTransform& transform,
    const ImportOptions& options) {
  try {
    std::string why;
    if (!options.IsValid(&why))
      return Invalid(absl::StrCat("import options: ", why));
    if (!(std::isfinite(transform.meters_per_deg_lon) &&
          std::isfinite(transform.meters_per_deg_lat) &&
          transform.meters_per_deg_lon > 0 && transform.meters_per_deg_lat > 0))
      return Invalid("the floor's geo transform is not usable");
    absl::StatusOr<json> parsed = ParseJson(geojson, options, "GeoJSON");
    if (!parsed.ok()) return parsed.status();
    const json* geometry = &*parsed;
    if (const json* type = Member(*geometry, "type");
        type != nullptr && type->is_string() &&
        type->get<std::string>() == "Feature") {
      geometry = Member(*geometry, "geometry");
      if (geometry == nullptr || !geometry->is_object())
        return Invalid("the Feature has no geometry object");
    }
    ImportStats stats;
    CoordinateParser parser(options, &stats);
    RawFeature f;
    f.label = "geometry";
    absl::Status s = ParseGeometry(*geometry, f.label, &parser, &f, &stats);
    if (!s.ok()) return s;
    if (f.kind != RawFeature::Kind::kPolygons || f.polygons.size() != 1)
      return Invalid("the area must be one Polygon (or a MultiPolygon of one)");
    engine::Polygon polygon;
    int64_t budget = options.max_intersection_tests;
    s = ToLocalPolygon(f.polygons[0], transform, "polygon 0", &budget,
                       &polygon);
    if (!s.ok()) return s;
    for (const engine::Vec2& p : polygon.outer) {
      if (!(std::abs(p.x()) <= options.max_floor_size_m &&
            std::abs(p.y()) <= options.max_floor_size_m))
        return Invalid("the polygon lies too far from the floor");
    }
    return polygon;
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("out of memory parsing GeoJSON");
  } catch (const std::exception& e) {
    return Invalid(absl::StrCat("malformed GeoJSON: ", e.what()));
  }
}

}  // namespace xins::mapstore
