// xins-sim-experiment: the paper's localisation experiment in simulation
// (XINS "Evaluation of Localization using XINS", Fig. 8; client/sim_experiment.h).
//
//   xins-sim-experiment [--out DIR] [--seed N] [--laps K] [--runs LIST]
//                       [--filter-seed N] [--filter NAME=VALUE,...]
//
// For each run (placement-direction, default all six: hand-cw hand-ccw
// swing-cw swing-ccw pocket-cw pocket-ccw) it simulates the walk, streams it
// through an in-process SessionEngine in `full` mode and in `pdr_only` mode
// (without walls: INS-only; with walls: as xinsd runs pdr_only), and prints
// one table row: RMS / mean / max error against the truth, the waypoint
// mean, and the INS against the truth (steps, step length, attitude and VEM
// heading errors). With --out DIR it writes DIR/results.json and, per run,
// DIR/<placement>-<direction>.tracks.json (truth, INS-only and filter
// tracks) and DIR/<placement>-<direction>.svg (client/svg_plot.h: floor plan,
// truth, INS-only, the filter, and the filter from the true start).
// Exit codes: 0 ok, 1 failure, 2 usage.
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "xins/client/sim_experiment.h"
#include "xins/client/svg_plot.h"

namespace {

namespace xc = xins::client;
namespace xs = xins::sim;

constexpr char kUsage[] =
    "usage: xins-sim-experiment [--out DIR] [--seed N] [--laps K] [--filter-seed N]\n"
    "                           [--runs hand-cw,hand-ccw,swing-cw,swing-ccw,pocket-cw,"
    "pocket-ccw]\n"
    "                           [--filter NAME=VALUE,...]  (ParticleFilterOptions: "
    "initial_scale_sigma,\n"
    "                           sigma_scale, sigma_length_frac, sigma_heading_rad, "
    "sigma_offset_rad,\n"
    "                           vem_kappa, max_particles, min_particles, "
    "mode_if_mean_unwalkable)\n";

int Usage(const std::string& why = "") {
  if (!why.empty()) std::fprintf(stderr, "xins-sim-experiment: %s\n", why.c_str());
  std::fputs(kUsage, stderr);
  return 2;
}

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

nlohmann::json ModeJson(const xc::ModeResult& m) {
  return {{"rms_m", m.rms_m},
          {"mean_m", m.mean_m},
          {"max_m", m.max_m},
          {"waypoint_mean_m", m.waypoint_mean_m},
          {"final_error_m", m.final_error_m},
          {"estimates", m.estimates_scored},
          {"steps", m.steps_detected},
          {"walker_scale", m.walker_scale},
          {"walker_scale_steps", m.walker_scale_steps}};
}

nlohmann::json TrackJson(const std::vector<xc::TrackPoint>& track) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : track) a.push_back({p.t_us / 1000, p.xy.x(), p.xy.y()});
  return a;
}

bool WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  return static_cast<bool>(out);
}

// DIR/<run>.svg: the floor plan, truth, INS-only and the filter (the paper's
// Fig. 8: grey rectangle, red INS-only, blue particle filter).
bool WritePlot(const std::string& path, const xc::SimExperimentVenue& venue,
               const xc::SimRunResult& run, const std::string& name) {
  const xs::VenueFloor& f = venue.sim.floors[0];
  xc::PlotFloor floor;
  floor.name = f.name;
  auto ring = [](const xs::Polygon& poly) {
    xc::PlotPolyline out;
    for (const auto& v : poly) out.push_back(v);
    return out;
  };
  floor.outline.push_back(ring(f.outline));
  for (const auto& o : f.obstacles) floor.obstacles.push_back(ring(o));
  if (!f.stairs.empty()) floor.landmarks.push_back(ring(f.stairs));
  auto track = [](const std::vector<xc::TrackPoint>& t) {
    xc::PlotPolyline out;
    for (const auto& p : t) out.push_back(p.xy);
    return out;
  };
  xc::PlotPolyline truth;
  for (const auto& m : run.truth.samples) truth.push_back(m.position.head<2>());
  char title[200];
  std::snprintf(title, sizeof(title),
                "%s, seed %llu: RMS full %.2f m, full from the start %.2f m (returning walker "
                "%.2f m), INS-only %.2f m",
                name.c_str(), static_cast<unsigned long long>(run.options.seed),
                run.full.rms_m, run.full_known_start.rms_m, run.returning_known_start.rms_m,
                run.ins_only.rms_m);
  xc::SvgPlotOptions options;
  options.pixels_per_m = 24.0;
  options.title = title;
  xc::SvgPlot plot(options);
  plot.AddFloor(floor);
  xc::PathStyle thick;
  thick.width_px = 2.5;
  plot.AddPath("truth", "#2a9d8f", truth, thick);
  plot.AddPath("INS-only (pdr_only, no walls)", "#e63946", track(run.ins_only.estimates));
  plot.AddPath("filter (full)", "#1d3557", track(run.full.estimates));
  xc::PathStyle dashed;
  dashed.dashed = true;
  plot.AddPath("filter (full, from the start)", "#8d99ae", track(run.full_known_start.estimates),
               dashed);
  plot.AddPath("filter (full, from the start, returning walker)", "#f4a261",
               track(run.returning_known_start.estimates), dashed);
  const absl::Status st = plot.Write(path);
  if (!st.ok()) {
    std::fprintf(stderr, "xins-sim-experiment: %s\n", std::string(st.message()).c_str());
    return false;
  }
  return true;
}

// The command line's settings.
struct Flags {
  std::string out_dir;
  xc::SimRunOptions base;
  std::vector<std::string> runs = {"hand-cw",  "hand-ccw",  "swing-cw",
                                   "swing-ccw", "pocket-cw", "pocket-ccw"};
};

// Applies --filter NAME=VALUE[,...] to f; an exit code if the value is bad.
std::optional<int> ParseFilterFlag(const std::string& v, xins::engine::ParticleFilterOptions* f) {
  // Ablations: NAME=VALUE[,NAME=VALUE...] of ParticleFilterOptions.
  for (const std::string& kv : Split(v)) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos) return Usage("--filter needs NAME=VALUE");
    const std::string k = kv.substr(0, eq);
    double x = 0;
    if (!absl::SimpleAtod(kv.substr(eq + 1), &x)) {
      return Usage("--filter " + kv + ": the value must be a number");
    }
    if (k == "initial_scale_sigma") f->initial_scale_sigma = x;
    else if (k == "sigma_scale") f->sigma_scale = x;
    else if (k == "sigma_length_frac") f->sigma_length_frac = x;
    else if (k == "sigma_heading_rad") f->sigma_heading_rad = x;
    else if (k == "sigma_offset_rad") f->sigma_offset_rad = x;
    else if (k == "vem_kappa") f->vem_kappa = x;
    else if (k == "max_particles") f->max_particles = static_cast<int>(x);
    else if (k == "min_particles") f->min_particles = static_cast<int>(x);
    else if (k == "mode_if_mean_unwalkable") f->mode_if_mean_unwalkable = x != 0;
    else return Usage("unknown filter option " + k);
  }
  return std::nullopt;
}

// Parses argv into flags; an exit code if the program should stop (--help, bad usage).
std::optional<int> ParseFlags(int argc, char** argv, Flags* flags) {
  xc::SimRunOptions& base = flags->base;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (i + 1 >= argc) return Usage("missing value for " + a);
    const std::string v = argv[++i];
    if (a == "--out") {
      flags->out_dir = v;
    } else if (a == "--seed") {
      if (!absl::SimpleAtoi(v, &base.seed)) return Usage("--seed must be a number >= 0");
    } else if (a == "--filter-seed") {
      if (!absl::SimpleAtoi(v, &base.filter_seed)) {
        return Usage("--filter-seed must be a number >= 0");
      }
    } else if (a == "--laps") {
      if (!absl::SimpleAtoi(v, &base.laps) || base.laps < 1 || base.laps > 20) {
        return Usage("--laps must be in [1, 20]");
      }
    } else if (a == "--filter") {
      if (const std::optional<int> rc = ParseFilterFlag(v, &base.filter)) return rc;
    } else if (a == "--runs") {
      flags->runs = Split(v);
    } else {
      return Usage("unknown flag " + a);
    }
  }
  return std::nullopt;
}

// Turns each run name into its options (all checked before any runs); an exit code if one is bad.
std::optional<int> PlanRuns(const Flags& flags,
                            std::vector<std::pair<std::string, xc::SimRunOptions>>* planned) {
  for (const std::string& name : flags.runs) {
    const size_t dash = name.find('-');
    xc::SimRunOptions o = flags.base;
    if (dash == std::string::npos || !xs::ParsePlacement(name.substr(0, dash), &o.placement) ||
        !xs::ParseDirection(name.substr(dash + 1), &o.direction)) {
      return Usage("bad run " + name + " (placement-direction, e.g. swing-ccw)");
    }
    planned->emplace_back(name, o);
  }
  return std::nullopt;
}

// Prints the results table's header line.
void PrintTableHeader() {
  std::printf("%-11s %8s %8s %8s %8s | %8s | %8s %8s %6s | %8s %8s | %8s | %6s %6s %6s %7s %7s "
              "%6s %6s\n",
              "run", "full rms", "mean", "max", "wp mean", "start rms", "ret rms", "ret strt",
              "scale", "ins rms", "ins max", "pdr+map",
              "steps", "truth", "len", "att mu", "att rms", "vem", "phase");
}

// Prints one run's table row and flushes stdout.
void PrintTableRow(const std::string& name, const xc::SimRunResult& r) {
  std::printf(
      "%-11s %8.2f %8.2f %8.2f %8.2f | %8.2f | %8.2f %8.2f %6.3f | %8.2f %8.2f | %8.2f | %6d %6d "
      "%6.3f %7.1f %7.1f %6.1f %6.2f\n",
      name.c_str(), r.full.rms_m, r.full.mean_m, r.full.max_m, r.full.waypoint_mean_m,
      r.full_known_start.rms_m, r.returning_full.rms_m, r.returning_known_start.rms_m,
      r.earlier.walker_scale, r.ins_only.rms_m, r.ins_only.max_m, r.pdr_map.rms_m,
      r.ins.detected_steps,
      r.ins.truth_steps, r.ins.mean_step_length_m / std::max(1e-9, r.ins.truth_mean_step_m),
      r.ins.attitude_mean_deg, r.ins.attitude_rms_deg, r.ins.vem_axis_rms_deg,
      r.ins.step_phase);
  std::fflush(stdout);
}

// One run's entry of results.json.
nlohmann::json RunJson(const std::string& name, const xc::SimRunOptions& o,
                       const xc::SimRunResult& r) {
  return {{"run", name},
          {"placement", xs::PlacementName(o.placement)},
          {"direction", xs::DirectionName(o.direction)},
          {"full", ModeJson(r.full)},
          {"full_known_start", ModeJson(r.full_known_start)},
          {"earlier_session", ModeJson(r.earlier)},
          {"returning_full", ModeJson(r.returning_full)},
          {"returning_full_known_start", ModeJson(r.returning_known_start)},
          {"ins_only", ModeJson(r.ins_only)},
          {"pdr_only_walls", ModeJson(r.pdr_map)},
          {"ins",
           {{"detected_steps", r.ins.detected_steps},
            {"truth_steps", r.ins.truth_steps},
            {"truth_mean_step_m", r.ins.truth_mean_step_m},
            {"mean_step_length_m", r.ins.mean_step_length_m},
            {"attitude_mean_deg", r.ins.attitude_mean_deg},
            {"attitude_rms_deg", r.ins.attitude_rms_deg},
            {"vem_axis_rms_deg", r.ins.vem_axis_rms_deg},
            {"vem_valid_fraction", r.ins.vem_valid_fraction},
            {"vem_mean_linearity", r.ins.vem_mean_linearity},
            {"step_phase", r.ins.step_phase}}}};
}

// Writes DIR/<run>.tracks.json and DIR/<run>.svg; false if either fails.
bool WriteRunFiles(const std::string& out_dir, const std::string& name,
                   const xc::SimExperimentVenue& venue, const xc::SimRunResult& r) {
  std::vector<xc::TrackPoint> truth;
  for (size_t k = 0; k < r.truth.samples.size(); k += 10) {
    truth.push_back({r.truth.samples[k].t_us, r.truth.samples[k].position.head<2>()});
  }
  const nlohmann::json tracks = {{"run", name},
                                 {"truth", TrackJson(truth)},
                                 {"ins_only", TrackJson(r.ins_only.estimates)},
                                 {"pdr_only_walls", TrackJson(r.pdr_map.estimates)},
                                 {"full", TrackJson(r.full.estimates)},
                                 {"full_known_start", TrackJson(r.full_known_start.estimates)},
                                 {"returning_full", TrackJson(r.returning_full.estimates)},
                                 {"returning_full_known_start",
                                  TrackJson(r.returning_known_start.estimates)}};
  const std::string base_path = out_dir + "/" + name;
  if (!WriteText(base_path + ".tracks.json", tracks.dump() + "\n")) return false;
  if (!WritePlot(base_path + ".svg", venue, r, name)) return false;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  if (const std::optional<int> rc = ParseFlags(argc, argv, &flags)) return *rc;
  const std::string& out_dir = flags.out_dir;
  const xc::SimRunOptions& base = flags.base;
  std::vector<std::pair<std::string, xc::SimRunOptions>> planned;
  if (const std::optional<int> rc = PlanRuns(flags, &planned)) return *rc;
  if (!out_dir.empty() && ::mkdir(out_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "xins-sim-experiment: mkdir %s: %s\n", out_dir.c_str(),
                 std::strerror(errno));
    return 1;
  }
  auto venue = xc::BuildSimExperimentVenue({});
  if (!venue.ok()) {
    std::fprintf(stderr, "xins-sim-experiment: venue: %s\n",
                 std::string(venue.status().message()).c_str());
    return 1;
  }
  nlohmann::json results = {{"seed", base.seed},
                            {"filter_seed", base.filter_seed},
                            {"laps", base.laps},
                            {"survey_fingerprints", venue->fingerprints},
                            {"runs", nlohmann::json::array()}};
  PrintTableHeader();
  for (const auto& [name, o] : planned) {
    const xc::SimRunResult r = xc::RunSimExperiment(*venue, o);
    PrintTableRow(name, r);
    results["runs"].push_back(RunJson(name, o, r));
    if (!out_dir.empty() && !WriteRunFiles(out_dir, name, *venue, r)) return 1;
  }
  if (!out_dir.empty() && !WriteText(out_dir + "/results.json", results.dump(2) + "\n")) return 1;
  return 0;
}
