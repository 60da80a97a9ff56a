#include "xins/mapstore/geojson.h"

#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace xins::mapstore {
namespace {

using engine::Vec2;
using ::testing::HasSubstr;

const std::string kSite2 = std::string(XINS_SHARED_DIR) + "/data/ilc20/site2";

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Waypoint {
  int64_t t_ms;
  Vec2 p;
};

// TYPE_WAYPOINT lines (unix_ms \t TYPE_WAYPOINT \t x \t y) of a .txt.gz.
std::vector<Waypoint> ReadWaypoints(const std::string& path) {
  std::vector<Waypoint> out;
  gzFile f = gzopen(path.c_str(), "rb");
  if (f == nullptr) return out;
  std::vector<char> buf(1 << 16);
  std::string line;
  while (gzgets(f, buf.data(), static_cast<int>(buf.size())) != nullptr) {
    line += buf.data();
    if (line.empty() || line.back() != '\n') {
      if (gzeof(f) == 0) continue;  // A line longer than the buffer.
    }
    if (line.find("\tTYPE_WAYPOINT\t") != std::string::npos) {
      long long t = 0;
      double x = 0, y = 0;
      if (std::sscanf(line.c_str(), "%lld\tTYPE_WAYPOINT\t%lf\t%lf", &t, &x,
                      &y) == 3)
        out.push_back({t, Vec2(x, y)});
    }
    line.clear();
  }
  gzclose(f);
  return out;
}

std::vector<std::string> FloorNames() {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(kSite2)) {
    if (entry.is_directory() &&
        std::filesystem::exists(entry.path() / "geojson_map.json"))
      names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

ImportedFloor MustImportFloor(const std::string& floor) {
  const std::string dir = kSite2 + "/" + floor;
  absl::StatusOr<Extent> extent =
      ParseFloorInfoJson(ReadFile(dir + "/floor_info.json"));
  EXPECT_TRUE(extent.ok()) << extent.status();
  absl::StatusOr<ImportedFloor> imported =
      ImportFloorGeoJson(ReadFile(dir + "/geojson_map.json"), *extent);
  EXPECT_TRUE(imported.ok()) << floor << ": " << imported.status();
  if (!imported.ok()) return ImportedFloor{};
  return *std::move(imported);
}

TEST(GeoJsonImportTest, ImportsEverySite2FloorWithItsExtent) {
  const std::vector<std::string> floors = FloorNames();
  ASSERT_EQ(floors.size(), 9u);
  for (const std::string& floor : floors) {
    const std::string dir = kSite2 + "/" + floor;
    const nlohmann::json raw =
        nlohmann::json::parse(ReadFile(dir + "/geojson_map.json"));
    const Extent extent =
        *ParseFloorInfoJson(ReadFile(dir + "/floor_info.json"));
    const ImportedFloor f = MustImportFloor(floor);
    const ImportStats& s = f.stats;
    EXPECT_EQ(s.features, static_cast<int>(raw["features"].size())) << floor;
    EXPECT_EQ(s.outline_feature, 0);
    EXPECT_EQ(s.closed_features, s.features - 1) << floor;
    EXPECT_EQ(s.solid_features, s.closed_features) << floor;
    // The outline's bounding box is exactly the extent.
    EXPECT_NEAR(f.plan.bounds().min.x(), 0.0, 1e-6) << floor;
    EXPECT_NEAR(f.plan.bounds().min.y(), 0.0, 1e-6) << floor;
    EXPECT_NEAR(f.plan.bounds().max.x(), extent.width_m, 1e-6) << floor;
    EXPECT_NEAR(f.plan.bounds().max.y(), extent.height_m, 1e-6) << floor;
    EXPECT_GT(s.walkable_area_m2, 0.0);
    EXPECT_LT(s.walkable_area_m2, s.outline_area_m2);
    EXPECT_GE(s.wall_segments, s.vertices - s.line_features);
    std::printf(
        "[ floor %s ] %d features, %d rings, %lld vertices (%lld duplicates "
        "dropped), %lld walls, outline %.0f m^2, walkable %.0f m^2, "
        "%zu warnings%s%s\n",
        floor.c_str(), s.features, s.rings, static_cast<long long>(s.vertices),
        static_cast<long long>(s.duplicate_vertices_removed),
        static_cast<long long>(s.wall_segments), s.outline_area_m2,
        s.walkable_area_m2, s.warnings.size(), s.warnings.empty() ? "" : ": ",
        s.warnings.empty() ? "" : s.warnings[0].c_str());
  }
}

// The issue's requirement: every waypoint of every trace (all floors) is
// walkable: inside the floor outline and outside the closed features.
TEST(GeoJsonImportTest, EveryIlcWaypointIsWalkable) {
  int64_t total = 0, walkable = 0, traces = 0;
  int64_t segments = 0, crossing = 0, zero = 0, grid_brute_mismatch = 0;
  double crossing_length = 0.0, segment_length = 0.0;
  for (const std::string& floor : FloorNames()) {
    const ImportedFloor f = MustImportFloor(floor);
    int64_t floor_total = 0, floor_walkable = 0, floor_segments = 0,
            floor_crossing = 0;
    for (const auto& entry : std::filesystem::directory_iterator(
             kSite2 + "/" + floor + "/traces")) {
      const std::vector<Waypoint> wps = ReadWaypoints(entry.path().string());
      ++traces;
      for (size_t i = 0; i < wps.size(); ++i) {
        ++floor_total;
        const bool ok = f.plan.IsWalkable(wps[i].p);
        EXPECT_EQ(ok, f.plan.IsWalkableBruteForce(wps[i].p));
        if (ok) {
          ++floor_walkable;
        } else {
          ADD_FAILURE() << floor << " " << entry.path().filename().string()
                        << " waypoint " << i << " at (" << wps[i].p.transpose()
                        << ") is not walkable";
        }
        if (i == 0) continue;
        const Vec2 a = wps[i - 1].p, b = wps[i].p;
        const double c = f.plan.GetCrossPossibility(a, b);
        if (c != f.plan.GetCrossPossibilityBruteForce(a, b))
          ++grid_brute_mismatch;
        ++floor_segments;
        segment_length += (b - a).norm();
        if (c < 1.0) {
          ++floor_crossing;
          crossing_length += (b - a).norm();
          if (c == 0.0) ++zero;
        }
      }
    }
    std::printf(
        "[ floor %s ] waypoints %lld, walkable %lld; consecutive "
        "segments %lld, crossing a wall %lld\n",
        floor.c_str(), static_cast<long long>(floor_total),
        static_cast<long long>(floor_walkable),
        static_cast<long long>(floor_segments),
        static_cast<long long>(floor_crossing));
    total += floor_total;
    walkable += floor_walkable;
    segments += floor_segments;
    crossing += floor_crossing;
  }
  std::printf(
      "[ all ] %lld traces, %lld waypoints, %lld walkable; %lld "
      "consecutive-waypoint segments (mean %.1f m), %lld cross a wall "
      "(mean %.1f m), %lld of them solid (possibility 0)\n",
      static_cast<long long>(traces), static_cast<long long>(total),
      static_cast<long long>(walkable), static_cast<long long>(segments),
      segments ? segment_length / segments : 0.0,
      static_cast<long long>(crossing),
      crossing ? crossing_length / crossing : 0.0,
      static_cast<long long>(zero));
  EXPECT_GT(traces, 300);
  EXPECT_GT(total, 1000);
  EXPECT_EQ(walkable, total);
  EXPECT_EQ(grid_brute_mismatch, 0);
}

TEST(GeoJsonImportTest, Site2F1QueriesAgreeWithBruteForceAndAreFast) {
  const ImportedFloor f = MustImportFloor("F1");
  std::mt19937_64 rng(1);
  std::vector<std::pair<Vec2, Vec2>> steps;
  std::uniform_real_distribution<double> angle(0, 2 * M_PI);
  std::normal_distribution<double> length(0.7, 0.1);
  while (steps.size() < 200000) {
    Vec2 a;
    ASSERT_TRUE(f.plan.SampleWalkablePoint(rng, &a));
    const double th = angle(rng);
    steps.emplace_back(a, a + length(rng) * Vec2(std::cos(th), std::sin(th)));
  }
  int mismatches = 0, blocked = 0;
  for (size_t i = 0; i < 20000; ++i) {
    const double g =
        f.plan.GetCrossPossibility(steps[i].first, steps[i].second);
    if (g !=
        f.plan.GetCrossPossibilityBruteForce(steps[i].first, steps[i].second))
      ++mismatches;
    blocked += g < 1.0;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(blocked, 0);
  double sink = 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int rep = 0; rep < 5; ++rep)
    for (const auto& s : steps)
      sink += f.plan.GetCrossPossibility(s.first, s.second);
  const auto t1 = std::chrono::steady_clock::now();
  int walk = 0;
  for (int rep = 0; rep < 5; ++rep)
    for (const auto& s : steps) walk += f.plan.IsWalkable(s.second);
  const auto t2 = std::chrono::steady_clock::now();
  const double n = 5.0 * steps.size();
  std::printf(
      "[ F1 ] %zu walls, grid %dx%d at %.2f m; GetCrossPossibility "
      "%.1f ns per 0.7 m step (%.1f%% blocked), IsWalkable %.1f ns "
      "(sink %.0f %d)\n",
      f.plan.walls().size(), f.plan.grid_width(), f.plan.grid_height(),
      f.plan.cell_size_m(),
      std::chrono::duration<double, std::nano>(t1 - t0).count() / n,
      100.0 * blocked / 20000,
      std::chrono::duration<double, std::nano>(t2 - t1).count() / n, sink,
      walk);
}

TEST(GeoJsonImportTest, DerivesCorridorJunctionsOnSite2) {
  for (const std::string& floor : FloorNames()) {
    const std::string dir = kSite2 + "/" + floor;
    ImportOptions options;
    options.derive_junctions = true;
    options.derived_id_prefix = floor + "/";
    absl::StatusOr<ImportedFloor> f = ImportFloorGeoJson(
        ReadFile(dir + "/geojson_map.json"),
        *ParseFloorInfoJson(ReadFile(dir + "/floor_info.json")), options);
    ASSERT_TRUE(f.ok()) << f.status();
    // The maps declare no landmarks; all of these are derived junctions.
    EXPECT_GT(f->landmarks.size(), 0u) << floor;
    for (const engine::Landmark& l : f->landmarks) {
      EXPECT_TRUE(l.derived);
      EXPECT_EQ(l.kind, engine::LandmarkKind::kAisleJunction);
      EXPECT_EQ(l.id.rfind(floor + "/junction-", 0), 0u) << l.id;
      const engine::Box2 box = engine::RingBounds(l.area.outer);
      EXPECT_TRUE(f->plan.IsWalkable((box.min + box.max) / 2)) << l.id;
    }
    std::printf("[ floor %s ] %zu derived corridor junctions\n", floor.c_str(),
                f->landmarks.size());
  }
}

// ---- broken and edge-case input ------------------------------------------

std::string Collection(const std::string& features) {
  return R"({"type":"FeatureCollection","features":[)" + features + "]}";
}
std::string PolygonFeature(const std::string& coords,
                           const std::string& props = "{}") {
  return R"({"type":"Feature","properties":)" + props +
         R"(,"geometry":{"type":"Polygon","coordinates":)" + coords + "}}";
}
// A ~111 m x ~96 m outline at 30 N, and a shop inside it.
const std::string kOutline = PolygonFeature(
    "[[[120,30],[120.001,30],[120.001,30.001],[120,30.001],[120,30]]]");
const std::string kShop = PolygonFeature(
    "[[[120.0002,30.0002],[120.0004,30.0002],[120.0004,30.0004],[120.0002,30."
    "0004],"
    "[120.0002,30.0002]]]");

absl::Status ImportStatus(const std::string& text,
                          std::optional<Extent> extent = std::nullopt,
                          const ImportOptions& options = ImportOptions()) {
  return ImportFloorGeoJson(text, extent, options).status();
}

void ExpectInvalid(const absl::Status& s,
                   const std::vector<std::string>& parts) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  for (const std::string& part : parts)
    EXPECT_THAT(std::string(s.message()), HasSubstr(part));
}

TEST(GeoJsonImportTest, FeaturesKeepTheirPlaceIdNameAndCategory) {
  auto f = ImportFloorGeoJson(
      Collection(kOutline + "," +
                 PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                                "[120.0004,30.0004],[120.0002,30.0002]]]",
                                R"({"xins:id":17,"name":"Tea","xins:category":" Cafe "})") +
                 "," + kShop),
      std::nullopt);
  ASSERT_TRUE(f.ok()) << f.status();
  const auto& features = f->plan.spec().features;
  ASSERT_EQ(features.size(), 2u);
  EXPECT_EQ(features[0].id, "17");
  EXPECT_EQ(features[0].name, "Tea");
  EXPECT_EQ(features[0].category, "cafe");
  EXPECT_EQ(features[1].id, "");
  EXPECT_EQ(features[1].category, "");
}

// Stored content (strict_places false, as SnapshotOptions imports it) keeps loading with a
// place property an older importer ignored: the value is dropped, with a warning.
TEST(GeoJsonImportTest, ALenientImportDropsABadPlacePropertyWithAWarning) {
  const std::string text = Collection(
      kOutline + "," +
      PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                     "[120.0004,30.0004],[120.0002,30.0002]]]",
                     R"({"xins:category":"Coffee Shop","xins:id":""})"));
  ExpectInvalid(ImportStatus(text), {"feature 1"});
  ImportOptions lenient;
  lenient.strict_places = false;
  auto f = ImportFloorGeoJson(text, std::nullopt, lenient);
  ASSERT_TRUE(f.ok()) << f.status();
  ASSERT_EQ(f->plan.spec().features.size(), 1u);
  EXPECT_EQ(f->plan.spec().features[0].category, "");
  EXPECT_EQ(f->plan.spec().features[0].id, "");
  int warned = 0;
  for (const std::string& w : f->stats.warnings) warned += w.find("ignored") != std::string::npos;
  EXPECT_EQ(warned, 2);
}

TEST(GeoJsonImportTest, ValidSmallPlan) {
  const std::string text = Collection(
      kOutline + "," + kShop + "," +
      PolygonFeature(
          "[[[120.0006,30.0006],[120.0008,30.0006],[120.0008,30.0008],"
          "[120.0006,30.0008],[120.0006,30.0006]]]",
          R"({"xins:cross":0.5,"name":"table"})") +
      "," +
      PolygonFeature(
          "[[[120.0001,30.0008],[120.0002,30.0008],[120.0002,30.0009],"
          "[120.0001,30.0009],[120.0001,30.0008]]]",
          R"({"xins:landmark":"elevator","xins:id":"lift-a","name":"A",)"
          R"("xins:connects":["F1","F2"]})") +
      R"(,{"type":"Feature","properties":{"xins:cross":0.25},"geometry":)"
      R"({"type":"LineString","coordinates":[[120.0005,30],[120.0005,30.0001]]}})"
      R"(,{"type":"Feature","properties":null,"geometry":{"type":"Point","coordinates":[120,30]}})");
  absl::StatusOr<ImportedFloor> r = ImportFloorGeoJson(text, std::nullopt);
  ASSERT_TRUE(r.ok()) << r.status();
  const ImportStats& s = r->stats;
  EXPECT_EQ(s.features, 6);
  EXPECT_EQ(s.closed_features, 2);
  EXPECT_EQ(s.solid_features, 1);
  EXPECT_EQ(s.line_features, 1);
  EXPECT_EQ(s.landmark_features, 1);
  EXPECT_EQ(s.skipped_features, 1);
  EXPECT_EQ(s.warnings.size(), 1u);
  // Geodesic size: 0.001 deg of latitude is 111.19 m; of longitude at 30 N,
  // 111.19 * cos(30 deg) = 96.30 m.
  EXPECT_NEAR(s.height_m, 111.195, 0.01);
  EXPECT_NEAR(s.width_m, 96.297, 0.01);
  const engine::FloorPlan& plan = r->plan;
  const GeoTransform& t = r->transform;
  // Inside the shop: not walkable; inside the table: walkable.
  EXPECT_FALSE(plan.IsWalkable(t.ToLocal(120.0003, 30.0003)));
  EXPECT_TRUE(plan.IsWalkable(t.ToLocal(120.0007, 30.0007)));
  EXPECT_TRUE(plan.IsWalkable(t.ToLocal(120.0005, 30.0005)));
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(t.ToLocal(120.00055, 30.0007),
                                            t.ToLocal(120.00065, 30.0007)),
                   0.5);
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(t.ToLocal(120.00045, 30.00005),
                                            t.ToLocal(120.00055, 30.00005)),
                   0.25);
  // The landmark is an area, not a wall.
  ASSERT_EQ(r->landmarks.size(), 1u);
  const engine::Landmark& l = r->landmarks[0];
  EXPECT_EQ(l.id, "lift-a");
  EXPECT_EQ(l.kind, engine::LandmarkKind::kElevator);
  EXPECT_EQ(l.name, "A");
  EXPECT_EQ(l.connects_floors, (std::vector<std::string>{"F1", "F2"}));
  EXPECT_DOUBLE_EQ(plan.GetCrossPossibility(t.ToLocal(120.00015, 30.00075),
                                            t.ToLocal(120.00015, 30.00085)),
                   1.0);
  // The round trip of the transform.
  double lon, lat;
  t.ToLonLat(t.ToLocal(120.0004, 30.0007), &lon, &lat);
  EXPECT_NEAR(lon, 120.0004, 1e-12);
  EXPECT_NEAR(lat, 30.0007, 1e-12);

  // With an extent, the outline's box maps onto [0,W] x [0,H].
  absl::StatusOr<ImportedFloor> e =
      ImportFloorGeoJson(text, Extent{200.0, 100.0});
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_NEAR(e->plan.bounds().max.x(), 200.0, 1e-9);
  EXPECT_NEAR(e->plan.bounds().max.y(), 100.0, 1e-9);
  // ... and a stretched extent gets a warning.
  EXPECT_THAT(e->stats.warnings.back(), HasSubstr("scale"));

  // Polygons for the admin API.
  absl::StatusOr<engine::Polygon> area = ParsePolygonGeoJson(
      R"({"type":"Polygon","coordinates":[[[120.0001,30.0001],[120.0002,30.0001],)"
      R"([120.0002,30.0002],[120.0001,30.0001]]]})",
      t);
  ASSERT_TRUE(area.ok()) << area.status();
  EXPECT_EQ(area->outer.size(), 3u);
  ExpectInvalid(
      ParsePolygonGeoJson(R"({"type":"Point","coordinates":[1,2]})", t)
          .status(),
      {"Polygon"});
}

TEST(GeoJsonImportTest, MultiPolygonWithHoles) {
  const std::string outline =
      R"({"type":"Feature","properties":{},"geometry":{"type":"MultiPolygon","coordinates":[)"
      R"([[[120,30],[120.001,30],[120.001,30.001],[120,30.001],[120,30]],)"
      R"([[120.0004,30.0004],[120.0006,30.0004],[120.0006,30.0006],[120.0004,30.0006],[120.0004,30.0004]]],)"
      R"([[[120.002,30],[120.003,30],[120.003,30.001],[120.002,30]]]]}})";
  absl::StatusOr<ImportedFloor> r =
      ImportFloorGeoJson(Collection(outline), std::nullopt);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->stats.polygons, 2);
  EXPECT_EQ(r->stats.holes, 1);
  const GeoTransform& t = r->transform;
  EXPECT_TRUE(r->plan.IsWalkable(t.ToLocal(120.0002, 30.0002)));
  EXPECT_FALSE(r->plan.IsWalkable(t.ToLocal(120.0005, 30.0005)));  // Hole.
  EXPECT_FALSE(r->plan.IsWalkable(t.ToLocal(120.0015, 30.0005)));  // Between.
  EXPECT_TRUE(r->plan.IsWalkable(t.ToLocal(120.0028, 30.0002)));   // 2nd part.
}

TEST(GeoJsonImportTest, BrokenInputIsInvalidArgumentSayingWhere) {
  ExpectInvalid(ImportStatus("{\"type\": \"FeatureColl"),
                {"not valid JSON", "byte"});
  ExpectInvalid(ImportStatus(""), {"not valid JSON"});
  ExpectInvalid(ImportStatus("[1,2,3]"), {"must be an object"});
  ExpectInvalid(ImportStatus(R"({"type":"Topology"})"), {"FeatureCollection"});
  ExpectInvalid(ImportStatus(R"({"type":"FeatureCollection","features":{}})"),
                {"\"features\" array"});
  ExpectInvalid(ImportStatus(Collection("")), {"no features"});
  ExpectInvalid(ImportStatus(Collection(kOutline + ",42")),
                {"feature 1", "object"});
  // Unclosed ring, in feature 1.
  ExpectInvalid(ImportStatus(Collection(
                    kOutline + "," +
                    PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                                   "[120.0004,30.0004],[120.0002,30.0004]]]"))),
                {"feature 1", "ring 0", "not closed"});
  // Fewer than 3 distinct points.
  ExpectInvalid(ImportStatus(Collection(
                    PolygonFeature("[[[120,30],[120.1,30],[120,30]]]"))),
                {"feature 0", "at least 4"});
  ExpectInvalid(ImportStatus(Collection(PolygonFeature(
                    "[[[120,30],[120.1,30],[120.1,30],[120,30]]]"))),
                {"feature 0", "distinct"});
  // NaN is not JSON; overflowing numbers are not finite.
  ExpectInvalid(ImportStatus(Collection(PolygonFeature(
                    "[[[NaN,30],[120.1,30],[120.1,30.1],[NaN,30]]]"))),
                {"not valid JSON"});
  {
    const absl::Status s = ImportStatus(Collection(
        PolygonFeature("[[[1e999,30],[120.1,30],[120.1,30.1],[1e999,30]]]")));
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  }
  // Wrong types.
  ExpectInvalid(ImportStatus(Collection(PolygonFeature("\"abc\""))),
                {"feature 0", "coordinates"});
  ExpectInvalid(ImportStatus(Collection(PolygonFeature("[\"abc\"]"))),
                {"feature 0", "polygon 0", "ring must be an array"});
  ExpectInvalid(ImportStatus(Collection(PolygonFeature(
                    "[[[\"120\",30],[120.1,30],[120.1,30.1],[120,30]]]"))),
                {"feature 0", "position 0", "not a number"});
  ExpectInvalid(
      ImportStatus(Collection(
          kOutline + "," +
          R"({"type":"Feature","geometry":{"type":"Circle","coordinates":[]}})")),
      {"feature 1", "Circle"});
  ExpectInvalid(ImportStatus(Collection(
                    R"({"type":"Feature","properties":[],"geometry":null})")),
                {"feature 0", "properties"});
  // The outline must be a polygon.
  ExpectInvalid(
      ImportStatus(Collection(
          R"({"type":"Feature","geometry":{"type":"LineString","coordinates":[[1,2],[3,4]]}})")),
      {"outline", "Polygon"});
  // Lon/lat out of range.
  ExpectInvalid(ImportStatus(Collection(PolygonFeature(
                    "[[[200,30],[200.1,30],[200.1,30.1],[200,30]]]"))),
                {"feature 0", "longitude 200"});
  ExpectInvalid(ImportStatus(Collection(PolygonFeature(
                    "[[[120,95],[120.1,95],[120.1,95.1],[120,95]]]"))),
                {"feature 0", "latitude 95"});
  // Self-intersecting ring (a bow tie) in feature 1.
  ExpectInvalid(
      ImportStatus(Collection(
          kOutline + "," +
          PolygonFeature(
              "[[[120.0002,30.0002],[120.0004,30.0004],[120.0004,30.0002],"
              "[120.0002,30.0004],[120.0002,30.0002]]]"))),
      {"feature 1", "self-intersects"});
  // xins:cross out of range or of the wrong type, naming the feature.
  ExpectInvalid(ImportStatus(Collection(
                    kOutline + "," +
                    PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                                   "[120.0004,30.0004],[120.0002,30.0002]]]",
                                   R"({"xins:cross":1.5})"))),
                {"feature 1", "xins:cross", "1.5"});
  ExpectInvalid(ImportStatus(Collection(
                    kOutline + "," +
                    PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                                   "[120.0004,30.0004],[120.0002,30.0002]]]",
                                   R"({"xins:cross":"0.5"})"))),
                {"feature 1", "xins:cross", "number"});
  // A category that is not a word, an empty or overlong xins:id.
  for (const char* props : {R"({"xins:category":"two words"})", R"({"xins:category":7})",
                            R"({"xins:category":""})"}) {
    ExpectInvalid(ImportStatus(Collection(
                      kOutline + "," +
                      PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                                     "[120.0004,30.0004],[120.0002,30.0002]]]",
                                     props))),
                  {"feature 1", "xins:category", "a word"});
  }
  ExpectInvalid(ImportStatus(Collection(
                    kOutline + "," +
                    PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                                   "[120.0004,30.0004],[120.0002,30.0002]]]",
                                   R"({"xins:id":""})"))),
                {"feature 1", "xins:id"});
  // Landmarks: unknown kind; duplicate ids.
  ExpectInvalid(ImportStatus(Collection(
                    kOutline + "," +
                    PolygonFeature("[[[120.0002,30.0002],[120.0004,30.0002],"
                                   "[120.0004,30.0004],[120.0002,30.0002]]]",
                                   R"({"xins:landmark":"fountain"})"))),
                {"feature 1", "xins:landmark"});
  const std::string lift = PolygonFeature(
      "[[[120.0002,30.0002],[120.0004,30.0002],[120.0004,30.0004],[120.0002,30."
      "0002]]]",
      R"({"xins:landmark":"elevator","xins:id":"x"})");
  ExpectInvalid(ImportStatus(Collection(kOutline + "," + lift + "," + lift)),
                {"landmark", "duplicate"});
  // Absurd sizes.
  ExpectInvalid(ImportStatus(Collection(kOutline), Extent{1e7, 10}),
                {"extent", "limit"});
  ExpectInvalid(ImportStatus(Collection(kOutline), Extent{NAN, 10}),
                {"extent"});
  ExpectInvalid(ImportStatus(Collection(
                    PolygonFeature("[[[100,10],[140,10],[140,40],[100,10]]]"))),
                {"spans", "limit"});
  ExpectInvalid(
      ImportStatus(Collection(
          kOutline + "," +
          PolygonFeature("[[[10,10],[10.1,10],[10.1,10.1],[10,10]]]"))),
      {"feature 1", "from the floor"});
  ExpectInvalid(ImportStatus(std::string(200, '[') + std::string(200, ']')),
                {"nests deeper"});
  ImportOptions small;
  small.max_vertices = 6;
  ExpectInvalid(
      ImportStatus(Collection(kOutline + "," + kShop), std::nullopt, small),
      {"feature 1", "vertices in total"});
  small = ImportOptions();
  small.max_bytes = 100;
  ExpectInvalid(
      ImportStatus(Collection(kOutline + "," + kShop), std::nullopt, small),
      {"bytes", "limit"});
  small = ImportOptions();
  small.max_features = 1;
  ExpectInvalid(
      ImportStatus(Collection(kOutline + "," + kShop), std::nullopt, small),
      {"features", "limit"});
  // Bad options are refused too.
  small = ImportOptions();
  small.plan.cell_size_m = -1;
  ExpectInvalid(ImportStatus(Collection(kOutline), std::nullopt, small),
                {"options"});

  ExpectInvalid(ParseFloorInfoJson("{}").status(), {"map_info"});
  ExpectInvalid(
      ParseFloorInfoJson(R"({"map_info":{"width":-1,"height":2}})").status(),
      {"width"});
  ASSERT_TRUE(
      ParseFloorInfoJson(R"({"map_info":{"width":3,"height":2}})").ok());
}

// Mutated documents never crash the importer: each is accepted or refused
// with INVALID_ARGUMENT.
TEST(GeoJsonImportTest, MutatedInputNeverCrashes) {
  const std::string base = Collection(kOutline + "," + kShop);
  std::mt19937_64 rng(9);
  const char alphabet[] = "[]{},:\"0123456789.-eE \\ntrufalsn";
  int ok = 0, invalid = 0;
  for (int i = 0; i < 3000; ++i) {
    std::string text = base;
    if (i < static_cast<int>(base.size())) {
      text = base.substr(0, i);  // Every truncation.
    } else {
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int k = 0; k < edits; ++k) {
        const size_t pos = rng() % text.size();
        text[pos] = alphabet[rng() % (sizeof(alphabet) - 1)];
      }
    }
    const absl::Status s = ImportStatus(text);
    if (s.ok()) {
      ++ok;
    } else {
      EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
      ++invalid;
    }
  }
  EXPECT_GT(invalid, 0);
  std::printf("[ mutations ] %d accepted, %d refused\n", ok, invalid);
}

}  // namespace
}  // namespace xins::mapstore
