// Locator's logic, shared by the gRPC service (Track, Locate) and the HTTP JSON session API:
// protobuf in, engine work, protobuf or absl::Status out. Transport concerns (streams, HTTP
// connections, authentication of resumes) stay in the adapters.
//
//   StartSession   a TrackStart checked on its own (ValidateStart), then against the store: the
//                  venue must exist (NOT_FOUND) and have a published version
//                  (FAILED_PRECONDITION); the session pins that version's immutable snapshot
//                  and gets an engine::SessionEngine configured from start.options, with its
//                  own SessionQueue (session_queue.h). May block on SQLite: call it on the
//                  worker pool.
//   PostBatch      one converted batch through the session's engine, queued after the
//                  session's earlier tasks (on the search lane when the engine may search). It
//                  records the newest estimate (TrackSession::LastEstimate, for operators' GET
//                  /v1/sessions), counts the batch in the metrics, and hands the result to
//                  `done` on the thread that ran it.
//   Locate         the WiFi-only fix of one scan (engine/x/wifi_locate.h Locate) against the
//                  venue's published version: NOT_FOUND for an unknown venue,
//                  FAILED_PRECONDITION without a published version or a survey, and NOT_FOUND
//                  when the scan matches none of the surveyed access points. May block.
#ifndef XINS_SERVER_LOCATOR_CORE_H_
#define XINS_SERVER_LOCATOR_CORE_H_

#include <boost/asio/thread_pool.hpp>
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "xins/engine/fusion/session.h"
#include "xins/engine/map/venue.h"
#include "xins/mapstore/store.h"
#include "xins/server/checkpoints.h"
#include "xins/server/convert.h"
#include "xins/server/metrics.h"
#include "xins/server/recorder.h"
#include "xins/server/route_planner.h"
#include "xins/server/session_guide.h"
#include "xins/server/session_queue.h"
#include "xins/server/session_registry.h"
#include "xins/v1/locator.pb.h"

namespace xins::server {

// Loads the immutable snapshot of a published venue version (cached by the map
// store).
using VenueLoader = std::function<absl::StatusOr<std::shared_ptr<const engine::Venue>>(
    const std::string& venue_id, int64_t version)>;

// A session's engine and the queue its tasks run in. Shared by its adapter (a Track
// reactor or an HTTP session) and the batch tasks in flight, so it outlives
// whichever ends first.
//
// Device state improves over sessions: a session starts from its device's stored accelerometer
// calibration (and quasi-static sets) and its device model's RSSI offset, and when it ends (the
// last reference drops, unless SaveDeviceState ran before) its engine moves to the worker pool,
// which finishes its calibration and writes back what it refined: the sets it found
// with the stored ones and the calibration refit on them (engine OnlineCalibrator), and the
// offset. Two sessions of one device at once: each merges its sets with what the other stored
// (Store::UpdateDeviceCalibration); the last refit to end is the fit.
// A batch's change of a guided session's destination: a new one, or none (to unset).
struct DestinationChange {
  std::optional<v1::RouteEndpoint> to;
  bool accessible = false;
};

class TrackSession {
 public:
  // `metrics` (may be null) counts the device-state writes that fail.
  TrackSession(SessionLanes* lanes, mapstore::Store* store, MetricsRegistry* metrics,
               std::shared_ptr<const engine::Venue> venue, const engine::SessionOptions& options,
               std::string device_id, std::string device_model);
  ~TrackSession();

  // Every task that uses the engine goes through it.
  const std::shared_ptr<SessionQueue> queue;
  const std::shared_ptr<const engine::Venue> venue;
  // Used by `queue`'s tasks only; handed to the worker pool when the session ends.
  std::unique_ptr<engine::SessionEngine> engine;
  const std::string device_id;
  const std::string device_model;
  const int64_t started_unix_ms;
  // The walker's step-length scale the session started from (learnt by the device's earlier
  // sessions): the pace of a route's ETA from this session.
  const double walker_scale;
  // A guided session's guide (session_guide.h); used by `queue`'s tasks only.
  std::optional<SessionGuide> guide;
  void Guide(const DestinationChange& change) {
    if (change.to.has_value()) {
      guide.emplace(*change.to, change.accessible, kWalkingSpeedMps * walker_scale);
    } else {
      guide.reset();
    }
  }

  // The newest estimate and when it was made (Unix ms); nullopt before the
  // first. Any thread. A guided session's comes with its guidance, the route it follows in it
  // (for the viewer).
  struct Last {
    v1::Estimate estimate;
    int64_t unix_ms = 0;
    std::optional<v1::Guidance> guidance;
  };
  std::optional<Last> LastEstimate() const;
  void SetLastEstimate(const v1::TrackEstimate& estimate);
  // The session's whole trajectory smoothed (engine::SessionEngine::SmoothedTrajectory); a
  // task of `queue`, like every use of the engine.
  v1::TrackSmoothed SmoothedTrack() const;

  // When the session last took a batch (or started); any thread. The registry's idle sweep
  // reads it.
  void Touch() { last_active_ = std::chrono::steady_clock::now().time_since_epoch().count(); }
  std::chrono::steady_clock::time_point last_active() const {
    return std::chrono::steady_clock::time_point(std::chrono::steady_clock::duration(last_active_.load()));
  }

  // Fleet checkpoints (checkpoints.h). What a checkpoint carries besides the engine state: set
  // by the adapter once the session is registered, before its first batch; read by `queue`'s
  // tasks.
  struct CheckpointIdentity {
    std::string session_id;
    v1::TrackStart start;      // without resume fields
    v1::TrackStarted started;  // without the resume token
    std::string resume_token_sha256;
  };
  std::optional<CheckpointIdentity> checkpoint_identity;
  // The newest batch the engine consumed (any thread), and when the next periodic checkpoint
  // is due (`queue`'s tasks).
  std::atomic<uint64_t> last_batch_seq{0};
  std::chrono::steady_clock::time_point next_checkpoint{};
  // Told each stored checkpoint's batch_seq: the stream attached now (any thread).
  void SetCheckpointListener(std::function<void(uint64_t)> listener);
  std::function<void(uint64_t)> CheckpointListener() const;

  // Set when xinsd runs with --record-dir; used by `queue`'s tasks only.
  std::unique_ptr<SessionRecorder> recorder;

  // Writes back what the session refined (see the class comment) now, as a task of `queue`,
  // once its last batch is done: a Track stream the client closed does this before its final
  // status, so a session started after that status starts from it. Later calls, and the
  // destructor, then write nothing.
  void SaveDeviceState();

 private:
  std::atomic<std::chrono::steady_clock::rep> last_active_{0};
  std::atomic<bool> device_state_saved_{false};
  boost::asio::thread_pool* const pool_;
  mapstore::Store* const store_;
  MetricsRegistry* const metrics_;
  const double initial_rssi_weight_;
  mutable std::mutex mu_;
  std::optional<Last> last_;
  std::function<void(uint64_t)> on_checkpoint_;  // guarded by mu_
};

// What a started session is, before an adapter registers it.
struct StartedSession {
  std::shared_ptr<TrackSession> session;
  // venue_id, map_version, mode and seed filled in; session_id and resume_token
  // are the adapter's (it registers the session).
  v1::TrackStarted started;
};

// The responses to one batch, in the order Track writes them: warnings, then
// estimates.
struct BatchResult {
  std::vector<v1::TrackWarning> warnings;
  std::vector<v1::TrackEstimate> estimates;
  double seconds = 0;  // engine time
};

// Checks a start message on its own (no store access).
absl::Status ValidateStart(const v1::TrackStart& start);

// The engine options a (valid) start asks for on `venue`, with what earlier sessions learnt
// about the phone and its model from `store` (its stored accelerometer calibration, its model's
// RSSI offset; best effort). A zero seed is drawn from the OS here. The service and a caller
// running the engine in-process get the same options, hence the same estimates.
absl::StatusOr<engine::SessionOptions> EngineOptionsFor(const v1::TrackStart& start,
                                                       const engine::Venue& venue,
                                                       mapstore::Store* store);

class LocatorCore {
 public:
  // record_dir: xinsd --record-dir (recorder.h); empty = sessions are not recorded.
  LocatorCore(mapstore::Store* store, VenueLoader venues, MetricsRegistry* metrics,
              SessionLanes* lanes, BatchLimits limits = {}, std::string record_dir = "")
      : store_(store),
        venues_(std::move(venues)),
        metrics_(metrics),
        lanes_(lanes),
        limits_(limits),
        record_dir_(std::move(record_dir)),
        routes_([this](const std::string& venue_id) { return Published(venue_id); },
                [this](const std::string& id, std::string_view token) {
                  return SessionPosition(id, token);
                }) {}

  const BatchLimits& limits() const { return limits_; }
  boost::asio::thread_pool* pool() const { return lanes_->workers(); }
  // Whether PostBatch wants the batch's protobuf (to record it).
  bool recording() const { return !record_dir_.empty(); }

  absl::StatusOr<StartedSession> StartSession(const v1::TrackStart& start);

  // Fleet checkpoints (checkpoints.h), off when never called. `fetch_version` (may be empty)
  // copies a map version this replica lacks from the fleet's map source (MapSync).
  using VersionFetcher = std::function<absl::Status(const std::string& venue_id, int64_t)>;
  void EnableCheckpoints(Checkpoints* checkpoints, VersionFetcher fetch_version);
  Checkpoints* checkpoints() const { return checkpoints_; }
  // The registered session's identity for its checkpoints (TrackSession::CheckpointIdentity).
  void IdentifyForCheckpoints(TrackSession* session, const v1::TrackStart& start,
                              const v1::TrackStarted& started) const;
  // Checkpoints the session as a task of its queue, after its batches so far: written by the
  // writer thread (sync false), or at once in the task (sync true, a drain); then `then` runs
  // in the task (may be empty). Without checkpoints or an identity, nothing is written and
  // `then` runs at once, on the caller's thread.
  void Checkpoint(std::shared_ptr<TrackSession> session, bool sync, std::function<void()> then);
  // A resume of a session this xinsd does not hold: from its checkpoint, its token checked
  // (UNAUTHENTICATED), on the version it pinned (copied from the map source if missing), its
  // engine restored. `started` comes back with the session id and token, resumed, and
  // resume_from_seq. NOT_FOUND without a checkpoint; UNAVAILABLE while Redis is down.
  absl::StatusOr<StartedSession> RestoreSession(const std::string& session_id,
                                                std::string_view resume_token);

  // ToEngineBatch with this core's limits, counting the dropped samples in the metrics, and the
  // batch's change of destination (SensorBatch.destination, clear_destination; nullopt: none),
  // checked. Cheap: adapters call it on their own thread to refuse a bad batch before queueing
  // it.
  absl::Status ConvertBatch(const v1::SensorBatch& batch, engine::SensorBatchInput* out,
                            std::vector<v1::TrackWarning>* warnings,
                            std::optional<DestinationChange>* change);

  // `raw` is the batch as received, for the recording (nullopt when !recording()); `change`
  // takes effect before the batch's samples.
  void PostBatch(std::shared_ptr<TrackSession> session, engine::SensorBatchInput input,
                 std::optional<v1::SensorBatch> raw, std::optional<DestinationChange> change,
                 std::function<void(BatchResult)> done);

  absl::StatusOr<v1::LocateResponse> Locate(const v1::LocateRequest& request);
  // Locator.Route and Locator.FindPlaces (route_planner.h) on the venue's published version;
  // a route or search from a session_id needs the registry (RouteFromSessionsOf).
  absl::StatusOr<v1::RouteResponse> Route(const v1::RouteRequest& request) {
    return routes_.Route(request);
  }
  absl::StatusOr<v1::FindPlacesResponse> FindPlaces(const v1::FindPlacesRequest& request) {
    return routes_.FindPlaces(request);
  }
  // The live sessions that routes may start from; set once, before the first request.
  void RouteFromSessionsOf(const SessionRegistry* registry) { sessions_ = registry; }

 private:
  BatchResult ProcessBatch(TrackSession* session, const engine::SensorBatchInput& input,
                           const v1::SensorBatch* raw);
  // The session's checkpoint now (a task of its queue), its time counted.
  v1::SessionCheckpoint TakeCheckpoint(TrackSession* session) const;
  absl::StatusOr<StartedSession> Restore(const std::string& session_id,
                                         std::string_view resume_token);

  // The venue's published snapshot: NOT_FOUND unknown venue, FAILED_PRECONDITION unpublished.
  absl::StatusOr<std::shared_ptr<const engine::Venue>> Published(const std::string& venue_id);
  // A live session's position for a route from it: NOT_FOUND when it is not live here,
  // UNAUTHENTICATED without its resume token.
  absl::StatusOr<RoutePlanner::SessionPosition> SessionPosition(const std::string& id,
                                                                std::string_view resume_token) const;

  mapstore::Store* store_;
  VenueLoader venues_;
  MetricsRegistry* metrics_;
  SessionLanes* lanes_;
  const BatchLimits limits_;
  const std::string record_dir_;
  Checkpoints* checkpoints_ = nullptr;
  VersionFetcher fetch_version_;
  const SessionRegistry* sessions_ = nullptr;
  RoutePlanner routes_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_LOCATOR_CORE_H_
