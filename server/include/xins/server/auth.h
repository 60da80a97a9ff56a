// Admin authentication: every MapAdmin call (and the admin HTTP routes) must carry
// `authorization: Bearer <token>`, where <token> is the content of --admin-token-file
// (surrounding whitespace ignored). The comparison is constant-time, and the token is never
// logged. Reload() re-reads the file (xinsd calls it on SIGHUP); the old token stops working.
#ifndef XINS_SERVER_AUTH_H_
#define XINS_SERVER_AUTH_H_

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace xins::server {

// Secrets in files (the admin token, --redis-password-file, --checkpoint-key-file): the
// content stripped of surrounding whitespace, at least kMinSecretBytes of printable ASCII
// without spaces. FAILED_PRECONDITION naming `what` and the file, saying what to do.
inline constexpr size_t kMinSecretBytes = 16;
absl::StatusOr<std::string> ReadSecretFile(const std::string& path, const char* what);

class AdminAuth {
 public:
  // Reads the token file. Fails (with what to do) when it is missing, unreadable, or holds a
  // token that breaks ReadSecretFile's rule.
  static absl::StatusOr<std::unique_ptr<AdminAuth>> FromFile(std::string path);

  // `authorization` is the raw header/metadata value, e.g. "Bearer abc...". OK when it matches;
  // UNAUTHENTICATED with a message saying what is missing otherwise.
  absl::Status Check(std::string_view authorization) const;

  // Re-reads the token file. On failure the current token stays in force.
  absl::Status Reload();

 private:
  explicit AdminAuth(std::string path) : path_(std::move(path)) {}
  static absl::StatusOr<std::string> ReadToken(const std::string& path);

  const std::string path_;
  mutable std::mutex mu_;
  std::string token_;
};

// True when a and b are equal; the time taken depends only on their lengths.
bool ConstantTimeEquals(std::string_view a, std::string_view b);

// The token of an `authorization: Bearer <token>` value (scheme case-insensitive, the token
// stripped of surrounding whitespace); nullopt when the value does not use the Bearer scheme.
std::optional<std::string_view> BearerToken(std::string_view authorization);

}  // namespace xins::server

#endif  // XINS_SERVER_AUTH_H_
