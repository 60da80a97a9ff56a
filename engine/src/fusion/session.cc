#include "xins/engine/fusion/session.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <string>
#include <utility>

#include "xins/engine/angles.h"
#include "xins/engine/fusion/landmark_preference.h"
#include "xins/engine/ins/ins_pipeline.h"
#include "xins/engine/state_io.h"
#include "xins/engine/x/rssi_offset.h"
#include "xins/engine/x/wifi_likelihood.h"
#include "xins/engine/x/wifi_locate.h"
#include "xins/engine/x/x_signal.h"

namespace xins::engine {
namespace {

constexpr double kDegToRad = kPi / 180.0;

// Scan-hint model (XINS contribution 4): the posterior's radius grows by about
// kGrowthMps per second of walking without X signals; the next scan is due when
// it would reach kTargetUncertaintyM. Clamped to [kMinDelayMs, kMaxDelayMs].
constexpr double kTargetUncertaintyM = 6.0;
constexpr double kGrowthMps = 0.25;
constexpr int kMinDelayMs = 2000;
constexpr int kMaxDelayMs = 30000;

// Step alignment (session.h): at most this many steps of continuation while
// the next step awaits confirmation; the period when the cadence is unknown.
constexpr double kMaxLead = 0.8;
constexpr double kDefaultStepPeriodS = 0.55;
// A step older than this many periods is not continued (the walker has stopped).
constexpr double kMaxAlignmentPeriods = 2.5;
// Cadences outside this range (Hz) are not a walking period; kDefaultStepPeriodS stands in.
constexpr double kMinCadenceHz = 0.5;
constexpr double kMaxCadenceHz = 4.0;

// WiFi hypotheses (initialisation and recovery): floors at least this probable given the scan,
// each fix at least this wide (m).
constexpr double kMinHypothesisFloorProbability = 0.05;
constexpr double kMinHypothesisSigmaM = 3.0;
// The device's RSSI offset learns only from estimates at least this certain (spread, m).
constexpr double kRssiLearningMaxSpreadM = 5.0;
// iBeacon sightings held for the next scan at most (a flood is dropped beyond it).
constexpr size_t kMaxPendingBeacons = 4096;

// iBeacon sightings make scans of their own only in a walk that has had no WiFi scan for this
// long (or none): otherwise they join the WiFi scans (kBeaconJoinWindowUs).
constexpr int64_t kWifiLessAfterUs = 10000000;
// Before the first WiFi scan, sightings wait this long for one (session.cc, BeaconScanWaitUs):
// of site2's 252 survey walks (split.tsv) with both, 31 have their first scan more than 2 s after
// their first beacon, 8 more than 3 s (3.4-17.6 s: a stretch without WiFi).
constexpr int64_t kFirstWifiWaitUs = 3000000;

// SaveState's format (session.h): the magic "XSES" (as its little-endian u32) and version.
constexpr char kStateMagic[5] = "XSES";
constexpr uint32_t kStateMagicU32 = 'X' | ('S' << 8) | ('E' << 16) | (uint32_t{'S'} << 24);
constexpr uint32_t kStateVersion = 1;

int NextScanDelayMs(double uncertainty_m) {
  const double s = (kTargetUncertaintyM - uncertainty_m) / kGrowthMps;
  return static_cast<int>(std::clamp(s * 1000.0, double{kMinDelayMs}, double{kMaxDelayMs}));
}

}  // namespace

double UncertaintyCalibration::Radius68(double spread_m) const {
  return std::hypot(scale * std::max(0.0, spread_m), floor_m);
}

bool UncertaintyCalibration::IsValid(std::string* why) const {
  if (!(scale >= 0 && scale <= 100) || !(floor_m >= 0 && floor_m <= 1000)) {
    if (why) *why = "uncertainty calibration: scale must be in [0, 100], floor_m in [0, 1000]";
    return false;
  }
  return true;
}

bool SessionOptions::IsValid(std::string* why) const {
  if (!filter.IsValid(why)) return false;
  for (const UncertaintyCalibration* c : {&wifi_uncertainty, &filter_uncertainty,
                                          &trusted_start_uncertainty, &smoothed_uncertainty}) {
    if (!c->IsValid(why)) return false;
  }
  if (!(trusted_start_wifi_bias_sigma_m >= 0 && trusted_start_wifi_bias_sigma_m <= 100)) {
    if (why) *why = "trusted_start_wifi_bias_sigma_m must be in [0, 100]";
    return false;
  }
  if (mode == TrackMode::kPdrOnly && !initial_position) {
    if (why) *why = "mode pdr_only needs an initial position";
    return false;
  }
  if (initial_position && (!initial_position->position.allFinite() ||
                           !(initial_position->sigma_m > 0))) {
    if (why) *why = "initial position must be finite with sigma_m > 0";
    return false;
  }
  if (!(recovery_check_interval_s >= 0 && recovery_check_interval_s <= 3600) ||
      !(recovery_check_uncertainty_m >= 0) || !std::isfinite(recovery_check_uncertainty_m)) {
    if (why) *why = "recovery_check_interval_s must be in [0, 3600], recovery_check_uncertainty_m >= 0";
    return false;
  }
  if (!(smoothing_lag_s >= 0 && smoothing_lag_s <= 60) || smoother_max_records < 2) {
    if (why) *why = "smoothing_lag_s must be in [0, 60] and smoother_max_records >= 2";
    return false;
  }
  if (!(trusted_start_sigma_m >= 0) || !std::isfinite(trusted_start_sigma_m)) {
    if (why) *why = "trusted_start_sigma_m must be finite and >= 0";
    return false;
  }
  if (!wifi_flattening.IsValid(why)) return false;
  if (!turn.IsValid(why)) return false;
  if (!hypothesis_search.IsValid(why)) return false;
  if (!(wifi_weight >= 0 && wifi_weight <= 100)) {
    if (why) *why = "wifi_weight must be in [0, 100]";
    return false;
  }
  if (!(walker_scale_prior_steps > 0) || !std::isfinite(walker_scale_prior_steps) ||
      !(stored_scale_sigma >= 0) || !std::isfinite(stored_scale_sigma)) {
    if (why) {
      *why = "walker_scale_prior_steps must be finite and > 0, stored_scale_sigma finite and "
             ">= 0";
    }
    return false;
  }
  if (!device.IsValid(why)) return false;
  return true;
}

bool DevicePrior::IsValid(std::string* why) const {
  if (!(walker_scale > 0) || !std::isfinite(walker_scale) || !(walker_scale_steps >= 0) ||
      !std::isfinite(walker_scale_steps)) {
    if (why) *why = "walker_scale must be finite and > 0, walker_scale_steps finite and >= 0";
    return false;
  }
  if (!(rssi_offset_weight >= 0) || !std::isfinite(rssi_offset_weight)) {
    if (why) *why = "rssi_offset_weight must be finite and >= 0";
    return false;
  }
  if (!std::isfinite(rssi_offset_db) || std::fabs(rssi_offset_db) > 40) {
    if (why) *why = "rssi_offset_db must be finite, within +-40 dB";
    return false;
  }
  return true;
}

struct SessionEngine::Impl {
  Impl(const Venue& venue, const SessionOptions& o)
      : venue(venue),
        options(o),
        floor_ptrs(FloorPointers(venue)),
        filter(floor_ptrs, FilterOptions(o), o.seed),
        calibrator(OnlineCalibrationOptions(), o.device.calibration, o.device.calibration_sets),
        smoother(static_cast<size_t>(o.smoother_max_records)) {
    InsPipelineOptions ins_options;
    if (o.device.calibration) ins_options.accel_calibration = *o.device.calibration;
    ins = std::make_unique<InsPipeline>(ins_options);
    ins->SetWalkerScale(o.device.walker_scale);
    for (const Floor& f : venue.floors()) ordinals.push_back(f.ordinal);
    if (venue.wifi_model() && venue.wifi_model()->num_floors() == static_cast<int>(floor_ptrs.size())) {
      likelihood = std::make_unique<WifiLikelihood>(venue.wifi_model());
      WifiLikelihoodOptions heard_only;
      heard_only.use_missed_aps = false;
      beacon_likelihood = std::make_unique<WifiLikelihood>(venue.wifi_model(), heard_only);
    }
    RssiOffsetOptions ro;
    ro.prior_offset_db = o.device.rssi_offset_db;
    rssi = RssiOffsetEstimator(ro);
    if (o.device.rssi_offset_weight > 0) {
      rssi.Reset(o.device.rssi_offset_db, o.device.rssi_offset_weight);
    }
  }

  static std::vector<const FloorPlan*> FloorPointers(const Venue& venue) {
    std::vector<const FloorPlan*> out;
    for (const Floor& f : venue.floors()) out.push_back(&f.plan);
    return out;
  }

  static ParticleFilterOptions FilterOptions(const SessionOptions& o) {
    ParticleFilterOptions f = o.filter;
    if (o.mode == TrackMode::kPdrWifi) f.use_walls = false;
    if (o.initial_position && o.initial_position->heading_rad) f.offset_known = true;
    if (TrustedStart(o) && o.trusted_start_wifi_bias_sigma_m > 0) {
      f.wifi_bias_sigma_m = o.trusted_start_wifi_bias_sigma_m;
    }
    if (o.device.walker_scale_steps > 0) {
      const double k = o.walker_scale_prior_steps;
      f.initial_scale_sigma = std::min(
          f.initial_scale_sigma,
          std::max(o.stored_scale_sigma,
                   f.initial_scale_sigma * std::sqrt(k / (k + o.device.walker_scale_steps))));
    }
    return f;
  }

  bool UsesInertial() const { return options.mode != TrackMode::kWifiOnly; }
  static bool TrustedStart(const SessionOptions& o) {
    return o.initial_position && o.initial_position->sigma_m <= o.trusted_start_sigma_m;
  }
  bool TrustedStart() const { return TrustedStart(options); }
  // The filter's walls are on (not pdr_wifi, not turned off): the map constrains it.
  bool UsesMap() const { return filter.options().use_walls; }
  bool UsesX() const { return options.mode != TrackMode::kPdrOnly && likelihood != nullptr; }

  void Emit(int64_t t_us, std::vector<SessionEstimate>* out) {
    SessionEstimate e;
    e.t_us = t_us;
    e.calibration = calibrator.calibration()  ? CalibrationStateKind::kCalibrated
                    : calibrator.sets().empty() ? CalibrationStateKind::kUncalibrated
                                                : CalibrationStateKind::kCollecting;
    e.calibration_sets = static_cast<int>(calibrator.sets().size());
    if (calibrator.calibration()) e.accel_calibration = *calibrator.calibration();
    if (options.mode == TrackMode::kWifiOnly) {
      if (!last_fix.valid) return;
      e.floor = last_fix.floor;
      e.floor_probability =
          last_fix.floor < static_cast<int>(last_fix.floor_probabilities.size())
              ? last_fix.floor_probabilities[last_fix.floor]
              : 1.0;
      e.position = Vec2(last_fix.x_m, last_fix.y_m);
      e.uncertainty_m = options.wifi_uncertainty.Radius68(last_fix.sigma_m);
      e.next_wifi_scan_delay_ms = 0;  // WiFi is all there is
    } else {
      const FilterEstimate f = filter.Estimate();
      if (!f.valid) return;
      e.floor = f.floor;
      e.floor_probability = f.floor_probability;
      e.position = f.position + StepAlignment(t_us) * step_delta;
      e.heading_rad = f.heading_rad;
      e.uncertainty_m = (TrustedStart() ? options.trusted_start_uncertainty
                                        : options.filter_uncertainty)
                            .Radius68(f.uncertainty_m);
      e.particles = f.particles;
      // The hint follows the cloud's own spread: what another scan could still narrow.
      e.next_wifi_scan_delay_ms = NextScanDelayMs(f.uncertainty_m);
    }
    // Algorithm 1 at the estimate, with the map alone (no WiFi candidates: S is empty there).
    if (e.floor >= 0 && e.floor < static_cast<int>(venue.floors().size())) {
      e.landmark = GetLandmark(e.position, LandmarkSupport(), InsHint(),
                               venue.floors()[e.floor].landmarks, GetLandmarkOptions());
    }
    out->push_back(e);
  }

  // Fraction of the last step's displacement to add to the filter mean at t
  // (session.h, "Time alignment").
  double StepAlignment(int64_t t_us) const {
    if (!options.align_steps || !have_step_delta) return 0.0;
    const double since = 1e-6 * static_cast<double>(t_us - step_t_us);
    if (since < 0.0 || since > kMaxAlignmentPeriods * step_period_s) return 0.0;
    return std::clamp(since / step_period_s - 1.0, -1.0, kMaxLead);
  }

  void ApplyInsOutput(std::vector<SessionEstimate>* estimates, std::vector<Warning>* warnings) {
    ins->TakeOutput(&ins_out);
    for (const Warning& w : ins_out.warnings) warnings->push_back(w);
    if (!UsesInertial()) return;
    for (const FloorChangeEvent& fc : ins_out.floor_changes) {
      filter.ChangeFloor(ordinals, fc.direction);
      chain_next = false;
    }
    for (const InsStep& s : ins_out.steps) {
      ++steps;
      if (!filter.initialized()) continue;
      StepInput in;
      in.t_us = s.t_us;
      in.length_m = s.length_m;
      if (s.attitude_yaw_valid) {
        in.yaw_rad = s.attitude_yaw_deg * kDegToRad;
      } else if (s.vem_valid) {
        in.yaw_rad = s.vem_heading_deg[0] * kDegToRad;
      } else {
        continue;  // no direction at all: skip the step
      }
      if (s.vem_valid) {
        in.vem_axis_rad = std::fmod(s.vem_heading_deg[0] * kDegToRad, kPi);
        in.vem_confidence = std::clamp(s.vem_linearity, 0.0, 1.0);
      }
      const FilterEstimate before = filter.Estimate();
      filter.Step(in);
      if (s.attitude_yaw_valid && turns.Add(in.yaw_rad) && options.turn_constraint && UsesMap()) {
        ConstrainTurn(venue, options.turn, &filter);
      }
      const FilterEstimate after = filter.Estimate();
      if (after.valid && (UsesMap() || UsesX())) {
        ++constrained_steps;
        session_scale = after.mean_scale;
      }
      have_step_delta = before.valid && after.valid && before.floor == after.floor;
      const double period =
          s.cadence_hz > kMinCadenceHz && s.cadence_hz < kMaxCadenceHz ? 1.0 / s.cadence_hz
                                                                         : kDefaultStepPeriodS;
      if (have_step_delta) {
        step_delta = after.position - before.position;
        step_t_us = s.t_us;
        step_period_s = period;
      }
      // The filter's mean after a step is where the walker is one period after its strike
      // (the file comment of session.h).
      if (filter.last_step_moments().valid) {
        Record(s.t_us + static_cast<int64_t>(period * (options.align_steps ? 1e6 : 0.0)),
               &filter.last_step_moments());
      }
      Emit(s.t_us, estimates);
    }
  }

  void InitializeFromWifi(const WifiScan& scan, const WifiLikelihood& lik) {
    std::vector<PositionHypothesis> hyps = Hypotheses(scan, lik);
    if (!hyps.empty()) filter.Initialize(hyps);
  }

  // Adds the filter's state after an event to the smoother's history: after a Step with its
  // moments (step), after an observation (nullptr: the position did not move), or at a new
  // segment (chain_next false: initialised, re-seeded, changed floor). Then emits the
  // fixed-lag revisions that fall due.
  void Record(int64_t t_us, const StepMoments* step) {
    const FilterEstimate f = filter.Estimate();
    if (!f.valid) return;
    SmootherRecord r;
    r.t_us = t_us;
    r.floor = f.floor;
    const CloudMoments now = filter.Moments();
    r.mean = now.mean;
    r.cov = now.cov;
    r.chained = chain_next && !smoother.empty() && smoother.back().floor == r.floor;
    if (r.chained && step != nullptr) {
      r.pred_mean = step->pred.mean;
      r.pred_cov = step->pred.cov;
      r.cross = step->cross;
    } else if (r.chained) {
      r.pred_mean = smoother.back().mean;
      r.pred_cov = smoother.back().cov;
      r.cross = smoother.back().cov;
    }
    smoother.Add(r);
    chain_next = true;
    EmitRevisions();
  }

  // The fixed-lag revisions due, into revisions_out (Process's `revisions`; none if null).
  void EmitRevisions() {
    std::vector<SessionEstimate>* out = revisions_out;
    if (out == nullptr || !(options.smoothing_lag_s > 0) || smoother.empty()) return;
    const int64_t due = smoother.back().t_us - static_cast<int64_t>(options.smoothing_lag_s * 1e6);
    next_revision = std::max(next_revision, smoother.dropped());
    const size_t first = static_cast<size_t>(next_revision - smoother.dropped());
    size_t end = first;
    while (end < smoother.size() && smoother.at(end).t_us <= due) ++end;
    if (end == first) return;
    const std::vector<SmoothedPoint> pts = smoother.SmoothFrom(first);
    for (size_t k = 0; k < end - first; ++k) out->push_back(Revised(pts[k]));
    next_revision = smoother.AbsoluteIndex(end);
  }

  SessionEstimate Revised(const SmoothedPoint& p) const {
    SessionEstimate e;
    e.t_us = p.t_us;
    e.floor = p.floor;
    e.floor_probability = 1.0;
    e.position = p.position;
    e.uncertainty_m = options.smoothed_uncertainty.Radius68(Radius68(p.cov));
    e.revised = true;
    return e;
  }

  // WiFi fixes on every floor the scan makes plausible, weighted by floor.
  std::vector<PositionHypothesis> Hypotheses(const WifiScan& scan, const WifiLikelihood& lik) {
    std::vector<PositionHypothesis> out;
    for (const WifiFix& fix :
         LocateEachFloor(lik, scan, rssi.offset_db(), kMinHypothesisFloorProbability,
                         options.hypothesis_search)) {
      out.push_back({fix.floor, Vec2(fix.x_m, fix.y_m),
                     std::max(kMinHypothesisSigmaM, fix.sigma_m),
                     fix.floor_probabilities[fix.floor], /*biased=*/true});
    }
    return out;
  }

  // A WiFi scan, or (wifi_measured false) a scan made of iBeacon sightings alone, which the
  // heard APs' terms score without the penalty for WiFi APs not heard (none were measured).
  void ApplyScan(const WifiScan& raw, std::vector<SessionEstimate>* estimates,
                 bool wifi_measured = true) {
    if (!UsesX()) return;
    const WifiLikelihood& lik = wifi_measured ? *likelihood : *beacon_likelihood;
    // Join the iBeacon sightings around the scan.
    WifiScan scan = raw;
    while (!recent_beacons.empty() &&
           recent_beacons.front().t_us < scan.t_us - kBeaconJoinWindowUs) {
      recent_beacons.pop_front();
    }
    for (const WifiScan& b : recent_beacons) {
      if (b.t_us <= scan.t_us + kBeaconJoinWindowUs) {
        scan.entries.insert(scan.entries.end(), b.entries.begin(), b.entries.end());
      }
    }
    if (options.mode == TrackMode::kWifiOnly) {
      WifiFix fix = Locate(lik, scan, rssi.offset_db());
      if (fix.valid) {
        last_fix = fix;
        if (fix.sigma_m < kRssiLearningMaxSpreadM && wifi_measured) {
          rssi.Update(*venue_wifi(), fix.floor, fix.x_m, fix.y_m, scan);
        }
      }
      Emit(scan.t_us, estimates);
      return;
    }
    // A filter that only beacons started gives way to the first WiFi scan's fuller evidence.
    if (!filter.initialized() || (wifi_measured && beacon_started)) {
      InitializeFromWifi(scan, lik);
      beacon_started = !wifi_measured && filter.initialized();
      if (filter.initialized()) {
        last_observed_scan_us = scan.t_us;
        chain_next = false;
        Record(scan.t_us, nullptr);
        Emit(scan.t_us, estimates);
      }
      return;
    }
    const WifiScanLikelihood obs(&lik, scan, rssi.offset_db(), options.wifi_flattening);
    const bool check = RecoveryCheckDue(scan.t_us);
    if (check) last_recovery_check_us = scan.t_us;
    const bool recover = check && (!TrustedStart() || filter.collapsed());
    const LandmarkPreference preferred(&obs, &venue);
    const bool prefer = options.landmark_preference && UsesMap();
    if (last_observed_scan_us >= 0) filter.DiffuseBias(1e-6 * (scan.t_us - last_observed_scan_us));
    last_observed_scan_us = scan.t_us;
    if (filter.Observe(prefer ? static_cast<const XSignalLikelihood&>(preferred) : obs,
                       options.wifi_weight,
                       recover ? Hypotheses(scan, lik) : std::vector<PositionHypothesis>())) {
      chain_next = false;
    }
    Record(scan.t_us, nullptr);
    const FilterEstimate f = filter.Estimate();
    if (f.valid && f.uncertainty_m < kRssiLearningMaxSpreadM && wifi_measured) {
      rssi.Update(*venue_wifi(), f.floor, f.position.x(), f.position.y(), scan);
    }
    Emit(scan.t_us, estimates);
  }

  // How long a pending sighting waits for a WiFi scan to join: the join window, and before the
  // session's first WiFi scan kFirstWifiWaitUs (a walk's first scan can come 2-3 s after its
  // first beacons; scans of beacons alone are the poorer evidence).
  int64_t BeaconScanWaitUs() const {
    return last_scan_us < 0 ? kFirstWifiWaitUs : kBeaconJoinWindowUs;
  }

  // No WiFi scan for kWifiLessAfterUs before t_us (or none at all).
  bool WifiLess(int64_t t_us) const {
    return last_scan_us < 0 || t_us - last_scan_us > kWifiLessAfterUs;
  }

  // Once the oldest pending sighting is BeaconScanWaitUs() old and no WiFi scan took it, the
  // sightings of the last kBeaconJoinWindowUs become a beacon-only scan (ApplyScan joins them).
  void MaybeApplyBeaconScan(int64_t now_us, std::vector<SessionEstimate>* estimates,
                            std::vector<Warning>* warnings) {
    if (pending_beacon_us < 0 || now_us - pending_beacon_us < BeaconScanWaitUs() ||
        recent_beacons.empty()) {
      return;
    }
    pending_beacon_us = -1;
    WifiScan scan;
    scan.t_us = recent_beacons.back().t_us;
    if (scan.t_us <= last_beacon_scan_us) return;
    last_beacon_scan_us = scan.t_us;
    ApplyInsOutput(estimates, warnings);
    ApplyScan(scan, estimates, /*wifi_measured=*/false);
  }

  // Whether a scan at t_us meets a recovery check (session.h, recovery_check_interval_s).
  bool RecoveryCheckDue(int64_t t_us) const {
    const FilterEstimate prior = filter.Estimate();
    return last_recovery_check_us < 0 || !prior.valid ||
           prior.uncertainty_m >= options.recovery_check_uncertainty_m ||
           t_us - last_recovery_check_us >=
               static_cast<int64_t>(options.recovery_check_interval_s * 1e6);
  }

  bool MaySearch(const SensorBatchInput& batch) const {
    if (UsesX() && batch.wifi.empty() && !batch.beacons.empty()) {
      return options.mode == TrackMode::kWifiOnly || !filter.initialized();
    }
    if (!UsesX() || batch.wifi.empty()) return false;
    if (options.mode == TrackMode::kWifiOnly || !filter.initialized()) return true;
    if (TrustedStart() && !filter.collapsed()) return false;
    return std::any_of(batch.wifi.begin(), batch.wifi.end(),
                       [&](const WifiScan& scan) { return RecoveryCheckDue(scan.t_us); });
  }

  const WifiModel* venue_wifi() const { return &likelihood->model(); }

  // ---- The resumable state (session.h, SaveState) ----
  void Save(StateWriter& w) const {
    w.Tag(kStateMagic);
    w.U32(kStateVersion);
    w.U8(static_cast<uint8_t>(options.mode));
    w.U32(static_cast<uint32_t>(venue.floors().size()));
    w.Tag("DEVP");
    const DevicePrior& d = options.device;
    for (double v :
         {d.walker_scale, d.walker_scale_steps, d.rssi_offset_db, d.rssi_offset_weight}) {
      w.F64(v);
    }
    w.Tag("SESS");
    SaveFields(w);
    w.Tag("RSSI");
    rssi.SaveState(w);
    w.Tag("TURN");
    turns.SaveState(w);
    w.Tag("CALI");
    calibrator.SaveState(w);
    w.Tag("INSP");
    ins->SaveState(w);
    w.Tag("PFLT");
    filter.SaveState(w);
  }

  // An Impl on `venue` with `o` (but the device prior of the state) holding the state in
  // `bytes`; null, with *why, when they do not fit.
  static std::unique_ptr<Impl> Restore(const Venue& venue, const SessionOptions& o,
                                       std::string_view bytes, std::string* why) {
    StateReader r(bytes);
    SessionOptions restored = o;
    std::unique_ptr<Impl> impl;
    if (ReadHeader(r, venue, o.mode) && ReadDevicePrior(r, &restored.device)) {
      // The calibration and sets of `o.device` go in, and the state's replace them.
      impl = std::make_unique<Impl>(venue, restored);
      if (impl->Load(r) && !r.AtEnd()) {
        r.Fail(std::to_string(r.remaining()) + " trailing bytes after the state");
      }
    }
    if (r.ok()) return impl;
    *why = r.error();
    return nullptr;
  }

  static bool ReadHeader(StateReader& r, const Venue& venue, TrackMode mode) {
    uint32_t magic, version, floors;
    uint8_t state_mode;
    if (!r.U32(&magic)) return false;
    if (magic != kStateMagicU32) return r.Fail("not a session state (wrong magic)");
    if (!r.U32(&version)) return false;
    if (version != kStateVersion) {
      return r.Fail("format version " + std::to_string(version) + ", this engine reads version " +
                    std::to_string(kStateVersion));
    }
    if (!r.U8(&state_mode) || !r.U32(&floors)) return false;
    if (state_mode != static_cast<uint8_t>(mode)) {
      return r.Fail("a state of mode " + std::to_string(state_mode) + ", this engine's mode is " +
                    std::to_string(static_cast<int>(mode)));
    }
    if (floors != venue.floors().size()) {
      return r.Fail("a state for a venue of " + std::to_string(floors) + " floors, this one has " +
                    std::to_string(venue.floors().size()));
    }
    return true;
  }

  static bool ReadDevicePrior(StateReader& r, DevicePrior* d) {
    if (!r.Tag("DEVP", "device prior")) return false;
    for (double* v : {&d->walker_scale, &d->walker_scale_steps, &d->rssi_offset_db,
                      &d->rssi_offset_weight}) {
      if (!r.F64(v)) return false;
    }
    std::string why;
    return d->IsValid(&why) || r.Fail(why);
  }

  // The parts, into this freshly built Impl (Restore discards it if they do not fit).
  bool Load(StateReader& r) {
    return r.Tag("SESS", "session") && LoadFields(r) && r.Tag("RSSI", "RSSI offset") &&
           rssi.LoadState(r) && r.Tag("TURN", "turn detector") && turns.LoadState(r) &&
           r.Tag("CALI", "calibration") && calibrator.LoadState(r) && r.Tag("INSP", "INS") &&
           ins->LoadState(r) && r.Tag("PFLT", "particle filter") && filter.LoadState(r);
  }

  void SaveFields(StateWriter& w) const {
    w.I64(steps);
    w.I64(constrained_steps);
    w.F64(session_scale);
    w.Bool(beacon_started);
    for (int64_t t : {last_t_us, last_scan_us, last_beacon_scan_us, last_recovery_check_us,
                      last_observed_scan_us}) {
      w.I64(t);
    }
    w.Bool(chain_next);
    w.Bool(have_step_delta);
    w.F64(step_delta.x());
    w.F64(step_delta.y());
    w.I64(step_t_us);
    w.F64(step_period_s);
    w.Bool(last_fix.valid);
    w.I32(last_fix.floor);
    for (double v : {last_fix.x_m, last_fix.y_m, last_fix.sigma_m, last_fix.log_likelihood}) {
      w.F64(v);
    }
    w.I32(last_fix.n_terms);
    w.F64Vector(last_fix.floor_probabilities);
  }

  bool LoadFields(StateReader& r) {
    double dx, dy;
    if (!r.I64(&steps) || !r.I64(&constrained_steps) || !r.F64(&session_scale) ||
        !r.Bool(&beacon_started)) {
      return false;
    }
    for (int64_t* t : {&last_t_us, &last_scan_us, &last_beacon_scan_us, &last_recovery_check_us,
                       &last_observed_scan_us}) {
      if (!r.I64(t)) return false;
    }
    if (!r.Bool(&chain_next) || !r.Bool(&have_step_delta) || !r.F64(&dx) || !r.F64(&dy) ||
        !r.I64(&step_t_us) || !r.F64(&step_period_s)) {
      return false;
    }
    step_delta = Vec2(dx, dy);
    if (steps < 0 || constrained_steps < 0 || !(session_scale > 0) ||
        !std::isfinite(session_scale) || !step_delta.allFinite() || !(step_period_s > 0) ||
        !std::isfinite(step_period_s)) {
      return r.Fail("the step counts, scale or last step are invalid");
    }
    return LoadFix(r);
  }

  bool LoadFix(StateReader& r) {
    int32_t floor, n_terms;
    size_t n;
    WifiFix& f = last_fix;
    if (!r.Bool(&f.valid) || !r.I32(&floor) || !r.F64(&f.x_m) || !r.F64(&f.y_m) ||
        !r.F64(&f.sigma_m) || !r.F64(&f.log_likelihood) || !r.I32(&n_terms) ||
        !r.Count(sizeof(double), venue.floors().size(), &n) ||
        !r.F64Array(n, &f.floor_probabilities)) {
      return false;
    }
    f.floor = floor;
    f.n_terms = n_terms;
    if (f.valid && (floor < 0 || floor >= static_cast<int>(venue.floors().size()) ||
                    !std::isfinite(f.x_m) || !std::isfinite(f.y_m))) {
      return r.Fail("the last WiFi fix is not on one of this venue's floors");
    }
    return true;
  }

  const Venue& venue;  // SessionEngine::venue_ holds it for the Impl's life.
  SessionOptions options;
  std::vector<const FloorPlan*> floor_ptrs;
  std::vector<int> ordinals;
  ParticleFilter filter;
  std::unique_ptr<InsPipeline> ins;
  OnlineCalibrator calibrator;
  InsOutput ins_out;
  std::unique_ptr<WifiLikelihood> likelihood;
  std::unique_ptr<WifiLikelihood> beacon_likelihood;  // heard terms only (ApplyScan)
  // The first iBeacon sighting not yet joined to a scan, while no WiFi scan came for
  // kWifiLessAfterUs (-1: none): a walk without WiFi localises on its beacons alone.
  int64_t pending_beacon_us = -1;
  bool beacon_started = false;  // a beacon-only scan initialised the filter, no WiFi scan yet
  RssiOffsetEstimator rssi;
  TurnDetector turns{options.turn};
  WifiFix last_fix;
  std::deque<WifiScan> recent_beacons;
  int64_t last_t_us = 0;
  // The last step's displacement of the filter mean, its time and period.
  bool have_step_delta = false;
  Vec2 step_delta = Vec2::Zero();
  int64_t step_t_us = 0;
  double step_period_s = 0.55;
  int64_t last_scan_us = -1;
  int64_t last_beacon_scan_us = -1;
  int64_t last_recovery_check_us = -1;
  int64_t last_observed_scan_us = -1;  // the filter's bias was last advanced to this scan
  TrajectorySmoother smoother;
  bool chain_next = false;     // the next record continues the smoother's segment
  uint64_t next_revision = 0;  // absolute smoother index of the next fixed-lag revision
  std::vector<SessionEstimate>* revisions_out = nullptr;  // during Process only
  int64_t steps = 0;
  // Steps the map or WiFi constrained, and the filter's mean scale after the last of them.
  int64_t constrained_steps = 0;
  double session_scale = 1.0;
};

SessionEngine::SessionEngine(std::shared_ptr<const Venue> venue, const SessionOptions& options)
    : venue_(std::move(venue)), impl_(std::make_unique<Impl>(*venue_, options)) {
  if (options.initial_position && options.initial_position->floor >= 0 &&
      options.initial_position->floor < static_cast<int>(venue_->floors().size())) {
    const InitialPosition& p = *options.initial_position;
    impl_->filter.Initialize({{p.floor, p.position, p.sigma_m, 1.0}});
  }
}

SessionEngine::~SessionEngine() = default;

std::string SessionEngine::SaveState() const {
  StateWriter w;
  impl_->Save(w);
  return w.Release();
}

bool SessionEngine::RestoreState(std::string_view bytes, std::string* error) {
  std::string why;
  std::unique_ptr<Impl> restored = Impl::Restore(*venue_, impl_->options, bytes, &why);
  if (restored == nullptr) {
    if (error != nullptr) *error = "session state refused: " + why;
    return false;
  }
  impl_ = std::move(restored);
  return true;
}

void SessionEngine::FinishCalibration() {
  if (impl_->options.refine_calibration && impl_->calibrator.Finish()) {
    impl_->ins->SetAccelCalibration(*impl_->calibrator.calibration());
  }
}
SessionSummary SessionEngine::Summary() const {
  const Impl& s = *impl_;
  const DevicePrior& prior = s.options.device;
  SessionSummary out;
  out.calibration = s.calibrator.calibration();
  out.calibration_sets = s.calibrator.sets();
  out.fresh_calibration_sets = s.calibrator.fresh_sets();
  out.calibration_refit = s.calibrator.refit();
  out.calibration_residual = s.calibrator.residual();
  out.rssi_offset_db = s.rssi.offset_db();
  out.rssi_offset_weight = s.rssi.weight();
  out.steps = s.steps;
  const double stored = std::min(prior.walker_scale_steps, kMaxWalkerScaleSteps);
  const double fresh = static_cast<double>(s.constrained_steps);
  out.walker_scale =
      stored + fresh > 0
          ? (stored * prior.walker_scale + fresh * (prior.walker_scale * s.session_scale)) /
                (stored + fresh)
          : prior.walker_scale;
  out.walker_scale_steps = std::min(prior.walker_scale_steps + s.constrained_steps,
                                    kMaxWalkerScaleSteps);
  out.walker_scale_fresh_steps = s.constrained_steps;
  return out;
}
std::vector<SessionEstimate> SessionEngine::SmoothedTrajectory() const {
  std::vector<SessionEstimate> out;
  for (const SmoothedPoint& p : impl_->smoother.SmoothAll()) out.push_back(impl_->Revised(p));
  return out;
}
bool SessionEngine::MaySearch(const SensorBatchInput& batch) const {
  return impl_->MaySearch(batch);
}

void SessionEngine::Process(const SensorBatchInput& batch, std::vector<SessionEstimate>* estimates,
                            std::vector<Warning>* warnings,
                            std::vector<SessionEstimate>* revisions) {
  Impl& s = *impl_;
  s.revisions_out = revisions;
  // Merge the streams in time order: (time, stream, index), stable within a stream.
  enum Kind { kAccel, kGyro, kMag, kRot, kPressure, kBeacon, kWifi };
  struct Item {
    int64_t t;
    int kind;
    size_t i;
  };
  std::vector<Item> items;
  items.reserve(batch.accelerometer.size() + batch.gyroscope.size() + batch.magnetometer.size() +
                batch.rotation_vector.size() + batch.pressure.size() + batch.wifi.size() +
                batch.beacons.size());
  auto add = [&](const auto& v, int kind) {
    for (size_t i = 0; i < v.size(); ++i) items.push_back({v[i].t_us, kind, i});
  };
  add(batch.accelerometer, kAccel);
  add(batch.gyroscope, kGyro);
  add(batch.magnetometer, kMag);
  add(batch.rotation_vector, kRot);
  add(batch.pressure, kPressure);
  add(batch.beacons, kBeacon);
  add(batch.wifi, kWifi);
  std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    return a.t != b.t ? a.t < b.t : a.kind < b.kind;
  });
  int stale_scans = 0;
  const size_t estimates_before = estimates->size();
  for (const Item& it : items) {
    switch (it.kind) {
      case kAccel:
        s.ins->AddAccelerometer(batch.accelerometer[it.i]);
        if (s.options.refine_calibration && s.calibrator.Add(batch.accelerometer[it.i])) {
          s.ins->SetAccelCalibration(*s.calibrator.calibration());
        }
        break;
      case kGyro: s.ins->AddGyroscope(batch.gyroscope[it.i]); break;
      case kMag: s.ins->AddMagnetometer(batch.magnetometer[it.i]); break;
      case kRot: s.ins->AddRotationVector(batch.rotation_vector[it.i]); break;
      case kPressure: s.ins->AddPressure(batch.pressure[it.i]); break;
      case kBeacon:
        if (s.recent_beacons.size() < kMaxPendingBeacons) s.recent_beacons.push_back(batch.beacons[it.i]);
        if (s.pending_beacon_us < 0 && s.WifiLess(it.t)) s.pending_beacon_us = it.t;
        break;
      case kWifi: {
        const WifiScan& scan = batch.wifi[it.i];
        if (scan.t_us <= s.last_scan_us) {
          ++stale_scans;
          break;
        }
        s.last_scan_us = scan.t_us;
        s.pending_beacon_us = -1;  // the scan joins the sightings around it
        s.ApplyInsOutput(estimates, warnings);  // steps up to the scan come first
        s.ApplyScan(scan, estimates);
        break;
      }
    }
    s.last_t_us = std::max(s.last_t_us, it.t);
    s.MaybeApplyBeaconScan(s.last_t_us, estimates, warnings);
  }
  s.ApplyInsOutput(estimates, warnings);
  if (stale_scans > 0) {
    Warning w;
    w.reason = WarningReason::kOutOfOrder;
    w.stream = SensorStream::kWifi;
    w.count = stale_scans;
    w.message = "WiFi scans not newer than the previous scan were dropped";
    warnings->push_back(w);
  }
  // At least one estimate per batch that advanced time.
  if (estimates->size() == estimates_before && !items.empty()) s.Emit(s.last_t_us, estimates);
  s.revisions_out = nullptr;
}

}  // namespace xins::engine
