// Survey fingerprints from recorded walks (xins-survey import-ilc): each WiFi scan (and
// iBeacon reading) of a survey trace becomes a fingerprint at the position the surveyor had
// when the scan completed.
//
// Positions are interpolated between consecutive waypoints along the detected steps, not
// linearly in time: the INS pipeline (engine/ins) finds the step times, and between waypoints
// w_k (time t_k) and w_k+1 the position at time t is
//     w_k + (w_k+1 - w_k) * s(t) / S,
// where S is the number of steps detected in (t_k, t_k+1] and s(t) the (fractional) number
// taken by time t. A walker who pauses stays put, where time interpolation would drift on.
// Segments without steps fall back to time. Scans outside the first/last waypoint are
// dropped (no position). position_sigma_m grows with the segment: 0.5 m + 5% of its length.
//
// WiFi entries whose last-seen time is more than max_entry_age_ms before the scan are cached
// results heard somewhere else on the walk: they are dropped (and counted). The fingerprint is
// placed where the surveyor was at the median last-seen time of the entries it keeps (the
// radio measured then; the scan completes later).
#ifndef XINS_CLIENT_SURVEY_H_
#define XINS_CLIENT_SURVEY_H_

#include <string>
#include <vector>

#include "xins/client/ilc_trace.h"
#include "xins/v1/admin.pb.h"

namespace xins::client {

struct SurveyOptions {
  int64_t max_entry_age_ms = 5000;
  bool interpolate_along_steps = true;  // false: linear in time (for comparison)
};

struct SurveyResult {
  std::vector<v1::Fingerprint> fingerprints;
  int64_t dropped_stale_entries = 0;
  int64_t dropped_scans = 0;  // outside the waypoints
  int64_t steps = 0;
};

SurveyResult FingerprintsFromTrace(const Trace& trace, const std::string& floor,
                                   const SurveyOptions& options);

// Step times (us) the INS pipeline detects in the trace.
std::vector<int64_t> DetectStepTimes(const Trace& trace);

}  // namespace xins::client

#endif  // XINS_CLIENT_SURVEY_H_
