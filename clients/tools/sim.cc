// xins-sim: the synthetic venue and walker (xins/sim/*.h), written as ILC 2.0
// files.
//
//   xins-sim venue OUTDIR
//       OUTDIR/F1/geojson_map.json, OUTDIR/F1/floor_info.json (and F2...),
//       the layout of ../shared/data/ilc20/site2 (xins-survey import-ilc),
//       plus OUTDIR/FLOOR/wifi_aps.json (the simulated APs; an extra).
//   xins-sim walk [--seed N] [--placement hand|swing|pocket] [--direction
//   cw|ccw]
//       [--laps K] [--stairs] [--step-length M] [--cadence HZ]
//       [--device-seed N] --out TRACE.txt[.gz] [--truth TRUTH.jsonl]
//       One walk round the 5.35 m x 13.35 m block (XINS "Evaluation of
//       Localization"), optionally up the stairs and one lap on F2.
//   xins-sim walk --static-sets N [--seed N] [--hold S] [--device-seed N]
//       --out TRACE [--truth TRUTH.jsonl]
//       A calibration recording: the phone put down in N random orientations
//       (hold S..S+4 s each, default 8) with motion in between; --hold 9600
//       --static-sets 1 gives a 160-minute static recording (xins-calib allan).
// The device errors (accelerometer bias/scale etc.) are drawn from
// --device-seed (default: the seed) and written to the truth header.
// Exit codes: 0 ok, 1 failure, 2 usage.
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "absl/strings/numbers.h"
#include "xins/client/cli.h"
#include "xins/client/ilc_trace.h"
#include "xins/sim/ilc_export.h"
#include "xins/sim/motion.h"
#include "xins/sim/sensors.h"
#include "xins/sim/venue.h"

namespace {


bool MakeDir(const std::string& path) {
  if (::mkdir(path.c_str(), 0755) == 0 || errno == EEXIST) return true;
  std::fprintf(stderr, "xins-sim: mkdir %s: %s\n", path.c_str(),
               std::strerror(errno));
  return false;
}

bool WriteFile(const std::string& path, const std::string& text) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) {
    std::fprintf(stderr, "xins-sim: %s: %s\n", path.c_str(),
                 std::strerror(errno));
    return false;
  }
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  return std::fclose(f) == 0 && ok;
}

int RunVenue(const std::string& out) {
  const xins::sim::Venue venue = xins::sim::MakeRectangleVenue();
  if (!MakeDir(out)) return 1;
  for (size_t f = 0; f < venue.floors.size(); ++f) {
    const std::string dir = out + "/" + venue.floors[f].name;
    if (!MakeDir(dir) || !MakeDir(dir + "/traces")) return 1;
    if (!WriteFile(dir + "/geojson_map.json",
                   xins::sim::FloorGeoJson(venue, f)) ||
        !WriteFile(dir + "/floor_info.json", xins::sim::FloorInfoJson(venue)) ||
        !WriteFile(dir + "/wifi_aps.json", xins::sim::FloorApsJson(venue, f))) {
      return 1;
    }
  }
  std::printf(
      "{\"venue\": \"%s\", \"floors\": %zu, \"width_m\": %.3f, \"height_m\": "
      "%.3f, "
      "\"aps\": %zu, \"out\": \"%s\"}\n",
      venue.options.site_id.c_str(), venue.floors.size(), venue.width_m,
      venue.height_m, venue.aps.size(), out.c_str());
  return 0;
}

// The walk subcommand's flags.
struct WalkFlags {
  xins::sim::WalkOptions walk;
  uint64_t seed = 1, device_seed = 0;
  std::string placement = xins::sim::PlacementName(walk.placement);
  std::string direction = xins::sim::DirectionName(walk.direction);
  int static_sets = 0;
  double hold = 8.0;
  std::string out, truth_path;
  const CLI::Option* device_seed_flag = nullptr;  // given or not
};

// Declares `walk` and its flags, read into *f.
CLI::App* AddWalkCommand(CLI::App& app, WalkFlags* f) {
  CLI::App* walk = app.add_subcommand(
      "walk", "One simulated walk, or a calibration recording, as an ILC 2.0 trace.");
  walk->footer(
      "A walk: --laps rounds of the 5.35 m x 13.35 m block (XINS \"Evaluation of Localization\"),\n"
      "then with --stairs up the stairs and one lap on F2. With --static-sets N instead: the\n"
      "phone put down in N random orientations, held S..S+4 s each (--hold S), with motion in\n"
      "between; --static-sets 1 --hold 9600 is a 160-minute static recording (xins-calib allan).\n"
      "Prints one JSON line (out, samples, wifi_scans, waypoints, duration_s).");
  walk->add_option("--seed", f->seed, "Walker, sensor noise and device seed")
      ->transform(xins::client::WholeNumber(false))
      ->capture_default_str();
  walk->add_option("--device-seed", f->device_seed,
                   "Seed of the device errors, accelerometer bias etc. (default: --seed)")
      ->transform(xins::client::WholeNumber(false));
  f->device_seed_flag = walk->get_option("--device-seed");
  walk->add_option("--placement", f->placement, "Where the phone is carried")
      ->check(CLI::IsMember({"hand", "swing", "pocket"}))
      ->capture_default_str();
  walk->add_option("--direction", f->direction, "Round the block clockwise or counterclockwise")
      ->check(CLI::IsMember({"cw", "ccw"}))
      ->capture_default_str();
  walk->add_option("--laps", f->walk.laps, "Laps of the block, 0 to 1000 (0: only with --stairs)")
      ->transform(xins::client::WholeNumber(true))
      ->capture_default_str();
  walk->add_flag("--stairs", f->walk.stairs, "After the laps, up the stairs and one lap on F2");
  walk->add_option("--step-length", f->walk.step_length_m,
                   "Step length, m, 0.2 to 1.5 (default 0: drawn in [0.55, 0.75])");
  walk->add_option("--cadence", f->walk.cadence_hz,
                   "Steps per second, Hz, 0.5 to 3.5 (default 0: drawn in [1.6, 2.1])");
  walk->add_option("--static-sets", f->static_sets,
                   "A calibration recording of N static sets instead of a walk")
      ->transform(xins::client::WholeNumber(true))
      ->check(xins::client::AtLeast(1));
  walk->add_option("--hold", f->hold,
                   "With --static-sets: hold each set S to S+4 s (S alone from 100 s), s")
      ->check(xins::client::GreaterThan(0))
      ->capture_default_str();
  walk->add_option("--out", f->out, "The ILC 2.0 trace to write (.txt or .txt.gz)")->required();
  walk->add_option("--truth", f->truth_path, "Also write the truth as JSON lines here");
  return walk;
}

// Simulates what the walk flags ask for and writes it; the exit code (2: an option out of range,
// as WalkOptions / StaticSetOptions::IsValid say).
int Walk(const WalkFlags& f, const CLI::App& command) {
  xins::sim::WalkOptions walk = f.walk;
  xins::sim::StaticSetOptions sets;
  const uint64_t seed = f.seed;
  const std::string& out = f.out;
  const std::string& truth_path = f.truth_path;
  xins::sim::ParsePlacement(f.placement, &walk.placement);  // checked by the flag
  xins::sim::ParseDirection(f.direction, &walk.direction);
  const uint64_t device_seed = f.device_seed_flag->count() > 0 ? f.device_seed : seed;
  const xins::sim::DeviceErrors device = xins::sim::RandomDevice(device_seed);
  xins::sim::SensorOptions sensors;
  sensors.seed = seed;
  std::string why;

  xins::sim::SimRecording rec;
  std::string truth_text;
  if (f.static_sets > 0) {
    sets.seed = seed;
    sets.num_sets = f.static_sets;
    sets.hold_min_s = f.hold;
    sets.hold_max_s = f.hold < 100 ? f.hold + 4.0 : f.hold;
    if (!sets.IsValid(&why)) return xins::client::UsageError(command, why);
    const xins::sim::StaticSetTruth truth = xins::sim::SimulateStaticSets(sets);
    rec =
        xins::sim::SimulateSensors(nullptr, truth.samples, {}, device, sensors);
    rec.site_id = "xins-sim-calibration";
    if (!truth_path.empty())
      truth_text = xins::sim::StaticTruthJsonl(truth, device, sensors);
  } else {
    walk.seed = seed;
    if (!walk.IsValid(&why)) return xins::client::UsageError(command, why);
    const xins::sim::Venue venue = xins::sim::MakeRectangleVenue();
    const xins::sim::WalkTruth truth = xins::sim::SimulateWalk(venue, walk);
    rec = xins::sim::SimulateSensors(&venue, truth.samples, truth.waypoints,
                                     device, sensors);
    if (!truth_path.empty()) {
      truth_text = xins::sim::WalkTruthJsonl(venue, truth, device, sensors);
    }
  }
  const xins::client::Trace trace = xins::sim::ToIlcTrace(rec);
  if (absl::Status st = xins::client::WriteTrace(trace, out); !st.ok()) {
    std::fprintf(stderr, "xins-sim: %s\n", std::string(st.message()).c_str());
    return 1;
  }
  if (!truth_path.empty() && !WriteFile(truth_path, truth_text)) return 1;
  std::printf(
      "{\"out\": \"%s\", \"samples\": %zu, \"wifi_scans\": %zu, \"waypoints\": "
      "%zu, "
      "\"duration_s\": %.2f}\n",
      out.c_str(), rec.accel_raw.size(), rec.wifi.size(), rec.waypoints.size(),
      1e-6 * static_cast<double>(rec.end_us - rec.start_us));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  xins::client::ToolApp app{"The synthetic venue and walker (xins/sim), written as ILC 2.0 files.", "xins-sim"};
  app.require_subcommand(1);

  std::string venue_dir;
  CLI::App* venue =
      app.add_subcommand("venue", "Write the simulated venue as ILC 2.0 floors; one JSON line.");
  venue->footer(
      "OUTDIR/FLOOR/geojson_map.json and floor_info.json for F1 and F2 (the layout xins-survey\n"
      "import-ilc reads), OUTDIR/FLOOR/traces/, and OUTDIR/FLOOR/wifi_aps.json (the simulated\n"
      "APs; an extra).");
  venue->add_option("OUTDIR", venue_dir, "The directory to write (made if missing)")->required();

  WalkFlags walk_flags;
  CLI::App* walk = AddWalkCommand(app, &walk_flags);

  if (auto code = xins::client::ParseCommandLine(app, argc, argv)) return *code;
  if (venue->parsed()) return RunVenue(venue_dir);
  return Walk(walk_flags, *walk);
}
