#include "xins/client/survey.h"

#include <algorithm>
#include <cmath>

#include "xins/client/trace_ins.h"

namespace xins::client {

std::vector<int64_t> DetectStepTimes(const Trace& trace) {
  engine::InsPipeline ins;
  RunInsOnTrace(trace, &ins);
  engine::InsOutput out;
  ins.TakeOutput(&out);
  std::vector<int64_t> times;
  for (const auto& step : out.steps) times.push_back(step.t_us);
  return times;
}

namespace {

// Position at time t_ms along the waypoints, by steps (see the header).
bool PositionAt(const std::vector<TraceWaypoint>& w, const std::vector<int64_t>& steps_us,
                bool by_steps, int64_t t_ms, double* x, double* y, double* sigma) {
  if (w.empty() || t_ms < w.front().t_ms || t_ms > w.back().t_ms) return false;
  size_t k = std::upper_bound(w.begin(), w.end(), t_ms,
                              [](int64_t t, const TraceWaypoint& p) { return t < p.t_ms; }) -
             w.begin();
  if (k == 0) k = 1;
  if (k >= w.size()) k = w.size() - 1;
  const TraceWaypoint& a = w[k - 1];
  const TraceWaypoint& b = w[k];
  double f;
  const double span_ms = static_cast<double>(b.t_ms - a.t_ms);
  const double time_f = span_ms > 0 ? (t_ms - a.t_ms) / span_ms : 0.0;
  auto lo = std::upper_bound(steps_us.begin(), steps_us.end(), a.t_ms * 1000);
  auto hi = std::upper_bound(steps_us.begin(), steps_us.end(), b.t_ms * 1000);
  const double total = static_cast<double>(hi - lo);
  if (!by_steps || total < 1) {
    f = time_f;
  } else {
    // Steps taken by t, with the current step done in proportion to its time.
    auto done = std::upper_bound(lo, hi, t_ms * 1000);
    double taken = static_cast<double>(done - lo);
    if (done != hi) {
      const int64_t prev = done == lo ? a.t_ms * 1000 : *(done - 1);
      const double step_span = static_cast<double>(*done - prev);
      if (step_span > 0) taken += (t_ms * 1000 - prev) / step_span;
    }
    f = std::clamp(taken / total, 0.0, 1.0);
  }
  *x = a.x + f * (b.x - a.x);
  *y = a.y + f * (b.y - a.y);
  *sigma = 0.5 + 0.05 * std::hypot(b.x - a.x, b.y - a.y);
  return true;
}

}  // namespace

SurveyResult FingerprintsFromTrace(const Trace& trace, const std::string& floor,
                                   const SurveyOptions& options) {
  SurveyResult r;
  const std::vector<int64_t> steps =
      options.interpolate_along_steps ? DetectStepTimes(trace) : std::vector<int64_t>();
  r.steps = static_cast<int64_t>(steps.size());
  for (const WifiScan& scan : trace.wifi) {
    // The radio heard most entries a little before the scan completed: place the fingerprint
    // at the median last-seen time of the entries it keeps.
    std::vector<int64_t> seen;
    for (const WifiEntry& e : scan.entries) {
      const int64_t last = e.last_seen_ms > 0 ? std::min(e.last_seen_ms, scan.t_ms) : scan.t_ms;
      if (scan.t_ms - last <= options.max_entry_age_ms) seen.push_back(last);
    }
    if (seen.empty()) {
      r.dropped_stale_entries += static_cast<int64_t>(scan.entries.size());
      continue;
    }
    std::nth_element(seen.begin(), seen.begin() + seen.size() / 2, seen.end());
    const int64_t t_measured = seen[seen.size() / 2];
    double x, y, sigma;
    if (!PositionAt(trace.waypoints, steps, options.interpolate_along_steps, t_measured, &x, &y,
                    &sigma)) {
      ++r.dropped_scans;
      continue;
    }
    v1::Fingerprint fp;
    fp.set_floor(floor);
    fp.set_x_m(x);
    fp.set_y_m(y);
    fp.set_position_sigma_m(static_cast<float>(sigma));
    fp.mutable_wifi()->set_t_us(scan.t_us());
    for (const WifiEntry& e : scan.entries) {
      if (e.last_seen_ms > 0 && scan.t_ms - e.last_seen_ms > options.max_entry_age_ms) {
        ++r.dropped_stale_entries;
        continue;
      }
      auto* ap = fp.mutable_wifi()->add_aps();
      ap->set_bssid(e.bssid);
      ap->set_ssid(e.ssid);
      ap->set_rssi_dbm(e.rssi_dbm);
      ap->set_frequency_mhz(e.frequency_mhz);
      ap->set_last_seen_us(e.last_seen_ms * 1000);
    }
    r.fingerprints.push_back(std::move(fp));
  }
  // iBeacon readings join the WiFi fingerprint measured nearest in time (within 2 s): a
  // fingerprint of beacons alone would tell the heat maps that no AP was heard there.
  std::vector<int64_t> fp_times;
  for (const auto& fp : r.fingerprints) fp_times.push_back(fp.wifi().t_us() / 1000);
  for (const BeaconReading& b : trace.beacons) {
    auto it = std::lower_bound(fp_times.begin(), fp_times.end(), b.t_ms);
    size_t best = fp_times.size();
    int64_t best_dt = 2001;
    for (auto c : {it, it == fp_times.begin() ? it : it - 1}) {
      if (c == fp_times.end()) continue;
      const int64_t dt = std::llabs(*c - b.t_ms);
      if (dt < best_dt) best_dt = dt, best = c - fp_times.begin();
    }
    if (best == fp_times.size()) continue;
    auto* s = r.fingerprints[best].add_beacons();
    s->set_t_us(r.fingerprints[best].wifi().t_us());
    s->set_uuid(b.uuid);
    s->set_major(static_cast<uint32_t>(std::max(0, b.major)));
    s->set_minor(static_cast<uint32_t>(std::max(0, b.minor)));
    s->set_tx_power_dbm(b.tx_power_dbm);
    s->set_rssi_dbm(b.rssi_dbm);
    s->set_distance_m(static_cast<float>(b.distance_m));
    s->set_mac(b.mac);
  }
  return r;
}

}  // namespace xins::client
