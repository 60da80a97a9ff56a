// The one place where absl::Status codes become gRPC status codes and HTTP status codes.
#ifndef XINS_SERVER_STATUS_H_
#define XINS_SERVER_STATUS_H_

#include <string>

#include <grpcpp/server_context.h>
#include <grpcpp/support/status.h>

#include "absl/status/status.h"

namespace xins::server {

// absl and gRPC share the canonical code numbering; this keeps the message.
grpc::Status ToGrpcStatus(const absl::Status& status);
// The same, for a call about to finish on `ctx` with it: a retry delay the status carries
// (peer_limits.h, SetRetryAfter) goes into the trailing metadata as grpc-retry-pushback-ms,
// which gRPC clients' retry policies obey.
grpc::Status ToGrpcStatus(const absl::Status& status, grpc::ServerContextBase* ctx);

// The Retry-After value (whole seconds, at least 1) of a status that carries a retry delay;
// empty when it carries none.
std::string RetryAfterSeconds(const absl::Status& status);

// HTTP status for a canonical code (Google API "HTTP mapping" of google.rpc.Code).
int ToHttpStatus(absl::StatusCode code);

// Canonical name of a gRPC code, e.g. "NOT_FOUND" (as Prometheus labels and JSON errors use).
std::string GrpcCodeName(grpc::StatusCode code);

// JSON error body {"error": {"code": HTTP, "status": "NOT_FOUND", "message": "..."}}, HTTP
// being the response's status: ToHttpStatus(status.code()) unless a route answers another
// (405 for a method a path does not allow).
std::string JsonErrorBody(const absl::Status& status, int http_status);
inline std::string JsonErrorBody(const absl::Status& status) {
  return JsonErrorBody(status, ToHttpStatus(status.code()));
}

}  // namespace xins::server

#endif  // XINS_SERVER_STATUS_H_
