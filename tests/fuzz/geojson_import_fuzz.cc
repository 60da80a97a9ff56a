// Fuzz target: GeoJSON floor import (mapstore/include/xins/mapstore/geojson.h) on arbitrary
// text, with the ILC extent and without. Checked: an imported floor has a finite extent within
// the limit, and its plan's indexed queries (walkable, wall crossing) agree with the brute-force
// references at points taken from the input; landmark polygons parse in its frame or fail
// cleanly.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "fuzz_check.h"
#include "xins/mapstore/geojson.h"

namespace {

// Points in [-0.1, 1.1] of the extent, from the input's bytes (deterministic).
xins::engine::Vec2 PointFrom(const uint8_t* data, size_t size, size_t k, double w, double h) {
  auto byte = [&](size_t i) { return size == 0 ? 0 : data[(k * 7 + i) % size]; };
  return xins::engine::Vec2((byte(0) / 255.0 * 1.2 - 0.1) * w, (byte(1) / 255.0 * 1.2 - 0.1) * h);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const xins::mapstore::ImportOptions options;
  for (bool with_extent : {true, false}) {
    std::optional<xins::mapstore::Extent> extent;
    if (with_extent) extent = xins::mapstore::Extent{240.0, 180.0};
    auto floor = xins::mapstore::ImportFloorGeoJson(text, extent, options);
    if (!floor.ok()) {
      XINS_FUZZ_CHECK(floor.status().code() == absl::StatusCode::kInvalidArgument ||
                          floor.status().code() == absl::StatusCode::kResourceExhausted,
                      floor.status().ToString());
      XINS_FUZZ_CHECK(!floor.status().message().empty(), "an error says what");
      continue;
    }
    const auto& stats = floor->stats;
    XINS_FUZZ_CHECK(std::isfinite(stats.width_m) && std::isfinite(stats.height_m) &&
                        stats.width_m > 0 && stats.height_m > 0 &&
                        stats.width_m <= options.max_floor_size_m &&
                        stats.height_m <= options.max_floor_size_m,
                    "extent");
    const auto& plan = floor->plan;
    for (size_t k = 0; k < 8; ++k) {
      const auto a = PointFrom(data, size, k, stats.width_m, stats.height_m);
      const auto b = PointFrom(data, size, k + 8, stats.width_m, stats.height_m);
      XINS_FUZZ_CHECK(plan.IsWalkable(a) == plan.IsWalkableBruteForce(a), "IsWalkable");
      const double cross = plan.GetCrossPossibility(a, b);
      XINS_FUZZ_CHECK(std::abs(cross - plan.GetCrossPossibilityBruteForce(a, b)) < 1e-9,
                      "GetCrossPossibility");
      XINS_FUZZ_CHECK(cross >= 0 && cross <= 1, "cross possibility in [0, 1]");
    }
    auto area = xins::mapstore::ParsePolygonGeoJson(text, floor->transform, options);
    if (!area.ok()) XINS_FUZZ_CHECK(!area.status().message().empty(), "an error says what");
  }
  return 0;
}
