// xins-ins-eval: the INS pipeline alone on recorded ILC 2.0 walks, against their waypoints.
//
//   xins-ins-eval [--split split.tsv --role ROLE] [--min-segment-m M] [--weinberg-k K]
//                 [--weinberg-intercept M] [--weinberg-cadence M_PER_HZ] [--steps-out FILE]
//                 [TRACE...]
//
// --split selects the TRACEs it lists (of --role); with no TRACE, it names them: the ILC layout,
// SPLIT_DIR/site/floor/traces/ID.txt.gz (client/ilc_trace.h ReadSplitTraces).
// Per trace (the medians over traces are the summary): the step distance from its
// first waypoint to its last against the path length through its waypoints,
//   trace step distance error = |sum of step lengths - sum of segment lengths| / path length
// (one JSON line per trace). And per segment between consecutive waypoints (segments of at
// least --min-segment-m, default 3 m), stricter, since no segment's error offsets another's:
//   step distance error = |sum of step lengths in the segment - segment length| / length
//   heading errors against the segment's bearing: VEM (mod 180 deg: the closer candidate) and
//   attitude yaw (mod 360), both as the circular mean over the segment's steps.
// Also the attitude against the OS rotation vector (mean angle), and the median over all steps of
// the smoothed magnitude's peak-to-peak (the step-length model's input: steps.h) and cadence,
// which is how the simulator's gait amplitudes are matched to real walks. The summary line has
// the medians (over traces for the trace figure, over segments for the others). The straight
// line between waypoints is shorter than the walk where the surveyor curved, so the distance
// error is biased towards over-counting. --steps-out writes the steps between each trace's first
// and last waypoint as JSON lines (trace, t_ms, length_m, peak_to_peak_mps2, cadence_hz), the
// step-length model's inputs, for fitting it to the survey walks.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "xins/client/cli.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/trace_ins.h"
#include "xins/engine/angles.h"

namespace {

using ::xins::engine::kPi;

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double AngleDiffDeg(double a, double b, double period) {
  double d = std::fmod(std::fabs(a - b), period);
  return std::min(d, period - d);
}

// The command line.
struct EvalArgs {
  std::string split, role, steps_out;
  double min_segment = 3.0;
  xins::engine::InsPipelineOptions options;  // --weinberg-*: the step-length model (steps.h)
  std::vector<std::string> traces;
};


// Declares the flags and TRACE..., read into *args.
void AddFlags(CLI::App& app, EvalArgs* args) {
  auto& length = args->options.steps.length;
  app.add_option("--split", args->split,
                 "A split.tsv: only the TRACEs it lists (no TRACE: all, from beside it)")
      ->type_name("FILE");
  app.add_option("--role", args->role, "With --split: only the traces of this role");
  app.add_option("--min-segment-m", args->min_segment,
                 "The shortest segment between waypoints in the segment figures, m")
      ->check(xins::client::Finite())
      ->capture_default_str();
  app.add_option("--weinberg-k", length.weinberg_k, "The step-length model's constant (steps.h)")
      ->check(xins::client::Finite())
      ->capture_default_str();
  app.add_option("--weinberg-intercept", length.weinberg_intercept_m,
                 "The step-length model's intercept, m")
      ->check(xins::client::Finite())
      ->capture_default_str();
  app.add_option("--weinberg-cadence", length.weinberg_cadence_m_s,
                 "The step-length model's cadence term, m per Hz")
      ->check(xins::client::Finite())
      ->capture_default_str();
  app.add_option("--steps-out", args->steps_out,
                 "Write the steps between the first and last waypoints as JSON lines")
      ->type_name("FILE");
  app.add_option("TRACE", args->traces, "ILC 2.0 traces (.txt or .txt.gz)");
}

// The checks of several flags together; why they fail, or "".
std::string CheckArgs(const EvalArgs& args) {
  std::string why;
  if (!args.options.IsValid(&why)) return why;
  if (!args.role.empty() && args.split.empty()) {
    return "--role " + args.role + " needs --split FILE";
  }
  if (args.traces.empty() && args.split.empty()) {
    return "no TRACE given: list the trace files, or give --split (its traces are then read from "
           "beside it, SPLIT_DIR/site/floor/traces/ID.txt.gz)";
  }
  return "";
}

// With --split, the traces it lists (of --role, when given) into *allowed, and all of those
// into args->traces when no TRACE was given; why it cannot be read, or "".
std::string ReadAllowed(EvalArgs* args, std::map<std::string, std::string>* allowed) {
  if (args->split.empty()) return "";
  auto listed = xins::client::ReadSplitTraces(args->split, args->role);
  if (!listed.ok()) return std::string(listed.status().message());
  *allowed = *std::move(listed);
  if (args->traces.empty()) {
    for (const auto& [id, path] : *allowed) args->traces.push_back(path);
  }
  return "";
}

// The figures collected over the traces (segment ones over segments of at least min_segment).
struct Figures {
  std::vector<double> dist_err, dist_ratio, vem_err, yaw_err, rv_angle, peak_to_peak, cadence;
  std::vector<double> trace_err, trace_ratio;
  int used = 0;  // traces evaluated
};

// Writes the steps between the first and the last waypoint as --steps-out JSON lines.
void WriteSteps(std::FILE* steps_file, const std::string& id,
                const std::vector<xins::client::TraceWaypoint>& w,
                const std::vector<xins::engine::InsStep>& steps) {
  for (const auto& s : steps) {
    if (s.t_us <= w.front().t_ms * 1000 || s.t_us > w.back().t_ms * 1000) continue;
    std::fprintf(steps_file,
                 "{\"trace\":\"%s\",\"t_ms\":%lld,\"length_m\":%.4f,"
                 "\"peak_to_peak_mps2\":%.4f,\"cadence_hz\":%.4f}\n",
                 id.c_str(), static_cast<long long>(s.t_us / 1000), s.length_m,
                 s.detail.peak_to_peak_mps2, s.cadence_hz);
  }
}

// Scores each segment between consecutive waypoints into *fig (those of at least
// min_segment) and sums all segments' lengths into *path_m and their steps' into *walked_m.
void ScoreSegments(const std::vector<xins::client::TraceWaypoint>& w,
                   const std::vector<xins::engine::InsStep>& steps, double min_segment,
                   Figures* fig, double* path_m, double* walked_m) {
  for (size_t k = 1; k < w.size(); ++k) {
    const double dx = w[k].x - w[k - 1].x, dy = w[k].y - w[k - 1].y;
    const double len = std::hypot(dx, dy);
    double steps_len = 0, ve = 0, vn = 0, ye = 0, yn = 0;
    int vem_n = 0, yaw_n = 0;
    for (const auto& s : steps) {
      if (s.t_us <= w[k - 1].t_ms * 1000 || s.t_us > w[k].t_ms * 1000) continue;
      steps_len += s.length_m;
      if (s.vem_valid) {  // axial mean: double the angle
        const double a = 2 * s.vem_heading_deg[0] * kPi / 180;
        ve += std::sin(a), vn += std::cos(a), ++vem_n;
      }
      if (s.attitude_yaw_valid) {
        const double a = s.attitude_yaw_deg * kPi / 180;
        ye += std::sin(a), yn += std::cos(a), ++yaw_n;
      }
    }
    *path_m += len;
    *walked_m += steps_len;
    if (len < min_segment) continue;
    const double bearing = std::fmod(std::atan2(dx, dy) * 180 / kPi + 360, 360);
    fig->dist_err.push_back(std::fabs(steps_len - len) / len);
    fig->dist_ratio.push_back(steps_len / len);
    if (vem_n) fig->vem_err.push_back(AngleDiffDeg(std::atan2(ve, vn) * 90 / kPi, bearing, 180));
    if (yaw_n) fig->yaw_err.push_back(AngleDiffDeg(std::atan2(ye, yn) * 180 / kPi, bearing, 360));
  }
}

// Runs the INS on one trace (skipped, with a warning, when it cannot be read; silently when it
// has fewer than two waypoints), adds its figures to *fig and prints its JSON line.
void EvaluateTrace(const EvalArgs& args, const std::string& path, std::FILE* steps_file,
                   Figures* fig) {
  auto trace = xins::client::ReadTrace(path);
  if (!trace.ok()) {
    std::fprintf(stderr, "xins-ins-eval: skipped %s: %s\n", path.c_str(),
                 std::string(trace.status().message()).c_str());
    return;
  }
  if (trace->waypoints.size() < 2) return;
  ++fig->used;
  xins::engine::InsPipeline ins(args.options);
  xins::client::RunInsOnTrace(*trace, &ins);
  xins::engine::InsOutput out;
  ins.TakeOutput(&out);
  for (const auto& s : out.steps) {
    fig->peak_to_peak.push_back(s.detail.peak_to_peak_mps2);
    if (s.cadence_hz > 0) fig->cadence.push_back(s.cadence_hz);
  }
  if (ins.stats().rotation_vector_compared > 0) {
    fig->rv_angle.push_back(ins.stats().rotation_vector_mean_angle_deg);
  }
  const auto& w = trace->waypoints;
  if (steps_file != nullptr) {
    WriteSteps(steps_file, xins::client::TraceIdFromPath(path), w, out.steps);
  }
  // The trace's path and steps are the sums over all its segments; the segment figures use
  // those of at least min_segment only.
  double path_m = 0, walked_m = 0;
  ScoreSegments(w, out.steps, args.min_segment, fig, &path_m, &walked_m);
  if (path_m >= args.min_segment) {
    fig->trace_err.push_back(std::fabs(walked_m - path_m) / path_m);
    fig->trace_ratio.push_back(walked_m / path_m);
    std::printf("{\"trace\":\"%s\",\"waypoints\":%zu,\"path_m\":%.2f,\"steps_m\":%.2f,"
                "\"step_distance_error\":%.3f}\n",
                xins::client::TraceIdFromPath(path).c_str(), w.size(), path_m, walked_m,
                fig->trace_err.back());
  }
}

// Prints the summary line: the medians over traces and over segments.
void PrintSummary(const Figures& fig) {
  // A median of nothing (no trace, no segment) is null, not NaN: the line stays JSON.
  auto num = [](double v, int digits) {
    if (!std::isfinite(v)) return std::string("null");
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
    return std::string(buf);
  };
  std::printf(
      "{\"traces\":%d,\"median_trace_step_distance_error\":%s,"
      "\"median_trace_step_distance_ratio\":%s,\"segments\":%zu,"
      "\"median_step_distance_error\":%s,\"median_step_distance_ratio\":%s,"
      "\"median_vem_heading_error_deg_mod180\":%s,\"median_attitude_yaw_error_deg\":%s,"
      "\"median_rotation_vector_angle_deg\":%s,\"median_step_peak_to_peak_mps2\":%s,"
      "\"median_cadence_hz\":%s}\n",
      fig.used, num(Median(fig.trace_err), 3).c_str(), num(Median(fig.trace_ratio), 3).c_str(),
      fig.dist_err.size(), num(Median(fig.dist_err), 3).c_str(),
      num(Median(fig.dist_ratio), 3).c_str(), num(Median(fig.vem_err), 1).c_str(),
      num(Median(fig.yaw_err), 1).c_str(), num(Median(fig.rv_angle), 1).c_str(),
      num(Median(fig.peak_to_peak), 2).c_str(), num(Median(fig.cadence), 2).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  xins::client::ToolApp app{"The INS pipeline alone on recorded ILC 2.0 walks, against their waypoints.",
               "xins-ins-eval"};
  app.footer(
      "One JSON line per trace (its step distance against the path through its waypoints), then\n"
      "a summary line of medians over traces and over segments (step distance, VEM and attitude\n"
      "heading errors, rotation vector agreement, step peak-to-peak and cadence).");
  EvalArgs args;
  AddFlags(app, &args);
  if (auto code = xins::client::ParseCommandLine(app, argc, argv)) return *code;
  if (const std::string why = CheckArgs(args); !why.empty()) {
    return xins::client::UsageError(app, why);
  }
  // With --split, only the traces it lists (of --role, when given); with no TRACE, all of those.
  std::map<std::string, std::string> allowed;
  if (const std::string why = ReadAllowed(&args, &allowed); !why.empty()) {
    return xins::client::UsageError(app, why);
  }
  std::FILE* steps_file = nullptr;
  if (!args.steps_out.empty() &&
      (steps_file = std::fopen(args.steps_out.c_str(), "w")) == nullptr) {
    std::fprintf(stderr, "xins-ins-eval: cannot write %s\n", args.steps_out.c_str());
    return 2;
  }
  Figures fig;
  for (const std::string& path : args.traces) {
    if (!args.split.empty() && !allowed.count(xins::client::TraceIdFromPath(path))) continue;
    EvaluateTrace(args, path, steps_file, &fig);
  }
  if (steps_file != nullptr) std::fclose(steps_file);
  PrintSummary(fig);
  return fig.used > 0 ? 0 : 1;
}
