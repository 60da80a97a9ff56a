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
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "xins/client/cli.h"
#include "xins/client/sim_experiment.h"
#include "xins/client/svg_plot.h"

namespace {

namespace xc = xins::client;
namespace xs = xins::sim;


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
  std::vector<std::string> filter;  // each --filter, in order
  std::string runs = "hand-cw,hand-ccw,swing-cw,swing-ccw,pocket-cw,pocket-ccw";
};

using FilterOptions = xins::engine::ParticleFilterOptions;

// What --filter NAME=VALUE can set: ablations of ParticleFilterOptions.
struct FilterOption {
  const char* name;
  void (*set)(double value, FilterOptions* f);
};
const FilterOption kFilterOptions[] = {
    {"initial_scale_sigma", [](double x, FilterOptions* f) { f->initial_scale_sigma = x; }},
    {"sigma_scale", [](double x, FilterOptions* f) { f->sigma_scale = x; }},
    {"sigma_length_frac", [](double x, FilterOptions* f) { f->sigma_length_frac = x; }},
    {"sigma_heading_rad", [](double x, FilterOptions* f) { f->sigma_heading_rad = x; }},
    {"sigma_offset_rad", [](double x, FilterOptions* f) { f->sigma_offset_rad = x; }},
    {"vem_kappa", [](double x, FilterOptions* f) { f->vem_kappa = x; }},
    {"max_particles", [](double x, FilterOptions* f) { f->max_particles = static_cast<int>(x); }},
    {"min_particles", [](double x, FilterOptions* f) { f->min_particles = static_cast<int>(x); }},
    {"mode_if_mean_unwalkable",
     [](double x, FilterOptions* f) { f->mode_if_mean_unwalkable = x != 0; }},
};

// Applies one --filter NAME=VALUE[,NAME=VALUE...] to *f; why it cannot, or "".
std::string ApplyFilter(const std::string& v, FilterOptions* f) {
  for (const std::string& kv : Split(v)) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos) return "needs NAME=VALUE, not " + kv;
    const std::string k = kv.substr(0, eq);
    double x = 0;
    if (!absl::SimpleAtod(kv.substr(eq + 1), &x)) return kv + ": the value must be a number";
    const FilterOption* option = nullptr;
    for (const FilterOption& o : kFilterOptions) {
      if (k == o.name) option = &o;
    }
    if (option == nullptr) return "unknown filter option " + k;
    option->set(x, f);
  }
  return "";
}

// The help's footer: what --runs and --filter take.
std::string Footer() {
  std::string names = "  ";
  size_t column = names.size();
  for (const FilterOption& o : kFilterOptions) {
    const size_t n = std::strlen(o.name);
    if (column > 2) {
      const bool wrap = column + 2 + n > 92;
      names += wrap ? ",\n  " : ", ";
      column = wrap ? 2 : column + 2;
    }
    names += o.name;
    column += n;
  }
  return "A run is PLACEMENT-DIRECTION: hand, swing or pocket; cw or ccw (e.g. swing-ccw).\n"
         "--filter NAME=VALUE sets one of the filter's options (engine::ParticleFilterOptions;\n"
         "mode_if_mean_unwalkable: 0 or 1), each NAME one of:\n" +
         names + "\n";
}

// The run named PLACEMENT-DIRECTION into *o; false when the name is not one.
bool ParseRun(const std::string& name, xc::SimRunOptions* o) {
  const size_t dash = name.find('-');
  return dash != std::string::npos && xs::ParsePlacement(name.substr(0, dash), &o->placement) &&
         xs::ParseDirection(name.substr(dash + 1), &o->direction);
}

// Declares the flags, read into *flags.
void AddFlags(CLI::App& app, Flags* flags) {
  xc::SimRunOptions& base = flags->base;
  app.footer(Footer());
  app.add_option("--out", flags->out_dir,
                 "Write DIR/results.json and per run DIR/RUN.tracks.json and DIR/RUN.svg")
      ->type_name("DIR");
  app.add_option("--seed", base.seed, "Walk, device and sensor seed (xins-sim walk --seed)")
      ->transform(xins::client::WholeNumber(false))
      ->capture_default_str();
  app.add_option("--laps", base.laps, "Laps of the block per walk")
      ->transform(xins::client::WholeNumber(true))
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  app.add_option("--filter-seed", base.filter_seed, "The particle filter's seed")
      ->transform(xins::client::WholeNumber(false))
      ->capture_default_str();
  app.add_option("--runs", flags->runs, "The runs, comma-separated, in order (see below)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            xc::SimRunOptions o;
            for (const std::string& name : Split(text)) {
              if (!ParseRun(name, &o)) {
                return "bad run " + name + " (placement-direction, e.g. swing-ccw)";
              }
            }
            return "";
          },
          ""))
      ->capture_default_str();
  app.add_option("--filter", flags->filter,
                 "Filter ablations NAME=VALUE[,...], may be repeated (see below)")
      ->type_name("NAME=VALUE")
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
      ->allow_extra_args(false)
      ->check(CLI::Validator(
          [](std::string& text) {
            FilterOptions scratch;
            return ApplyFilter(text, &scratch);
          },
          ""));
}

// Turns each run name into its options (the flags are checked).
std::vector<std::pair<std::string, xc::SimRunOptions>> PlanRuns(const Flags& flags) {
  std::vector<std::pair<std::string, xc::SimRunOptions>> planned;
  for (const std::string& name : Split(flags.runs)) {
    xc::SimRunOptions o = flags.base;
    ParseRun(name, &o);
    planned.emplace_back(name, o);
  }
  return planned;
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
  xins::client::ToolApp app{
      "The paper's localisation experiment in simulation (XINS Fig. 8), in-process: one "
      "table row per run.",
      "xins-sim-experiment"};
  Flags flags;
  AddFlags(app, &flags);
  if (auto code = xc::ParseCommandLine(app, argc, argv)) return *code;
  for (const std::string& f : flags.filter) ApplyFilter(f, &flags.base.filter);  // checked
  const std::string& out_dir = flags.out_dir;
  const xc::SimRunOptions& base = flags.base;
  const std::vector<std::pair<std::string, xc::SimRunOptions>> planned = PlanRuns(flags);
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
