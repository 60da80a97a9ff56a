#include "xins/server/http_routes.h"

#include <cctype>

#include <google/protobuf/util/json_util.h>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "xins/server/status.h"

namespace xins::server {
namespace {

HttpResponse Error(const absl::Status& status) {
  HttpResponse r;
  r.status = ToHttpStatus(status.code());
  r.body = JsonErrorBody(status);
  if (status.code() == absl::StatusCode::kUnauthenticated) {
    r.headers["WWW-Authenticate"] = "Bearer realm=\"xins\"";
  }
  return r;
}

HttpResponse Json(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  HttpResponse r;
  auto st = google::protobuf::util::MessageToJsonString(message, &r.body, options);
  if (!st.ok()) return Error(absl::InternalError("cannot encode response as JSON"));
  r.body += "\n";
  return r;
}

template <typename T>
HttpResponse JsonOr(const absl::StatusOr<T>& result) {
  return result.ok() ? Json(*result) : Error(result.status());
}

// Percent-decodes a query component ('+' is a space); malformed escapes are kept as they are.
std::string UrlDecode(std::string_view s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
               std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      out += static_cast<char>(std::stoi(std::string(s.substr(i + 1, 2)), nullptr, 16));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

// The value of `name` in a query string ("a=1&b=2"), decoded; empty if absent.
std::string QueryParam(std::string_view query, std::string_view name) {
  while (!query.empty()) {
    const size_t amp = query.find('&');
    std::string_view kv = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    const size_t eq = kv.find('=');
    if (UrlDecode(kv.substr(0, eq)) == name) {
      return eq == std::string_view::npos ? std::string() : UrlDecode(kv.substr(eq + 1));
    }
  }
  return "";
}

// The route's label for metrics: fixed strings, never ids from the path.
std::string RouteLabel(const HttpRequest& req) {
  if (req.path == "/healthz" || req.path == "/metrics" || req.path == "/v1/venues") {
    return req.path;
  }
  if (absl::StartsWith(req.path, "/v1/venues/")) return "/v1/venues/{id}";
  return "other";
}

}  // namespace

HttpRouter MakeHttpRouter(HttpRouteDeps deps) {
  return [deps](const HttpRequest& req) -> HttpResponse {
    HttpResponse r = [&]() -> HttpResponse {
      if (req.path == "/healthz") {
        if (req.method != "GET" && req.method != "HEAD") {
          return Error(absl::InvalidArgumentError("use GET /healthz"));
        }
        if (!deps.ready->load()) {
          HttpResponse nr = Error(absl::UnavailableError("not ready"));
          return nr;
        }
        HttpResponse ok;
        ok.body = "{\"status\":\"ok\"}\n";
        return ok;
      }
      if (req.path == "/metrics") {
        HttpResponse m;
        m.content_type = "text/plain; version=0.0.4; charset=utf-8";
        m.body = deps.metrics->Render();
        return m;
      }
      if (req.path == "/v1/venues" || absl::StartsWith(req.path, "/v1/venues/")) {
        if (auto st = deps.auth->Check(req.Header("authorization")); !st.ok()) {
          deps.metrics->Add(metric::kAuthFailures, {{"method", "http:" + RouteLabel(req)}});
          return Error(st);
        }
        if (req.method != "GET") {
          HttpResponse e = Error(absl::UnimplementedError(
              "only GET is served on /v1/venues over HTTP; use xins.v1.MapAdmin over gRPC to "
              "change venues"));
          e.status = 405;
          e.headers["Allow"] = "GET";
          return e;
        }
        if (req.path == "/v1/venues") {
          v1::ListVenuesRequest list;
          const std::string size = QueryParam(req.query, "page_size");
          int page_size = 0;
          if (!size.empty() && !absl::SimpleAtoi(size, &page_size)) {
            return Error(absl::InvalidArgumentError("page_size must be an integer"));
          }
          list.set_page_size(page_size);
          list.set_page_token(QueryParam(req.query, "page_token"));
          return JsonOr(deps.admin->ListVenues(list));
        }
        v1::GetVenueRequest get;
        get.set_venue_id(req.path.substr(std::string("/v1/venues/").size()));
        return JsonOr(deps.admin->GetVenue(get));
      }
      return Error(absl::NotFoundError("no such route; see /healthz, /metrics, /v1/venues"));
    }();
    deps.metrics->Add(metric::kHttpRequests,
                      {{"route", RouteLabel(req)}, {"code", std::to_string(r.status)}});
    return r;
  };
}

}  // namespace xins::server
