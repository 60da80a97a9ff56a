// A fleet replica's copy of the maps (xinsd --map-source HOST:PORT): the admin instance takes
// every MapAdmin write, and each replica keeps its own SQLite copy of the published versions,
// so it starts and serves with Redis or the admin down.
//
// A catch-up asks the source for its venues (MapAdmin.ListVenues) and pulls each version this
// store lacks (MapAdmin.ExportVersion, checked against its size and SHA-256), writes it with
// Store::ImportVersion (idempotent, one transaction) and builds its snapshot; a venue the
// source no longer has is removed, ending its sessions; and the app keys are copied
// (MapAdmin.ExportApiKeys: their hashes), so visitors' keys work on every replica. Sessions
// keep the version they pinned;
// new ones get the newest. A catch-up runs at start (before xinsd serves), on every message on
// the Redis channel kMapChannel (the admin publishes one after each Publish, DeleteVenue,
// CreateApiKey and RevokeApiKey),
// when the subscription (re)connects, and every poll period in any case, so a publish arrives
// within a second or so with Redis, and within the poll period without it.
#ifndef XINS_SERVER_MAP_SYNC_H_
#define XINS_SERVER_MAP_SYNC_H_

#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "xins/mapstore/store.h"
#include "xins/server/admin_core.h"
#include "xins/server/metrics.h"
#include "xins/server/redis.h"

namespace grpc {
class ClientContext;
}

namespace xins::server {

// The channel of map changes: each message is {"venue": ID, "version": N} (0: deleted), or
// {"venue": ID, "keys": "changed"} (an app key created or revoked).
inline constexpr char kMapChannel[] = "xins:maps";
// The message the admin instance publishes on kMapChannel.
std::string MapChangeMessage(const std::string& venue_id, int64_t version);

struct MapSyncOptions {
  std::string source;  // the admin instance's gRPC HOST:PORT
  std::string token;   // its admin token (this xinsd's --admin-token-file)
  std::chrono::seconds poll{30};
  std::chrono::seconds call_timeout{120};  // one source call (an export of a large venue)
  std::optional<RedisOptions> redis;       // the change notifications; none: polling only
};

class MapSync {
 public:
  MapSync(MapSyncOptions options, AdminCore* core, const mapstore::Store* store,
          MetricsRegistry* metrics);
  ~MapSync();  // Stop()

  // One catch-up (see above), synchronously. The first error, after trying every venue.
  absl::Status CatchUp();
  // Copies one version from the source unless this store has it (a session resumed here
  // from its checkpoint pinned a version older than the ones this replica copied).
  absl::Status EnsureVersion(const std::string& venue_id, int64_t version);
  // The background thread: notifications and polling, until Stop.
  void Start();
  void Stop();

 private:
  struct Source;  // the gRPC channel and stub
  // A source call's deadline (call_timeout) and admin token.
  void Authorize(grpc::ClientContext* ctx) const;
  absl::Status Pull(const std::string& venue_id, int64_t version);
  void Run();

  const MapSyncOptions options_;
  AdminCore* core_;
  const mapstore::Store* store_;
  MetricsRegistry* metrics_;
  std::unique_ptr<Source> source_;
  std::mutex catch_up_mu_;  // one catch-up at a time

  std::mutex mu_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_MAP_SYNC_H_
