#include "xins/server/status.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "xins/server/json.h"
#include "xins/server/peer_limits.h"

namespace xins::server {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

grpc::Status ToGrpcStatus(const absl::Status& status, grpc::ServerContextBase* ctx) {
  if (auto delay = RetryAfter(status); delay && ctx) {
    ctx->AddTrailingMetadata("grpc-retry-pushback-ms", std::to_string(delay->count()));
  }
  return ToGrpcStatus(status);
}

std::string RetryAfterSeconds(const absl::Status& status) {
  auto delay = RetryAfter(status);
  if (!delay) return "";
  return std::to_string(std::max<int64_t>(1, (delay->count() + 999) / 1000));
}

int ToHttpStatus(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk: return 200;
    case absl::StatusCode::kCancelled: return 499;
    case absl::StatusCode::kInvalidArgument: return 400;
    case absl::StatusCode::kOutOfRange: return 400;
    case absl::StatusCode::kFailedPrecondition: return 400;
    case absl::StatusCode::kDeadlineExceeded: return 504;
    case absl::StatusCode::kNotFound: return 404;
    case absl::StatusCode::kAlreadyExists: return 409;
    case absl::StatusCode::kAborted: return 409;
    case absl::StatusCode::kPermissionDenied: return 403;
    case absl::StatusCode::kUnauthenticated: return 401;
    case absl::StatusCode::kResourceExhausted: return 429;
    case absl::StatusCode::kUnimplemented: return 501;
    case absl::StatusCode::kUnavailable: return 503;
    default: return 500;
  }
}

std::string GrpcCodeName(grpc::StatusCode code) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

std::string JsonErrorBody(const absl::Status& status, int http_status) {
  return absl::StrCat("{\"error\":{\"code\":", http_status, ",\"status\":\"",
                      absl::StatusCodeToString(status.code()), "\",\"message\":",
                      JsonQuote(std::string(status.message())), "}}\n");
}

}  // namespace xins::server
