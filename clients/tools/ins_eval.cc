// xins-ins-eval: the INS pipeline alone on recorded ILC 2.0 walks, against their waypoints
// (issue 3's real-trace figures).
//
//   xins-ins-eval [--split split.tsv --role ROLE] TRACE...
//
// Per trace, between consecutive waypoints (segments of at least --min-segment-m, default 3 m):
//   step distance error = |sum of step lengths in the segment - segment length| / length
//   heading errors against the segment's bearing: VEM (mod 180 deg: the closer candidate) and
//   attitude yaw (mod 360), both as the circular mean over the segment's steps.
// Also the attitude against the OS rotation vector (mean angle), and the median over all steps of
// the smoothed magnitude's peak-to-peak (the step-length model's input: steps.h) and cadence,
// which is how the simulator's gait amplitudes are matched to real walks. Prints one JSON line per trace
// and a summary line with the medians. The straight line between waypoints is shorter than the
// walk where the surveyor curved, so the distance error is biased towards over-counting.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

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
  std::string split, role;
  double min_segment = 3.0;
  std::vector<std::string> traces;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--split" && i + 1 < argc) split = argv[++i];
    else if (a == "--role" && i + 1 < argc) role = argv[++i];
    else if (a == "--min-segment-m" && i + 1 < argc) min_segment = std::atof(argv[++i]);
    else if (a.rfind("--", 0) == 0) {
      std::fprintf(stderr, "usage: xins-ins-eval [--split FILE --role ROLE] TRACE...\n");
      return 2;
    } else {
      traces.push_back(a);
    }
  }
  std::set<std::string> allowed;
  if (!split.empty()) {
    std::ifstream in(split);
    std::string line;
    while (std::getline(in, line)) {
      std::stringstream ss(line);
      std::vector<std::string> c;
      std::string f;
      while (std::getline(ss, f, '\t')) c.push_back(f);
      if (c.size() >= 4 && (role.empty() || c[3] == role)) allowed.insert(c[2]);
    }
  }
  std::vector<double> dist_err, dist_ratio, vem_err, yaw_err, rv_angle, peak_to_peak, cadence;
  int used = 0;
  for (const std::string& path : traces) {
    if (!allowed.empty() && !allowed.count(xins::client::TraceIdFromPath(path))) continue;
    auto trace = xins::client::ReadTrace(path);
    if (!trace.ok() || trace->waypoints.size() < 2) continue;
    ++used;
    xins::engine::InsPipeline ins;
    xins::client::RunInsOnTrace(*trace, &ins);
    xins::engine::InsOutput out;
    ins.TakeOutput(&out);
    for (const auto& s : out.steps) {
      peak_to_peak.push_back(s.detail.peak_to_peak_mps2);
      if (s.cadence_hz > 0) cadence.push_back(s.cadence_hz);
    }
    if (ins.stats().rotation_vector_compared > 0) rv_angle.push_back(ins.stats().rotation_vector_mean_angle_deg);
    const auto& w = trace->waypoints;
    for (size_t k = 1; k < w.size(); ++k) {
      const double dx = w[k].x - w[k - 1].x, dy = w[k].y - w[k - 1].y;
      const double len = std::hypot(dx, dy);
      if (len < min_segment) continue;
      const double bearing = std::fmod(std::atan2(dx, dy) * 180 / kPi + 360, 360);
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
      dist_err.push_back(std::fabs(steps_len - len) / len);
      dist_ratio.push_back(steps_len / len);
      if (vem_n) vem_err.push_back(AngleDiffDeg(std::atan2(ve, vn) * 90 / kPi, bearing, 180));
      if (yaw_n) yaw_err.push_back(AngleDiffDeg(std::atan2(ye, yn) * 180 / kPi, bearing, 360));
    }
  }
  std::printf(
      "{\"traces\":%d,\"segments\":%zu,\"median_step_distance_error\":%.3f,"
      "\"median_step_distance_ratio\":%.3f,"
      "\"median_vem_heading_error_deg_mod180\":%.1f,\"median_attitude_yaw_error_deg\":%.1f,"
      "\"median_rotation_vector_angle_deg\":%.1f,\"median_step_peak_to_peak_mps2\":%.2f,"
      "\"median_cadence_hz\":%.2f}\n",
      used, dist_err.size(), Median(dist_err), Median(dist_ratio), Median(vem_err), Median(yaw_err), Median(rv_angle),
      Median(peak_to_peak), Median(cadence));
  return used > 0 ? 0 : 1;
}
