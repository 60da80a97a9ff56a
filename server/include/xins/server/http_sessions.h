// The HTTP JSON session API's sessions (POST /v1/sessions, POST /v1/sessions/{id}/batches,
// DELETE /v1/sessions/{id}): the same LocatorCore sessions as Locator.Track, held between
// requests instead of by a stream.
//
// - Start: LocatorCore::StartSession on the worker pool; the session is registered in the
//   SessionRegistry (transport "http"), which gives it an unguessable id and resume token and
//   enforces --max-sessions (RESOURCE_EXHAUSTED, HTTP 429). A start with resume fields is
//   INVALID_ARGUMENT: HTTP sessions live between requests and need no resume.
// - Batch: the caller presents `authorization: Bearer <resume_token>` (checked by the
//   registry, in constant time). The batch is converted with Track's limits, then processed
//   in the session's queue (session_queue.h); `done` is called from there with the batch's
//   warnings and estimates. Batches of one session run in the order they arrive. At most
//   Options::max_pending_batches wait per session: beyond that, RESOURCE_EXHAUSTED (HTTP 429),
//   as a client that sends faster than its session keeps up. A batch over the limits is
//   refused (RESOURCE_EXHAUSTED) and the session goes on.
// - End: removes the session; batches in flight still complete, then what the session refined
//   for its device (TrackSession::SaveDeviceState: calibration, RSSI offset) is written, and only
//   then is `done` called: a session started after the answer starts from it.
// - Idle: a session with no request for more than Options::idle_timeout is dropped (swept every
//   few seconds on the io_context); its id then answers NOT_FOUND. One that has sent no batch
//   within Options::start_timeout of its start (--start-timeout-s, as a Track stream must
//   start within it) is dropped too: a session that costs its caller nothing does not live.
// - Quotas: a start counts against its caller's (peer_limits.h) live sessions and session
//   starts, as a Track start does.
// - Forced venue deletes and shutdown (SessionRegistry::Terminate*) end a session: its next
//   request gets the terminating status, and it is removed.
// Thread-safe.
#ifndef XINS_SERVER_HTTP_SESSIONS_H_
#define XINS_SERVER_HTTP_SESSIONS_H_

#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "xins/server/locator_core.h"
#include "xins/server/session_registry.h"

namespace xins::server {

class HttpSessions {
 public:
  using Clock = std::chrono::steady_clock;
  struct Options {
    std::chrono::seconds idle_timeout{300};
    std::chrono::seconds start_timeout{10};
    int max_pending_batches = 8;
    bool IsValid(std::string* why) const;
  };

  HttpSessions(LocatorCore* core, SessionRegistry* registry, PeerLimits* limits,
               Options options);
  HttpSessions(LocatorCore* core, SessionRegistry* registry, PeerLimits* limits)
      : HttpSessions(core, registry, limits, Options{}) {}
  // Unregisters the sessions still open.
  ~HttpSessions();

  // Runs on the worker pool; `done` is called from there.
  void Start(const v1::TrackStart& start, const Caller& caller,
             std::function<void(absl::StatusOr<v1::TrackStarted>)> done);

  // `done` is called exactly once: inline for errors found before the engine,
  // else from the thread that ran the session's task.
  void Batch(const std::string& id, std::string_view authorization, const v1::SensorBatch& batch,
             std::function<void(absl::StatusOr<BatchResult>)> done);

  // `done` is called exactly once: inline for errors, else from the thread that ran the
  // session's task. Ends the session; gives its whole smoothed trajectory.
  void End(const std::string& id, std::string_view authorization,
           std::function<void(absl::StatusOr<v1::TrackSmoothed>)> done);
  // The session's whole trajectory so far, smoothed, after the batches already queued; the
  // session goes on. `done` as for End.
  void Track(const std::string& id, std::string_view authorization,
             std::function<void(absl::StatusOr<v1::TrackSmoothed>)> done);

  // Drops sessions idle since before now - idle_timeout, and those without a batch since
  // before now - start_timeout; returns how many.
  int Sweep(Clock::time_point now);
  // Sweeps every few seconds on `io` until the io_context stops or this is
  // destroyed.
  void StartSweeping(boost::asio::io_context* io);

  size_t size() const;

 private:
  struct Session {
    std::shared_ptr<TrackSession> track;
    std::atomic<Clock::rep> last_used{0};  // Clock::time_point's count
    Clock::rep started = 0;                // set before the session is shared
    std::atomic<bool> batched{false};      // a batch has arrived
    std::atomic<int> pending{0};           // batches posted, not yet answered
    std::mutex mu;
    absl::Status ended;  // guarded by mu; set by a registry terminate, OK while live
    void Touch() { last_used = Clock::now().time_since_epoch().count(); }
  };
  // The session if `authorization` carries its token; NOT_FOUND /
  // UNAUTHENTICATED otherwise.
  absl::StatusOr<std::shared_ptr<Session>> FindLocked(const std::string& id,
                                                      std::string_view authorization);
  // FindLocked under mu_.
  absl::StatusOr<std::shared_ptr<Session>> Find(const std::string& id,
                                                std::string_view authorization);
  // Removes from here and from the registry; false if it was not here. Call
  // without mu_.
  bool Remove(const std::string& id);
  void ScheduleSweep();

  LocatorCore* core_;
  SessionRegistry* registry_;
  PeerLimits* limits_;
  const Options options_;

  mutable std::mutex mu_;
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  std::unique_ptr<boost::asio::steady_timer> timer_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);  // for the sweep timer
};

}  // namespace xins::server

#endif  // XINS_SERVER_HTTP_SESSIONS_H_
