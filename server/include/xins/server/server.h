// xinsd as a library: the store, the gRPC services (Locator, MapAdmin, reflection), the HTTP
// server, the worker pool and metrics, wired together. Tests and xinsd's main use it alike.
#ifndef XINS_SERVER_SERVER_H_
#define XINS_SERVER_SERVER_H_

#include <memory>

#include "absl/status/statusor.h"
#include "xins/server/options.h"

namespace xins::server {

class Server {
 public:
  // Opens the store (creating its directory), reads the token, binds both listeners and
  // starts serving. /healthz answers 200 from the moment this returns.
  static absl::StatusOr<std::unique_ptr<Server>> Start(const ServerOptions& options);
  ~Server();

  int grpc_port() const;
  int http_port() const;

  // Stops accepting work: /healthz turns 503, open Track streams end with UNAVAILABLE, calls
  // in flight get the grace period, then everything stops. Idempotent; blocks until done.
  void Shutdown();

  // Re-reads the admin token file (SIGHUP). On failure the old token stays.
  absl::Status ReloadAdminToken();

 private:
  struct Impl;
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_SERVER_H_
