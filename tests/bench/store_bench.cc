// How the map store's publish and load times grow with the survey size (issue 7, "Cost
// growth"): a real SQLite file holding site2 F1's real floor plan and N synthetic survey
// fingerprints (an AP every 20 m, log-distance path loss with 4 dB shadowing, heard down to
// -92 dBm: ~100 APs per scan, as in site2's real scans), published once per N.
//   BM_StoreLoad/N: what a server does on a version's first use (mapstore::VenueCache):
//   LoadVersion (floors, landmarks and the WiFi model blob from SQLite) and BuildVenue (GeoJSON
//   import into the FloorPlan, derived corridor junctions, WiFi model deserialisation).
//   Counters: publish_s, Publish's wall time (the heat maps and the routing graph are built
//   inside it) for that N, model_mib, the serialised WiFi model, and routing_mib, the
//   serialised routing graph. BuildVenue reads the graph back and derives the places.
// Links xins_mapstore (tests/bench/CMakeLists.txt).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "benchmark/benchmark.h"
#include "nlohmann/json.hpp"
#include "xins/mapstore/snapshot.h"
#include "xins/mapstore/store.h"

namespace xins {
namespace {

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "store_bench: %s\n", what.c_str());
  std::abort();
}

template <typename T>
T Must(absl::StatusOr<T> v, const char* what) {
  if (!v.ok()) Die(std::string(what) + ": " + v.status().ToString());
  return *std::move(v);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Die("cannot read " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Published {
  std::string dir;
  std::unique_ptr<mapstore::Store> store;
  int64_t version = 0;
  double publish_s = 0;
  size_t model_bytes = 0;
  size_t routing_bytes = 0;
};

// A store with site2 F1 and n fingerprints, published (built once per n).
const Published& StoreWith(int n) {
  static std::map<int, std::unique_ptr<Published>> cache;
  auto& slot = cache[n];
  if (slot) return *slot;
  slot = std::make_unique<Published>();
  Published& p = *slot;
  p.dir = std::filesystem::temp_directory_path() /
          ("xins-store-bench-" + std::to_string(getpid()) + "-" + std::to_string(n));
  std::filesystem::remove_all(p.dir);
  std::filesystem::create_directories(p.dir);
  p.store = Must(mapstore::Store::Open(p.dir + "/xins.db"), "open store");
  mapstore::Venue venue;
  venue.id = "site2";
  Must(p.store->CreateVenue(venue), "create venue");
  const std::string f1 = std::string(XINS_SHARED_DIR) + "/data/ilc20/site2/F1";
  const auto info = nlohmann::json::parse(ReadFile(f1 + "/floor_info.json"));
  mapstore::FloorRecord floor;
  floor.venue_id = "site2";
  floor.name = "F1";
  floor.geojson = ReadFile(f1 + "/geojson_map.json");
  floor.width_m = info["map_info"]["width"].get<double>();
  floor.height_m = info["map_info"]["height"].get<double>();
  Must(p.store->PutFloor(floor), "put floor");
  std::vector<std::pair<double, double>> aps;
  for (double y = 10; y < floor.height_m; y += 20)
    for (double x = 10; x < floor.width_m; x += 20) aps.emplace_back(x, y);
  std::mt19937_64 rng(static_cast<uint64_t>(n));
  std::uniform_real_distribution<double> ux(0, floor.width_m), uy(0, floor.height_m);
  std::normal_distribution<double> shadow(0.0, 4.0);
  std::vector<mapstore::FingerprintRecord> fps;
  for (int k = 0; k < n; ++k) {
    mapstore::FingerprintRecord fp;
    fp.floor = "F1";
    fp.x_m = ux(rng);
    fp.y_m = uy(rng);
    fp.sigma_m = 0.5;
    fp.t_us = k * 2000000LL;
    for (size_t a = 0; a < aps.size(); ++a) {
      const double d = std::max(1.0, std::hypot(aps[a].first - fp.x_m, aps[a].second - fp.y_m));
      const double rssi = -35.0 - 25.0 * std::log10(d) + shadow(rng);
      if (rssi > -92.0) {
        fp.entries.push_back({0x001122000000ull + a, static_cast<float>(rssi), 2437, 0});
      }
    }
    fps.push_back(std::move(fp));
  }
  Must(p.store->AddFingerprints("site2", "bench-phone", "store_bench", fps), "add fingerprints");
  const mapstore::SnapshotOptions options;
  const auto t0 = std::chrono::steady_clock::now();
  const mapstore::MapVersion v = Must(
      p.store->Publish("site2", "bench",
                       [&](const mapstore::MapContent& draft) {
                         return mapstore::BuildModels(draft, options);
                       }),
      "publish");
  p.publish_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  p.version = v.version;
  const mapstore::MapContent content = Must(p.store->LoadVersion("site2", p.version), "load");
  p.model_bytes = content.models.count(mapstore::kWifiModelKind)
                      ? content.models.at(mapstore::kWifiModelKind).size()
                      : 0;
  p.routing_bytes = content.models.count(mapstore::kRoutingModelKind)
                        ? content.models.at(mapstore::kRoutingModelKind).size()
                        : 0;
  std::atexit([] {
    for (auto& [k, v] : cache) {
      if (v) std::filesystem::remove_all(v->dir);
    }
  });
  return p;
}

void BM_StoreLoad(benchmark::State& state) {
  const Published& p = StoreWith(static_cast<int>(state.range(0)));
  const mapstore::SnapshotOptions options;
  for (auto _ : state) {
    const mapstore::MapContent content = Must(p.store->LoadVersion("site2", p.version), "load");
    auto venue = Must(mapstore::BuildVenue(content, options), "build venue");
    benchmark::DoNotOptimize(venue.get());
  }
  state.counters["publish_s"] = p.publish_s;
  state.counters["model_mib"] = p.model_bytes / 1048576.0;
  state.counters["routing_mib"] = p.routing_bytes / 1048576.0;
}
BENCHMARK(BM_StoreLoad)->Arg(250)->Arg(1000)->Arg(4000)->Arg(16000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace xins
