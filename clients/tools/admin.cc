// xins-admin: a small MapAdmin command line over gRPC.
//
//   xins-admin [--server HOST:PORT] [--token-file FILE] COMMAND ...
//     list                       venues, one JSON object per line
//     get ID                     one venue as JSON
//     create ID NAME [DESCR]     create a venue
//     publish ID [NOTE]          publish the venue's draft as a new map version
//     versions ID                its published versions
//     delete ID [--force]        delete a venue (--force ends sessions pinning it)
// Defaults: --server 127.0.0.1:50051, --token-file var/admin-token (as xinsd's).
// Exit codes: 0 ok, 1 the call failed (gRPC status printed), 2 usage.
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "xins/v1/admin.grpc.pb.h"

namespace {

constexpr char kUsage[] =
    "usage: xins-admin [--server HOST:PORT] [--token-file FILE] COMMAND ...\n"
    "  list | get ID | create ID NAME [DESCRIPTION] | publish ID [NOTE] | versions ID |\n"
    "  delete ID [--force]\n";

int Usage() {
  std::fputs(kUsage, stderr);
  return 2;
}

void PrintJson(const google::protobuf::Message& m) {
  std::string out;
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(m, &out, options);
  std::puts(out.c_str());
}

int Fail(const grpc::Status& st) {
  std::fprintf(stderr, "xins-admin: %s: %s\n",
               st.error_code() == grpc::UNAVAILABLE
                   ? "UNAVAILABLE (is xinsd running?)"
                   : absl::StatusCodeToString(static_cast<absl::StatusCode>(st.error_code()))
                         .c_str(),
               st.error_message().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string server = "127.0.0.1:50051", token_file = "var/admin-token";
  std::vector<std::string> args;
  bool force = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if ((a == "--server" || a == "--token-file") && i + 1 < argc) {
      (a == "--server" ? server : token_file) = argv[++i];
    } else if (a == "--force") {
      force = true;
    } else if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a.rfind("--", 0) == 0) {
      std::fprintf(stderr, "xins-admin: unknown flag %s\n", a.c_str());
      return Usage();
    } else {
      args.push_back(a);
    }
  }
  if (args.empty()) return Usage();
  std::ifstream in(token_file);
  if (!in) {
    std::fprintf(stderr, "xins-admin: cannot read token file '%s' (see --token-file)\n",
                 token_file.c_str());
    return 2;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  std::string token = ss.str();
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) token.pop_back();

  auto stub = xins::v1::MapAdmin::NewStub(
      grpc::CreateChannel(server, grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.AddMetadata("authorization", "Bearer " + token);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  const std::string& cmd = args[0];
  namespace v1 = xins::v1;
  grpc::Status st;
  if (cmd == "list" && args.size() == 1) {
    v1::ListVenuesResponse resp;
    std::string token_page;
    do {
      grpc::ClientContext page_ctx;
      page_ctx.AddMetadata("authorization", "Bearer " + token);
      v1::ListVenuesRequest req;
      req.set_page_token(token_page);
      st = stub->ListVenues(&page_ctx, req, &resp);
      if (!st.ok()) return Fail(st);
      for (const auto& v : resp.venues()) PrintJson(v);
      token_page = resp.next_page_token();
    } while (!token_page.empty());
    return 0;
  }
  if (cmd == "get" && args.size() == 2) {
    v1::GetVenueRequest req;
    req.set_venue_id(args[1]);
    v1::Venue resp;
    st = stub->GetVenue(&ctx, req, &resp);
    if (st.ok()) PrintJson(resp);
  } else if (cmd == "create" && (args.size() == 3 || args.size() == 4)) {
    v1::CreateVenueRequest req;
    req.mutable_venue()->set_id(args[1]);
    req.mutable_venue()->set_name(args[2]);
    if (args.size() == 4) req.mutable_venue()->set_description(args[3]);
    v1::Venue resp;
    st = stub->CreateVenue(&ctx, req, &resp);
    if (st.ok()) PrintJson(resp);
  } else if (cmd == "publish" && (args.size() == 2 || args.size() == 3)) {
    v1::PublishRequest req;
    req.set_venue_id(args[1]);
    if (args.size() == 3) req.set_note(args[2]);
    v1::MapVersion resp;
    st = stub->Publish(&ctx, req, &resp);
    if (st.ok()) PrintJson(resp);
  } else if (cmd == "versions" && args.size() == 2) {
    v1::ListVersionsRequest req;
    req.set_venue_id(args[1]);
    v1::ListVersionsResponse resp;
    st = stub->ListVersions(&ctx, req, &resp);
    if (st.ok()) {
      for (const auto& v : resp.versions()) PrintJson(v);
    }
  } else if (cmd == "delete" && args.size() == 2) {
    v1::DeleteVenueRequest req;
    req.set_venue_id(args[1]);
    req.set_force(force);
    v1::DeleteVenueResponse resp;
    st = stub->DeleteVenue(&ctx, req, &resp);
    if (st.ok()) PrintJson(resp);
  } else {
    return Usage();
  }
  return st.ok() ? 0 : Fail(st);
}
