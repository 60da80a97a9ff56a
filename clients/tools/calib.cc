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

#include "xins/client/cli.h"
#include "xins/client/ilc_trace.h"
#include "xins/sim/calib_report.h"
#include "xins/sim/json_text.h"

namespace {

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

int Accel(const std::string& trace_path, const std::string& allan_path,
          const xins::sim::AccelReportOptions& options) {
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

int Allan(const std::string& trace_path, const xins::engine::AveragingWindowOptions& window) {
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
  xins::client::ToolApp app{"Accelerometer calibration from a recorded trace (XINS eq. 1-3).", "xins-calib"};
  app.require_subcommand(1);

  std::string trace_path, allan_path;
  xins::sim::AccelReportOptions accel_options;
  CLI::App* accel = app.add_subcommand("accel", "Estimate the bias and scale; one JSON object.");
  accel->add_option("--window", accel_options.window_s,
                    "Averaging window, s (default: the Allan choice, else 6 s)")
      ->check(xins::client::GreaterThan(0));
  accel->add_option("--allan", allan_path, "A static recording to choose the window on");
  accel->add_option("TRACE", trace_path, "ILC 2.0 trace (.txt or .txt.gz)")->required();

  xins::engine::AveragingWindowOptions window;
  CLI::App* allan = app.add_subcommand("allan", "Allan deviation per averaging time; JSON lines.");
  allan->add_option("--max-window", window.max_window_s, "Longest averaging time, s")
      ->capture_default_str();
  allan->add_option("TRACE", trace_path, "ILC 2.0 trace of one static recording")->required();

  if (auto code = xins::client::ParseCommandLine(app, argc, argv)) return *code;
  if (accel->parsed()) return Accel(trace_path, allan_path, accel_options);
  std::string why;
  if (!window.IsValid(&why)) return xins::client::UsageError(*allan, why);
  return Allan(trace_path, window);
}
