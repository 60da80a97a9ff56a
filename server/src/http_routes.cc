#include "xins/server/http_routes.h"

#include <google/protobuf/util/json_util.h>

#include <boost/asio/post.hpp>
#include <atomic>
#include <cctype>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "web/assets.h"
#include "xins/server/json.h"
#include "xins/server/status.h"

namespace xins::server {
namespace {

HttpResponse Error(const absl::Status& status, int http_status) {
  HttpResponse r;
  r.status = http_status;
  r.body = JsonErrorBody(status, http_status);
  if (status.code() == absl::StatusCode::kUnauthenticated) {
    r.headers["WWW-Authenticate"] = "Bearer realm=\"xins\"";
  }
  if (std::string retry = RetryAfterSeconds(status); !retry.empty()) {
    r.headers["Retry-After"] = retry;
  }
  return r;
}
HttpResponse Error(const absl::Status& status) { return Error(status, ToHttpStatus(status.code())); }

HttpResponse MethodNotAllowed(const std::string& allow, const std::string& path) {
  HttpResponse e = Error(
      absl::UnimplementedError(absl::StrCat("method not allowed on ", path, "; allowed: ", allow)),
      405);
  e.headers["Allow"] = allow;
  return e;
}

// protobuf's JSON mapping of `message`, or an empty string if it cannot be
// encoded.
std::string ToJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  std::string out;
  if (!google::protobuf::util::MessageToJsonString(message, &out, options).ok()) return "";
  return out;
}

HttpResponse Json(const google::protobuf::Message& message) {
  HttpResponse r;
  r.body = ToJson(message);
  if (r.body.empty()) return Error(absl::InternalError("cannot encode response as JSON"));
  r.body += "\n";
  return r;
}

template <typename T>
HttpResponse JsonOr(const absl::StatusOr<T>& result) {
  return result.ok() ? Json(*result) : Error(result.status());
}

std::string QueryParam(std::string_view query, std::string_view name);

// Parses JSON text into `message` (protobuf JSON mapping; unknown fields refused). `what`
// names the text in errors ("JSON body", "line 3").
absl::Status ParseJsonText(const std::string& text, google::protobuf::Message* message,
                           const std::string& what) {
  const std::string& type = message->GetDescriptor()->full_name();
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat(what, " must be a JSON object (", type, ")"));
  }
  // protobuf's parser does not say where the syntax breaks; nlohmann's does
  // (line, column).
  if (!nlohmann::json::accept(text)) {
    std::string where = "not valid JSON";
    try {
      const nlohmann::json ignored = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {  // parse_error, or out_of_range (1e99999)
      where = e.what();
    }
    return absl::InvalidArgumentError(absl::StrCat("malformed ", what, " for ", type, ": ", where));
  }
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  auto st = google::protobuf::util::JsonStringToMessage(text, message, options);
  if (!st.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("malformed ", what, " for ", type, ": ", std::string(st.message())));
  }
  return absl::OkStatus();
}

absl::Status ParseBody(const HttpRequest& req, google::protobuf::Message* message) {
  return ParseJsonText(req.body, message, "JSON body");
}

// "true"/"1" -> true; "", "false", "0" -> false; anything else is an error.
absl::StatusOr<bool> BoolParam(std::string_view query, std::string_view name) {
  const std::string v = QueryParam(query, name);
  if (v.empty() || v == "false" || v == "0") return false;
  if (v == "true" || v == "1") return true;
  return absl::InvalidArgumentError(absl::StrCat(std::string(name), " must be true or false"));
}

// Percent-decodes a query component ('+' is a space); malformed escapes are
// kept as they are.
std::string UrlDecode(std::string_view s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() &&
               std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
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

// "/v1/sessions/abc/batches" -> {"v1", "sessions", "abc", "batches"} (segments
// decoded).
std::vector<std::string> Segments(const std::string& path) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i < path.size()) {
    if (path[i] == '/') {
      ++i;
      continue;
    }
    const size_t j = path.find('/', i);
    out.push_back(UrlDecode(path.substr(i, j == std::string::npos ? std::string::npos : j - i)));
    if (j == std::string::npos) break;
    i = j;
  }
  return out;
}

HttpResponse Asset(const web::Asset& asset) {
  HttpResponse r;
  r.content_type = asset.content_type;
  r.body.assign(asset.data, asset.size);
  r.headers["Cache-Control"] = "no-cache";
  r.headers["X-Content-Type-Options"] = "nosniff";
  r.headers["Content-Security-Policy"] =
      "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'";
  return r;
}

std::string SessionsJson(const SessionRegistry& registry, const std::string& venue_id) {
  std::string out = "{\"sessions\":[";
  bool first = true;
  for (const SessionRegistry::Listed& s : registry.List(venue_id)) {
    if (!first) out += ",";
    first = false;
    absl::StrAppend(&out, "{\"sessionId\":", JsonQuote(s.id),
                    ",\"venueId\":", JsonQuote(s.venue_id), ",\"mapVersion\":\"", s.map_version,
                    "\",\"transport\":", JsonQuote(s.transport));
    if (s.session) {
      absl::StrAppend(&out, ",\"deviceModel\":", JsonQuote(s.session->device_model),
                      ",\"startedUnixMs\":\"", s.session->started_unix_ms, "\"");
      if (auto last = s.session->LastEstimate()) {
        absl::StrAppend(&out, ",\"lastEstimateUnixMs\":\"", last->unix_ms,
                        "\",\"lastEstimate\":", ToJson(last->estimate));
        if (last->guidance) absl::StrAppend(&out, ",\"guidance\":", ToJson(*last->guidance));
      }
    }
    out += "}";
  }
  return out + "]}\n";
}

HttpResponse BatchJson(const BatchResult& result) {
  HttpResponse r;
  r.body = "{\"estimates\":[";
  for (size_t i = 0; i < result.estimates.size(); ++i) {
    if (i) r.body += ",";
    r.body += ToJson(result.estimates[i]);
  }
  r.body += "],\"warnings\":[";
  for (size_t i = 0; i < result.warnings.size(); ++i) {
    if (i) r.body += ",";
    r.body += ToJson(result.warnings[i]);
  }
  r.body += "]}\n";
  return r;
}

// What a handler gets besides the request: the segments its pattern's {name}s matched, in
// order (args[0], ...), and on a visitor route its caller, identified and charged once, by
// Route (Router::WithinQuota).
struct RouteArgs {
  std::vector<std::string> path;
  Caller caller;
  const std::string& operator[](size_t i) const { return path[i]; }
};
struct RouteLookup;  // A request's row in kRoutes (below).

class Router {
 public:
  explicit Router(HttpRouteDeps deps) : d_(deps) {}

  // Answers `req`, whose row `lookup` is (LookUpRoute).
  void Route(const HttpRequest& req, const RouteLookup& lookup, HttpResponder respond);

  // ---- Handlers, one per row of kRoutes ----
  void Index(const HttpRequest&, const RouteArgs&, HttpResponder respond) {
    respond(Asset(web::IndexHtml()));
  }
  void ViewerJs(const HttpRequest&, const RouteArgs&, HttpResponder respond) {
    respond(Asset(web::ViewerJs()));
  }
  void ViewerCss(const HttpRequest&, const RouteArgs&, HttpResponder respond) {
    respond(Asset(web::ViewerCss()));
  }
  void Healthz(const HttpRequest&, const RouteArgs&, HttpResponder respond) {
    if (!d_.ready->load()) return respond(Error(absl::UnavailableError("not ready")));
    HttpResponse ok;
    ok.body = "{\"status\":\"ok\"}\n";
    respond(ok);
  }
  void Metrics(const HttpRequest&, const RouteArgs&, HttpResponder respond) {
    HttpResponse m;
    m.content_type = "text/plain; version=0.0.4; charset=utf-8";
    // Session gauges are read from the registry at scrape time.
    d_.metrics->Set(metric::kSessions, {}, d_.registry->size());
    d_.metrics->Set(metric::kDetachedSessions, {}, d_.registry->detached());
    m.body = d_.metrics->Render();
    respond(m);
  }
  void Locate(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::LocateRequest locate;
    if (auto st = ParseBody(req, &locate); !st.ok()) return respond(Error(st));
    if (absl::Status venue = CheckVenue(a.caller, locate.venue_id()); !venue.ok()) {
      return respond(Error(venue));
    }
    LocatorCore* core = d_.locator;
    OnPool([core, locate] { return JsonOr(core->Locate(locate)); }, std::move(respond));
  }

  void Route(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::RouteRequest route;
    if (auto st = ParseBody(req, &route); !st.ok()) return respond(Error(st));
    route.set_venue_id(a[0]);
    if (absl::Status venue = CheckVenue(a.caller, route.venue_id()); !venue.ok()) {
      return respond(Error(venue));
    }
    LocatorCore* core = d_.locator;
    OnPool([core, route] { return JsonOr(core->Route(route)); }, std::move(respond));
  }

  // GET /v1/venues/{id}/places?id=|name_prefix=|category= [&limit=&accessible=], and with a
  // category, near: floor=&x_m=&y_m=, or place=. (Near a session: Locator.FindPlaces, whose
  // near carries the resume token, which a URL would put in logs.)
  void FindPlaces(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::FindPlacesRequest find;
    find.set_venue_id(a[0]);
    find.set_id(QueryParam(req.query, "id"));
    find.set_name_prefix(QueryParam(req.query, "name_prefix"));
    find.set_category(QueryParam(req.query, "category"));
    if (const std::string limit = QueryParam(req.query, "limit"); !limit.empty()) {
      int n = 0;
      if (!absl::SimpleAtoi(limit, &n)) {
        return respond(Error(absl::InvalidArgumentError("limit must be an integer")));
      }
      find.set_limit(n);
    }
    auto accessible = BoolParam(req.query, "accessible");
    if (!accessible.ok()) return respond(Error(accessible.status()));
    find.set_accessible(*accessible);
    if (const std::string floor = QueryParam(req.query, "floor"); !floor.empty()) {
      v1::FloorPoint* p = find.mutable_near()->mutable_point();
      p->set_floor(floor);
      double x = 0, y = 0;
      if (!absl::SimpleAtod(QueryParam(req.query, "x_m"), &x) ||
          !absl::SimpleAtod(QueryParam(req.query, "y_m"), &y)) {
        return respond(Error(absl::InvalidArgumentError("floor= needs x_m= and y_m= (meters)")));
      }
      p->set_x_m(x);
      p->set_y_m(y);
    } else if (const std::string place = QueryParam(req.query, "place"); !place.empty()) {
      find.mutable_near()->set_place(place);
    }
    if (absl::Status venue = CheckVenue(a.caller, find.venue_id()); !venue.ok()) {
      return respond(Error(venue));
    }
    LocatorCore* core = d_.locator;
    OnPool([core, find] { return JsonOr(core->FindPlaces(find)); }, std::move(respond));
  }

  // The MapAdmin mirror (see the header for the routes). Reads and writes go through the same
  // AdminCore as gRPC, on the worker pool.
  void ListVenues(const HttpRequest& req, const RouteArgs&, HttpResponder respond) {
    v1::ListVenuesRequest list;
    const std::string size = QueryParam(req.query, "page_size");
    int page_size = 0;
    if (!size.empty() && !absl::SimpleAtoi(size, &page_size)) {
      return respond(Error(absl::InvalidArgumentError("page_size must be an integer")));
    }
    list.set_page_size(page_size);
    list.set_page_token(QueryParam(req.query, "page_token"));
    AdminCore* admin = d_.admin;
    OnPool([admin, list] { return JsonOr(admin->ListVenues(list)); }, std::move(respond));
  }
  void CreateVenue(const HttpRequest& req, const RouteArgs&, HttpResponder respond) {
    v1::CreateVenueRequest create;
    if (auto st = ParseBody(req, create.mutable_venue()); !st.ok()) return respond(Error(st));
    AdminCore* admin = d_.admin;
    OnPool([admin, create] { return Created(admin->CreateVenue(create)); }, std::move(respond));
  }
  void GetVenue(const HttpRequest&, const RouteArgs& a, HttpResponder respond) {
    AdminCore* admin = d_.admin;
    OnPool([admin, venue_id = a[0]] { return VenueWithFloors(admin, venue_id); },
           std::move(respond));
  }
  void UpdateVenue(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::UpdateVenueRequest update;
    if (auto st = ParseBody(req, update.mutable_venue()); !st.ok()) return respond(Error(st));
    if (!update.venue().id().empty() && update.venue().id() != a[0]) {
      return respond(Error(absl::InvalidArgumentError(
          "the body's id differs from the venue id in the path; ids cannot be changed")));
    }
    update.mutable_venue()->set_id(a[0]);
    AdminCore* admin = d_.admin;
    OnPool([admin, update] { return JsonOr(admin->UpdateVenue(update)); }, std::move(respond));
  }
  void DeleteVenue(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::DeleteVenueRequest del;
    del.set_venue_id(a[0]);
    auto force = BoolParam(req.query, "force");
    if (!force.ok()) return respond(Error(force.status()));
    del.set_force(*force);
    AdminCore* admin = d_.admin;
    OnPool([admin, del] { return JsonOr(admin->DeleteVenue(del)); }, std::move(respond));
  }
  void ListFloors(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    auto version = VersionParam(req);
    if (!version.ok()) return respond(Error(version.status()));
    AdminCore* admin = d_.admin;
    OnPool(
        [admin, venue_id = a[0], version = *version]() -> HttpResponse {
          auto resolved = ResolveVersion(admin, venue_id, version);
          if (!resolved.ok()) return Error(resolved.status());
          v1::ListFloorsRequest list;
          list.set_venue_id(venue_id);
          list.set_version(*resolved);
          return JsonOr(admin->ListFloors(list));
        },
        std::move(respond));
  }
  void GetFloor(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    auto version = VersionParam(req);
    if (!version.ok()) return respond(Error(version.status()));
    bool geojson = false;
    const std::string floor = FloorName(a[1], &geojson);
    AdminCore* admin = d_.admin;
    OnPool([admin, venue_id = a[0], floor, version = *version,
            geojson] { return Floor(admin, venue_id, floor, version, geojson); },
           std::move(respond));
  }
  void PutFloor(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    bool geojson = false;
    const std::string floor = FloorName(a[1], &geojson);
    v1::PutFloorRequest put;
    v1::Floor* f = put.mutable_floor();
    if (geojson) {
      // The raw GeoJSON as the body; the extent and ordinal in the query.
      f->set_geojson(req.body);
      double w = 0, h = 0;
      if (!absl::SimpleAtod(QueryParam(req.query, "width_m"), &w) ||
          !absl::SimpleAtod(QueryParam(req.query, "height_m"), &h)) {
        return respond(Error(absl::InvalidArgumentError(
            "PUT .../floors/{floor}.geojson needs ?width_m=W&height_m=H (the extent the "
            "GeoJSON's bounding box maps onto, meters)")));
      }
      f->mutable_extent()->set_width_m(w);
      f->mutable_extent()->set_height_m(h);
      const std::string ordinal = QueryParam(req.query, "ordinal");
      int o = 0;
      if (!ordinal.empty()) {
        if (!absl::SimpleAtoi(ordinal, &o)) {
          return respond(Error(absl::InvalidArgumentError("ordinal must be an integer")));
        }
        f->mutable_ordinal()->set_value(o);
      }
    } else if (auto st = ParseBody(req, f); !st.ok()) {
      return respond(Error(st));
    }
    f->set_venue_id(a[0]);
    f->set_name(floor);
    AdminCore* admin = d_.admin;
    OnPool([admin, put] { return JsonOr(admin->PutFloor(put)); }, std::move(respond));
  }
  void DeleteFloor(const HttpRequest&, const RouteArgs& a, HttpResponder respond) {
    bool geojson = false;
    v1::DeleteFloorRequest del;
    del.set_venue_id(a[0]);
    del.set_floor(FloorName(a[1], &geojson));
    AdminCore* admin = d_.admin;
    OnPool([admin, del] { return JsonOr(admin->DeleteFloor(del)); }, std::move(respond));
  }
  void Publish(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::PublishRequest publish;
    if (req.body.find_first_not_of(" \t\r\n") != std::string::npos) {
      if (auto st = ParseBody(req, &publish); !st.ok()) return respond(Error(st));
    }
    publish.set_venue_id(a[0]);
    AdminCore* admin = d_.admin;
    OnPool([admin, publish] { return Created(admin->Publish(publish)); }, std::move(respond));
  }
  void ListVersions(const HttpRequest&, const RouteArgs& a, HttpResponder respond) {
    v1::ListVersionsRequest list;
    list.set_venue_id(a[0]);
    AdminCore* admin = d_.admin;
    OnPool([admin, list] { return JsonOr(admin->ListVersions(list)); }, std::move(respond));
  }
  void ListLandmarks(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    auto version = VersionParam(req);
    if (!version.ok()) return respond(Error(version.status()));
    v1::ListLandmarksRequest list;
    list.set_venue_id(a[0]);
    list.set_floor(QueryParam(req.query, "floor"));
    list.set_version(std::max<int64_t>(*version, 0));
    AdminCore* admin = d_.admin;
    OnPool([admin, list] { return JsonOr(admin->ListLandmarks(list)); }, std::move(respond));
  }
  void PutLandmark(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::PutLandmarkRequest put;
    if (auto st = ParseBody(req, put.mutable_landmark()); !st.ok()) return respond(Error(st));
    put.mutable_landmark()->set_venue_id(a[0]);
    AdminCore* admin = d_.admin;
    OnPool([admin, put] { return JsonOr(admin->PutLandmark(put)); }, std::move(respond));
  }
  void DeleteLandmark(const HttpRequest&, const RouteArgs& a, HttpResponder respond) {
    v1::DeleteLandmarkRequest del;
    del.set_venue_id(a[0]);
    del.set_landmark_id(a[1]);
    AdminCore* admin = d_.admin;
    OnPool([admin, del] { return JsonOr(admin->DeleteLandmark(del)); }, std::move(respond));
  }
  // JSON lines, one Fingerprint each; all or nothing, like one UploadSurvey stream.
  void UploadSurvey(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::SurveyHeader header;
    header.set_venue_id(a[0]);
    header.set_source(QueryParam(req.query, "source"));
    header.set_device_model(QueryParam(req.query, "device_model"));
    std::vector<v1::Fingerprint> fingerprints;
    size_t line_no = 0;
    for (size_t pos = 0; pos < req.body.size();) {
      size_t nl = req.body.find('\n', pos);
      if (nl == std::string::npos) nl = req.body.size();
      const std::string line = req.body.substr(pos, nl - pos);
      pos = nl + 1;
      ++line_no;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      v1::Fingerprint fp;
      if (auto st = ParseJsonText(line, &fp, absl::StrCat("line ", line_no)); !st.ok()) {
        return respond(Error(
            absl::InvalidArgumentError(absl::StrCat(st.message(), "; nothing was uploaded"))));
      }
      fingerprints.push_back(std::move(fp));
    }
    if (fingerprints.empty()) {
      return respond(Error(absl::InvalidArgumentError(
          "the body must hold fingerprints, one xins.v1.Fingerprint JSON object per line")));
    }
    AdminCore* admin = d_.admin;
    OnPool([admin, header, fingerprints = std::move(fingerprints)] {
      return Created(admin->UploadSurvey(header, fingerprints));
    }, std::move(respond));
  }
  void DeleteSurvey(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::DeleteSurveyRequest del;
    del.set_venue_id(a[0]);
    del.set_floor(QueryParam(req.query, "floor"));
    AdminCore* admin = d_.admin;
    OnPool([admin, del] { return JsonOr(admin->DeleteSurvey(del)); }, std::move(respond));
  }

  // App keys: POST takes {"name", "quota"} and answers the secret once (201).
  void CreateApiKey(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::CreateApiKeyRequest create;
    if (req.body.find_first_not_of(" \t\r\n") != std::string::npos) {
      if (auto st = ParseBody(req, &create); !st.ok()) return respond(Error(st));
    }
    create.set_venue_id(a[0]);
    AdminCore* admin = d_.admin;
    OnPool([admin, create] { return Created(admin->CreateApiKey(create)); }, std::move(respond));
  }
  void ListApiKeys(const HttpRequest&, const RouteArgs& a, HttpResponder respond) {
    v1::ListApiKeysRequest list;
    list.set_venue_id(a[0]);
    AdminCore* admin = d_.admin;
    OnPool([admin, list] { return JsonOr(admin->ListApiKeys(list)); }, std::move(respond));
  }
  void RevokeApiKey(const HttpRequest&, const RouteArgs& a, HttpResponder respond) {
    v1::RevokeApiKeyRequest revoke;
    revoke.set_venue_id(a[0]);
    revoke.set_key_id(a[1]);
    AdminCore* admin = d_.admin;
    OnPool([admin, revoke] { return JsonOr(admin->RevokeApiKey(revoke)); }, std::move(respond));
  }

  // The session API (HttpSessions); a session's calls carry its resume token.
  void ListSessions(const HttpRequest& req, const RouteArgs&, HttpResponder respond) {
    HttpResponse r;
    r.body = SessionsJson(*d_.registry, QueryParam(req.query, "venue_id"));
    r.headers["Cache-Control"] = "no-store";
    respond(r);
  }
  // GET /v1/sessions/stream[?venue_id=&interval_ms=]: ListSessions' answer as server-sent
  // events, one every interval_ms (200 to 10000; default 1000), at most kMaxSessionStreams
  // streams at once (503 beyond: poll /v1/sessions instead).
  void StreamSessions(const HttpRequest& req, const RouteArgs&, HttpResponder respond) {
    int interval_ms = 1000;
    if (const std::string v = QueryParam(req.query, "interval_ms"); !v.empty()) {
      if (!absl::SimpleAtoi(v, &interval_ms) || interval_ms < 200 || interval_ms > 10000) {
        return respond(Error(absl::InvalidArgumentError("interval_ms must be 200 to 10000")));
      }
    }
    if (streams_->fetch_add(1) >= kMaxSessionStreams) {
      --*streams_;
      return respond(Error(absl::UnavailableError(absl::StrCat(
          "already ", kMaxSessionStreams, " session streams; poll GET /v1/sessions instead"))));
    }
    // Counts the stream while its source lives (as long as the connection streams).
    auto held = std::shared_ptr<void>(nullptr, [streams = streams_](void*) { --*streams; });
    HttpResponse r;
    r.event_interval = std::chrono::milliseconds(interval_ms);
    r.next_event = [registry = d_.registry, venue = QueryParam(req.query, "venue_id"),
                    held]() -> std::optional<std::string> {
      std::string json = SessionsJson(*registry, venue);
      while (!json.empty() && json.back() == '\n') json.pop_back();
      return json;
    };
    respond(std::move(r));
  }
  void StartSession(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::TrackStart start;
    if (auto st = ParseBody(req, &start); !st.ok()) return respond(Error(st));
    d_.sessions->Start(start, a.caller,
                       [respond = std::move(respond)](absl::StatusOr<v1::TrackStarted> started) {
                         respond(JsonOr(started));
                       });
  }
  void EndSession(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    d_.sessions->End(a[0], req.Header("authorization"),
                     [respond = std::move(respond)](absl::StatusOr<v1::TrackSmoothed> smoothed) {
                       respond(JsonOr(smoothed));
                     });
  }
  void SessionTrack(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    d_.sessions->Track(a[0], req.Header("authorization"),
                       [respond = std::move(respond)](absl::StatusOr<v1::TrackSmoothed> smoothed) {
                         respond(JsonOr(smoothed));
                       });
  }
  void SessionBatch(const HttpRequest& req, const RouteArgs& a, HttpResponder respond) {
    v1::SensorBatch batch;
    if (auto st = ParseBody(req, &batch); !st.ok()) return respond(Error(st));
    d_.sessions->Batch(a[0], req.Header("authorization"), batch,
                       [respond = std::move(respond)](absl::StatusOr<BatchResult> result) {
                         respond(result.ok() ? BatchJson(*result) : Error(result.status()));
                       });
  }

 private:
  // A visitor call's caller (peer_limits.h: the x-api-key's key, else the connection's peer, or
  // a trusted proxy's X-Forwarded-For) into *caller, and its quotas: its bytes, and for a query
  // (kVisitorQuery) one request. False (and answered: 401 for a bad key, 429 with Retry-After
  // past a quota) if refused.
  bool WithinQuota(const HttpRequest& req, bool query, Caller* caller,
                   const HttpResponder& respond) {
    absl::StatusOr<Caller> identified =
        d_.limits->Identify(req.peer, req.Header("x-forwarded-for"), req.Header("x-api-key"));
    absl::Status quota = identified.status();
    if (quota.ok() && query) quota = d_.limits->TakeRequest(*identified);
    if (quota.ok()) quota = d_.limits->TakeBytes(*identified, req.body.size());
    if (!quota.ok()) {
      respond(Error(quota));
      return false;
    }
    *caller = *std::move(identified);
    return true;
  }

  // `label`: the route's metric label, for the failure's count.
  bool Admin(const HttpRequest& req, const std::string& label, const HttpResponder& respond) {
    if (auto st = d_.auth->Check(req.Header("authorization")); !st.ok()) {
      d_.metrics->Add(metric::kAuthFailures, {{"method", "http:" + label}});
      respond(Error(st));
      return false;
    }
    return true;
  }

  // Runs `work` (which may block on SQLite or the engine) on the worker pool.
  void OnPool(std::function<HttpResponse()> work, HttpResponder respond) {
    boost::asio::post(*d_.pool,
                      [work = std::move(work), respond = std::move(respond)] { respond(work()); });
  }

  // ?version=N (a map version, >= 0); -1 when absent: the published one.
  static absl::StatusOr<int64_t> VersionParam(const HttpRequest& req) {
    const std::string v = QueryParam(req.query, "version");
    int64_t version = -1;
    if (!v.empty() && (!absl::SimpleAtoi(v, &version) || version < 0)) {
      return absl::InvalidArgumentError("version must be an integer >= 0");
    }
    return version;
  }

  // A floor segment "F1" or "F1.geojson" (*geojson: the raw GeoJSON is wanted).
  static std::string FloorName(std::string segment, bool* geojson) {
    *geojson = absl::EndsWith(segment, ".geojson");
    if (*geojson) segment.resize(segment.size() - std::string(".geojson").size());
    return segment;
  }

  template <typename T>
  static HttpResponse Created(const absl::StatusOr<T>& result) {
    HttpResponse r = JsonOr(result);
    if (r.status == 200) r.status = 201;
    return r;
  }

  // `version` < 0 means the published one (FAILED_PRECONDITION when there is none).
  static absl::StatusOr<int64_t> ResolveVersion(AdminCore* admin, const std::string& venue_id,
                                                int64_t version) {
    if (version >= 0) return version;
    v1::GetVenueRequest get;
    get.set_venue_id(venue_id);
    auto venue = admin->GetVenue(get);
    if (!venue.ok()) return venue.status();
    if (venue->published_version() == 0) {
      return absl::FailedPreconditionError(absl::StrCat(
          "venue '", venue_id, "' has no published version; ask for the draft with ?version=0"));
    }
    return venue->published_version();
  }

  static HttpResponse VenueWithFloors(AdminCore* admin, const std::string& venue_id) {
    v1::GetVenueRequest get;
    get.set_venue_id(venue_id);
    auto venue = admin->GetVenue(get);
    if (!venue.ok()) return Error(venue.status());
    v1::ListFloorsRequest list;
    list.set_venue_id(venue_id);
    list.set_version(venue->published_version());
    auto floors = admin->ListFloors(list);
    if (!floors.ok()) return Error(floors.status());
    HttpResponse r = Json(*venue);
    if (r.status != 200) return r;
    // {...venue fields...} + "floorsVersion" and "floors": each a Floor in
    // protobuf JSON.
    const size_t close = r.body.rfind('}');
    std::string extra = absl::StrCat(r.body.size() > 3 ? "," : "", "\"floorsVersion\":\"",
                                     venue->published_version(), "\",\"floors\":[");
    for (int i = 0; i < floors->floors_size(); ++i) {
      if (i) extra += ",";
      extra += ToJson(floors->floors(i));
    }
    extra += "]";
    r.body.insert(close, extra);
    return r;
  }

  static HttpResponse Floor(AdminCore* admin, const std::string& venue_id, const std::string& floor,
                            int64_t requested, bool geojson) {
    auto resolved = ResolveVersion(admin, venue_id, requested);
    if (!resolved.ok()) return Error(resolved.status());
    const int64_t version = *resolved;
    v1::GetFloorRequest get;
    get.set_venue_id(venue_id);
    get.set_floor(floor);
    get.set_version(version);
    auto f = admin->GetFloor(get);
    if (!f.ok()) return Error(f.status());
    if (!geojson) return Json(*f);
    HttpResponse r;
    r.content_type = "application/geo+json";
    r.body = f->geojson();
    r.headers["X-Xins-Map-Version"] = std::to_string(version);
    return r;
  }

  const HttpRouteDeps d_;
  static constexpr int kMaxSessionStreams = 64;
  // Session event streams open now; shared with each stream's source, which may outlive this.
  const std::shared_ptr<std::atomic<int>> streams_ = std::make_shared<std::atomic<int>>(0);
};

// Who may call a route, and what it costs the caller's quotas (peer_limits.h).
enum class Access {
  kPublic,        // the viewer, health and metrics: anyone, no quota
  kAdmin,         // the admin token
  kVisitor,       // anyone; the body's bytes count against the caller's byte quota
  kVisitorQuery,  // as kVisitor, and one request of the caller's request quota
};

// The route table. A row: the method (GET rows answer HEAD too), the path pattern, which is
// also the route's metric label ("{name}" matches any one segment, never part of a label),
// who may call it, and the handler.
struct RouteRow {
  const char* method;
  const char* pattern;
  Access access;
  void (Router::*handle)(const HttpRequest&, const RouteArgs&, HttpResponder);
};

constexpr RouteRow kRoutes[] = {
    {"GET", "/", Access::kPublic, &Router::Index},
    {"GET", "/index.html", Access::kPublic, &Router::Index},
    {"GET", "/viewer.js", Access::kPublic, &Router::ViewerJs},
    {"GET", "/viewer.css", Access::kPublic, &Router::ViewerCss},
    {"GET", "/healthz", Access::kPublic, &Router::Healthz},
    {"GET", "/metrics", Access::kPublic, &Router::Metrics},
    {"POST", "/v1/locate", Access::kVisitorQuery, &Router::Locate},
    {"POST", "/v1/venues/{id}/route", Access::kVisitorQuery, &Router::Route},
    {"GET", "/v1/venues/{id}/places", Access::kVisitorQuery, &Router::FindPlaces},
    {"GET", "/v1/venues", Access::kAdmin, &Router::ListVenues},
    {"POST", "/v1/venues", Access::kAdmin, &Router::CreateVenue},
    {"GET", "/v1/venues/{id}", Access::kAdmin, &Router::GetVenue},
    {"PATCH", "/v1/venues/{id}", Access::kAdmin, &Router::UpdateVenue},
    {"PUT", "/v1/venues/{id}", Access::kAdmin, &Router::UpdateVenue},
    {"DELETE", "/v1/venues/{id}", Access::kAdmin, &Router::DeleteVenue},
    {"GET", "/v1/venues/{id}/floors", Access::kAdmin, &Router::ListFloors},
    {"GET", "/v1/venues/{id}/floors/{floor}", Access::kAdmin, &Router::GetFloor},
    {"PUT", "/v1/venues/{id}/floors/{floor}", Access::kAdmin, &Router::PutFloor},
    {"DELETE", "/v1/venues/{id}/floors/{floor}", Access::kAdmin, &Router::DeleteFloor},
    {"POST", "/v1/venues/{id}/publish", Access::kAdmin, &Router::Publish},
    {"GET", "/v1/venues/{id}/versions", Access::kAdmin, &Router::ListVersions},
    {"GET", "/v1/venues/{id}/landmarks", Access::kAdmin, &Router::ListLandmarks},
    {"POST", "/v1/venues/{id}/landmarks", Access::kAdmin, &Router::PutLandmark},
    {"PUT", "/v1/venues/{id}/landmarks", Access::kAdmin, &Router::PutLandmark},
    {"DELETE", "/v1/venues/{id}/landmarks/{landmark}", Access::kAdmin, &Router::DeleteLandmark},
    {"POST", "/v1/venues/{id}/survey", Access::kAdmin, &Router::UploadSurvey},
    {"DELETE", "/v1/venues/{id}/survey", Access::kAdmin, &Router::DeleteSurvey},
    {"GET", "/v1/venues/{id}/keys", Access::kAdmin, &Router::ListApiKeys},
    {"POST", "/v1/venues/{id}/keys", Access::kAdmin, &Router::CreateApiKey},
    {"DELETE", "/v1/venues/{id}/keys/{key}", Access::kAdmin, &Router::RevokeApiKey},
    {"GET", "/v1/sessions", Access::kAdmin, &Router::ListSessions},
    {"GET", "/v1/sessions/stream", Access::kAdmin, &Router::StreamSessions},
    {"POST", "/v1/sessions", Access::kVisitor, &Router::StartSession},
    {"DELETE", "/v1/sessions/{id}", Access::kVisitor, &Router::EndSession},
    {"GET", "/v1/sessions/{id}/track", Access::kVisitor, &Router::SessionTrack},
    {"POST", "/v1/sessions/{id}/batches", Access::kVisitor, &Router::SessionBatch},
};

// Whether the pattern's segments `parts` match the path's; its {name} segments' values in *args.
bool PatternMatches(const std::vector<std::string>& parts,
                    const std::vector<std::string>& segments, RouteArgs* args) {
  if (parts.size() != segments.size()) return false;
  args->path.clear();
  for (size_t i = 0; i < parts.size(); ++i) {
    if (!parts[i].empty() && parts[i].front() == '{') {
      args->path.push_back(segments[i]);
    } else if (parts[i] != segments[i]) {
      return false;
    }
  }
  return true;
}

// A request's row in kRoutes (nullptr when none takes its method and path), with the row's path
// arguments and what the table says of the path.
struct RouteLookup {
  const RouteRow* row = nullptr;
  RouteArgs args;
  RouteMatch match;
};

RouteLookup LookUpRoute(const HttpRequest& req) {
  // Each row's pattern split into segments, once.
  static const std::vector<std::vector<std::string>> kParts = [] {
    std::vector<std::vector<std::string>> parts;
    for (const RouteRow& row : kRoutes) parts.push_back(Segments(row.pattern));
    return parts;
  }();
  const std::vector<std::string> segments = Segments(req.path);
  const std::string method = req.method == "HEAD" ? "GET" : req.method;
  RouteLookup out;
  RouteMatch& match = out.match;
  RouteArgs row_args;
  for (size_t i = 0; i < std::size(kRoutes); ++i) {
    const RouteRow& row = kRoutes[i];
    if (!PatternMatches(kParts[i], segments, &row_args)) continue;
    if (match.label == "other") match.label = row.pattern;
    if (match.allowed.find(row.method) == std::string::npos) {
      match.allowed += std::string(match.allowed.empty() ? "" : ", ") + row.method;
    }
    match.admin_only = match.admin_only && row.access == Access::kAdmin;
    if (out.row == nullptr && method == row.method) {
      out.row = &row;
      out.args = row_args;
    }
  }
  match.method_allowed = out.row != nullptr;
  if (match.label == "other") match.admin_only = false;
  return out;
}

void Router::Route(const HttpRequest& req, const RouteLookup& lookup, HttpResponder respond) {
  const RouteMatch& match = lookup.match;
  const bool under_venues = absl::StartsWith(req.path, "/v1/venues/") || req.path == "/v1/venues";
  if (lookup.row == nullptr) {
    // The admin area answers nothing, not even "no such route", without the token.
    if ((match.admin_only || (match.label == "other" && under_venues)) &&
        !Admin(req, match.label, respond)) {
      return;
    }
    if (match.label != "other") return respond(MethodNotAllowed(match.allowed, req.path));
    if (under_venues) {
      return respond(Error(absl::NotFoundError("no such route under /v1/venues/{id}")));
    }
    if (absl::StartsWith(req.path, "/v1/sessions/")) {
      return respond(Error(absl::NotFoundError("no such route under /v1/sessions")));
    }
    return respond(Error(absl::NotFoundError(
        "no such route; see /, /healthz, /metrics, /v1/venues, /v1/sessions, /v1/locate")));
  }
  const Access access = lookup.row->access;
  if (access == Access::kAdmin && !Admin(req, match.label, respond)) return;
  if (access != Access::kVisitor && access != Access::kVisitorQuery) {
    return (this->*(lookup.row->handle))(req, lookup.args, std::move(respond));
  }
  RouteArgs args = lookup.args;
  if (!WithinQuota(req, access == Access::kVisitorQuery, &args.caller, respond)) return;
  (this->*(lookup.row->handle))(req, args, std::move(respond));
}

}  // namespace

RouteMatch MatchRoute(const HttpRequest& req) { return LookUpRoute(req).match; }

std::vector<std::pair<std::string, std::string>> RouteTable() {
  std::vector<std::pair<std::string, std::string>> rows;
  for (const RouteRow& row : kRoutes) rows.emplace_back(row.method, row.pattern);
  return rows;
}

AsyncHttpRouter MakeHttpRouter(HttpRouteDeps deps) {
  auto router = std::make_shared<Router>(deps);
  MetricsRegistry* metrics = deps.metrics;
  return [router, metrics](const HttpRequest& req, HttpResponder respond) {
    const RouteLookup lookup = LookUpRoute(req);  // once: the row and the metric label
    router->Route(req, lookup, [metrics, label = lookup.match.label,
                                respond = std::move(respond)](HttpResponse r) {
      metrics->Add(metric::kHttpRequests, {{"route", label}, {"code", std::to_string(r.status)}});
      respond(std::move(r));
    });
  };
}

}  // namespace xins::server
