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
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "xins/client/ilc_trace.h"
#include "xins/sim/ilc_export.h"
#include "xins/sim/motion.h"
#include "xins/sim/sensors.h"
#include "xins/sim/venue.h"

namespace {

constexpr char kUsage[] =
    "usage: xins-sim venue OUTDIR\n"
    "       xins-sim walk [--seed N] [--placement hand|swing|pocket] "
    "[--direction cw|ccw]\n"
    "                     [--laps K] [--stairs] [--step-length M] [--cadence "
    "HZ]\n"
    "                     [--device-seed N] --out TRACE.txt[.gz] [--truth "
    "TRUTH.jsonl]\n"
    "       xins-sim walk --static-sets N [--hold S] [--seed N] [--device-seed "
    "N]\n"
    "                     --out TRACE.txt[.gz] [--truth TRUTH.jsonl]\n";

int Usage(const std::string& why = "") {
  if (!why.empty()) std::fprintf(stderr, "xins-sim: %s\n", why.c_str());
  std::fputs(kUsage, stderr);
  return 2;
}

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

int RunVenue(const std::vector<std::string>& args) {
  if (args.size() != 1) return Usage("venue takes OUTDIR");
  const xins::sim::Venue venue = xins::sim::MakeRectangleVenue();
  const std::string out = args[0];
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

bool ParseU64(const std::string& s, uint64_t* v) {
  char* end = nullptr;
  errno = 0;
  *v = std::strtoull(s.c_str(), &end, 10);
  return errno == 0 && end != s.c_str() && *end == '\0';
}
bool ParseD(const std::string& s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0';
}

int Walk(const std::vector<std::string>& args) {
  xins::sim::WalkOptions walk;
  xins::sim::StaticSetOptions sets;
  uint64_t seed = 1, device_seed = 0;
  bool have_device_seed = false;
  int static_sets = 0;
  double hold = 8.0;
  std::string out, truth_path;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](std::string* v) {
      if (i + 1 >= args.size()) return false;
      *v = args[++i];
      return true;
    };
    std::string v;
    double d = 0;
    uint64_t u = 0;
    if (a == "--stairs") {
      walk.stairs = true;
    } else if (!value(&v)) {
      return Usage("unknown flag or missing value: " + a);
    } else if (a == "--seed") {
      if (!ParseU64(v, &seed)) return Usage("--seed needs an integer");
    } else if (a == "--device-seed") {
      if (!ParseU64(v, &device_seed))
        return Usage("--device-seed needs an integer");
      have_device_seed = true;
    } else if (a == "--placement") {
      if (!xins::sim::ParsePlacement(v, &walk.placement))
        return Usage("bad --placement " + v);
    } else if (a == "--direction") {
      if (!xins::sim::ParseDirection(v, &walk.direction))
        return Usage("bad --direction " + v);
    } else if (a == "--laps") {
      if (!ParseU64(v, &u)) return Usage("--laps needs an integer");
      walk.laps = static_cast<int>(u);
    } else if (a == "--step-length") {
      if (!ParseD(v, &walk.step_length_m))
        return Usage("--step-length needs metres");
    } else if (a == "--cadence") {
      if (!ParseD(v, &walk.cadence_hz)) return Usage("--cadence needs Hz");
    } else if (a == "--static-sets") {
      if (!ParseU64(v, &u) || u < 1)
        return Usage("--static-sets needs an integer >= 1");
      static_sets = static_cast<int>(u);
    } else if (a == "--hold") {
      if (!ParseD(v, &d) || d <= 0) return Usage("--hold needs seconds > 0");
      hold = d;
    } else if (a == "--out") {
      out = v;
    } else if (a == "--truth") {
      truth_path = v;
    } else {
      return Usage("unknown flag " + a);
    }
  }
  if (out.empty()) return Usage("--out is required");
  if (!have_device_seed) device_seed = seed;
  const xins::sim::DeviceErrors device = xins::sim::RandomDevice(device_seed);
  xins::sim::SensorOptions sensors;
  sensors.seed = seed;
  std::string why;

  xins::sim::SimRecording rec;
  std::string truth_text;
  if (static_sets > 0) {
    sets.seed = seed;
    sets.num_sets = static_sets;
    sets.hold_min_s = hold;
    sets.hold_max_s = hold < 100 ? hold + 4.0 : hold;
    if (!sets.IsValid(&why)) return Usage(why);
    const xins::sim::StaticSetTruth truth = xins::sim::SimulateStaticSets(sets);
    rec =
        xins::sim::SimulateSensors(nullptr, truth.samples, {}, device, sensors);
    rec.site_id = "xins-sim-calibration";
    if (!truth_path.empty())
      truth_text = xins::sim::StaticTruthJsonl(truth, device, sensors);
  } else {
    walk.seed = seed;
    if (!walk.IsValid(&why)) return Usage(why);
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
  if (argc < 2) return Usage();
  const std::string cmd = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  if (cmd == "venue") return RunVenue(args);
  if (cmd == "walk") return Walk(args);
  if (cmd == "-h" || cmd == "--help") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  return Usage("unknown command " + cmd);
}
