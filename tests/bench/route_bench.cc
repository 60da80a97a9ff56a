// Route queries on ILC site2's 9 floors (issue 33's "speed and size"), with the connectors
// tests/mapstore/site2_venue.h declares. Each benchmark cycles through 256 random pairs of
// walkable points (the same every run); its p50 and p99 over the pairs are printed as counters
// (ms), besides Google Benchmark's mean per query.
//   build/bench/route_bench --benchmark_repetitions=3
#include <algorithm>
#include <chrono>
#include <random>
#include <string>
#include <vector>

#include "../mapstore/site2_venue.h"
#include "benchmark/benchmark.h"
#include "xins/engine/map/places.h"
#include "xins/engine/map/routing.h"
#include "xins/mapstore/snapshot.h"

namespace {

using xins::engine::Route;
using xins::engine::RouteEnd;
using xins::engine::RoutingGraph;

struct Site2 {
  xins::engine::Venue venue;
  RoutingGraph graph;
};

const Site2& TheSite2() {
  static const Site2* s = [] {
    auto* out = new Site2;
    std::string why;
    out->venue = xins::mapstore::testing::Site2Venue(&why);
    if (out->venue.floors().empty()) {
      std::fprintf(stderr, "site2: %s\n", why.c_str());
      std::abort();
    }
    if (!RoutingGraph::Build(out->venue, xins::engine::RoutingOptions(), &out->graph, &why)) {
      std::fprintf(stderr, "graph: %s\n", why.c_str());
      std::abort();
    }
    return out;
  }();
  return *s;
}

std::vector<std::pair<RouteEnd, RouteEnd>> Pairs(bool between_floors) {
  const Site2& s = TheSite2();
  std::mt19937_64 rng(between_floors ? 2 : 1);
  const int floors = static_cast<int>(s.venue.floors().size());
  std::vector<std::pair<RouteEnd, RouteEnd>> out;
  while (out.size() < 256) {
    RouteEnd a, b;
    a.floor = static_cast<int>(rng() % floors);
    b.floor = between_floors ? (a.floor + 1 + static_cast<int>(rng() % (floors - 1))) % floors
                             : a.floor;
    if (!s.venue.floors()[a.floor].plan.SampleWalkablePoint(rng, &a.point) ||
        !s.venue.floors()[b.floor].plan.SampleWalkablePoint(rng, &b.point)) {
      continue;
    }
    Route r;
    if (s.graph.FindRoute(a, b, false, &r, nullptr) == xins::engine::RouteError::kOk) {
      out.emplace_back(a, b);
    }
  }
  return out;
}

void RunRoutes(benchmark::State& state, bool between_floors) {
  const Site2& s = TheSite2();
  const auto pairs = Pairs(between_floors);
  std::vector<double> ms;
  size_t k = 0;
  double length = 0.0;
  for (auto _ : state) {
    const auto& [a, b] = pairs[k++ % pairs.size()];
    Route r;
    const auto t0 = std::chrono::steady_clock::now();
    s.graph.FindRoute(a, b, false, &r, nullptr);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    length += r.length_m;
    benchmark::DoNotOptimize(r.legs.data());
  }
  std::sort(ms.begin(), ms.end());
  state.counters["p50_ms"] = ms[ms.size() / 2];
  state.counters["p99_ms"] = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  state.counters["mean_length_m"] = length / static_cast<double>(ms.size());
  state.counters["graph_nodes"] = static_cast<double>(s.graph.num_nodes());
  state.counters["graph_mb"] = static_cast<double>(s.graph.MemoryBytes()) / 1e6;
}

void BM_RouteWithinFloorSite2(benchmark::State& state) { RunRoutes(state, false); }
BENCHMARK(BM_RouteWithinFloorSite2)->Unit(benchmark::kMillisecond);

void BM_RouteBetweenFloorsSite2(benchmark::State& state) { RunRoutes(state, true); }
BENCHMARK(BM_RouteBetweenFloorsSite2)->Unit(benchmark::kMillisecond);

// Building the graph of all 9 floors (what a publish adds).
void BM_BuildRoutingGraphSite2(benchmark::State& state) {
  const Site2& s = TheSite2();
  for (auto _ : state) {
    RoutingGraph g;
    RoutingGraph::Build(s.venue, xins::engine::RoutingOptions(), &g, nullptr);
    benchmark::DoNotOptimize(g.num_nodes());
  }
}
BENCHMARK(BM_BuildRoutingGraphSite2)->Unit(benchmark::kMillisecond);

// Reading the stored graph back and deriving the places (what a venue load adds); the stored
// size as a counter.
void BM_LoadRoutingGraphSite2(benchmark::State& state) {
  const Site2& s = TheSite2();
  const std::string blob = s.graph.Serialize();
  for (auto _ : state) {
    RoutingGraph g;
    std::string why;
    if (!RoutingGraph::Deserialize(blob, s.venue, &g, &why)) {
      state.SkipWithError(why.c_str());
      return;
    }
    const auto places = xins::engine::PlaceIndex::Build(s.venue, g);
    benchmark::DoNotOptimize(places.places().size());
  }
  state.counters["stored_mb"] = static_cast<double>(blob.size()) / 1e6;
}
BENCHMARK(BM_LoadRoutingGraphSite2)->Unit(benchmark::kMillisecond);

// What navigation adds to a publish of site2's 9 floors: mapstore::BuildModels on a draft of
// the floors without a survey (so no heat maps), which imports the floors and builds and
// serialises the routing graph. Before graphs were stored it did nothing without a survey.
void BM_PublishModelsSite2(benchmark::State& state) {
  using xins::mapstore::testing::Site2Dir;
  using xins::mapstore::testing::Site2ReadFile;
  xins::mapstore::MapContent draft;
  draft.venue_id = "site2";
  for (const xins::engine::Floor& f : TheSite2().venue.floors()) {
    xins::mapstore::FloorRecord r;
    r.name = f.name;
    r.ordinal = f.ordinal;
    r.width_m = f.width_m;
    r.height_m = f.height_m;
    r.geojson = Site2ReadFile(Site2Dir() + "/" + f.name + "/geojson_map.json");
    draft.floors.push_back(std::move(r));
  }
  const xins::mapstore::SnapshotOptions options;
  size_t bytes = 0;
  for (auto _ : state) {
    auto models = xins::mapstore::BuildModels(draft, options);
    if (!models.ok()) {
      state.SkipWithError(std::string(models.status().message()).c_str());
      return;
    }
    bytes = models->at(xins::mapstore::kRoutingModelKind).size();
  }
  state.counters["routing_mb"] = static_cast<double>(bytes) / 1e6;
}
BENCHMARK(BM_PublishModelsSite2)->Unit(benchmark::kMillisecond);

}  // namespace
