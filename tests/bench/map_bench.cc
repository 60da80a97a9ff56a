// Benchmarks of the map component on site2 F1 with all its walls (issue 4:
// "GetCrossPossibility (ns per step segment)"), the WiFi likelihood of a particle cloud on
// heat maps over F1's extent ("ns per particle per scan"), and the particle filter's step there with wall
// checks (issue 5: "ns per particle-step, with wall checks on site2 F1").
// Links xins_engine only (tests/bench/CMakeLists.txt), so it reads the
// GeoJSON itself with the header-only nlohmann/json and the ILC extent rule
// (outline lon/lat box -> [0,W] x [0,H]); mapstore's importer does the same
// with full validation.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "benchmark/benchmark.h"
#include "nlohmann/json.hpp"
#include "xins/engine/map/floor_plan.h"
#include "xins/engine/fusion/particle_filter.h"
#include "xins/engine/map/landmarks.h"
#include "xins/engine/x/wifi_locate.h"
#include "xins/engine/x/wifi_model.h"
#include "xins/engine/x/x_signal.h"

namespace xins {
namespace {

using engine::Vec2;

std::string SharedDir() {
#ifdef XINS_SHARED_DIR
  return XINS_SHARED_DIR;
#else
  // tests/bench/map_bench.cc -> the checkout -> ../shared beside it.
  return (std::filesystem::path(__FILE__)
              .parent_path()
              .parent_path()
              .parent_path() /
          ".." / "shared")
      .string();
#endif
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// keep_every: keep every k-th feature (the outline always), for the cost-growth table over
// the number of walls.
engine::FloorPlan LoadF1(double cell_size_m, int keep_every = 1) {
  const std::string dir = SharedDir() + "/data/ilc20/site2/F1";
  const auto info = nlohmann::json::parse(ReadFile(dir + "/floor_info.json"));
  const double w = info["map_info"]["width"].get<double>();
  const double h = info["map_info"]["height"].get<double>();
  const auto doc = nlohmann::json::parse(ReadFile(dir + "/geojson_map.json"));
  // Polygons of a feature, still in lon/lat.
  auto polygons_of = [](const nlohmann::json& geometry) {
    std::vector<nlohmann::json> out;
    if (geometry["type"] == "Polygon") out.push_back(geometry["coordinates"]);
    if (geometry["type"] == "MultiPolygon")
      for (const auto& p : geometry["coordinates"]) out.push_back(p);
    return out;
  };
  const auto& features = doc["features"];
  double lon0 = 1e9, lon1 = -1e9, lat0 = 1e9, lat1 = -1e9;
  for (const auto& polygon : polygons_of(features[0]["geometry"]))
    for (const auto& p : polygon[0]) {
      lon0 = std::min(lon0, p[0].get<double>());
      lon1 = std::max(lon1, p[0].get<double>());
      lat0 = std::min(lat0, p[1].get<double>());
      lat1 = std::max(lat1, p[1].get<double>());
    }
  auto ring_of = [&](const nlohmann::json& ring) {
    engine::Ring out;
    for (size_t i = 0; i + 1 < ring.size(); ++i) {  // Drop the closing copy.
      const Vec2 q((ring[i][0].get<double>() - lon0) / (lon1 - lon0) * w,
                   (ring[i][1].get<double>() - lat0) / (lat1 - lat0) * h);
      if (out.empty() || out.back() != q) out.push_back(q);
    }
    while (out.size() > 1 && out.front() == out.back()) out.pop_back();
    return out;
  };
  engine::FloorPlanSpec spec;
  for (size_t f = 0; f < features.size(); ++f) {
    std::vector<engine::Polygon> polygons;
    for (const auto& coords : polygons_of(features[f]["geometry"])) {
      engine::Polygon polygon;
      polygon.outer = ring_of(coords[0]);
      for (size_t r = 1; r < coords.size(); ++r)
        polygon.holes.push_back(ring_of(coords[r]));
      polygons.push_back(std::move(polygon));
    }
    if (f == 0) {
      spec.outline = std::move(polygons);
    } else if (f % keep_every == 0) {
      engine::MapFeature feature;
      feature.polygons = std::move(polygons);
      spec.features.push_back(std::move(feature));
    }
  }
  engine::FloorPlanOptions options;
  options.cell_size_m = cell_size_m;
  engine::FloorPlan plan;
  std::string why;
  if (!engine::FloorPlan::Build(std::move(spec), options, &plan, &why))
    std::abort();
  return plan;
}

const engine::FloorPlan& F1(double cell_size_m, int keep_every = 1) {
  static std::vector<std::pair<std::pair<double, int>, engine::FloorPlan>> cache;
  for (const auto& [key, plan] : cache)
    if (key == std::make_pair(cell_size_m, keep_every)) return plan;
  cache.emplace_back(std::make_pair(cell_size_m, keep_every), LoadF1(cell_size_m, keep_every));
  return cache.back().second;
}

// Random ~0.7 m steps from uniformly sampled walkable points.
std::vector<std::pair<Vec2, Vec2>> Steps(const engine::FloorPlan& plan,
                                         double length_m, size_t n) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI);
  std::normal_distribution<double> length(length_m, 0.1 * length_m);
  std::vector<std::pair<Vec2, Vec2>> steps;
  while (steps.size() < n) {
    Vec2 a;
    if (!plan.SampleWalkablePoint(rng, &a)) std::abort();
    const double th = angle(rng);
    steps.emplace_back(a, a + length(rng) * Vec2(std::cos(th), std::sin(th)));
  }
  return steps;
}

// Arg 0: cell size in cm; arg 1: step length in cm.
void BM_GetCrossPossibility(benchmark::State& state) {
  const engine::FloorPlan& plan = F1(state.range(0) / 100.0);
  const auto steps = Steps(plan, state.range(1) / 100.0, 1 << 16);
  size_t i = 0;
  for (auto _ : state) {
    const auto& s = steps[i++ & (steps.size() - 1)];
    benchmark::DoNotOptimize(plan.GetCrossPossibility(s.first, s.second));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_GetCrossPossibility)
    ->Args({100, 70})
    ->Args({50, 70})
    ->Args({200, 70})
    ->Args({100, 500});

void BM_GetCrossPossibilityBruteForce(benchmark::State& state) {
  const engine::FloorPlan& plan = F1(1.0);
  const auto steps = Steps(plan, 0.7, 1 << 12);
  size_t i = 0;
  for (auto _ : state) {
    const auto& s = steps[i++ & (steps.size() - 1)];
    benchmark::DoNotOptimize(
        plan.GetCrossPossibilityBruteForce(s.first, s.second));
  }
}
BENCHMARK(BM_GetCrossPossibilityBruteForce);

void BM_IsWalkable(benchmark::State& state) {
  const engine::FloorPlan& plan = F1(1.0);
  const auto steps = Steps(plan, 0.7, 1 << 16);
  size_t i = 0;
  for (auto _ : state) {
    const auto& s = steps[i++ & (steps.size() - 1)];
    benchmark::DoNotOptimize(plan.IsWalkable(s.second));
  }
}
BENCHMARK(BM_IsWalkable);

// Points off the walkable area (in a shop or a wall, within 4 m of a walkable point) projected
// back onto it within 10 m, as a floor change or a WiFi hypothesis in a shop does.
void BM_ProjectToWalkableF1(benchmark::State& state) {
  const engine::FloorPlan& plan = F1(1.0);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> off(-4.0, 4.0);
  std::vector<Vec2> points;
  for (const auto& s : Steps(plan, 0.7, 1 << 16)) {
    const Vec2 p = s.first + Vec2(off(rng), off(rng));
    if (!plan.IsWalkable(p)) points.push_back(p);
    if (points.size() == 4096) break;
  }
  size_t i = 0;
  for (auto _ : state) {
    Vec2 q;
    benchmark::DoNotOptimize(plan.ProjectToWalkable(points[i++ % points.size()], 10.0, &q));
    benchmark::DoNotOptimize(q);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ProjectToWalkableF1);

void BM_BuildF1(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(LoadF1(1.0).walls().size());
}
BENCHMARK(BM_BuildF1)->Unit(benchmark::kMillisecond);

void BM_DeriveJunctionsF1(benchmark::State& state) {
  const engine::FloorPlan& plan = F1(1.0);
  for (auto _ : state) {
    auto junctions = engine::DeriveCorridorJunctions(plan, {}, "");
    benchmark::DoNotOptimize(junctions.size());
  }
}
BENCHMARK(BM_DeriveJunctionsF1)->Unit(benchmark::kMillisecond);

}  // namespace
// One detected step of a fixed-size cloud walking a corridor of site2 F1 (propagation, wall
// check per particle, weights, KLD bookkeeping; resampling when the ESS drops). items/s are
// particle-steps per second: ns per particle-step = 1e9 / items_per_second.
// A fixed-size cloud of n particles random-walking site2 F1 (plan: F1 with every k-th
// feature), one Step per iteration; the steps carry a VEM axis (the walking direction,
// confidence 0.8), as the INS gives. With `wifi`, every scan_every-th step also weighs every
// particle by a WiFi scan heard at the cloud's mean (the heat maps below).
void RunFilterSteps(benchmark::State& state, const engine::FloorPlan& plan, int n,
                    const engine::WifiLikelihood* wifi, int scan_every = 1);

void BM_FilterStepF1(benchmark::State& state) {
  RunFilterSteps(state, F1(1.0), static_cast<int>(state.range(0)), nullptr);
}
BENCHMARK(BM_FilterStepF1)->Arg(500)->Arg(2000)->Arg(5000);

// Cost growth with the number of walls: 2000 particles on F1 keeping every k-th feature.
void BM_FilterStepWallsF1(benchmark::State& state) {
  const engine::FloorPlan& plan = F1(1.0, static_cast<int>(state.range(0)));
  RunFilterSteps(state, plan, 2000, nullptr);
  state.counters["walls"] = static_cast<double>(plan.walls().size());
}
BENCHMARK(BM_FilterStepWallsF1)->Arg(1000000)->Arg(8)->Arg(4)->Arg(2)->Arg(1);

// WiFi heat maps over site2 F1's extent from a synthetic survey (the benchmark links the engine
// only, so it cannot read the gzip traces): an AP every 20 m, log-distance path loss
// -35 - 25 log10(d) dBm with 4 dB shadowing, heard down to -92 dBm, scanned every 3 m. About 100
// APs heard per scan near the middle, as in site2's real scans (~100 fresh entries).
struct F1Wifi {
  engine::WifiModel model;
  std::vector<engine::ApId> ids;
  std::vector<Vec2> aps;
  engine::WifiScan ScanAt(const Vec2& p, std::mt19937_64* rng) const {
    std::normal_distribution<double> shadow(0.0, 4.0);
    engine::WifiScan scan;
    for (size_t a = 0; a < aps.size(); ++a) {
      const double d = std::max(1.0, (aps[a] - p).norm());
      const double rssi = -35.0 - 25.0 * std::log10(d) + shadow(*rng);
      if (rssi > -92.0) scan.entries.push_back({ids[a], static_cast<float>(rssi), 2437, 0});
    }
    return scan;
  }
};

const F1Wifi& Wifi() {
  static const F1Wifi* const wifi = [] {
    auto* w = new F1Wifi;
    const engine::Box2& b = F1(1.0).bounds();
    const double width = b.max.x(), height = b.max.y();
    for (double y = 10; y < height; y += 20) {
      for (double x = 10; x < width; x += 20) {
        w->aps.push_back(Vec2(x, y));
        w->ids.push_back(0x001122000000ull + w->ids.size());
      }
    }
    std::mt19937_64 rng(3);
    std::vector<engine::Fingerprint> survey;
    for (double y = 1.5; y < height; y += 3) {
      for (double x = 1.5; x < width; x += 3) {
        engine::Fingerprint fp;
        fp.x_m = x;
        fp.y_m = y;
        fp.position_sigma_m = 0.5;
        fp.scan = w->ScanAt(Vec2(x, y), &rng);
        survey.push_back(std::move(fp));
      }
    }
    std::string why;
    if (!engine::WifiModel::Build({{0, "F1", width, height}}, survey, {}, &w->model, &why)) {
      std::fprintf(stderr, "heat maps: %s\n", why.c_str());
      std::abort();
    }
    return w;
  }();
  return *wifi;
}

// The particle filter's WiFi correction: one scan's log-likelihood at every particle of a cloud
// of N within 10 m of the scan's true position (XSignalLikelihood::LogLikelihoods). items/s are
// particle-scans per second: ns per particle per scan = 1e9 / items_per_second.
void BM_WifiLikelihoodCloudF1(benchmark::State& state) {
  const F1Wifi& wifi = Wifi();
  const engine::WifiLikelihood lik(&wifi.model);
  const engine::Box2& b = F1(1.0).bounds();
  const Vec2 at(0.5 * b.max.x(), 0.5 * b.max.y());
  std::mt19937_64 rng(5);
  const engine::WifiScan scan = wifi.ScanAt(at, &rng);
  const engine::WifiScanLikelihood obs(&lik, scan, 0.0);
  const int n = static_cast<int>(state.range(0));
  std::uniform_real_distribution<double> off(-10, 10);
  std::vector<int> floors(n, 0);
  std::vector<double> xs, ys, out;
  for (int i = 0; i < n; ++i) {
    xs.push_back(at.x() + off(rng));
    ys.push_back(at.y() + off(rng));
  }
  for (auto _ : state) {
    obs.LogLikelihoods(floors, xs, ys, &out);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["heard_aps"] = static_cast<double>(scan.entries.size());
}
BENCHMARK(BM_WifiLikelihoodCloudF1)->Arg(500)->Arg(2000);

// The session's WiFi search for filter hypotheses (at start and at each recovery check, the
// largest cost per scan in xinsd): LocateEachFloor with the session's options (top_k_fine 8) for
// scans at 64 walkable points of F1, one floor's prescreen, focused coarse grid and refinement.
// items/s are scans searched per second, per floor.
void BM_LocateEachFloorF1(benchmark::State& state) {
  const F1Wifi& wifi = Wifi();
  const engine::WifiLikelihood lik(&wifi.model);
  std::mt19937_64 rng(11);
  std::vector<engine::WifiScan> scans;
  while (scans.size() < 64) {
    Vec2 p;
    if (!F1(1.0).SampleWalkablePoint(rng, &p)) std::abort();
    scans.push_back(wifi.ScanAt(p, &rng));
  }
  engine::WifiLocateOptions o;
  o.top_k_fine = 8;
  size_t k = 0;
  for (auto _ : state) {
    auto fixes = engine::LocateEachFloor(lik, scans[k++ % scans.size()], 0.0, 0.05, o);
    benchmark::DoNotOptimize(fixes.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_LocateEachFloorF1);

// The filter kernel (issue 7): particle-steps with wall checks and WiFi weighting on site2 F1,
// a scan at every step (the worst case). items/s are particle-steps per second.
void BM_FilterKernelF1(benchmark::State& state) {
  const engine::WifiLikelihood lik(&Wifi().model);
  RunFilterSteps(state, F1(1.0), static_cast<int>(state.range(0)), &lik);
}
BENCHMARK(BM_FilterKernelF1)->Arg(500)->Arg(2000)->Arg(5000);

// The same with a scan every 4th step, as phones scan (every ~2 s, a step every ~0.55 s).
void BM_FilterKernelScanEvery4F1(benchmark::State& state) {
  const engine::WifiLikelihood lik(&Wifi().model);
  RunFilterSteps(state, F1(1.0), static_cast<int>(state.range(0)), &lik, 4);
}
BENCHMARK(BM_FilterKernelScanEvery4F1)->Arg(2000);

void RunFilterSteps(benchmark::State& state, const engine::FloorPlan& plan, int n,
                    const engine::WifiLikelihood* wifi, int scan_every) {
  engine::ParticleFilterOptions o;
  o.min_particles = o.max_particles = o.initial_particles = n;
  std::vector<const engine::FloorPlan*> floors = {&plan};
  engine::ParticleFilter filter(floors, o, 7);
  std::mt19937_64 rng(1);
  Vec2 start;
  if (!plan.SampleWalkablePoint(rng, &start)) std::abort();
  engine::PositionHypothesis h;
  h.position = start;
  h.sigma_m = 3.0;
  if (!filter.Initialize({h})) std::abort();
  engine::StepInput step;
  std::uniform_real_distribution<double> turn(-0.3, 0.3);
  double yaw = 0;
  // Scans on a 2 m lattice, made on first use outside the timing.
  std::map<std::pair<int, int>, engine::WifiScan> scans;
  std::mt19937_64 scan_rng(9);
  int64_t unique_cells = 0;
  // The walk restarts every kWalkSteps steps, so that the places the cloud visits (and the walls
  // near them) do not depend on how many iterations the framework chooses to run.
  constexpr int64_t kWalkSteps = 256;
  int64_t walked = 0;
  for (auto _ : state) {
    if (++walked % kWalkSteps == 0) {
      state.PauseTiming();
      rng.seed(1);
      yaw = 0;
      filter.Initialize({h});
      state.ResumeTiming();
    }
    step.t_us += 550000;
    yaw += turn(rng);
    step.yaw_rad = yaw;
    step.vem_axis_rad = yaw;
    step.vem_confidence = 0.8;
    filter.Step(step);
    if (wifi != nullptr && walked % scan_every == 0) {
      state.PauseTiming();
      const engine::FilterEstimate e = filter.Estimate();
      const std::pair<int, int> key(static_cast<int>(e.position.x() / 2),
                                    static_cast<int>(e.position.y() / 2));
      auto it = scans.find(key);
      if (it == scans.end()) {
        it = scans.emplace(key, Wifi().ScanAt(Vec2(2.0 * key.first + 1, 2.0 * key.second + 1),
                                              &scan_rng)).first;
      }
      std::set<std::pair<int, int>> cells;
      for (int i = 0; i < filter.size(); ++i) {
        cells.emplace(static_cast<int>(filter.x()[i]), static_cast<int>(filter.y()[i]));
      }
      unique_cells += cells.size();
      state.ResumeTiming();
      filter.Observe(engine::WifiScanLikelihood(wifi, it->second, 0.0), 1.0);
    }
    if (filter.collapsed() || filter.size() == 0) {  // walked into a dead end: start again
      state.PauseTiming();
      filter.Initialize({h});
      state.ResumeTiming();
    }
  }
  state.SetItemsProcessed(state.iterations() * n);
  if (wifi != nullptr) {
    state.counters["cells_per_scan"] =
        static_cast<double>(unique_cells) * scan_every / std::max<int64_t>(1, state.iterations());
  }
}

}  // namespace xins
