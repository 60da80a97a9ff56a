// Fuzz target: xinsd's HTTP request parser and router. The input is the bytes a client sends
// on a connection; ParseHttpRequest (server/include/xins/server/http_server.h) parses them as
// a connection does, and a request goes through the real router (MakeHttpRouter) over the fuzz
// store (fuzz_venue.h; the seeds carry its admin token). Checked: every answer has a status
// code in 200..599, and every error answer is the JSON error body
// {"error":{"code":HTTP,...}} with the same code.
#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>

#include <atomic>
#include <cstdint>
#include <fstream>
#include <future>

#include "fuzz_check.h"
#include "fuzz_venue.h"
#include "xins/server/http_routes.h"

namespace {

struct Routes {
  std::unique_ptr<xins::server::AdminAuth> auth;
  // Quotas out of the way: the fuzzer's requests all come from one caller.
  xins::server::PeerLimits limits{[] {
    xins::server::PeerLimitOptions o;
    o.quota.sessions_per_peer = 1 << 30;
    o.quota.session_starts_per_min = o.quota.requests_per_s = o.quota.bytes_per_s = 1e12;
    return o;
  }()};
  std::unique_ptr<xins::server::HttpSessions> sessions;
  std::atomic<bool> ready{true};
  xins::server::AsyncHttpRouter router;
};

Routes& SharedRoutes() {
  static Routes* routes = [] {
    xins::fuzz::FuzzVenue& venue = xins::fuzz::SharedVenue();
    auto* r = new Routes;
    const std::string token_file = venue.dir + "/admin-token";
    std::ofstream(token_file) << xins::fuzz::kAdminToken << "\n";
    auto auth = xins::server::AdminAuth::FromFile(token_file);
    XINS_FUZZ_CHECK(auth.ok(), auth.status().ToString());
    r->auth = *std::move(auth);
    r->sessions = std::make_unique<xins::server::HttpSessions>(venue.locator.get(),
                                                               &venue.registry, &r->limits);
    r->router = xins::server::MakeHttpRouter({&r->ready, &venue.metrics, r->auth.get(),
                                              venue.admin.get(), venue.locator.get(),
                                              r->sessions.get(), &venue.registry, &r->limits,
                                              &venue.pool});
    return r;
  }();
  return *routes;
}

void CheckResponse(const xins::server::HttpResponse& r) {
  XINS_FUZZ_CHECK(r.status >= 200 && r.status <= 599, std::to_string(r.status));
  if (r.status < 400) return;
  google::protobuf::Struct body;
  const auto parsed = google::protobuf::util::JsonStringToMessage(r.body, &body);
  XINS_FUZZ_CHECK(parsed.ok(), "error body is not JSON: " + r.body);
  const auto& fields = body.fields();
  auto error = fields.find("error");
  XINS_FUZZ_CHECK(error != fields.end() && error->second.has_struct_value(), r.body);
  const auto& e = error->second.struct_value().fields();
  auto code = e.find("code");
  XINS_FUZZ_CHECK(code != e.end() && code->second.number_value() == r.status, r.body);
  XINS_FUZZ_CHECK(e.count("message") == 1, r.body);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Routes& routes = SharedRoutes();
  xins::server::HttpServer::Limits limits;
  limits.body_bytes = 1 << 20;
  auto parsed = xins::server::ParseHttpRequest(
      std::string_view(reinterpret_cast<const char*>(data), size), limits);
  if (auto* bad = std::get_if<xins::server::HttpResponse>(&parsed)) {
    XINS_FUZZ_CHECK(bad->status == 400 || bad->status == 413, std::to_string(bad->status));
    CheckResponse(*bad);
    return 0;
  }
  std::promise<xins::server::HttpResponse> done;
  routes.router(std::get<xins::server::HttpRequest>(parsed),
                [&done](xins::server::HttpResponse r) { done.set_value(std::move(r)); });
  CheckResponse(done.get_future().get());
  return 0;
}
