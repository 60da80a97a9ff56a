// xins-wifi-eval: WiFi-only evaluation of the engine's heat-map model
// (engine/x) on ILC 2.0 data.
//
//   xins-wifi-eval [--data DIR] [--site site2] [--mode test|cv] [--folds 5]
//                  [--bandwidth M] [--cell M] [--effective-aps N]
//                  [--floor-score max|mean] [--beacons 0|1] [--min-fp N]
//                  [--coarse M] [--max-age MS] [--timing 0|1]
//                  [--prior-p P] [--prior-mean DBM] [--prior-sigma DB]
//
// Model: built from the `survey` role traces of DIR/split.tsv. Each scan's
// position is interpolated LINEARLY IN TIME between the two waypoints around
// it (scans outside the first..last waypoint times are not used), with a
// position sigma of 1.5 m. Entry age = scan time - last_seen.
// With --beacons 1, iBeacon readings within +-1 s of a scan join it as
// entries keyed by BeaconId(uuid, major, minor).
//
// --mode test: scores the `test` role traces: for each waypoint, the newest
// scan at or before its time (the first scan if none is; as the kNN
// baseline in DIR/../../tools/wifi-knn-baseline does) is located with
// engine::Locate (floor not given). Prints mean / median / p75 error, floor
// accuracy and the ILC metric (error + 15 * |floor ordinal difference|).
// --mode cv: the same on the survey traces only, K-fold by trace (for
// tuning without touching the test role).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "xins/client/cli.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/metric.h"
#include "xins/engine/fusion/session.h"
#include "xins/engine/x/wifi_likelihood.h"
#include "xins/engine/x/wifi_locate.h"
#include "xins/engine/x/wifi_model.h"
#include "xins/engine/x/wifi_types.h"

namespace {

namespace eng = xins::engine;
namespace cl = xins::client;

struct Args {
  std::string data = "/work/shared/data/ilc20";
  std::string site = "site2";
  std::string mode = "test";
  int folds = 5;
  double bandwidth = 3.0;
  double cell = 1.0;
  double effective_aps = 8.0;
  std::string floor_score = "max";
  int beacons = 0;
  int min_fp = 3;
  double coarse = 3.0;
  int max_age = 5000;
  int timing = 1;
  // The heat map's prior where the survey says little (wifi_model.h: p0, m0, s0).
  double prior_p = eng::WifiModelOptions().prior_p_heard;
  double prior_mean = eng::WifiModelOptions().prior_mean_dbm;
  double prior_sigma = eng::WifiModelOptions().prior_sigma_db;
};

int FloorOrdinal(const std::string& name) {
  if (name.size() >= 2 && name[0] == 'B') return -std::atoi(name.c_str() + 1);
  if (name.size() >= 2 && name[0] == 'F')
    return std::atoi(name.c_str() + 1) - 1;
  return 0;
}

bool ReadExtent(const std::string& path, double* w, double* h) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string s = ss.str();
  auto num = [&](const std::string& key, double* out) {
    const size_t k = s.find("\"" + key + "\"");
    if (k == std::string::npos) return false;
    const size_t c = s.find(':', k);
    if (c == std::string::npos) return false;
    *out = std::strtod(s.c_str() + c + 1, nullptr);
    return *out > 0;
  };
  return num("width", w) && num("height", h);
}

struct TraceData {
  std::string id;
  int floor = 0;                     // Model floor index.
  std::vector<eng::WifiScan> scans;  // Sorted by time.
  std::vector<cl::TraceWaypoint> waypoints;
};

eng::WifiScan ToEngineScan(const cl::WifiScan& s,
                           const std::vector<cl::BeaconReading>& beacons,
                           bool use_beacons) {
  eng::WifiScan out;
  out.t_us = s.t_us();
  for (const cl::WifiEntry& e : s.entries) {
    eng::WifiEntry x;
    if (!eng::ParseMac(e.bssid, &x.id)) continue;
    x.rssi_dbm = static_cast<float>(e.rssi_dbm);
    x.frequency_mhz = e.frequency_mhz;
    x.age_ms = static_cast<int32_t>(
        std::clamp<int64_t>(s.t_ms - e.last_seen_ms, 0, 1 << 30));
    out.entries.push_back(x);
  }
  if (use_beacons) {
    std::map<eng::ApId, float> best;
    for (const cl::BeaconReading& b : beacons) {
      if (b.t_ms < s.t_ms - 1000 || b.t_ms > s.t_ms + 1000) continue;
      const eng::ApId id = eng::BeaconId(b.uuid, b.major, b.minor, b.mac);
      auto it = best.find(id);
      if (it == best.end() || it->second < b.rssi_dbm) best[id] = b.rssi_dbm;
    }
    for (const auto& kv : best)
      out.entries.push_back({kv.first, kv.second, 0, 0});
  }
  return out;
}


struct Score {
  std::vector<double> errors;
  int floor_right = 0;
  double metric_sum = 0.0;
  void Print(const char* label) const {
    double mean = 0.0;
    for (double e : errors) mean += e;
    mean /= std::max<size_t>(1, errors.size());
    std::printf(
        "%s: waypoints=%zu mean_error_m=%.2f median_m=%.2f p75_m=%.2f "
        "floor_accuracy=%.3f metric=%.2f\n",
        label, errors.size(), mean, cl::Percentile(errors, 0.5),
        cl::Percentile(errors, 0.75),
        static_cast<double>(floor_right) / std::max<size_t>(1, errors.size()),
        metric_sum / std::max<size_t>(1, errors.size()));
  }
};

// The likelihood's options from the flags.
eng::WifiLikelihoodOptions LikelihoodOptions(const Args& args) {
  eng::WifiLikelihoodOptions lo;
  lo.effective_aps = args.effective_aps;
  lo.max_age_ms = args.max_age;
  lo.fresh_age_ms = std::min(2000, args.max_age - 1);
  return lo;
}

// The fix search's options from the flags.
eng::WifiLocateOptions LocateOptions(const Args& args) {
  eng::WifiLocateOptions so;
  so.coarse_step_m = args.coarse;
  so.floor_score = args.floor_score == "mean" ? eng::WifiLocateOptions::FloorScore::kLogMeanExp
                                              : eng::WifiLocateOptions::FloorScore::kMax;
  return so;
}

void Evaluate(const eng::WifiModel& model, const std::vector<TraceData>& tests,
              const Args& args, Score* score) {
  const eng::WifiLikelihood lik(&model, LikelihoodOptions(args));
  const eng::WifiLocateOptions so = LocateOptions(args);
  for (const TraceData& t : tests) {
    if (t.scans.empty()) continue;
    std::map<size_t, eng::WifiFix> cache;
    for (const cl::TraceWaypoint& wp : t.waypoints) {
      size_t k = 0;
      for (size_t s = 0; s < t.scans.size(); ++s) {
        if (t.scans[s].t_us <= wp.t_us()) k = s;
      }
      auto it = cache.find(k);
      if (it == cache.end()) {
        it = cache.emplace(k, eng::Locate(lik, t.scans[k], 0.0, so)).first;
      }
      const eng::WifiFix& fix = it->second;
      int floor = fix.valid ? fix.floor : 0;
      const double x =
          fix.valid ? fix.x_m : model.floor_spec(floor).width_m / 2;
      const double y =
          fix.valid ? fix.y_m : model.floor_spec(floor).height_m / 2;
      const double e = std::hypot(x - wp.x, y - wp.y);
      const int df = std::abs(model.floor_spec(floor).ordinal -
                              model.floor_spec(t.floor).ordinal);
      score->errors.push_back(e);
      score->floor_right += df == 0;
      score->metric_sum += e + 15.0 * df;
    }
  }
}


// Declares the flags, read into *args (the model's, the likelihood's and the search's options
// are checked after parsing, by their IsValid).
void AddFlags(CLI::App& app, Args* args) {
  app.add_option("--data", args->data, "The ILC 2.0 data: DIR/split.tsv, DIR/SITE/FLOOR/...")
      ->type_name("DIR")
      ->capture_default_str();
  app.add_option("--site", args->site, "The site (split.tsv's first column)")
      ->capture_default_str();
  app.add_option("--mode", args->mode,
                 "test: score the test role; cv: K-fold by trace over the survey role")
      ->check(CLI::IsMember({"test", "cv"}))
      ->capture_default_str();
  app.add_option("--folds", args->folds, "--mode cv: the number of folds")
      ->transform(xins::client::WholeNumber())
      ->check(xins::client::AtLeast(1))
      ->capture_default_str();
  app.add_option("--bandwidth", args->bandwidth, "The heat map's kernel bandwidth h, m")
      ->capture_default_str();
  app.add_option("--cell", args->cell, "The heat map's cell size, m, at most 1")
      ->capture_default_str();
  app.add_option("--effective-aps", args->effective_aps,
                 "The likelihood's effective number of APs per scan (n_eff)")
      ->capture_default_str();
  app.add_option("--floor-score", args->floor_score,
                 "A floor's score in the fix search: its best cell or its log-mean-exp")
      ->check(CLI::IsMember({"max", "mean"}))
      ->capture_default_str();
  app.add_option("--beacons", args->beacons,
                 "1: iBeacon readings within 1 s of a scan join it as entries")
      ->transform(xins::client::WholeNumber())
      ->capture_default_str();
  app.add_option("--min-fp", args->min_fp, "Fingerprints an AP needs to get a heat map")
      ->transform(xins::client::WholeNumber())
      ->capture_default_str();
  app.add_option("--coarse", args->coarse, "The fix search's coarse grid step, m")
      ->capture_default_str();
  app.add_option("--max-age", args->max_age, "Scan entries older than this are dropped, ms")
      ->transform(xins::client::WholeNumber())
      ->capture_default_str();
  app.add_option("--timing", args->timing,
                 "1: also time the likelihood, Locate and LocateEachFloor (--mode test)")
      ->transform(xins::client::WholeNumber())
      ->capture_default_str();
  app.add_option("--prior-p", args->prior_p,
                 "The heat map's prior probability that an AP is heard (p0)")
      ->capture_default_str();
  app.add_option("--prior-mean", args->prior_mean, "The heat map's prior mean RSSI (m0), dBm")
      ->capture_default_str();
  app.add_option("--prior-sigma", args->prior_sigma, "The heat map's prior RSSI sigma (s0), dB")
      ->capture_default_str();
}

// One row of DIR/split.tsv for the chosen site.
struct SplitRow {
  std::string floor, trace, role;
};

// The site's floors and its survey and test traces.
struct Corpus {
  std::vector<eng::WifiFloorSpec> floors;
  std::map<std::string, int> floor_index;  // Floor name to index into floors.
  std::vector<TraceData> survey, test;
};

// Reads the site's rows of DIR/split.tsv and each floor's extent; false (after printing why)
// when either is missing (exit code 1).
bool ReadSplit(const Args& args, std::vector<SplitRow>* rows, Corpus* corpus) {
  std::ifstream split(args.data + "/split.tsv");
  if (!split) {
    std::fprintf(stderr, "cannot read %s/split.tsv\n", args.data.c_str());
    return false;
  }
  std::string line;
  std::getline(split, line);
  while (std::getline(split, line)) {
    std::stringstream ss(line);
    std::string site;
    SplitRow r;
    std::getline(ss, site, '\t');
    std::getline(ss, r.floor, '\t');
    std::getline(ss, r.trace, '\t');
    std::getline(ss, r.role, '\t');
    if (site == args.site) rows->push_back(r);
  }
  for (const SplitRow& r : *rows) {
    if (corpus->floor_index.count(r.floor)) continue;
    eng::WifiFloorSpec f;
    f.name = r.floor;
    f.ordinal = FloorOrdinal(r.floor);
    if (!ReadExtent(
            args.data + "/" + args.site + "/" + r.floor + "/floor_info.json",
            &f.width_m, &f.height_m)) {
      std::fprintf(stderr, "no extent for floor %s\n", r.floor.c_str());
      return false;
    }
    corpus->floor_index[r.floor] = static_cast<int>(corpus->floors.size());
    corpus->floors.push_back(f);
  }
  return true;
}

// Reads every row's trace into corpus->survey or corpus->test (skipping unreadable ones) and
// prints how long that took.
void ReadTraces(const Args& args, const std::vector<SplitRow>& rows, Corpus* corpus) {
  const auto t0 = std::chrono::steady_clock::now();
  for (const SplitRow& r : rows) {
    const std::string path = args.data + "/" + args.site + "/" + r.floor +
                             "/traces/" + r.trace + ".txt.gz";
    cl::ReadOptions ro;
    ro.strict = false;
    auto trace = cl::ReadTrace(path, ro);
    if (!trace.ok()) {
      std::fprintf(stderr, "%s\n",
                   std::string(trace.status().message()).c_str());
      continue;
    }
    TraceData d;
    d.id = r.trace;
    d.floor = corpus->floor_index[r.floor];
    d.waypoints = trace->waypoints;
    for (const cl::WifiScan& s : trace->wifi) {
      d.scans.push_back(ToEngineScan(s, trace->beacons, args.beacons != 0));
    }
    std::sort(d.scans.begin(), d.scans.end(),
              [](const eng::WifiScan& a, const eng::WifiScan& b) {
                return a.t_us < b.t_us;
              });
    (r.role == "survey" ? corpus->survey : corpus->test).push_back(std::move(d));
  }
  const auto t1 = std::chrono::steady_clock::now();
  std::printf("read %zu survey and %zu test traces in %.1f s\n", corpus->survey.size(),
              corpus->test.size(), std::chrono::duration<double>(t1 - t0).count());
}

// The traces' scans between their first and last waypoints as fingerprints, each at the
// position interpolated linearly in time between the waypoints around it.
std::vector<eng::Fingerprint> FingerprintsOf(const std::vector<const TraceData*>& traces) {
  std::vector<eng::Fingerprint> fps;
  for (const TraceData* t : traces) {
    const auto& w = t->waypoints;
    if (w.size() < 2) continue;
    for (const eng::WifiScan& s : t->scans) {
      const int64_t ts = s.t_us / 1000;
      if (ts < w.front().t_ms || ts > w.back().t_ms) continue;
      size_t k = 1;
      while (k + 1 < w.size() && w[k].t_ms < ts) ++k;
      const double span = static_cast<double>(w[k].t_ms - w[k - 1].t_ms);
      const double a = span > 0 ? (ts - w[k - 1].t_ms) / span : 0.0;
      eng::Fingerprint fp;
      fp.floor_index = t->floor;
      fp.x_m = w[k - 1].x + a * (w[k].x - w[k - 1].x);
      fp.y_m = w[k - 1].y + a * (w[k].y - w[k - 1].y);
      fp.position_sigma_m = 1.5;
      fp.scan = s;
      fps.push_back(std::move(fp));
    }
  }
  return fps;
}

// The heat-map model's options from the flags.
eng::WifiModelOptions ModelOptions(const Args& args) {
  eng::WifiModelOptions mo;
  mo.bandwidth_m = args.bandwidth;
  mo.cell_size_m = args.cell;
  mo.min_fingerprints_per_ap = args.min_fp;
  mo.prior_p_heard = args.prior_p;
  mo.prior_mean_dbm = args.prior_mean;
  mo.prior_sigma_db = args.prior_sigma;
  mo.max_age_ms = args.max_age;
  mo.fresh_age_ms = std::min(2000, args.max_age - 1);
  return mo;
}

// Builds *m from the traces' fingerprints, printing its size when `report`; false (after
// printing why) when the build fails.
bool BuildModel(const std::vector<eng::WifiFloorSpec>& floors, const eng::WifiModelOptions& mo,
                const std::vector<const TraceData*>& traces, eng::WifiModel* m, bool report) {
  const auto b0 = std::chrono::steady_clock::now();
  const std::vector<eng::Fingerprint> fps = FingerprintsOf(traces);
  std::string why;
  if (!eng::WifiModel::Build(floors, fps, mo, m, &why)) {
    std::fprintf(stderr, "build failed: %s\n", why.c_str());
    return false;
  }
  const auto b1 = std::chrono::steady_clock::now();
  if (report) {
    int aps = 0;
    for (int f = 0; f < m->num_floors(); ++f) aps += m->num_aps(f);
    const std::string blob = m->Serialize();
    std::printf(
        "model: fingerprints=%zu floor_aps=%d known_ids=%d cells=%zu "
        "memory=%.1f MB blob=%.1f MB build=%.2f s\n",
        fps.size(), aps, m->num_known_aps(), m->NumStoredCells(),
        m->MemoryBytes() / 1e6, blob.size() / 1e6,
        std::chrono::duration<double>(b1 - b0).count());
  }
  return true;
}

// --mode cv: K-fold by trace over the survey traces; the process's exit code.
int RunCrossValidation(const Args& args, const Corpus& corpus,
                       const eng::WifiModelOptions& mo) {
  const std::vector<TraceData>& survey = corpus.survey;
  Score score;
  for (int fold = 0; fold < args.folds; ++fold) {
    std::vector<const TraceData*> train;
    std::vector<TraceData> held;
    for (size_t k = 0; k < survey.size(); ++k) {
      if (static_cast<int>(k % args.folds) == fold) {
        held.push_back(survey[k]);
      } else {
        train.push_back(&survey[k]);
      }
    }
    eng::WifiModel m;
    if (!BuildModel(corpus.floors, mo, train, &m, fold == 0)) return 1;
    Evaluate(m, held, args, &score);
  }
  score.Print("cv(survey)");
  return 0;
}

// Times the likelihood, Locate and LocateEachFloor on the test traces' scans and prints it.
void PrintTiming(const eng::WifiModel& model, const std::vector<TraceData>& test) {
  // ns per LogProbabilityAt on real scans at particle-like positions.
  const eng::WifiLikelihood lik(&model);
  double evals = 0, sink = 0, heard = 0;
  const auto c0 = std::chrono::steady_clock::now();
  for (const TraceData& t : test) {
    for (const eng::WifiScan& s : t.scans) {
      const eng::PreparedScan p = lik.Prepare(s, t.floor, 0.0);
      heard += p.heard.size();
      for (int k = 0; k < 200; ++k) {
        const double x = 20 + (k * 37 % 180), y = 20 + (k * 53 % 170);
        sink += lik.LogProbabilityAt(p, x, y);
        ++evals;
      }
    }
  }
  const auto c1 = std::chrono::steady_clock::now();
  double scans = 0;
  for (const TraceData& t : test) scans += t.scans.size();
  std::printf(
      "likelihood: %.0f ns per particle per scan (%.0f evals, %.1f heard "
      "APs/scan in model)%s\n",
      std::chrono::duration<double, std::nano>(c1 - c0).count() / evals,
      evals, heard / std::max(1.0, scans), sink == 0.123 ? "." : "");
  // Locate time.
  const auto l0 = std::chrono::steady_clock::now();
  int n = 0;
  for (const TraceData& t : test) {
    for (size_t k = 0; k < t.scans.size() && k < 3; ++k, ++n)
      eng::Locate(lik, t.scans[k], 0.0);
  }
  const auto l1 = std::chrono::steady_clock::now();
  std::printf("locate: %.1f ms per scan (all floors)\n",
              std::chrono::duration<double, std::milli>(l1 - l0).count() /
                  std::max(1, n));
  // The filter's hypothesis search (session.cc: at start and at each recovery check), the
  // median of 5 passes over the same scans (a noisy shared machine).
  const eng::WifiLocateOptions each = eng::SessionOptions().hypothesis_search;
  size_t fixes = 0;
  std::vector<double> pass_ms;
  for (int pass = 0; pass < 5; ++pass) {
    fixes = 0;
    const auto e0 = std::chrono::steady_clock::now();
    for (const TraceData& t : test) {
      for (size_t k = 0; k < t.scans.size() && k < 3; ++k)
        fixes += eng::LocateEachFloor(lik, t.scans[k], 0.0, 0.05, each).size();
    }
    pass_ms.push_back(std::chrono::duration<double, std::milli>(
                          std::chrono::steady_clock::now() - e0).count());
  }
  std::sort(pass_ms.begin(), pass_ms.end());
  std::printf("locate each floor: %.2f ms per scan (%.2f floors per scan)\n",
              pass_ms[2] / std::max(1, n), static_cast<double>(fixes) / std::max(1, n));
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  xins::client::ToolApp app{"WiFi-only evaluation of the engine's heat-map model (engine/x) on ILC 2.0 data.",
               "xins-wifi-eval"};
  app.footer(
      "The model is built from the survey role of DIR/split.tsv (each scan placed linearly in\n"
      "time between the waypoints around it). Each waypoint of the scored traces is located\n"
      "from the newest scan at or before it; the result is the mean / median / p75 error, the\n"
      "floor accuracy and the ILC metric (error + 15 * floor difference).");
  Args args;
  AddFlags(app, &args);
  if (auto code = cl::ParseCommandLine(app, argc, argv)) return *code;
  std::string why;
  if (!ModelOptions(args).IsValid(&why) || !LikelihoodOptions(args).IsValid(&why) ||
      !LocateOptions(args).IsValid(&why)) {
    return cl::UsageError(app, why);
  }
  // Split and floors.
  std::vector<SplitRow> rows;
  Corpus corpus;
  if (!ReadSplit(args, &rows, &corpus)) return 1;
  // Traces.
  ReadTraces(args, rows, &corpus);

  const eng::WifiModelOptions mo = ModelOptions(args);
  if (args.mode == "cv") return RunCrossValidation(args, corpus, mo);

  std::vector<const TraceData*> train;
  for (const TraceData& t : corpus.survey) train.push_back(&t);
  eng::WifiModel model;
  if (!BuildModel(corpus.floors, mo, train, &model, true)) return 1;
  if (args.timing) PrintTiming(model, corpus.test);
  Score score;
  Evaluate(model, corpus.test, args, &score);
  score.Print("test");
  return 0;
}
