#include "xins/client/channel.h"

#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace xins::client {

absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> ChannelCredentialsFor(
    const std::string& ca_file) {
  if (ca_file.empty()) return grpc::InsecureChannelCredentials();
  std::ifstream in(ca_file, std::ios::binary);
  std::stringstream pem;
  if (in) pem << in.rdbuf();
  if (!in || pem.str().empty()) {
    return absl::NotFoundError(absl::StrCat("cannot read the CA certificate file '", ca_file,
                                            "' (--tls-ca): give xinsd's PEM certificate"));
  }
  grpc::SslCredentialsOptions options;
  options.pem_root_certs = pem.str();
  return grpc::SslCredentials(options);
}

}  // namespace xins::client
