// The live sessions of this process, of both transports (Locator.Track streams and the HTTP
// JSON session API): which venue and map version each pins, its resume token, and how to end
// it (forced venue deletes, shutdown, limits). Thread-safe.
//
// Lifecycle of a Track session:
//   Add      a started session gets an unguessable id and resume token (128 random bits each)
//            and is attached to its stream. More than RegistryOptions::max_sessions live
//            sessions (attached or detached), more than max_sessions_per_client of one
//            client (its TrackStart.device_id), or more than its caller's
//            QuotaOptions::sessions_per_peer of one caller (peer_limits.h: its address or app
//            key), is RESOURCE_EXHAUSTED; each refusal is counted in
//            xins_limit_refusals_total{limit}.
//   Detach   its stream broke (client cancelled, network drop, an error status): the session
//            stays, resumable, for RegistryOptions::idle_timeout.
//   Resume   a new stream presents id and token: NOT_FOUND for an unknown or expired id (or
//            one of the other transport), UNAUTHENTICATED for a wrong token (constant-time
//            compare). A session still attached to an older stream is taken over: the old
//            stream ends with ABORTED. Each attach gets a new attachment number, so a stale
//            stream's later Detach/Remove is ignored.
//   Remove   the session ended (the client half-closed, or it was terminated).
//   Sweep    drops detached sessions idle past the timeout; ends attached Track streams with no
//            batch for idle_timeout, and any session older than max_duration (if set), with
//            DEADLINE_EXCEEDED. HTTP sessions' idle expiry is HttpSessions' (between requests
//            they are not attached to anything).
#ifndef XINS_SERVER_SESSION_REGISTRY_H_
#define XINS_SERVER_SESSION_REGISTRY_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "xins/server/peer_limits.h"
#include "xins/v1/locator.pb.h"

namespace xins::server {

class MetricsRegistry;
class TrackSession;  // locator_core.h

// 128 bits from the OS CSPRNG (std::random_device -> /dev/urandom), as 32 hex characters.
std::string RandomHexId();

struct RegistryOptions {
  size_t max_sessions = 10000;
  // Live sessions of one client (TrackStart.device_id), so one phone or script cannot take
  // them all.
  size_t max_sessions_per_client = 16;
  // How long a detached session waits for a resume, and how long an attached Track stream
  // may go without a batch.
  std::chrono::seconds idle_timeout{300};
  // Longest life of a session; 0 = unlimited.
  std::chrono::seconds max_duration{0};
  bool IsValid(std::string* why) const;
};

class SessionRegistry {
 public:
  using Clock = std::chrono::steady_clock;
  using Terminate = std::function<void(const absl::Status& status)>;

  struct Entry {
    // "grpc" (Locator.Track) or "http" (the JSON session API).
    std::string transport;
    // Who started it (TrackStart.device_id), for max_sessions_per_client.
    std::string client;
    // Who called (peer_limits.h), for its quota's sessions_per_peer.
    Caller caller;
    // The session's engine state (null in some tests).
    std::shared_ptr<TrackSession> session;
    // The start's answer: venue_id, map_version, mode, seed. Add fills session_id and
    // resume_token, unless session_id is set (a session restored from its checkpoint, with
    // its own id and token; ALREADY_EXISTS if that id is live here).
    v1::TrackStarted started;
    // Ends the session's stream with `status`. Called with the registry lock held: it must
    // not block and must not call back into the registry.
    Terminate terminate;
  };
  struct Attached {
    v1::TrackStarted started;  // with session_id and resume_token
    std::shared_ptr<TrackSession> session;
    uint64_t attachment = 0;
  };
  struct Listed {
    std::string id;
    std::string venue_id;
    int64_t map_version = 0;
    std::string transport;
    bool attached = true;
    std::shared_ptr<const TrackSession> session;
  };

  // `metrics` (optional) counts the refusals.
  explicit SessionRegistry(RegistryOptions options = {}, MetricsRegistry* metrics = nullptr)
      : options_(options), metrics_(metrics) {}
  const RegistryOptions& options() const { return options_; }

  absl::StatusOr<Attached> Add(Entry entry, Clock::time_point now = Clock::now());
  // What Add would refuse now for a session of `client` from `caller` (any limit), so that an
  // adapter can refuse a start before building its engine. Add checks again.
  absl::Status CheckRoom(const std::string& client, const Caller& caller) const;
  // What a new session of `start` from `caller` passes before its engine is built, the same
  // for Track and the HTTP session API, in order: an app key's venue (CheckVenue), room
  // (CheckRoom), and one of the caller's session starts from `limits`.
  absl::Status AdmitNewSession(const v1::TrackStart& start, const Caller& caller,
                               PeerLimits* limits) const;
  absl::StatusOr<Attached> Resume(const std::string& id, std::string_view token,
                                  std::string_view transport, Terminate terminate);
  // OK if `token` is the session's resume token (constant-time compare); NOT_FOUND for an
  // unknown id or one of another transport, UNAUTHENTICATED for a wrong token.
  absl::Status Authorize(const std::string& id, std::string_view token,
                         std::string_view transport) const;
  void Detach(const std::string& id, uint64_t attachment, Clock::time_point now = Clock::now());
  // Removes the session if `attachment` is still its current one.
  void Remove(const std::string& id, uint64_t attachment);
  // Removes the session whatever its attachment (HTTP sessions).
  void Remove(const std::string& id);
  int Sweep(Clock::time_point now);

  size_t size() const;
  size_t detached() const;
  int CountForVenue(const std::string& venue_id) const;
  int CountForVersion(const std::string& venue_id, int64_t version) const;
  // A copy of the live sessions (of one venue, or all when venue_id is empty), by id.
  std::vector<Listed> List(const std::string& venue_id = "") const;
  // The live session `id` (attached or not, either transport) if `token` is its resume token:
  // NOT_FOUND for no such session, UNAUTHENTICATED for a wrong token (constant-time compare).
  absl::StatusOr<Listed> Find(const std::string& id, std::string_view token) const;

  // End sessions (attached ones through their terminate, detached ones at once); return how
  // many.
  int TerminateVenue(const std::string& venue_id, const absl::Status& status);
  int TerminateAll(const absl::Status& status);
  // Drops every session still held (outside the lock), attached or not, without ending any
  // stream; returns how many. Shutdown calls it once the RPCs are over and before the worker
  // pool stops, so that each session's last references go while the pool (its queue, its
  // device-state write) is still there.
  int Clear();

 private:
  struct Record {
    Entry entry;
    uint64_t attachment = 0;
    Clock::time_point created;
    Clock::time_point detached_at;  // valid while !entry.terminate
  };
  int TerminateWhere(const std::function<bool(const Record&)>& which, const absl::Status& status);
  static Listed ListedOf(const std::string& id, const Record& r);
  absl::Status CheckRoomLocked(const std::string& client, const Caller& caller) const;
  absl::Status AuthorizeLocked(const std::string& id, std::string_view token,
                               std::string_view transport) const;

  const RegistryOptions options_;
  MetricsRegistry* const metrics_;
  mutable std::mutex mu_;
  std::map<std::string, Record> sessions_;
  uint64_t next_attachment_ = 1;
};

}  // namespace xins::server

#endif  // XINS_SERVER_SESSION_REGISTRY_H_
