// xins-calib: accelerometer calibration from a recorded trace (XINS
// "Accelerometer Calibration"; the logic is xins/sim/calib_report.h).
//
//   xins-calib accel TRACE [--window S] [--allan STATIC_TRACE]
//       Reads TYPE_ACCELEROMETER_UNCALIBRATED lines (else TYPE_ACCELEROMETER)
//       and prints ONE JSON object: "bias" [3], "scale" [3] with
//       a_c = S (a_raw - b) (eq. 1), "static_windows" (calibration sets
//       used), "window_s" (the averaging window: --window, else the Allan
//       choice on STATIC_TRACE, else on the trace's longest static segment
//       when it is long enough, else the paper's 6 s; "window_source" says
//       which), the cost (eq. 3) before and after, "converged", and the
//       variance of the set magnitudes uncalibrated and calibrated. When the
//       calibration is refused (e.g. too few static windows) the object has
//       "error" and "hint" fields, bias/scale are the identity, exit code 1.
//   xins-calib allan TRACE [--max-window S]
//       JSON lines: {"tau_s", "m", "n", "adev": [x, y, z]} per averaging time
//       (Allan deviation, m/s^2, eq. 2, overlapping estimator), then one
//       summary line with "chosen_window_s" and the per-axis windows. Feed it
//       one static recording (e.g. `xins-sim walk --static-sets 1 --hold
//       9600`).
// Exit codes: 0 ok, 1 refused or unreadable, 2 usage.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "xins/client/ilc_trace.h"
#include "xins/sim/calib_report.h"
#include "xins/sim/json_text.h"

namespace {

constexpr char kUsage[] =
    "usage: xins-calib accel TRACE [--window S] [--allan STATIC_TRACE]\n"
    "       xins-calib allan TRACE [--max-window S]\n";

int Usage(const std::string& why = "") {
  if (!why.empty()) std::fprintf(stderr, "xins-calib: %s\n", why.c_str());
  std::fputs(kUsage, stderr);
  return 2;
}

// The accelerometer stream of a trace: uncalibrated when present.
bool LoadAccel(const std::string& path,
               std::vector<xins::engine::Vector3Sample>* out,
               std::string* source, std::string* error) {
  absl::StatusOr<xins::client::Trace> trace = xins::client::ReadTrace(path);
  if (!trace.ok()) {
    *error = std::string(trace.status().message());
    return false;
  }
  out->clear();
  if (!trace->accelerometer_uncalibrated.empty()) {
    *source = "TYPE_ACCELEROMETER_UNCALIBRATED";
    for (const auto& s : trace->accelerometer_uncalibrated)
      out->push_back({s.t_us(), s.v});
  } else {
    *source = "TYPE_ACCELEROMETER";
    for (const auto& s : trace->accelerometer) out->push_back({s.t_us(), s.v});
  }
  if (out->empty()) {
    *error = path +
             ": no TYPE_ACCELEROMETER_UNCALIBRATED or TYPE_ACCELEROMETER lines";
    return false;
  }
  return true;
}

int PrintError(const std::string& error, const std::string& hint) {
  std::printf("{\"error\": %s, \"hint\": %s}\n",
              xins::sim::JsonString(error).c_str(),
              xins::sim::JsonString(hint).c_str());
  return 1;
}

int Accel(const std::vector<std::string>& args) {
  std::string trace_path, allan_path;
  xins::sim::AccelReportOptions options;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--window" && i + 1 < args.size()) {
      char* end = nullptr;
      options.window_s = std::strtod(args[++i].c_str(), &end);
      if (*end != '\0' || !(options.window_s > 0))
        return Usage("--window needs seconds > 0");
    } else if (args[i] == "--allan" && i + 1 < args.size()) {
      allan_path = args[++i];
    } else if (!args[i].empty() && args[i][0] == '-') {
      return Usage("unknown flag " + args[i]);
    } else if (trace_path.empty()) {
      trace_path = args[i];
    } else {
      return Usage("one TRACE only");
    }
  }
  if (trace_path.empty()) return Usage("accel needs TRACE");
  std::vector<xins::engine::Vector3Sample> samples, allan;
  std::string source, error;
  if (!LoadAccel(trace_path, &samples, &source, &error)) {
    return PrintError(
        error,
        "pass an ILC 2.0 trace (.txt or .txt.gz) with accelerometer lines");
  }
  if (!allan_path.empty()) {
    std::string allan_source;
    if (!LoadAccel(allan_path, &allan, &allan_source, &error)) {
      return PrintError(
          error, "--allan needs a static recording with accelerometer lines");
    }
  }
  const xins::sim::AccelReport report =
      xins::sim::RunAccelCalibration(samples, allan, options);
  std::string json = xins::sim::AccelReportJson(report);
  json.insert(json.size() - 1,
              ", \"trace\": " + xins::sim::JsonString(trace_path) +
                  ", \"source\": " + xins::sim::JsonString(source));
  std::printf("%s\n", json.c_str());
  return report.ok ? 0 : 1;
}

int Allan(const std::vector<std::string>& args) {
  std::string trace_path;
  xins::engine::AveragingWindowOptions window;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--max-window" && i + 1 < args.size()) {
      char* end = nullptr;
      window.max_window_s = std::strtod(args[++i].c_str(), &end);
      if (*end != '\0') return Usage("--max-window needs seconds");
    } else if (!args[i].empty() && args[i][0] == '-') {
      return Usage("unknown flag " + args[i]);
    } else if (trace_path.empty()) {
      trace_path = args[i];
    } else {
      return Usage("one TRACE only");
    }
  }
  if (trace_path.empty()) return Usage("allan needs TRACE");
  std::string why;
  if (!window.IsValid(&why)) return Usage(why);
  std::vector<xins::engine::Vector3Sample> samples;
  std::string source, error;
  if (!LoadAccel(trace_path, &samples, &source, &error)) {
    return PrintError(error, "pass an ILC 2.0 trace with accelerometer lines");
  }
  const xins::sim::AllanReport report =
      xins::sim::RunAllan(samples, xins::engine::AllanOptions(), window);
  std::fputs(xins::sim::AllanReportJsonl(report).c_str(), stdout);
  return report.allan.ok && report.window.ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Usage();
  const std::string cmd = argv[1];
  const std::vector<std::string> args(argv + 2, argv + argc);
  if (cmd == "accel") return Accel(args);
  if (cmd == "allan") return Allan(args);
  if (cmd == "-h" || cmd == "--help") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  return Usage("unknown command " + cmd);
}
