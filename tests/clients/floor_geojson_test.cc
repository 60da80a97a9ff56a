#include "xins/client/floor_geojson.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "xins/client/ilc_trace.h"
#include "xins/engine/map/geometry.h"

namespace xins::client {
namespace {

using engine::Vec2;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(FloorGeoJsonTest, Site2FloorMapsOntoItsExtentAndHoldsItsWaypoints) {
  const std::string dir = XINS_SHARED_DIR "/data/ilc20/site2/F1";
  const std::string geojson = ReadFile(dir + "/geojson_map.json");
  if (geojson.empty()) GTEST_SKIP() << "no shared data in " << dir;
  const std::string info = ReadFile(dir + "/floor_info.json");
  // {"map_info": {"height": H, "width": W}}
  const auto num_after = [&](const std::string& key) {
    const size_t k = info.find("\"" + key + "\"");
    return std::stod(info.substr(info.find(':', k) + 1));
  };
  const double w = num_after("width"), h = num_after("height");
  auto floor = PlotFloorFromGeoJson(geojson, w, h, "F1");
  ASSERT_TRUE(floor.ok()) << floor.status();
  ASSERT_FALSE(floor->outline.empty());
  EXPECT_GT(floor->obstacles.size(), 10u);
  engine::Box2 outline_box;
  for (const auto& ring : floor->outline) outline_box.Extend(engine::RingBounds(ring));
  EXPECT_NEAR(outline_box.min.x(), 0, 1e-6);
  EXPECT_NEAR(outline_box.min.y(), 0, 1e-6);
  EXPECT_NEAR(outline_box.max.x(), w, 1e-6);
  EXPECT_NEAR(outline_box.max.y(), h, 1e-6);
  // The recorded waypoints lie inside the drawn outline (they are walkable in the server's
  // import of the same file, geojson_test): the frame agrees with the importer's.
  auto trace = ReadTrace(dir + "/traces/5dd35c7327889b0006b76850.txt.gz");
  ASSERT_TRUE(trace.ok()) << trace.status();
  ASSERT_FALSE(trace->waypoints.empty());
  int inside = 0;
  for (const TraceWaypoint& wp : trace->waypoints) {
    for (const auto& ring : floor->outline) inside += engine::PointInRing(Vec2(wp.x, wp.y), ring);
  }
  EXPECT_EQ(inside, static_cast<int>(trace->waypoints.size()));
  // And it draws: one path per obstacle ring.
  SvgPlot plot;
  plot.AddFloor(*floor);
  const std::string svg = plot.Render();
  size_t drawn = 0;
  for (size_t k = svg.find("class=\"floor-obstacle\""); k != std::string::npos;
       k = svg.find("class=\"floor-obstacle\"", k + 1)) {
    ++drawn;
  }
  EXPECT_EQ(drawn, floor->obstacles.size());
}

TEST(FloorGeoJsonTest, WithoutExtentUsesTheGeodesicScale) {
  // 0.0002 deg of latitude is 22.24 m; of longitude at the equator too.
  const std::string square =
      R"({"type":"FeatureCollection","features":[{"type":"Feature","properties":{},)"
      R"("geometry":{"type":"Polygon","coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],)"
      R"([0,0.0002],[0,0]]]}},{"type":"Feature","properties":{"xins:landmark":"door"},)"
      R"("geometry":{"type":"Polygon","coordinates":[[[0,0],[0.0001,0],[0.0001,0.0001],[0,0]]]}},)"
      R"({"type":"Feature","geometry":{"type":"LineString","coordinates":[[0,0.0001],[0.0001,0.0001]]}}]})";
  auto f = PlotFloorFromGeoJson(square, 0, 0);
  ASSERT_TRUE(f.ok()) << f.status();
  const double m = 6371008.8 * 0.0002 * M_PI / 180;
  EXPECT_NEAR(f->Bounds().max.x(), m, 1e-6);
  EXPECT_NEAR(f->Bounds().max.y(), m, 1e-6);
  EXPECT_EQ(f->landmarks.size(), 1u);
  EXPECT_EQ(f->walls.size(), 1u);
  EXPECT_TRUE(f->obstacles.empty());
}

TEST(FloorGeoJsonTest, BrokenInputIsAnErrorNotACrash) {
  for (const char* bad : {"", "{", "[]", R"({"type":"FeatureCollection","features":[]})",
                          R"({"type":"FeatureCollection","features":[{"type":"Feature",)"
                          R"("properties":{"type":7},"geometry":{"type":"Point","coordinates":[0,0]}}]})",
                          R"({"type":"Feature","geometry":{"type":"Polygon","coordinates":"x"}})"}) {
    auto f = PlotFloorFromGeoJson(bad, 10, 10);
    EXPECT_FALSE(f.ok()) << bad;
    EXPECT_EQ(f.status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

}  // namespace
}  // namespace xins::client
