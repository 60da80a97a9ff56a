// Survey fingerprints from a real recorded walk: positions along the waypoint polyline, at the
// median last-seen time, placed by steps rather than by time.
#include "xins/client/survey.h"

#include <cmath>

#include <gtest/gtest.h>

namespace xins::client {
namespace {

const char kTrace[] = XINS_SHARED_DIR "/data/ilc20/site2/F1/traces/5dd35c7327889b0006b76850.txt.gz";

// Distance from p to the polyline through the waypoints.
double DistanceToPath(const std::vector<TraceWaypoint>& w, double x, double y) {
  double best = INFINITY;
  for (size_t k = 1; k < w.size(); ++k) {
    const double ax = w[k - 1].x, ay = w[k - 1].y, bx = w[k].x, by = w[k].y;
    const double l2 = (bx - ax) * (bx - ax) + (by - ay) * (by - ay);
    double t = l2 > 0 ? ((x - ax) * (bx - ax) + (y - ay) * (by - ay)) / l2 : 0;
    t = std::clamp(t, 0.0, 1.0);
    best = std::min(best, std::hypot(x - (ax + t * (bx - ax)), y - (ay + t * (by - ay))));
  }
  return best;
}

TEST(SurveyTest, FingerprintsLieOnTheWalkAndFollowTheSteps) {
  auto trace = ReadTrace(kTrace);
  ASSERT_TRUE(trace.ok()) << trace.status();
  ASSERT_GE(trace->waypoints.size(), 3u);
  SurveyOptions by_steps;
  SurveyOptions by_time;
  by_time.interpolate_along_steps = false;
  const SurveyResult s = FingerprintsFromTrace(*trace, "F1", by_steps);
  const SurveyResult t = FingerprintsFromTrace(*trace, "F1", by_time);
  EXPECT_GT(s.steps, 50);  // a 75 s walk
  EXPECT_EQ(t.steps, 0);
  ASSERT_GT(s.fingerprints.size(), 10u);
  ASSERT_EQ(s.fingerprints.size(), t.fingerprints.size());
  double moved = 0;
  for (size_t i = 0; i < s.fingerprints.size(); ++i) {
    const auto& fp = s.fingerprints[i];
    EXPECT_EQ(fp.floor(), "F1");
    EXPECT_LT(DistanceToPath(trace->waypoints, fp.x_m(), fp.y_m()), 1e-6);
    EXPECT_GT(fp.position_sigma_m(), 0.4f);
    for (const auto& ap : fp.wifi().aps()) {
      EXPECT_LE(fp.wifi().t_us() - ap.last_seen_us(), by_steps.max_entry_age_ms * 1000);
    }
    moved += std::hypot(fp.x_m() - t.fingerprints[i].x_m(), fp.y_m() - t.fingerprints[i].y_m());
  }
  // Steps and time place the scans differently (cadence is not constant between waypoints).
  EXPECT_GT(moved / s.fingerprints.size(), 0.05);
  EXPECT_GT(s.dropped_stale_entries, 0);  // this trace has cached entries older than 5 s
}

TEST(SurveyTest, ATraceWithoutWaypointsGivesNoFingerprints) {
  auto trace = ReadTrace(kTrace);
  ASSERT_TRUE(trace.ok());
  trace->waypoints.clear();
  const SurveyResult r = FingerprintsFromTrace(*trace, "F1", SurveyOptions());
  EXPECT_TRUE(r.fingerprints.empty());
  EXPECT_EQ(r.dropped_scans, static_cast<int64_t>(trace->wifi.size()));
}

}  // namespace
}  // namespace xins::client
