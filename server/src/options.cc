#include "xins/server/options.h"

#include <CLI/CLI.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace xins::server {

absl::StatusOr<HostPort> ParseHostPort(const std::string& s) {
  const auto colon = s.rfind(':');
  if (colon == std::string::npos || colon == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", s, "' is not HOST:PORT (e.g. 127.0.0.1:50051, [::1]:0)"));
  }
  HostPort hp;
  hp.host = s.substr(0, colon);
  if (hp.host.size() >= 2 && hp.host.front() == '[' && hp.host.back() == ']') {
    hp.host = hp.host.substr(1, hp.host.size() - 2);
  }
  if (!absl::SimpleAtoi(s.substr(colon + 1), &hp.port) || hp.port < 0 || hp.port > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", s, "': port must be a number from 0 to 65535"));
  }
  return hp;
}

bool ServerOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string m) {
    if (why) *why = std::move(m);
    return false;
  };
  if (db_path.empty()) return fail("--db must not be empty");
  if (admin_token_file.empty()) return fail("--admin-token-file must not be empty");
  for (const auto* addr : {&grpc_listen, &http_listen}) {
    auto hp = ParseHostPort(*addr);
    if (!hp.ok()) return fail(std::string(hp.status().message()));
  }
  if (worker_threads < 0 || worker_threads > 256) return fail("--worker-threads must be 0..256");
  if (search_threads < -1 || search_threads > 256) return fail("--search-threads must be 0..256");
  if (shutdown_grace_s < 0 || shutdown_grace_s > 600) return fail("--shutdown-grace-s must be 0..600");
  if (max_sessions < 1) return fail("--max-sessions must be at least 1");
  if (max_sessions_per_client < 1) return fail("--max-sessions-per-client must be at least 1");
  if (std::string quota_why; !quota.IsValid(&quota_why)) return fail(quota_why);
  for (const std::string& block : trusted_proxies) {
    auto cidr = Cidr::Parse(block);
    if (!cidr.ok()) return fail(absl::StrCat("--trusted-proxy: ", cidr.status().message()));
  }
  for (const auto* addr : {&map_source, &redis}) {
    if (addr->empty()) continue;
    auto hp = ParseHostPort(*addr);
    if (!hp.ok()) return fail(std::string(hp.status().message()));
    if (hp->port == 0) return fail(absl::StrCat("'", *addr, "' needs a port other than 0"));
  }
  if (map_poll_s < 1 || map_poll_s > 3600) return fail("--map-poll-s must be 1..3600");
  if (!redis_password_file.empty() && redis.empty()) {
    return fail("--redis-password-file needs --redis");
  }
  if (!checkpoint_key_file.empty() && redis.empty()) {
    return fail("--checkpoint-key-file needs --redis (the checkpoints are kept there)");
  }
  if (checkpoint_interval_s < 1 || checkpoint_interval_s > 300) {
    return fail("--checkpoint-interval-s must be 1..300");
  }
  if (grpc_memory_mib < 64) return fail("--grpc-memory-mib must be at least 64");
  if (session_idle_timeout_s < 1) return fail("--session-idle-timeout-s must be at least 1");
  if (session_max_duration_s < 0) return fail("--session-max-duration-s must be >= 0");
  if (start_timeout_s < 1) return fail("--start-timeout-s must be at least 1");
  if (tls_cert.empty() != tls_key.empty()) {
    return fail("--tls-cert and --tls-key go together: give both for TLS, or neither");
  }
  if (log_level != "debug" && log_level != "info" && log_level != "warning" &&
      log_level != "error") {
    return fail("--log-level must be debug, info, warning or error");
  }
  return true;
}

namespace {

// The flags, each bound to its field of `o`; their text is `xinsd --help`.
void AddFlags(CLI::App& app, ServerOptions& o) {
  app.option_defaults()->always_capture_default();  // every flag's help shows its default
  app.add_option("--db", o.db_path, "SQLite map store (created if missing)")
      ->type_name("FILE");
  app.add_option("--grpc-listen", o.grpc_listen, "gRPC address (port 0 = any free port)")
      ->type_name("HOST:PORT");
  app.add_option("--http-listen", o.http_listen, "HTTP address for /healthz, /metrics, /v1")
      ->type_name("HOST:PORT");
  app.add_option("--admin-token-file", o.admin_token_file, "Bearer token for MapAdmin")
      ->type_name("FILE");
  app.add_option("--worker-threads", o.worker_threads,
                 "Session and admin worker threads (0 = 4 per core)");
  app.add_option("--search-threads", o.search_threads,
                 "Threads for the batches that search every floor's WiFi heat maps, in their "
                 "own queue (-1 = as many as the worker threads; 0 = in the workers' queue)");
  app.add_option("--shutdown-grace-s", o.shutdown_grace_s, "Seconds to drain calls on SIGTERM");
  app.add_option("--log-level", o.log_level, "debug, info, warning or error")
      ->type_name("LEVEL");
  app.add_option("--max-sessions", o.max_sessions, "Live sessions, Track and HTTP");
  app.add_option("--max-sessions-per-client", o.max_sessions_per_client,
                 "Live sessions of one device id");
  app.add_option("--max-sessions-per-peer", o.quota.sessions_per_peer,
                 "Live sessions of one caller: one address (an IPv6 /64), or one app key");
  app.add_option("--session-starts-per-peer-per-min", o.quota.session_starts_per_min,
                 "New sessions one caller may start per minute (a token bucket of as many)");
  app.add_option("--requests-per-peer-per-s", o.quota.requests_per_s,
                 "Locate calls of one caller per second (bursts of twice as many)");
  app.add_option("--bytes-per-peer-per-s", o.quota.bytes_per_s,
                 "Request bytes of one caller's visitor calls per second (bursts of 4 s)");
  app.add_option("--trusted-proxy", o.trusted_proxies,
                 "Balancers (CIDR, repeatable) whose X-Forwarded-For names the caller; "
                 "from other peers it is ignored")
      ->type_name("CIDR");
  app.add_flag("--require-api-key", o.require_api_key,
               "Visitor calls need an app key (x-api-key; MapAdmin.CreateApiKey issues them)");
  app.add_option("--grpc-memory-mib", o.grpc_memory_mib, "gRPC's memory quota, MiB");
  app.add_option("--session-idle-timeout-s", o.session_idle_timeout_s,
                 "A broken Track stream's session waits this long for a resume; streams and "
                 "HTTP sessions without a batch for this long end");
  app.add_option("--session-max-duration-s", o.session_max_duration_s,
                 "End sessions after this many seconds (0 = never)");
  app.add_option("--start-timeout-s", o.start_timeout_s,
                 "A Track stream must send its start within this many seconds");
  app.add_option("--record-dir", o.record_dir,
                 "Save each session's requests to DIR/*.xrec.gz for xins-replay (off by "
                 "default; PERSONAL LOCATION DATA)")
      ->type_name("DIR");
  app.add_option("--map-source", o.map_source,
                 "Be a fleet replica: copy the maps from the admin xinsd at this gRPC address "
                 "(with the --admin-token-file token) and refuse MapAdmin writes")
      ->type_name("HOST:PORT");
  app.add_option("--map-poll-s", o.map_poll_s,
                 "A replica asks its --map-source for new versions this often, besides the "
                 "Redis notifications");
  app.add_option("--redis", o.redis,
                 "The fleet's Redis: the admin announces map changes there, replicas listen")
      ->type_name("HOST:PORT");
  app.add_option("--redis-password-file", o.redis_password_file,
                 "File holding Redis' password (its requirepass)")
      ->type_name("FILE");
  app.add_option("--checkpoint-key-file", o.checkpoint_key_file,
                 "Checkpoint Track sessions in --redis, sealed (HMAC-SHA256) with the key in "
                 "this file, so that they resume on any replica with the same key")
      ->type_name("FILE");
  app.add_option("--checkpoint-interval-s", o.checkpoint_interval_s,
                 "Seconds between a session's checkpoints (also at a broken stream and a drain)");
  app.add_option("--tls-cert", o.tls_cert, "PEM certificate chain: gRPC and HTTP take TLS only")
      ->type_name("FILE");
  app.add_option("--tls-key", o.tls_key, "PEM private key of --tls-cert (both or neither)")
      ->type_name("FILE");
}

}  // namespace

absl::StatusOr<ServerOptions> ParseServerFlags(const std::vector<std::string>& args) {
  ServerOptions o;
  CLI::App app{"xinsd: the xins indoor positioning service (gRPC and HTTP).", "xinsd"};
  app.footer("Signals: SIGTERM/SIGINT drain and exit 0; SIGHUP re-reads the admin token file.");
  AddFlags(app, o);
  std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 takes them last first
  try {
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    return absl::NotFoundError(app.help());
  } catch (const CLI::ParseError& e) {
    return absl::InvalidArgumentError(e.what());
  }
  std::string why;
  if (!o.IsValid(&why)) return absl::InvalidArgumentError(why);
  return o;
}

}  // namespace xins::server
