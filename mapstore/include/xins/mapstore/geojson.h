// GeoJSON floor-plan import (XINS "Indoor Map").
//
// Input: a GeoJSON FeatureCollection (RFC 7946) in longitude/latitude
// (WGS-84 degrees), one floor. A single Feature is accepted as a collection
// of one.
//  - The floor outline is the feature whose properties.type is "floor", or
//    else the first feature. Its polygons (Polygon or MultiPolygon, holes
//    allowed) bound the walkable area; their edges are walls.
//  - Every other Polygon / MultiPolygon feature is a closed feature (a shop,
//    a pillar, a table): its edges are walls, and it is an obstacle for
//    walkability when solid (see engine/map/floor_plan.h).
//  - LineString / MultiLineString features are open walls.
//  - Point / MultiPoint / GeometryCollection / null geometries are skipped
//    with a warning.
// Properties read:
//  - "xins:cross": number in [0, 1], the crossing possibility of the
//    feature's walls (XINS: 0 a solid wall, the default; 0.5 a table).
//  - "xins:landmark": a landmark kind ("aisle_junction", "door", "stairs",
//    "elevator", "escalator", "other"; engine::LandmarkKindFromName). The
//    feature (Polygon, or MultiPolygon of one polygon) is then a landmark
//    area, not a wall. Its id is properties "xins:id", else the feature's
//    "id", else "landmark-<feature index>"; its name properties "name";
//    properties "xins:connects" (array of floor names) the floors it joins.
//  - Places (engine/map/places.h): every closed feature and landmark is one.
//    "xins:id" (a string or an integer) names it, else the feature's "id";
//    "name" is its name; "xins:category" (a word: letters, digits, '_', '-',
//    1 to 64, kept in lower case; e.g. "toilet") its category.
//
// Coordinates. With an extent (the ILC floor_info.json width W and height H,
// meters) the outline's lon/lat bounding box maps linearly onto [0,W] x
// [0,H] (../shared/data/ilc20/README.md):
//   x = (lon - lon_min) / (lon_max - lon_min) * W
//   y = (lat - lat_min) / (lat_max - lat_min) * H.
// Without one, a local east-north projection, equirectangular about the
// outline's south-west corner (lon_min, lat_min):
//   x = R cos(lat_min) (lon - lon_min) pi / 180,  y = R (lat - lat_min) pi /
//   180
// with R = 6371008.8 m (the IUGG mean Earth radius); under 1 cm of error
// over a 1 km floor away from the poles.
//
// Errors. Anything malformed is INVALID_ARGUMENT with a message saying where
// ("feature 12 (id 5dbc...), polygon 0, ring 1: ..."): not JSON (with the
// byte offset), nesting too deep, wrong member types, no features, an
// unclosed ring (first != last position), a ring with < 3 distinct
// vertices, non-numeric / non-finite coordinates, lon outside [-180, 180]
// or lat outside [-90, 90], a self-intersecting ring, "xins:cross" outside
// [0, 1], an unknown landmark kind, a duplicate landmark id, an absurd
// extent, or input beyond the ImportOptions limits. Consecutive duplicate
// vertices are dropped (counted in the stats). The importer never crashes or
// throws on any input.
#ifndef XINS_MAPSTORE_GEOJSON_H_
#define XINS_MAPSTORE_GEOJSON_H_

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "xins/engine/map/floor_plan.h"
#include "xins/engine/map/landmarks.h"

namespace xins::mapstore {

// A floor's extent in meters (ILC floor_info.json map_info width/height).
struct Extent {
  double width_m = 0.0;
  double height_m = 0.0;
};

// Parses {"map_info": {"width": W, "height": H}}.
absl::StatusOr<Extent> ParseFloorInfoJson(const std::string& json);

// The linear lon/lat -> floor-frame map of one imported floor:
//   x = (lon - lon0) * meters_per_deg_lon, y = (lat - lat0) *
//   meters_per_deg_lat.
// Stored with the floor so that later uploads (landmark polygons, GPS fixes)
// land in the same frame.
struct GeoTransform {
  double lon0 = 0.0;
  double lat0 = 0.0;
  double meters_per_deg_lon = 1.0;
  double meters_per_deg_lat = 1.0;

  engine::Vec2 ToLocal(double lon, double lat) const {
    return engine::Vec2((lon - lon0) * meters_per_deg_lon,
                        (lat - lat0) * meters_per_deg_lat);
  }
  void ToLonLat(const engine::Vec2& p, double* lon, double* lat) const {
    *lon = lon0 + p.x() / meters_per_deg_lon;
    *lat = lat0 + p.y() / meters_per_deg_lat;
  }
};

struct ImportOptions {
  // Limits against absurd or hostile input.
  size_t max_bytes = size_t{64} << 20;
  int max_nesting_depth = 32;
  int max_features = 100000;
  int64_t max_vertices = 1000000;  // Over all rings and lines.
  int max_ring_vertices = 20000;
  int max_rings_per_polygon = 10000;
  // Largest accepted floor side (m), for the extent and for the projected
  // features' bounding box.
  double max_floor_size_m = 10000.0;
  // Budget of edge-pair tests for self-intersection checks (all rings).
  int64_t max_intersection_tests = int64_t{200} << 20;
  // With an extent: warn when the extent's scale differs from the geodesic
  // one by more than this fraction (the data's frame may be stretched).
  double scale_warning_fraction = 0.05;
  // Grid and limits of the engine floor plan.
  engine::FloorPlanOptions plan;
  // Also derive corridor-junction landmarks (engine DeriveCorridorJunctions),
  // with ids "<derived_id_prefix>junction-<k>".
  // Place properties (xins:id, xins:category) that are not well formed fail the import (an
  // upload), or, false, are dropped with a warning (stored content: older importers ignored
  // them; mapstore::SnapshotOptions).
  bool strict_places = true;
  bool derive_junctions = false;
  engine::JunctionDerivationOptions junctions;
  std::string derived_id_prefix;

  bool IsValid(std::string* why) const;
};

struct ImportStats {
  int features = 0;          // In the collection.
  int outline_feature = -1;  // Index of the outline feature.
  int closed_features = 0;   // Polygon features besides the outline.
  int solid_features = 0;    // ... of which solid (xins:cross == 0).
  int line_features = 0;
  int landmark_features = 0;
  int skipped_features = 0;  // Points, null geometry, ...
  int polygons = 0;
  int rings = 0;  // Outer rings and holes.
  int holes = 0;
  int64_t vertices = 0;  // Distinct ring/line vertices kept.
  int64_t duplicate_vertices_removed = 0;
  int64_t wall_segments = 0;
  double outline_area_m2 = 0.0;   // Outline polygons minus their holes.
  double walkable_area_m2 = 0.0;  // engine::FloorPlan::walkable_area_m2().
  double width_m = 0.0;           // Floor frame extent used.
  double height_m = 0.0;
  std::vector<std::string> warnings;
};

struct ImportedFloor {
  engine::FloorPlan plan;
  // Declared landmarks (xins:landmark), then derived ones if asked for.
  std::vector<engine::Landmark> landmarks;
  GeoTransform transform;
  ImportStats stats;
};

// Imports one floor. `extent` as described in the file comment.
absl::StatusOr<ImportedFloor> ImportFloorGeoJson(
    const std::string& geojson, std::optional<Extent> extent,
    const ImportOptions& options = ImportOptions());

// Parses one polygon area (a GeoJSON Polygon geometry, a MultiPolygon of one
// polygon, or a Feature holding one) in lon/lat into the floor frame of
// `transform`, with the same checks as the importer. For landmark areas
// uploaded through the admin API (xins.v1.Landmark.geojson).
absl::StatusOr<engine::Polygon> ParsePolygonGeoJson(
    const std::string& geojson, const GeoTransform& transform,
    const ImportOptions& options = ImportOptions());

}  // namespace xins::mapstore

#endif  // XINS_MAPSTORE_GEOJSON_H_
