#include "xins/server/auth.h"

#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace xins::server {

bool ConstantTimeEquals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  volatile unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    diff = diff | (static_cast<unsigned char>(a[i]) ^ static_cast<unsigned char>(b[i]));
  }
  return diff == 0;
}

absl::StatusOr<std::string> ReadSecretFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return absl::FailedPreconditionError(absl::StrCat(
        "cannot read the ", what, " file '", path, "'; create one, e.g. `head -c 32 "
        "/dev/urandom | base64 > ", path, " && chmod 600 ", path, "`"));
  }
  std::stringstream ss;
  ss << in.rdbuf();
  std::string secret(absl::StripAsciiWhitespace(ss.str()));
  if (secret.size() < kMinSecretBytes) {
    return absl::FailedPreconditionError(
        absl::StrCat("the ", what, " in '", path, "' is shorter than ", kMinSecretBytes,
                     " bytes; write a longer random one there"));
  }
  for (unsigned char c : secret) {
    if (c < 0x21 || c > 0x7e) {
      return absl::FailedPreconditionError(absl::StrCat(
          "the ", what, " in '", path, "' must be printable ASCII without spaces"));
    }
  }
  return secret;
}

absl::StatusOr<std::string> AdminAuth::ReadToken(const std::string& path) {
  absl::StatusOr<std::string> token = ReadSecretFile(path, "admin token");
  if (!token.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat(token.status().message(), " (make run does this for var/admin-token)"));
  }
  return token;
}

absl::StatusOr<std::unique_ptr<AdminAuth>> AdminAuth::FromFile(std::string path) {
  auto token = ReadToken(path);
  if (!token.ok()) return token.status();
  std::unique_ptr<AdminAuth> auth(new AdminAuth(std::move(path)));
  auth->token_ = *std::move(token);
  return auth;
}

absl::Status AdminAuth::Reload() {
  auto token = ReadToken(path_);
  if (!token.ok()) return token.status();
  std::lock_guard<std::mutex> lock(mu_);
  token_ = *std::move(token);
  return absl::OkStatus();
}

std::optional<std::string_view> BearerToken(std::string_view authorization) {
  constexpr std::string_view kScheme = "Bearer ";
  // Debian's Abseil has its own string_view type: convert explicitly.
  auto absl_view = [](std::string_view v) { return absl::string_view(v.data(), v.size()); };
  if (authorization.size() <= kScheme.size() ||
      !absl::EqualsIgnoreCase(absl_view(authorization.substr(0, kScheme.size())),
                              absl_view(kScheme))) {
    return std::nullopt;
  }
  const absl::string_view token =
      absl::StripAsciiWhitespace(absl_view(authorization.substr(kScheme.size())));
  return std::string_view(token.data(), token.size());
}

absl::Status AdminAuth::Check(std::string_view authorization) const {
  if (authorization.empty()) {
    return absl::UnauthenticatedError(
        "admin call without credentials: send metadata 'authorization: Bearer <token>' with the "
        "token from xinsd's --admin-token-file");
  }
  const std::optional<std::string_view> presented = BearerToken(authorization);
  if (!presented) {
    return absl::UnauthenticatedError(
        "authorization must use the Bearer scheme: 'authorization: Bearer <token>'");
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (!ConstantTimeEquals(*presented, token_)) {
    return absl::UnauthenticatedError("invalid admin token");
  }
  return absl::OkStatus();
}

}  // namespace xins::server
