// The gRPC channel credentials of the tools' --tls-ca flag (xins-replay, xins-survey).
#ifndef XINS_CLIENT_CHANNEL_H_
#define XINS_CLIENT_CHANNEL_H_

#include <grpcpp/security/credentials.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace xins::client {

// Plain (insecure) credentials when `ca_file` is empty, for an xinsd without --tls-cert;
// otherwise TLS trusting the PEM certificates in `ca_file` (xinsd's own self-signed
// certificate, or the CA that signed it). NOT_FOUND naming the file when it cannot be read.
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> ChannelCredentialsFor(
    const std::string& ca_file);

}  // namespace xins::client

#endif  // XINS_CLIENT_CHANNEL_H_
