#include "xins/client/metric.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "xins/engine/map/venue.h"

namespace xins::client {

void WaypointScores::Append(const WaypointScores& other) {
  errors_m.insert(errors_m.end(), other.errors_m.begin(), other.errors_m.end());
  floor_differences.insert(floor_differences.end(), other.floor_differences.begin(),
                           other.floor_differences.end());
}

WaypointScores ScoreTrace(const std::vector<TimedEstimate>& e,
                          const std::vector<TraceWaypoint>& waypoints,
                          const std::string& truth_floor) {
  WaypointScores out;
  if (e.empty()) return out;
  int truth_ordinal = 0;
  const bool truth_known = engine::FloorOrdinalFromName(truth_floor, &truth_ordinal);
  for (const TraceWaypoint& w : waypoints) {
    // bisect_right on times.
    const auto it = std::upper_bound(e.begin(), e.end(), w.t_ms,
                                     [](int64_t t, const TimedEstimate& a) { return t < a.t_ms; });
    const size_t i = it - e.begin();
    double px, py;
    std::string floor;
    if (i == 0) {
      px = e.front().x, py = e.front().y, floor = e.front().floor;
    } else if (i == e.size()) {
      px = e.back().x, py = e.back().y, floor = e.back().floor;
    } else {
      const TimedEstimate& a = e[i - 1];
      const TimedEstimate& b = e[i];
      const double f = b.t_ms == a.t_ms ? 0.0 : double(w.t_ms - a.t_ms) / double(b.t_ms - a.t_ms);
      px = a.x + f * (b.x - a.x);
      py = a.y + f * (b.y - a.y);
      floor = a.floor;
    }
    int ordinal = 0;
    int diff;
    if (truth_known && engine::FloorOrdinalFromName(floor, &ordinal)) {
      diff = std::abs(ordinal - truth_ordinal);
    } else {
      diff = floor == truth_floor ? 0 : 1;
    }
    out.errors_m.push_back(std::hypot(px - w.x, py - w.y));
    out.floor_differences.push_back(diff);
  }
  return out;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, static_cast<size_t>(p * values.size()))];
}

MetricSummary Summarize(const WaypointScores& s) {
  MetricSummary m;
  m.waypoints = static_cast<int>(s.errors_m.size());
  if (m.waypoints == 0) return m;
  double sum = 0, metric = 0;
  int ok = 0;
  for (size_t i = 0; i < s.errors_m.size(); ++i) {
    sum += s.errors_m[i];
    metric += s.errors_m[i] + 15.0 * s.floor_differences[i];
    ok += s.floor_differences[i] == 0;
  }
  m.mean_error_m = sum / m.waypoints;
  m.median_error_m = Percentile(s.errors_m, 0.5);
  m.p75_error_m = Percentile(s.errors_m, 0.75);
  m.floor_accuracy = double(ok) / m.waypoints;
  m.metric = metric / m.waypoints;
  return m;
}

std::string TruthFloor(const std::string& path, const Trace& trace) {
  const std::filesystem::path p(path);
  if (p.parent_path().filename() == "traces") {
    return p.parent_path().parent_path().filename().string();
  }
  return trace.header.floor_name;
}

}  // namespace xins::client
