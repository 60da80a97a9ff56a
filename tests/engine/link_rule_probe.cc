// Link-rule probe (see tests/engine/CMakeLists.txt): an engine test that reaches for gRPC.
// Built only by the EngineLinkRule ctest cases, never by `all`.
#include <grpcpp/grpcpp.h>

int main() {
  auto channel = grpc::CreateChannel("127.0.0.1:1", grpc::InsecureChannelCredentials());
  return channel ? 0 : 1;
}
