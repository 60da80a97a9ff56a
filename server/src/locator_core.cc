#include "xins/server/locator_core.h"

#include <boost/asio/post.hpp>

#include <algorithm>
#include <random>

#include "absl/strings/str_cat.h"
#include "xins/engine/ins/calibration.h"
#include "xins/engine/x/wifi_likelihood.h"
#include "xins/engine/x/wifi_locate.h"
#include "xins/server/auth.h"  // ConstantTimeEquals
#include "xins/server/log.h"
#include "xins/server/peer_limits.h"  // Sha256Hex

namespace xins::server {
namespace {

constexpr size_t kMaxDeviceIdBytes = 128;

int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}


// A device-state write that failed: logged (without the device id) and counted, so that a
// store that stops taking them shows; the session itself has ended and loses nothing else.
void CheckDeviceStateWrite(const absl::Status& status, const char* what,
                           MetricsRegistry* metrics) {
  if (status.ok()) return;
  Log(LogLevel::kWarning, "device state not saved",
      {{"state", what}, {"error", std::string(status.message())}});
  if (metrics != nullptr) metrics->Add(metric::kDeviceStateWriteFailures, {{"state", what}});
}

// What a session refined, written back when it ends (see TrackSession): the calibration sets
// it found with the stored ones and the refit on them, its walker's step-length scale, and its
// device model's RSSI offset.
void WriteDeviceState(engine::SessionEngine* engine, mapstore::Store* store,
                      MetricsRegistry* metrics, const std::string& device_id,
                      const std::string& device_model, double initial_rssi_weight) {
  engine->FinishCalibration();
  const engine::SessionSummary summary = engine->Summary();
  if (!device_id.empty() && summary.fresh_calibration_sets > 0) {
    // Read and written in one transaction, merged with what is stored now: another session
    // of the same device may have ended since this one loaded its state.
    const absl::Status calibration = store->UpdateDeviceCalibration(
        device_id, [&summary](const std::optional<mapstore::DeviceCalibration>& stored) {
          mapstore::DeviceCalibration c;
          if (summary.calibration_refit) {
            c.fit = *summary.calibration;
            c.static_sets = static_cast<int>(summary.calibration_sets.size());
            c.residual = summary.calibration_residual;
          } else if (stored && stored->fitted) {
            c = *stored;  // new sets but no refit: the stored fit stays as it is
          } else {
            c.fitted = false;
          }
          // This session's sets first (fresh, then those it started from), then any another
          // session stored meanwhile; MergeCalibrationSets drops repeats.
          c.sets = engine::MergeCalibrationSets(
              stored ? stored->sets : std::vector<engine::CalibrationSet>(),
              summary.calibration_sets);
          return std::optional<mapstore::DeviceCalibration>(std::move(c));
        });
    CheckDeviceStateWrite(calibration, "calibration", metrics);
  }
  if (!device_id.empty() && summary.walker_scale_fresh_steps > 0) {
    mapstore::DeviceWalkerState walker;
    walker.device_id = device_id;
    walker.step_scale =
        std::clamp(summary.walker_scale, mapstore::DeviceWalkerState::kMinStepScale,
                   mapstore::DeviceWalkerState::kMaxStepScale);
    walker.steps = summary.walker_scale_steps;
    CheckDeviceStateWrite(store->PutDeviceWalker(walker), "walker", metrics);
  }
  if (device_model.empty() || !(summary.rssi_offset_weight > initial_rssi_weight)) return;
  mapstore::DeviceModelState state;
  state.model = device_model;
  state.rssi_offset_db = summary.rssi_offset_db;
  state.weight = summary.rssi_offset_weight;
  CheckDeviceStateWrite(store->PutDeviceModel(state), "rssi_offset", metrics);
}

// What earlier sessions learnt about this phone and its model (best effort: a store error
// only means starting from the defaults).
engine::DevicePrior ReadDevicePrior(mapstore::Store* store, const std::string& device_id,
                                    const std::string& device_model) {
  engine::DevicePrior prior;
  if (auto cal = store->GetDeviceCalibration(device_id); cal.ok() && cal->has_value()) {
    if ((*cal)->fitted) prior.calibration = (*cal)->fit;
    prior.calibration_sets = std::move((*cal)->sets);
  }
  if (auto w = store->GetDeviceWalker(device_id); w.ok() && w->has_value()) {
    // A row out of range (written by something else than xinsd) is ignored, not an error.
    if ((*w)->ValuesInRange()) {
      prior.walker_scale = (*w)->step_scale;
      prior.walker_scale_steps = (*w)->steps;
    }
  }
  if (!device_model.empty()) {
    if (auto m = store->GetDeviceModel(device_model); m.ok() && m->has_value()) {
      prior.rssi_offset_db = (*m)->rssi_offset_db;
      prior.rssi_offset_weight = (*m)->weight;
    }
  }
  return prior;
}

}  // namespace

TrackSession::TrackSession(SessionLanes* lanes, mapstore::Store* store, MetricsRegistry* metrics,
                           std::shared_ptr<const engine::Venue> v,
                           const engine::SessionOptions& options, std::string id,
                           std::string model)
    : queue(std::make_shared<SessionQueue>(lanes)),
      venue(v),
      engine(std::make_unique<engine::SessionEngine>(std::move(v), options)),
      device_id(std::move(id)),
      device_model(std::move(model)),
      started_unix_ms(NowUnixMs()),
      walker_scale(options.device.walker_scale),
      pool_(lanes->workers()),
      store_(store),
      metrics_(metrics),
      initial_rssi_weight_(engine->Summary().rssi_offset_weight) {
  Touch();
}

TrackSession::~TrackSession() {
  // No batch task holds the session any more: the engine is quiet. Its last calibration refit
  // and the store writes run on the worker pool, not on the thread that dropped the last
  // reference (often a gRPC thread, which never runs filter work).
  if (!store_ || device_state_saved_) return;
  boost::asio::post(*pool_, [engine = std::move(engine), store = store_, metrics = metrics_,
                             device_id = device_id, device_model = device_model,
                             initial = initial_rssi_weight_] {
    WriteDeviceState(engine.get(), store, metrics, device_id, device_model, initial);
  });
}

void TrackSession::SaveDeviceState() {
  if (!store_ || device_state_saved_.exchange(true)) return;
  WriteDeviceState(engine.get(), store_, metrics_, device_id, device_model,
                   initial_rssi_weight_);
}

v1::TrackSmoothed TrackSession::SmoothedTrack() const {
  v1::TrackSmoothed out;
  for (const engine::SessionEstimate& e : engine->SmoothedTrajectory()) {
    ToProtoEstimate(e, *venue, out.add_estimates());
  }
  return out;
}

void TrackSession::SetCheckpointListener(std::function<void(uint64_t)> listener) {
  std::lock_guard<std::mutex> lock(mu_);
  on_checkpoint_ = std::move(listener);
}

std::function<void(uint64_t)> TrackSession::CheckpointListener() const {
  std::lock_guard<std::mutex> lock(mu_);
  return on_checkpoint_;
}

std::optional<TrackSession::Last> TrackSession::LastEstimate() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_;
}

void TrackSession::SetLastEstimate(const v1::TrackEstimate& estimate) {
  Last last{estimate.estimate(), NowUnixMs(), std::nullopt};
  if (estimate.has_guidance() && guide.has_value()) {
    last.guidance = estimate.guidance();
    if (const v1::RouteResponse* route = guide->route()) *last.guidance->mutable_route() = *route;
  }
  std::lock_guard<std::mutex> lock(mu_);
  last_ = std::move(last);
}

absl::Status ValidateStart(const v1::TrackStart& start) {
  if (start.venue_id().empty()) {
    return absl::InvalidArgumentError("start.venue_id is required");
  }
  if (start.device_id().empty() || start.device_id().size() > kMaxDeviceIdBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("start.device_id is required, 1 to ", kMaxDeviceIdBytes, " bytes"));
  }
  const auto& o = start.options();
  if (!v1::TrackMode_IsValid(o.mode())) {
    return absl::InvalidArgumentError(absl::StrCat("start.options.mode ", o.mode(), " is unknown"));
  }
  if (o.mode() == v1::TRACK_MODE_PDR_ONLY && !o.has_initial_position()) {
    return absl::InvalidArgumentError(
        "start.options.mode TRACK_MODE_PDR_ONLY needs "
        "start.options.initial_position");
  }
  if (o.min_particles() < 0 || o.max_particles() < 0 ||
      (o.max_particles() > 0 && o.min_particles() > o.max_particles())) {
    return absl::InvalidArgumentError(
        "start.options: particle bounds must be >= 0 and min_particles <= "
        "max_particles");
  }
  if (start.has_destination()) return ValidateDestination(start.destination(), "start.destination");
  return absl::OkStatus();
}

absl::StatusOr<engine::SessionOptions> EngineOptionsFor(const v1::TrackStart& start,
                                                       const engine::Venue& venue,
                                                       mapstore::Store* store) {
  engine::SessionOptions options;
  const auto& o = start.options();
  options.mode = ToEngineMode(o.mode());
  options.seed = o.seed() != 0 ? o.seed() : (std::random_device{}() | 1u);
  if (o.smoothing_lag_s() != 0) {
    options.smoothing_lag_s = std::max(0.0, o.smoothing_lag_s());  // negative: none
  }
  if (o.min_particles() > 0) options.filter.min_particles = o.min_particles();
  if (o.max_particles() > 0) options.filter.max_particles = o.max_particles();
  options.filter.initial_particles = std::clamp(
      options.filter.initial_particles, options.filter.min_particles, options.filter.max_particles);
  if (o.has_initial_position()) {
    const v1::Estimate& p = o.initial_position();
    const engine::Floor* floor = venue.FindFloorByName(p.floor());
    if (!floor) {
      return absl::InvalidArgumentError(absl::StrCat("start.options.initial_position.floor '",
                                                     p.floor(), "' is not a floor of venue '",
                                                     venue.id(), "'"));
    }
    engine::InitialPosition init;
    init.floor = static_cast<int>(floor - venue.floors().data());
    init.position = engine::Vec2(p.x_m(), p.y_m());
    init.sigma_m = p.uncertainty_m() > 0 ? p.uncertainty_m() : 2.0;
    options.initial_position = init;
  }
  options.device = ReadDevicePrior(store, start.device_id(), start.device_model());
  std::string why;
  if (!options.IsValid(&why)) {
    return absl::InvalidArgumentError(absl::StrCat("start.options: ", why));
  }
  return options;
}

absl::StatusOr<StartedSession> LocatorCore::StartSession(const v1::TrackStart& start) {
  if (absl::Status st = ValidateStart(start); !st.ok()) return st;
  auto snapshot = Published(start.venue_id());
  if (!snapshot.ok()) return snapshot.status();
  const std::shared_ptr<const engine::Venue>& venue = *snapshot;

  auto engine_options = EngineOptionsFor(start, *venue, store_);
  if (!engine_options.ok()) return engine_options.status();
  const engine::SessionOptions& options = *engine_options;
  const auto& o = start.options();
  if (start.has_destination()) {
    if (absl::Status st = ValidateDestination(start.destination(), "start.destination", venue.get());
        !st.ok()) {
      return st;
    }
  }

  StartedSession out;
  out.session =
      std::make_shared<TrackSession>(lanes_, store_, metrics_, venue, options,
                                     start.device_id(), start.device_model());
  if (start.has_destination()) {
    out.session->Guide(DestinationChange{start.destination(), start.accessible()});
  }
  out.started.set_venue_id(venue->id());
  out.started.set_map_version(venue->version());
  out.started.set_mode(o.mode() == v1::TRACK_MODE_UNSPECIFIED ? v1::TRACK_MODE_FULL : o.mode());
  out.started.set_seed(options.seed);
  out.started.set_step_scale(options.device.walker_scale);
  out.started.set_step_scale_steps(options.device.walker_scale_steps);
  if (checkpoints_) {
    out.started.set_checkpoint_interval_ms(
        static_cast<int32_t>(checkpoints_->options().interval.count()));
  }
  if (!record_dir_.empty()) {
    auto recorder = SessionRecorder::Create(record_dir_, start);
    if (!recorder.ok()) {
      Log(LogLevel::kWarning, "recording: this session is not recorded",
          {{"error", std::string(recorder.status().message())}});
    } else {
      out.session->recorder = *std::move(recorder);
    }
  }
  return out;
}

namespace {

void CountDropped(MetricsRegistry* metrics, const std::vector<v1::TrackWarning>& warnings,
                  size_t from) {
  for (size_t i = from; i < warnings.size(); ++i) {
    const v1::TrackWarning& w = warnings[i];
    metrics->Add(metric::kDroppedSamples,
                 {{"stream", w.stream()}, {"reason", v1::TrackWarning::Reason_Name(w.reason())}},
                 w.count());
  }
}

}  // namespace

absl::Status LocatorCore::ConvertBatch(const v1::SensorBatch& batch,
                                       engine::SensorBatchInput* out,
                                       std::vector<v1::TrackWarning>* warnings,
                                       std::optional<DestinationChange>* change) {
  change->reset();
  if (batch.clear_destination() && batch.has_destination()) {
    return absl::InvalidArgumentError("batch: set destination or clear_destination, not both");
  }
  if (batch.has_destination()) {
    if (absl::Status st = ValidateDestination(batch.destination(), "batch.destination"); !st.ok()) {
      return st;
    }
    *change = DestinationChange{batch.destination(), batch.accessible()};
  } else if (batch.clear_destination()) {
    *change = DestinationChange{};
  }
  const size_t before = warnings->size();
  absl::Status st = ToEngineBatch(batch, limits_, out, warnings);
  CountDropped(metrics_, *warnings, before);
  return st;
}

void LocatorCore::PostBatch(std::shared_ptr<TrackSession> session, engine::SensorBatchInput input,
                            std::optional<v1::SensorBatch> raw,
                            std::optional<DestinationChange> change,
                            std::function<void(BatchResult)> done) {
  // The input is read by the queue's question (at the task's turn) and by the task.
  auto batch = std::make_shared<const engine::SensorBatchInput>(std::move(input));
  TrackSession* s = session.get();
  s->queue->Post(
      [this, session = std::move(session), batch, raw = std::move(raw), change = std::move(change),
       done = std::move(done)] {
        if (change.has_value()) session->Guide(*change);
        done(ProcessBatch(session.get(), *batch, raw ? &*raw : nullptr));
      },
      // Asked while the task above is queued, so the session is alive.
      [s, batch] { return s->engine->MaySearch(*batch); });
}

BatchResult LocatorCore::ProcessBatch(TrackSession* session,
                                      const engine::SensorBatchInput& input,
                                      const v1::SensorBatch* raw) {
  const auto started = std::chrono::steady_clock::now();
  session->Touch();
  if (session->recorder && raw) session->recorder->Write(*raw);
  std::vector<engine::SessionEstimate> estimates, revisions;
  std::vector<engine::Warning> engine_warnings;
  session->engine->Process(input, &estimates, &engine_warnings, &revisions);
  BatchResult out;
  out.warnings.reserve(engine_warnings.size());
  for (const auto& w : engine_warnings) out.warnings.push_back(ToProtoWarning(w, input.seq));
  out.estimates.reserve(estimates.size() + revisions.size());
  auto add = [&](const engine::SessionEstimate& e) {
    v1::TrackEstimate te;
    ToProtoEstimate(e, *session->venue, te.mutable_estimate());
    te.set_batch_seq(input.seq);
    te.set_revised(e.revised);
    out.estimates.push_back(std::move(te));
  };
  for (const auto& e : estimates) add(e);
  CountDropped(metrics_, out.warnings, 0);
  if (session->guide.has_value()) {
    for (v1::TrackEstimate& te : out.estimates) session->guide->Guide(*session->venue, &te, &out.warnings);
  }
  if (!out.estimates.empty()) {
    session->SetLastEstimate(out.estimates.back());
    metrics_->Observe(metric::kParticles, {}, out.estimates.back().estimate().particles());
  }
  // The revisions (each marked revised by the engine) follow the batch's live estimates.
  for (const auto& e : revisions) add(e);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  metrics_->Observe(metric::kBatchSeconds, {}, out.seconds);
  metrics_->Add(metric::kBatches, {});
  session->last_batch_seq = input.seq;
  const auto now = std::chrono::steady_clock::now();
  if (checkpoints_ && session->checkpoint_identity && now >= session->next_checkpoint) {
    session->next_checkpoint = now + checkpoints_->options().interval;
    checkpoints_->Enqueue(session->checkpoint_identity->session_id, TakeCheckpoint(session),
                          session->CheckpointListener());
  }
  return out;
}

void LocatorCore::EnableCheckpoints(Checkpoints* checkpoints, VersionFetcher fetch_version) {
  checkpoints_ = checkpoints;
  fetch_version_ = std::move(fetch_version);
}

void LocatorCore::IdentifyForCheckpoints(TrackSession* session, const v1::TrackStart& start,
                                         const v1::TrackStarted& started) const {
  if (!checkpoints_ || session->checkpoint_identity) return;
  TrackSession::CheckpointIdentity id;
  id.session_id = started.session_id();
  id.start = start;
  id.start.clear_resume_session_id();
  id.start.clear_resume_token();
  id.started = started;
  id.started.clear_resume_token();
  id.started.set_resumed(false);
  id.started.clear_resume_from_seq();
  id.resume_token_sha256 = Sha256Hex(started.resume_token());
  session->checkpoint_identity = std::move(id);
}

v1::SessionCheckpoint LocatorCore::TakeCheckpoint(TrackSession* session) const {
  const auto t0 = std::chrono::steady_clock::now();
  const TrackSession::CheckpointIdentity& id = *session->checkpoint_identity;
  v1::SessionCheckpoint out;
  *out.mutable_start() = id.start;
  *out.mutable_started() = id.started;
  out.set_resume_token_sha256(id.resume_token_sha256);
  out.set_batch_seq(session->last_batch_seq);
  out.set_engine_state(session->engine->SaveState());
  out.set_saved_unix_ms(NowUnixMs());
  metrics_->Observe(metric::kCheckpointSeconds, {},
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return out;
}

void LocatorCore::Checkpoint(std::shared_ptr<TrackSession> session, bool sync,
                             std::function<void()> then) {
  if (!checkpoints_ || !session->checkpoint_identity) {
    if (then) then();
    return;
  }
  TrackSession* s = session.get();
  s->queue->Post([this, session = std::move(session), sync, then = std::move(then)] {
    v1::SessionCheckpoint checkpoint = TakeCheckpoint(session.get());
    const std::string& id = session->checkpoint_identity->session_id;
    if (sync) {
      auto listener = session->CheckpointListener();
      if (checkpoints_->Write(id, checkpoint).ok() && listener) listener(checkpoint.batch_seq());
    } else {
      checkpoints_->Enqueue(id, std::move(checkpoint), session->CheckpointListener());
    }
    if (then) then();
  });
}

absl::StatusOr<StartedSession> LocatorCore::RestoreSession(const std::string& session_id,
                                                           std::string_view resume_token) {
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<StartedSession> out = Restore(session_id, resume_token);
  const absl::Status& st = out.status();
  const char* result = st.ok()                       ? "ok"
                       : absl::IsNotFound(st)        ? "not_found"
                       : absl::IsUnavailable(st)     ? "unavailable"
                       : absl::IsPermissionDenied(st) || absl::IsUnauthenticated(st) ? "refused"
                                                                                      : "error";
  metrics_->Add(metric::kRestores, {{"result", result}});
  if (st.ok()) {
    metrics_->Observe(metric::kRestoreSeconds, {},
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  } else if (!absl::IsNotFound(st)) {
    Log(LogLevel::kWarning, "session not restored from its checkpoint",
        {{"error", std::string(st.message())}});
  }
  return out;
}

absl::StatusOr<StartedSession> LocatorCore::Restore(const std::string& session_id,
                                                    std::string_view resume_token) {
  if (!checkpoints_) return absl::NotFoundError("this xinsd keeps no session checkpoints");
  auto checkpoint = checkpoints_->Read(session_id);
  if (!checkpoint.ok()) return checkpoint.status();
  if (!ConstantTimeEquals(Sha256Hex(resume_token), checkpoint->resume_token_sha256())) {
    return absl::UnauthenticatedError("wrong resume_token for this session");
  }
  const v1::TrackStarted& pinned = checkpoint->started();
  auto venue = venues_(pinned.venue_id(), pinned.map_version());
  if (!venue.ok() && absl::IsNotFound(venue.status()) && fetch_version_) {
    if (absl::Status st = fetch_version_(pinned.venue_id(), pinned.map_version()); !st.ok()) {
      return st;
    }
    venue = venues_(pinned.venue_id(), pinned.map_version());
  }
  if (!venue.ok()) return venue.status();
  v1::TrackStart start = checkpoint->start();
  start.mutable_options()->set_seed(pinned.seed());
  auto options = EngineOptionsFor(start, **venue, store_);
  if (!options.ok()) return options.status();
  StartedSession out;
  out.session = std::make_shared<TrackSession>(lanes_, store_, metrics_, *venue, *options,
                                               start.device_id(), start.device_model());
  std::string error;
  if (!out.session->engine->RestoreState(checkpoint->engine_state(), &error)) {
    return absl::FailedPreconditionError(
        absl::StrCat("the session's checkpoint does not restore (", error,
                     "); start a new session"));
  }
  out.session->last_batch_seq = checkpoint->batch_seq();
  // The start's destination comes back with it (a route from the restored estimate); one a
  // batch set later is not in the checkpoint.
  if (start.has_destination()) {
    out.session->Guide(DestinationChange{start.destination(), start.accessible()});
  }
  out.started = pinned;
  out.started.set_session_id(session_id);
  out.started.set_resume_token(std::string(resume_token));
  out.started.set_resumed(true);
  out.started.set_resume_from_seq(checkpoint->batch_seq());
  out.started.set_checkpoint_interval_ms(static_cast<int32_t>(checkpoints_->options().interval.count()));
  IdentifyForCheckpoints(out.session.get(), checkpoint->start(), out.started);
  return out;
}

absl::StatusOr<RoutePlanner::SessionPosition> LocatorCore::SessionPosition(
    const std::string& id, std::string_view resume_token) const {
  absl::StatusOr<SessionRegistry::Listed> listed =
      absl::NotFoundError(absl::StrCat("no live session '", id.substr(0, 64), "'"));
  if (sessions_ != nullptr && !id.empty() && id.size() <= 128) {
    listed = sessions_->Find(id, resume_token);
  }
  if (!listed.ok()) {
    return absl::Status(listed.status().code(),
                        absl::StrCat(listed.status().message(), " here; a route from a session "
                                     "needs its id and resume_token (TrackStarted)"));
  }
  if (listed->session == nullptr) return absl::NotFoundError("the session has no engine");
  RoutePlanner::SessionPosition out;
  out.venue_id = listed->venue_id;
  if (auto last = listed->session->LastEstimate()) out.estimate = last->estimate;
  out.walker_scale = listed->session->walker_scale;
  return out;
}

absl::StatusOr<std::shared_ptr<const engine::Venue>> LocatorCore::Published(
    const std::string& venue_id) {
  auto venue = store_->GetVenue(venue_id);
  if (!venue.ok()) return venue.status();
  if (venue->published_version == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("venue '", venue_id,
                     "' has no published map version yet; upload its floors and call "
                     "MapAdmin.Publish"));
  }
  return venues_(venue->id, venue->published_version);
}

absl::StatusOr<v1::LocateResponse> LocatorCore::Locate(const v1::LocateRequest& request) {
  if (request.venue_id().empty()) return absl::InvalidArgumentError("venue_id is required");
  if (request.wifi().aps_size() == 0 && request.beacons_size() == 0) {
    return absl::InvalidArgumentError("a LocateRequest needs entries in wifi.aps or beacons");
  }
  if (request.wifi().aps_size() > limits_.max_aps_per_scan) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the WiFi scan has ", request.wifi().aps_size(), " APs; the limit is ",
                     limits_.max_aps_per_scan));
  }
  if (request.beacons_size() > limits_.max_beacons) {
    return absl::ResourceExhaustedError(absl::StrCat("the request has ", request.beacons_size(),
                                                     " beacons; the limit is ",
                                                     limits_.max_beacons));
  }
  if (request.device_model().size() > mapstore::kMaxDeviceModelBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("device_model is longer than ", mapstore::kMaxDeviceModelBytes, " bytes"));
  }
  auto snapshot = Published(request.venue_id());
  if (!snapshot.ok()) return snapshot.status();
  const engine::Venue& venue = **snapshot;
  const engine::WifiModel* model = venue.wifi_model();
  if (model == nullptr || model->num_floors() != static_cast<int>(venue.floors().size())) {
    return absl::FailedPreconditionError(
        absl::StrCat("venue '", venue.id(), "' version ", venue.version(),
                     " has no WiFi survey; upload fingerprints (MapAdmin.UploadSurvey) and "
                     "publish again"));
  }
  engine::WifiScan scan;
  const int dropped = ToEngineScan(request.wifi(), request.beacons(), &scan);
  if (scan.entries.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("no usable entries in the scan (", dropped,
                     " dropped: a BSSID must be a MAC address like aa:bb:cc:dd:ee:ff)"));
  }
  double offset_db = 0;
  if (!request.device_model().empty()) {
    auto state = store_->GetDeviceModel(request.device_model());
    if (state.ok() && state->has_value()) offset_db = (*state)->rssi_offset_db;
  }
  const engine::WifiLikelihood likelihood(model);
  const engine::WifiFix fix = engine::Locate(likelihood, scan, offset_db);
  if (!fix.valid || fix.floor < 0 || fix.floor >= static_cast<int>(venue.floors().size())) {
    return absl::NotFoundError(absl::StrCat(
        "no position: the scan's ", scan.entries.size(),
        " entries match none of the access points surveyed in venue '", venue.id(), "'"));
  }
  v1::LocateResponse out;
  v1::Estimate* e = out.mutable_estimate();
  e->set_t_us(scan.t_us);
  const engine::Floor& floor = venue.floors()[fix.floor];
  e->set_floor(floor.name);
  e->set_floor_ordinal(floor.ordinal);
  e->set_x_m(fix.x_m);
  e->set_y_m(fix.y_m);
  // The 68% radius, calibrated as a wifi_only session's (engine::UncertaintyCalibration).
  static const engine::UncertaintyCalibration kWifi = engine::SessionOptions().wifi_uncertainty;
  e->set_uncertainty_m(kWifi.Radius68(fix.sigma_m));
  if (fix.floor < static_cast<int>(fix.floor_probabilities.size())) {
    e->set_floor_confidence(static_cast<float>(fix.floor_probabilities[fix.floor]));
  }
  out.set_map_version(venue.version());
  return out;
}

}  // namespace xins::server
