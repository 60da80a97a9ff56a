// A floor's stored GeoJSON (xins.v1.Floor.geojson, lon/lat) in the floor frame (metres, x east,
// y north), for drawing it on the client (svg_plot.h). Clients see no map store; this follows
// the frame contract of admin.proto's FloorExtent, as the importer
// (mapstore/include/xins/mapstore/geojson.h) and the web viewer do:
//  - the outline is the feature whose properties.type is "floor", else the first feature;
//  - with an extent W x H (both > 0), the outline's outer rings' lon/lat bounding box maps
//    linearly onto [0, W] x [0, H]:  x = (lon - lon_min) / (lon_max - lon_min) * W, same for y;
//  - without one, an equirectangular projection about (lon_min, lat_min), R = 6371008.8 m:
//    x = R cos(lat_min) (lon - lon_min) pi/180,  y = R (lat - lat_min) pi/180.
// Other Polygon / MultiPolygon features become obstacles, or landmarks when they carry
// properties "xins:landmark"; LineString / MultiLineString features become walls; anything
// else is skipped. This is for drawing only: the server's importer is the one that validates.
#ifndef XINS_CLIENT_FLOOR_GEOJSON_H_
#define XINS_CLIENT_FLOOR_GEOJSON_H_

#include <string>

#include "absl/status/statusor.h"
#include "xins/client/svg_plot.h"

namespace xins::client {

// INVALID_ARGUMENT (saying what) for text that is not JSON, has no features, or whose outline
// has no polygon with an extent of positive size.
absl::StatusOr<PlotFloor> PlotFloorFromGeoJson(const std::string& geojson, double width_m,
                                               double height_m, const std::string& name = "");

}  // namespace xins::client

#endif  // XINS_CLIENT_FLOOR_GEOJSON_H_
