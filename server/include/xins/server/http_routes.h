// xinsd's HTTP routes:
//   GET /healthz            200 {"status":"ok"} once ready, 503 before and while shutting down
//   GET /metrics            Prometheus text format
//   GET /v1/venues          admin (Bearer token): ListVenuesResponse as protobuf JSON;
//                           query page_size, page_token
//   GET /v1/venues/{id}     admin: Venue as protobuf JSON
// Bodies use protobuf's JSON mapping of the xins.v1 messages (lowerCamelCase field names).
// Errors: {"error":{"code":HTTP,"status":"NOT_FOUND","message":"..."}}.
#ifndef XINS_SERVER_HTTP_ROUTES_H_
#define XINS_SERVER_HTTP_ROUTES_H_

#include <atomic>

#include "xins/server/admin_core.h"
#include "xins/server/auth.h"
#include "xins/server/http_server.h"
#include "xins/server/metrics.h"

namespace xins::server {

struct HttpRouteDeps {
  const std::atomic<bool>* ready;
  MetricsRegistry* metrics;
  const AdminAuth* auth;
  AdminCore* admin;
};

HttpRouter MakeHttpRouter(HttpRouteDeps deps);

}  // namespace xins::server

#endif  // XINS_SERVER_HTTP_ROUTES_H_
