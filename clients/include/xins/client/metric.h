// The Indoor Location Competition 2.0 metric, computed the way ../shared/tools/score-estimates
// does (that script is the reference; the two must agree): at each waypoint the estimate is
// interpolated between the trace's two estimates around its time (the first or last estimate
// outside them), the floor is that of the latest estimate at or before it, and the metric is
// the mean over waypoints of error_m + 15 * |floor ordinal difference|.
#ifndef XINS_CLIENT_METRIC_H_
#define XINS_CLIENT_METRIC_H_

#include <string>
#include <vector>

#include "xins/client/ilc_trace.h"

namespace xins::client {

struct TimedEstimate {
  int64_t t_ms = 0;
  double x = 0, y = 0;
  std::string floor;
};

struct WaypointScores {
  std::vector<double> errors_m;
  std::vector<int> floor_differences;  // |ordinal difference|; 1 when a floor is unknown
  void Append(const WaypointScores& other);
};

// `estimates` sorted by time (ties keep their order). No estimates: nothing is scored.
WaypointScores ScoreTrace(const std::vector<TimedEstimate>& estimates,
                          const std::vector<TraceWaypoint>& waypoints,
                          const std::string& truth_floor);

struct MetricSummary {
  int waypoints = 0;
  double mean_error_m = 0, median_error_m = 0, p75_error_m = 0;
  double floor_accuracy = 0;
  double metric = 0;
};
MetricSummary Summarize(const WaypointScores& scores);

// The p-quantile of `values` as the reference scorer takes it: the sorted values' element
// floor(p * n) (the largest for p >= 1); 0 for none. p in [0, 1].
double Percentile(std::vector<double> values, double p);

// The floor a trace was recorded on: the FLOOR of .../FLOOR/traces/ID.txt[.gz], else the
// header's FloorName.
std::string TruthFloor(const std::string& path, const Trace& trace);

}  // namespace xins::client

#endif  // XINS_CLIENT_METRIC_H_
