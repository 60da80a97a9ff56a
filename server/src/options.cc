#include "xins/server/options.h"

#include <functional>
#include <map>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace xins::server {

std::string ServerUsage() {
  return "usage: xinsd [flags]\n"
         "  --db FILE                 SQLite map store (default var/xins.db; created if missing)\n"
         "  --grpc-listen HOST:PORT   gRPC address (default 127.0.0.1:50051; port 0 = any)\n"
         "  --http-listen HOST:PORT   HTTP address for /healthz, /metrics, /v1 (default "
         "127.0.0.1:8080)\n"
         "  --admin-token-file FILE   bearer token for MapAdmin (default var/admin-token)\n"
         "  --worker-threads N        session/admin worker threads (default: 4 per core)\n"
         "  --search-threads N        threads for the batches that search every floor's WiFi\n"
         "                            heat maps, in their own queue (default: as many as the\n"
         "                            worker threads; 0 = in the workers' queue)\n"
         "  --shutdown-grace-s N      seconds to drain calls on SIGTERM (default 5)\n"
         "  --log-level LEVEL         debug|info|warning|error (default info)\n"
         "  --max-sessions N          live sessions, Track and HTTP (default 10000)\n"
         "  --max-sessions-per-client N  live sessions of one device id (default 16)\n"
         "  --grpc-memory-mib N       gRPC's memory quota (default 2048)\n"
         "  --session-idle-timeout-s N  a broken Track stream's session waits N s for a resume;\n"
         "                            streams and HTTP sessions without a batch for N s end\n"
         "                            (default 300)\n"
         "  --session-max-duration-s N  end sessions after N s (default 0 = never)\n"
         "  --start-timeout-s N       a Track stream must send its start within N s (default 10)\n"
         "  --record-dir DIR          save each session's requests to DIR/*.xrec.gz for\n"
         "                            xins-replay (off by default; PERSONAL LOCATION DATA)\n"
         "  --tls-cert FILE           PEM certificate chain: gRPC and HTTP take TLS only\n"
         "  --tls-key FILE            PEM private key of --tls-cert (both or neither)\n"
         "Signals: SIGTERM/SIGINT drain and exit 0; SIGHUP re-reads the admin token file.\n";
}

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

absl::StatusOr<ServerOptions> ParseServerFlags(const std::vector<std::string>& args) {
  ServerOptions o;
  auto int_flag = [](int* out) {
    return [out](const std::string& v) { return absl::SimpleAtoi(v, out); };
  };
  auto str_flag = [](std::string* out) {
    return [out](const std::string& v) {
      *out = v;
      return true;
    };
  };
  const std::map<std::string, std::function<bool(const std::string&)>> flags = {
      {"--db", str_flag(&o.db_path)},
      {"--grpc-listen", str_flag(&o.grpc_listen)},
      {"--http-listen", str_flag(&o.http_listen)},
      {"--admin-token-file", str_flag(&o.admin_token_file)},
      {"--worker-threads", int_flag(&o.worker_threads)},
      {"--search-threads", int_flag(&o.search_threads)},
      {"--shutdown-grace-s", int_flag(&o.shutdown_grace_s)},
      {"--log-level", str_flag(&o.log_level)},
      {"--max-sessions", int_flag(&o.max_sessions)},
      {"--max-sessions-per-client", int_flag(&o.max_sessions_per_client)},
      {"--grpc-memory-mib", int_flag(&o.grpc_memory_mib)},
      {"--session-idle-timeout-s", int_flag(&o.session_idle_timeout_s)},
      {"--session-max-duration-s", int_flag(&o.session_max_duration_s)},
      {"--start-timeout-s", int_flag(&o.start_timeout_s)},
      {"--record-dir", str_flag(&o.record_dir)},
      {"--tls-cert", str_flag(&o.tls_cert)},
      {"--tls-key", str_flag(&o.tls_key)},
  };
  for (size_t i = 0; i < args.size(); ++i) {
    std::string name = args[i], value;
    if (name == "--help" || name == "-h") return absl::NotFoundError(ServerUsage());
    const auto eq = name.find('=');
    bool has_value = false;
    if (eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    auto it = flags.find(name);
    if (it == flags.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat("unknown flag '", name, "'\n", ServerUsage()));
    }
    if (!has_value) {
      if (i + 1 >= args.size()) {
        return absl::InvalidArgumentError(absl::StrCat("flag ", name, " needs a value"));
      }
      value = args[++i];
    }
    if (!it->second(value)) {
      return absl::InvalidArgumentError(absl::StrCat("bad value '", value, "' for ", name));
    }
  }
  std::string why;
  if (!o.IsValid(&why)) return absl::InvalidArgumentError(why);
  return o;
}

}  // namespace xins::server
