#include "xins/client/sim_experiment.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "absl/status/status.h"
#include "xins/client/survey.h"
#include "xins/engine/angles.h"
#include "xins/engine/ins/ins_pipeline.h"
#include "xins/engine/x/wifi_types.h"
#include "xins/mapstore/snapshot.h"
#include "xins/mapstore/store.h"
#include "xins/sim/ilc_export.h"

namespace xins::client {
namespace {

using ::xins::engine::kPi;
constexpr double kRadToDeg = 180.0 / kPi;


// True compass heading (deg clockwise from north) at t: the simulator's psi is
// counter-clockwise from east.
double TruthCompassDegAt(const sim::WalkTruth& truth, int64_t t_us) {
  const auto& s = truth.samples;
  auto it = std::lower_bound(s.begin(), s.end(), t_us,
                             [](const sim::MotionSample& m, int64_t t) { return m.t_us < t; });
  if (it == s.end()) --it;
  return engine::WrapCentered(90.0 - it->heading * kRadToDeg, 360.0);
}

// The walk's recording in 200 ms batches, as xins-replay streams an ILC trace
// (client/trace_batches.h): calibrated gyroscope and magnetometer streams, the
// accelerometer as recorded (the OS applies no calibration).
std::vector<engine::SensorBatchInput> Batches(const sim::SimRecording& r, int batch_ms) {
  std::map<int64_t, engine::SensorBatchInput> by_window;
  const int64_t t0 = r.start_us;
  const int64_t w = int64_t{batch_ms} * 1000;
  auto batch = [&](int64_t t_us) -> engine::SensorBatchInput& {
    return by_window[(t_us - t0) / w];
  };
  for (const auto& s : r.accel_raw) batch(s.t_us).accelerometer.push_back(s);
  for (size_t i = 0; i < r.gyro_raw.size(); ++i) {
    engine::Vector3Sample g = r.gyro_raw[i];
    if (i < r.gyro_bias_estimate.size()) g.v -= r.gyro_bias_estimate[i].v;
    batch(g.t_us).gyroscope.push_back(g);
  }
  for (const auto& s : r.mag_raw) {
    batch(s.t_us).magnetometer.push_back({s.t_us, s.v - r.mag_hard_iron});
  }
  for (const auto& s : r.rotation_vector) {
    batch(s.t_us).rotation_vector.push_back({s.t_us, s.q.x(), s.q.y(), s.q.z(), s.q.w()});
  }
  for (const auto& p : r.pressure) batch(p.t_us).pressure.push_back({p.t_us, p.hpa});
  for (const auto& scan : r.wifi) {
    engine::WifiScan e;
    e.t_us = scan.t_us;
    for (const auto& ap : scan.entries) {
      engine::WifiEntry we;
      if (!engine::ParseMac(ap.bssid, &we.id)) continue;
      we.rssi_dbm = static_cast<float>(ap.rssi_dbm);
      we.frequency_mhz = ap.frequency_mhz;
      // ILC times are ms: the age as the server computes it from them.
      const int64_t age_ms = scan.t_us / 1000 - ap.last_seen_us / 1000;
      we.age_ms = static_cast<int32_t>(std::max<int64_t>(0, age_ms));
      e.entries.push_back(we);
    }
    batch(scan.t_us).wifi.push_back(std::move(e));
  }
  std::vector<engine::SensorBatchInput> out;
  out.reserve(by_window.size());
  uint64_t seq = 0;
  for (auto& [k, b] : by_window) {
    b.seq = ++seq;
    out.push_back(std::move(b));
  }
  return out;
}

void Score(const sim::WalkTruth& truth, const std::vector<sim::PathWaypoint>& waypoints,
           ModeResult* m) {
  double s2 = 0, s1 = 0, mx = 0;
  int n = 0;
  for (const TrackPoint& p : m->estimates) {
    const double e = (p.xy - TruthPositionAt(truth, p.t_us)).norm();
    s2 += e * e;
    s1 += e;
    mx = std::max(mx, e);
    ++n;
  }
  m->estimates_scored = n;
  m->rms_m = n ? std::sqrt(s2 / n) : 0;
  m->mean_m = n ? s1 / n : 0;
  m->max_m = mx;
  m->final_error_m = n ? (m->estimates.back().xy -
                          TruthPositionAt(truth, m->estimates.back().t_us))
                             .norm()
                       : 0;
  // Waypoint metric: the estimate interpolated at each waypoint's time.
  double wsum = 0;
  int wn = 0;
  const auto& est = m->estimates;
  for (const sim::PathWaypoint& wp : waypoints) {
    if (est.empty() || wp.t_us < est.front().t_us) continue;
    auto it = std::lower_bound(est.begin(), est.end(), wp.t_us,
                               [](const TrackPoint& p, int64_t t) { return p.t_us < t; });
    Eigen::Vector2d xy;
    if (it == est.end()) {
      xy = est.back().xy;
    } else if (it == est.begin() || it->t_us == wp.t_us) {
      xy = it->xy;
    } else {
      const TrackPoint& a = *(it - 1);
      const double u = double(wp.t_us - a.t_us) / double(it->t_us - a.t_us);
      xy = a.xy + u * (it->xy - a.xy);
    }
    wsum += (xy - wp.xy).norm();
    ++wn;
  }
  m->waypoint_mean_m = wn ? wsum / wn : 0;
}

}  // namespace

Eigen::Vector2d TruthPositionAt(const sim::WalkTruth& truth, int64_t t_us) {
  const auto& s = truth.samples;
  if (s.empty()) return Eigen::Vector2d::Zero();
  if (t_us <= s.front().t_us) return s.front().position.head<2>();
  if (t_us >= s.back().t_us) return s.back().position.head<2>();
  auto it = std::lower_bound(s.begin(), s.end(), t_us,
                             [](const sim::MotionSample& m, int64_t t) { return m.t_us < t; });
  const sim::MotionSample& b = *it;
  const sim::MotionSample& a = *(it - 1);
  const double u = double(t_us - a.t_us) / double(b.t_us - a.t_us);
  return (a.position + u * (b.position - a.position)).head<2>();
}

absl::StatusOr<SimExperimentVenue> BuildSimExperimentVenue(const SimVenueOptions& options) {
  SimExperimentVenue out;
  out.sim = sim::MakeRectangleVenue();
  mapstore::MapContent draft;
  draft.venue_id = out.sim.options.site_id;
  for (size_t f = 0; f < out.sim.floors.size(); ++f) {
    mapstore::FloorRecord r;
    r.venue_id = draft.venue_id;
    r.name = out.sim.floors[f].name;
    r.ordinal = static_cast<int>(f);
    r.geojson = sim::FloorGeoJson(out.sim, static_cast<int>(f));
    r.width_m = out.sim.width_m;
    r.height_m = out.sim.height_m;
    draft.floors.push_back(std::move(r));
  }
  for (int k = 0; k < options.survey_walks; ++k) {
    sim::WalkOptions w;
    w.seed = options.first_survey_seed + k;
    w.placement = sim::Placement::kStaticHand;
    // As run-demo.sh: odd survey walks counterclockwise, even ones clockwise.
    w.direction = (k + 1) % 2 == 0 ? sim::Direction::kClockwise
                                   : sim::Direction::kCounterClockwise;
    w.laps = options.survey_laps;
    const sim::WalkTruth truth = sim::SimulateWalk(out.sim, w);
    const sim::SimRecording rec = SimulateRecording(out.sim, truth, w.seed);
    const Trace trace = sim::ToIlcTrace(rec);
    const SurveyResult survey = FingerprintsFromTrace(trace, out.sim.floors[0].name, {});
    for (const v1::Fingerprint& fp : survey.fingerprints) {
      mapstore::FingerprintRecord r;
      r.floor = fp.floor();
      r.x_m = fp.x_m();
      r.y_m = fp.y_m();
      r.sigma_m = fp.position_sigma_m();
      r.t_us = fp.wifi().t_us();
      for (const auto& ap : fp.wifi().aps()) {
        engine::WifiEntry e;
        if (!engine::ParseMac(ap.bssid(), &e.id)) continue;
        e.rssi_dbm = static_cast<float>(ap.rssi_dbm());
        e.frequency_mhz = ap.frequency_mhz();
        const int64_t age_us = ap.last_seen_us() > 0 ? fp.wifi().t_us() - ap.last_seen_us() : 0;
        e.age_ms = static_cast<int32_t>(std::clamp<int64_t>(age_us / 1000, 0, 1 << 30));
        r.entries.push_back(e);
      }
      if (!r.entries.empty()) draft.fingerprints.push_back(std::move(r));
    }
  }
  out.fingerprints = static_cast<int64_t>(draft.fingerprints.size());
  const mapstore::SnapshotOptions snapshot_options;
  auto models = mapstore::BuildModels(draft, snapshot_options);
  if (!models.ok()) return models.status();
  mapstore::MapContent version = draft;
  version.version = 1;
  version.fingerprints.clear();
  version.models = *std::move(models);
  auto venue = mapstore::BuildVenue(version, snapshot_options);
  if (!venue.ok()) return venue.status();
  out.engine = *std::move(venue);
  return out;
}

sim::SimRecording SimulateRecording(const sim::Venue& venue, const sim::WalkTruth& truth,
                                    uint64_t seed) {
  // As xins-sim walk: device errors from the seed, sensor noise seeded by it.
  const sim::DeviceErrors device = sim::RandomDevice(seed);
  sim::SensorOptions sensors;
  sensors.seed = seed;
  sim::SimRecording rec =
      sim::SimulateSensors(&venue, truth.samples, truth.waypoints, device, sensors);
  return rec;
}

ModeResult RunSessionOnRecording(const SimExperimentVenue& venue, const sim::WalkTruth& truth,
                                 const sim::SimRecording& recording, engine::TrackMode mode,
                                 const SimRunOptions& options, bool use_walls,
                                 bool known_start) {
  ModeResult m;
  m.mode = mode;
  engine::SessionOptions so;
  so.mode = mode;
  so.seed = options.filter_seed;
  so.filter = options.filter;
  so.filter.use_walls = so.filter.use_walls && use_walls;
  so.device.walker_scale = options.walker_scale;
  so.device.walker_scale_steps = options.walker_scale_steps;
  if (mode == engine::TrackMode::kPdrOnly || known_start) {
    engine::InitialPosition init;
    init.floor = truth.waypoints.empty() ? 0 : truth.waypoints.front().floor;
    init.position = TruthPositionAt(truth, truth.samples.front().t_us);
    init.sigma_m = options.pdr_initial_sigma_m;
    so.initial_position = init;
  }
  engine::SessionEngine session(venue.engine, so);
  std::vector<engine::SessionEstimate> estimates;
  std::vector<engine::Warning> warnings;
  for (const engine::SensorBatchInput& b : Batches(recording, options.batch_ms)) {
    estimates.clear();
    session.Process(b, &estimates, &warnings);
    for (const engine::SessionEstimate& e : estimates) {
      if (!m.estimates.empty() && e.t_us < m.estimates.back().t_us) continue;
      m.estimates.push_back({e.t_us, e.position});
    }
  }
  const engine::SessionSummary summary = session.Summary();
  m.steps_detected = summary.steps;
  m.walker_scale = summary.walker_scale;
  m.walker_scale_steps = summary.walker_scale_steps;
  Score(truth, truth.waypoints, &m);
  return m;
}

InsDiagnostics DiagnoseIns(const sim::WalkTruth& truth, const sim::SimRecording& recording) {
  InsDiagnostics d;
  engine::InsPipeline ins;
  engine::InsOutput out;
  std::vector<engine::InsStep> steps;
  // The same merge order as the session (stable by time, accelerometer first).
  const auto batches = Batches(recording, 200);
  for (const auto& b : batches) {
    struct Item {
      int64_t t;
      int kind;
      size_t i;
    };
    std::vector<Item> items;
    for (size_t i = 0; i < b.accelerometer.size(); ++i) items.push_back({b.accelerometer[i].t_us, 0, i});
    for (size_t i = 0; i < b.gyroscope.size(); ++i) items.push_back({b.gyroscope[i].t_us, 1, i});
    for (size_t i = 0; i < b.magnetometer.size(); ++i) items.push_back({b.magnetometer[i].t_us, 2, i});
    std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& c) {
      return a.t != c.t ? a.t < c.t : a.kind < c.kind;
    });
    for (const Item& it : items) {
      if (it.kind == 0) ins.AddAccelerometer(b.accelerometer[it.i]);
      if (it.kind == 1) ins.AddGyroscope(b.gyroscope[it.i]);
      if (it.kind == 2) ins.AddMagnetometer(b.magnetometer[it.i]);
    }
    ins.TakeOutput(&out);
    steps.insert(steps.end(), out.steps.begin(), out.steps.end());
  }
  ins.Finish();
  ins.TakeOutput(&out);
  steps.insert(steps.end(), out.steps.begin(), out.steps.end());

  d.truth_steps = static_cast<int>(truth.steps.size());
  d.detected_steps = static_cast<int>(steps.size());
  d.truth_mean_step_m = d.truth_steps ? truth.path_length_m / d.truth_steps : 0;
  double len = 0, am = 0, a2 = 0, v2 = 0, lin = 0;
  int na = 0, nv = 0;
  for (const engine::InsStep& s : steps) {
    len += s.length_m;
    if (s.t_us < truth.walk_start_us || s.t_us > truth.walk_end_us) continue;
    const double h = TruthCompassDegAt(truth, s.t_us);
    if (s.attitude_yaw_valid) {
      const double e = engine::WrapCentered(s.attitude_yaw_deg - h, 360.0);
      am += e;
      a2 += e * e;
      ++na;
    }
    if (s.vem_valid) {
      double e = engine::WrapCentered(s.vem_heading_deg[0] - h, 360.0);
      if (e > 90) e -= 180;
      if (e < -90) e += 180;
      v2 += e * e;
      lin += s.vem_linearity;
      ++nv;
    }
  }
  double phase = 0;
  int np = 0;
  for (const engine::InsStep& s : steps) {
    auto it = std::upper_bound(truth.steps.begin(), truth.steps.end(), s.t_us,
                               [](int64_t t, const sim::StepEvent& e) { return t < e.t_us; });
    if (it == truth.steps.begin() || it == truth.steps.end()) continue;
    const double period = 1e-6 * double(it->t_us - (it - 1)->t_us);
    phase += 1e-6 * double(s.t_us - (it - 1)->t_us) / period;
    ++np;
  }
  d.step_phase = np ? phase / np : 0;
  d.mean_step_length_m = steps.empty() ? 0 : len / steps.size();
  d.attitude_mean_deg = na ? am / na : 0;
  d.attitude_rms_deg = na ? std::sqrt(a2 / na) : 0;
  d.vem_axis_rms_deg = nv ? std::sqrt(v2 / nv) : 0;
  d.vem_valid_fraction = steps.empty() ? 0 : double(nv) / steps.size();
  d.vem_mean_linearity = nv ? lin / nv : 0;
  return d;
}

SimRunResult RunSimExperiment(const SimExperimentVenue& venue, const SimRunOptions& options) {
  SimRunResult r;
  r.options = options;
  sim::WalkOptions w;
  w.seed = options.seed;
  w.placement = options.placement;
  w.direction = options.direction;
  w.laps = options.laps;
  r.truth = sim::SimulateWalk(venue.sim, w);
  const sim::SimRecording rec = SimulateRecording(venue.sim, r.truth, options.seed);
  r.full = RunSessionOnRecording(venue, r.truth, rec, engine::TrackMode::kFull, options);
  r.full_known_start =
      RunSessionOnRecording(venue, r.truth, rec, engine::TrackMode::kFull, options, true, true);
  r.ins_only =
      RunSessionOnRecording(venue, r.truth, rec, engine::TrackMode::kPdrOnly, options, false);
  r.pdr_map = RunSessionOnRecording(venue, r.truth, rec, engine::TrackMode::kPdrOnly, options);
  r.ins = DiagnoseIns(r.truth, rec);

  sim::WalkOptions earlier_walk = w;
  earlier_walk.direction = w.direction == sim::Direction::kClockwise
                               ? sim::Direction::kCounterClockwise
                               : sim::Direction::kClockwise;
  const sim::WalkTruth earlier_truth = sim::SimulateWalk(venue.sim, earlier_walk);
  r.earlier = RunSessionOnRecording(venue, earlier_truth,
                                    SimulateRecording(venue.sim, earlier_truth, options.seed),
                                    engine::TrackMode::kFull, options);
  SimRunOptions returning = options;
  returning.walker_scale = r.earlier.walker_scale;
  returning.walker_scale_steps = r.earlier.walker_scale_steps;
  r.returning_full =
      RunSessionOnRecording(venue, r.truth, rec, engine::TrackMode::kFull, returning);
  r.returning_known_start =
      RunSessionOnRecording(venue, r.truth, rec, engine::TrackMode::kFull, returning, true, true);
  return r;
}

}  // namespace xins::client
