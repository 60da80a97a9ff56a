// xins-ins-eval: the INS pipeline alone on recorded ILC 2.0 walks, against their waypoints
// (issue 3's real-trace figures).
//
//   xins-ins-eval [--split split.tsv --role ROLE] [--min-segment-m M] [--weinberg-k K]
//                 [--weinberg-intercept M] [--weinberg-cadence M_PER_HZ] [--steps-out FILE]
//                 [TRACE...]
//
// --split selects the TRACEs it lists (of --role); with no TRACE, it names them: the ILC layout,
// SPLIT_DIR/site/floor/traces/ID.txt.gz (client/ilc_trace.h ReadSplitTraces).
// Per trace (issue 3: "compute per trace, and report the medians"): the step distance from its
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

#include "absl/strings/numbers.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/trace_ins.h"

namespace {

constexpr double kPi = 3.14159265358979323846;

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double AngleDiffDeg(double a, double b, double period) {
  double d = std::fmod(std::fabs(a - b), period);
  return std::min(d, period - d);
}

}  // namespace

int main(int argc, char** argv) {
  std::string split, role, steps_out;
  double min_segment = 3.0;
  xins::engine::InsPipelineOptions options;  // --weinberg-*: the step-length model (steps.h)
  std::vector<std::string> traces;
  auto& length = options.steps.length;
  const std::pair<const char*, double*> numbers[] = {
      {"--min-segment-m", &min_segment},
      {"--weinberg-k", &length.weinberg_k},
      {"--weinberg-intercept", &length.weinberg_intercept_m},
      {"--weinberg-cadence", &length.weinberg_cadence_m_s}};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    double* number = nullptr;
    for (const auto& [flag, v] : numbers) {
      if (a == flag) number = v;
    }
    if (number != nullptr && i + 1 < argc) {
      if (!absl::SimpleAtod(argv[++i], number) || !std::isfinite(*number)) {
        std::fprintf(stderr, "xins-ins-eval: %s needs a number, not '%s'\n", a.c_str(),
                     argv[i]);
        return 2;
      }
    } else if (a == "--split" && i + 1 < argc) split = argv[++i];
    else if (a == "--role" && i + 1 < argc) role = argv[++i];
    else if (a == "--steps-out" && i + 1 < argc) steps_out = argv[++i];
    else if (a.rfind("--", 0) == 0) {
      std::fprintf(stderr,
                   "usage: xins-ins-eval [--split FILE --role ROLE] [--min-segment-m M] "
                   "[--weinberg-k K] [--weinberg-intercept M] [--weinberg-cadence M_PER_HZ] "
                   "[--steps-out FILE] [TRACE...]\n");
      return 2;
    } else {
      traces.push_back(a);
    }
  }
  if (!role.empty() && split.empty()) {
    std::fprintf(stderr, "xins-ins-eval: --role %s needs --split FILE\n", role.c_str());
    return 2;
  }
  if (traces.empty() && split.empty()) {
    std::fprintf(stderr,
                 "xins-ins-eval: no TRACE given: list the trace files, or give --split (its "
                 "traces are then read from beside it, SPLIT_DIR/site/floor/traces/ID.txt.gz)\n");
    return 2;
  }
  // With --split, only the traces it lists (of --role, when given); with no TRACE, all of those.
  std::map<std::string, std::string> allowed;
  if (!split.empty()) {
    auto listed = xins::client::ReadSplitTraces(split, role);
    if (!listed.ok()) {
      std::fprintf(stderr, "xins-ins-eval: %s\n",
                   std::string(listed.status().message()).c_str());
      return 2;
    }
    allowed = *std::move(listed);
    if (traces.empty()) {
      for (const auto& [id, path] : allowed) traces.push_back(path);
    }
  }
  std::vector<double> dist_err, dist_ratio, vem_err, yaw_err, rv_angle, peak_to_peak, cadence;
  std::vector<double> trace_err, trace_ratio;
  std::FILE* steps_file = nullptr;
  if (!steps_out.empty() && (steps_file = std::fopen(steps_out.c_str(), "w")) == nullptr) {
    std::fprintf(stderr, "xins-ins-eval: cannot write %s\n", steps_out.c_str());
    return 2;
  }
  int used = 0;
  for (const std::string& path : traces) {
    if (!split.empty() && !allowed.count(xins::client::TraceIdFromPath(path))) continue;
    auto trace = xins::client::ReadTrace(path);
    if (!trace.ok()) {
      std::fprintf(stderr, "xins-ins-eval: skipped %s: %s\n", path.c_str(),
                   std::string(trace.status().message()).c_str());
      continue;
    }
    if (trace->waypoints.size() < 2) continue;
    ++used;
    xins::engine::InsPipeline ins(options);
    xins::client::RunInsOnTrace(*trace, &ins);
    xins::engine::InsOutput out;
    ins.TakeOutput(&out);
    for (const auto& s : out.steps) {
      peak_to_peak.push_back(s.detail.peak_to_peak_mps2);
      if (s.cadence_hz > 0) cadence.push_back(s.cadence_hz);
    }
    if (ins.stats().rotation_vector_compared > 0) rv_angle.push_back(ins.stats().rotation_vector_mean_angle_deg);
    const auto& w = trace->waypoints;
    if (steps_file != nullptr) {
      const std::string id = xins::client::TraceIdFromPath(path);
      for (const auto& s : out.steps) {
        if (s.t_us <= w.front().t_ms * 1000 || s.t_us > w.back().t_ms * 1000) continue;
        std::fprintf(steps_file,
                     "{\"trace\":\"%s\",\"t_ms\":%lld,\"length_m\":%.4f,"
                     "\"peak_to_peak_mps2\":%.4f,\"cadence_hz\":%.4f}\n",
                     id.c_str(), static_cast<long long>(s.t_us / 1000), s.length_m,
                     s.detail.peak_to_peak_mps2, s.cadence_hz);
      }
    }
    // The trace's path and steps are the sums over all its segments; the segment figures use
    // those of at least min_segment only.
    double path_m = 0, walked_m = 0;
    for (size_t k = 1; k < w.size(); ++k) {
      const double dx = w[k].x - w[k - 1].x, dy = w[k].y - w[k - 1].y;
      const double len = std::hypot(dx, dy);
      double steps_len = 0, ve = 0, vn = 0, ye = 0, yn = 0;
      int vem_n = 0, yaw_n = 0;
      for (const auto& s : out.steps) {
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
      path_m += len;
      walked_m += steps_len;
      if (len < min_segment) continue;
      const double bearing = std::fmod(std::atan2(dx, dy) * 180 / kPi + 360, 360);
      dist_err.push_back(std::fabs(steps_len - len) / len);
      dist_ratio.push_back(steps_len / len);
      if (vem_n) vem_err.push_back(AngleDiffDeg(std::atan2(ve, vn) * 90 / kPi, bearing, 180));
      if (yaw_n) yaw_err.push_back(AngleDiffDeg(std::atan2(ye, yn) * 180 / kPi, bearing, 360));
    }
    if (path_m >= min_segment) {
      trace_err.push_back(std::fabs(walked_m - path_m) / path_m);
      trace_ratio.push_back(walked_m / path_m);
      std::printf("{\"trace\":\"%s\",\"waypoints\":%zu,\"path_m\":%.2f,\"steps_m\":%.2f,"
                  "\"step_distance_error\":%.3f}\n",
                  xins::client::TraceIdFromPath(path).c_str(), w.size(), path_m, walked_m,
                  trace_err.back());
    }
  }
  if (steps_file != nullptr) std::fclose(steps_file);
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
      used, num(Median(trace_err), 3).c_str(), num(Median(trace_ratio), 3).c_str(),
      dist_err.size(), num(Median(dist_err), 3).c_str(), num(Median(dist_ratio), 3).c_str(),
      num(Median(vem_err), 1).c_str(), num(Median(yaw_err), 1).c_str(),
      num(Median(rv_angle), 1).c_str(), num(Median(peak_to_peak), 2).c_str(),
      num(Median(cadence), 2).c_str());
  return used > 0 ? 0 : 1;
}
