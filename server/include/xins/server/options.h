// xinsd's command line. The flags and defaults are a contract (DESIGN.md):
//   xinsd --db FILE --grpc-listen HOST:PORT --http-listen HOST:PORT --admin-token-file FILE
#ifndef XINS_SERVER_OPTIONS_H_
#define XINS_SERVER_OPTIONS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace xins::server {

struct ServerOptions {
  std::string db_path = "var/xins.db";
  std::string grpc_listen = "127.0.0.1:50051";
  std::string http_listen = "127.0.0.1:8080";
  std::string admin_token_file = "var/admin-token";
  // Worker threads for session and admin work (Boost.Asio pool); 0 = hardware concurrency.
  int worker_threads = 0;
  // Seconds that SIGTERM/SIGINT waits for open calls before cancelling them.
  int shutdown_grace_s = 5;
  std::string log_level = "info";
  // Sessions (session_registry.h): the most live sessions of both transports; how long a broken
  // Track stream's session waits for a resume (and an idle stream or HTTP session lives);
  // the longest a session may live (0 = unlimited); how long a new Track stream may take to
  // send its start.
  int max_sessions = 10000;
  int session_idle_timeout_s = 300;
  int session_max_duration_s = 0;
  int start_timeout_s = 10;
  // Opt-in: save every session's requests here (recorder.h). Personal location data.
  std::string record_dir;

  bool IsValid(std::string* why) const;
};

// A HOST:PORT pair; HOST may be a bracketed IPv6 address. PORT 0 picks a free port.
struct HostPort {
  std::string host;
  int port = 0;
};
absl::StatusOr<HostPort> ParseHostPort(const std::string& s);

// Parses argv. `--help` yields a NotFound status whose message is the usage text.
absl::StatusOr<ServerOptions> ParseServerFlags(const std::vector<std::string>& args);

std::string ServerUsage();

}  // namespace xins::server

#endif  // XINS_SERVER_OPTIONS_H_
