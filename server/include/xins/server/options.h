// xinsd's command line. The flags and defaults are a contract (docs/design.md, "Contracts"):
//   xinsd --db FILE --grpc-listen HOST:PORT --http-listen HOST:PORT --admin-token-file FILE
#ifndef XINS_SERVER_OPTIONS_H_
#define XINS_SERVER_OPTIONS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "xins/server/peer_limits.h"

namespace xins::server {

// Default worker threads per core. More threads than cores, so that a few heavier batches (a
// session's start, or its periodic check against every floor's heat maps) do not hold up the
// light batches of every other session; not many more, as each thread costs context switches.
// The searching batches run on a lane of their own (session_queue.h). How 4 was chosen:
// docs/tuning.md, "Worker threads".
inline constexpr unsigned kWorkerThreadsPerCore = 4;

// gRPC transport limits (server.cc): the largest message xinsd reads (a batch within
// BatchLimits is far smaller; a survey chunk of 1000 fingerprints fits), and keepalive:
// xinsd pings a connection idle for kKeepaliveTimeMs and drops it if no answer comes within
// kKeepaliveTimeoutMs (a phone that vanished); clients may ping at most every
// kMinClientPingIntervalMs (more often, twice, and the connection is closed with GOAWAY).
inline constexpr int kMaxReceiveMessageBytes = 4 << 20;
inline constexpr int kKeepaliveTimeMs = 60000;
inline constexpr int kKeepaliveTimeoutMs = 20000;
inline constexpr int kMinClientPingIntervalMs = 10000;

struct ServerOptions {
  std::string db_path = "var/xins.db";               // --db: the SQLite map store file
  std::string grpc_listen = "127.0.0.1:50051";       // --grpc-listen: gRPC HOST:PORT
  std::string http_listen = "127.0.0.1:8080";        // --http-listen: HTTP HOST:PORT
  std::string admin_token_file = "var/admin-token";  // --admin-token-file: MapAdmin token
  // Worker threads for session and admin work (Boost.Asio pool); 0 = kWorkerThreadsPerCore
  // per hardware core.
  int worker_threads = 0;
  // Threads of the search lane (session_queue.h); -1 = as many as the worker threads, 0 = no
  // lane (searching batches wait in the worker pool's queue like the others).
  int search_threads = -1;
  // Seconds that SIGTERM/SIGINT waits for open calls before cancelling them.
  int shutdown_grace_s = 5;
  std::string log_level = "info";  // debug, info, warning or error
  // Sessions (session_registry.h): the most live sessions of both transports; how long a broken
  // Track stream's session waits for a resume (and an idle stream or HTTP session lives);
  // the longest a session may live (0 = unlimited); how long a new Track stream may take to
  // send its start.
  int max_sessions = 10000;
  int max_sessions_per_client = 16;  // per TrackStart.device_id
  // Each caller's quota (peer_limits.h): live sessions, session starts per minute, Locate
  // requests per second and request bytes per second, per address (or app key).
  QuotaOptions quota;
  // --trusted-proxy: address blocks (CIDR) of the balancers whose X-Forwarded-For names the
  // caller; from any other peer the header is ignored. Empty: none.
  std::vector<std::string> trusted_proxies;
  // --require-api-key: visitor calls without an app key (x-api-key) are UNAUTHENTICATED.
  bool require_api_key = false;
  int session_idle_timeout_s = 300;
  int session_max_duration_s = 0;
  int start_timeout_s = 10;
  // Opt-in: save every session's requests here (recorder.h). Personal location data.
  std::string record_dir;
  // TLS for both gRPC and HTTP (PEM files; both or neither). With them, gRPC takes only TLS
  // connections and HTTP serves HTTPS only.
  std::string tls_cert;
  std::string tls_key;
  bool tls() const { return !tls_cert.empty(); }
  // The fleet (docs/design.md, "The fleet"). --map-source: this xinsd is a replica that
  // copies its maps from the admin instance there (map_sync.h), with the token in
  // --admin-token-file, and refuses MapAdmin writes; it polls every map_poll_s. --redis: the
  // fleet's Redis (HOST:PORT), for map change notifications; its password (requirepass) in
  // --redis-password-file.
  std::string map_source;
  int map_poll_s = 30;
  std::string redis;
  std::string redis_password_file;
  // With --redis: Track sessions are checkpointed there every checkpoint_interval_s, sealed
  // with the key in this file, and resume on any replica (checkpoints.h). Empty: none.
  std::string checkpoint_key_file;
  int checkpoint_interval_s = 5;
  // gRPC's memory quota (grpc::ResourceQuota): beyond it gRPC sheds load (smaller buffers,
  // refused new streams) before the process runs out of memory.
  int grpc_memory_mib = 2048;

  bool IsValid(std::string* why) const;
};

// A HOST:PORT pair; HOST may be a bracketed IPv6 address. PORT 0 picks a free port.
struct HostPort {
  std::string host;
  int port = 0;
};
absl::StatusOr<HostPort> ParseHostPort(const std::string& s);

// Parses argv (CLI11): flags as `--flag VALUE` or `--flag=VALUE`. `--help` yields a NotFound
// status whose message is the usage text; an unknown flag, a missing or malformed value, or
// options that are not IsValid yield InvalidArgument naming the flag.
absl::StatusOr<ServerOptions> ParseServerFlags(const std::vector<std::string>& args);

}  // namespace xins::server

#endif  // XINS_SERVER_OPTIONS_H_
