#include "xins/server/http_routes.h"

#include <google/protobuf/util/json_util.h>

#include <boost/asio/post.hpp>
#include <cctype>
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

// The route's label for metrics: fixed strings, never ids from the path.
std::string RouteLabel(const HttpRequest& req) {
  const std::vector<std::string> s = Segments(req.path);
  if (s.empty()) return "/";
  if (s.size() == 1 &&
      (s[0] == "healthz" || s[0] == "metrics" || s[0] == "viewer.js" || s[0] == "viewer.css")) {
    return "/" + s[0];
  }
  if (s[0] != "v1" || s.size() < 2) return "other";
  if (s[1] == "locate" && s.size() == 2) return "/v1/locate";
  if (s[1] == "venues") {
    if (s.size() == 2) return "/v1/venues";
    if (s.size() == 3) return "/v1/venues/{id}";
    if (s.size() == 4 && (s[3] == "floors" || s[3] == "publish" || s[3] == "versions" ||
                          s[3] == "landmarks" || s[3] == "survey")) {
      return "/v1/venues/{id}/" + s[3];
    }
    if (s.size() == 5 && s[3] == "floors") return "/v1/venues/{id}/floors/{floor}";
    if (s.size() == 5 && s[3] == "landmarks") return "/v1/venues/{id}/landmarks/{landmark}";
  }
  if (s[1] == "sessions") {
    if (s.size() == 2) return "/v1/sessions";
    if (s.size() == 3) return "/v1/sessions/{id}";
    if (s.size() == 4 && s[3] == "batches") return "/v1/sessions/{id}/batches";
    if (s.size() == 4 && s[3] == "track") return "/v1/sessions/{id}/track";
  }
  return "other";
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

class Router {
 public:
  explicit Router(HttpRouteDeps deps) : d_(deps) {}

  void Route(const HttpRequest& req, HttpResponder respond) {
    const std::vector<std::string> s = Segments(req.path);
    const bool get = req.method == "GET" || req.method == "HEAD";
    if (s.empty() || (s.size() == 1 && s[0] == "index.html")) {
      return respond(get ? Asset(web::IndexHtml()) : MethodNotAllowed("GET", req.path));
    }
    if (s.size() == 1 && s[0] == "viewer.js") {
      return respond(get ? Asset(web::ViewerJs()) : MethodNotAllowed("GET", req.path));
    }
    if (s.size() == 1 && s[0] == "viewer.css") {
      return respond(get ? Asset(web::ViewerCss()) : MethodNotAllowed("GET", req.path));
    }
    if (s.size() == 1 && s[0] == "healthz") {
      if (!get) return respond(MethodNotAllowed("GET", req.path));
      if (!d_.ready->load()) return respond(Error(absl::UnavailableError("not ready")));
      HttpResponse ok;
      ok.body = "{\"status\":\"ok\"}\n";
      return respond(ok);
    }
    if (s.size() == 1 && s[0] == "metrics") {
      HttpResponse m;
      m.content_type = "text/plain; version=0.0.4; charset=utf-8";
      // Session gauges are read from the registry at scrape time.
      d_.metrics->Set(metric::kSessions, {}, d_.registry->size());
      d_.metrics->Set(metric::kDetachedSessions, {}, d_.registry->detached());
      m.body = d_.metrics->Render();
      return respond(m);
    }
    if (s.size() >= 2 && s[0] == "v1") {
      if (s[1] == "venues") return Venues(req, s, std::move(respond));
      if (s[1] == "sessions") return Sessions(req, s, std::move(respond));
      if (s[1] == "locate" && s.size() == 2) return Locate(req, std::move(respond));
    }
    respond(
        Error(absl::NotFoundError("no such route; see /, /healthz, /metrics, "
                                  "/v1/venues, /v1/sessions, /v1/locate")));
  }

 private:
  bool Admin(const HttpRequest& req, const HttpResponder& respond) {
    if (auto st = d_.auth->Check(req.Header("authorization")); !st.ok()) {
      d_.metrics->Add(metric::kAuthFailures, {{"method", "http:" + RouteLabel(req)}});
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

  // The MapAdmin mirror (see the header for the routes). Reads and writes go through the same
  // AdminCore as gRPC, on the worker pool.
  void Venues(const HttpRequest& req, const std::vector<std::string>& s, HttpResponder respond) {
    if (!Admin(req, respond)) return;
    AdminCore* admin = d_.admin;
    const std::string& m = req.method;
    auto run = [&](auto work) { OnPool(std::move(work), std::move(respond)); };
    if (s.size() == 2) {
      if (m == "POST") {
        v1::CreateVenueRequest create;
        if (auto st = ParseBody(req, create.mutable_venue()); !st.ok()) return respond(Error(st));
        return run([admin, create] { return Created(admin->CreateVenue(create)); });
      }
      if (m != "GET") return respond(MethodNotAllowed("GET, POST", req.path));
      v1::ListVenuesRequest list;
      const std::string size = QueryParam(req.query, "page_size");
      int page_size = 0;
      if (!size.empty() && !absl::SimpleAtoi(size, &page_size)) {
        return respond(Error(absl::InvalidArgumentError("page_size must be an integer")));
      }
      list.set_page_size(page_size);
      list.set_page_token(QueryParam(req.query, "page_token"));
      return run([admin, list] { return JsonOr(admin->ListVenues(list)); });
    }
    const std::string venue_id = s[2];
    if (s.size() == 3) {
      if (m == "GET") return run([admin, venue_id] { return VenueWithFloors(admin, venue_id); });
      if (m == "PATCH" || m == "PUT") {
        v1::UpdateVenueRequest update;
        if (auto st = ParseBody(req, update.mutable_venue()); !st.ok()) return respond(Error(st));
        if (!update.venue().id().empty() && update.venue().id() != venue_id) {
          return respond(Error(absl::InvalidArgumentError(
              "the body's id differs from the venue id in the path; ids cannot be changed")));
        }
        update.mutable_venue()->set_id(venue_id);
        return run([admin, update] { return JsonOr(admin->UpdateVenue(update)); });
      }
      if (m == "DELETE") {
        v1::DeleteVenueRequest del;
        del.set_venue_id(venue_id);
        auto force = BoolParam(req.query, "force");
        if (!force.ok()) return respond(Error(force.status()));
        del.set_force(*force);
        return run([admin, del] { return JsonOr(admin->DeleteVenue(del)); });
      }
      return respond(MethodNotAllowed("GET, PATCH, PUT, DELETE", req.path));
    }
    const std::string& what = s[3];
    const std::string v = QueryParam(req.query, "version");
    int64_t version = -1;  // the published one
    if (!v.empty() && (!absl::SimpleAtoi(v, &version) || version < 0)) {
      return respond(Error(absl::InvalidArgumentError("version must be an integer >= 0")));
    }
    if (what == "floors" && s.size() == 4) {
      if (m != "GET") return respond(MethodNotAllowed("GET", req.path));
      return run([admin, venue_id, version]() -> HttpResponse {
        auto resolved = ResolveVersion(admin, venue_id, version);
        if (!resolved.ok()) return Error(resolved.status());
        v1::ListFloorsRequest list;
        list.set_venue_id(venue_id);
        list.set_version(*resolved);
        return JsonOr(admin->ListFloors(list));
      });
    }
    if (what == "floors" && s.size() == 5) {
      std::string floor = s[4];
      const bool geojson = absl::EndsWith(floor, ".geojson");
      if (geojson) floor.resize(floor.size() - std::string(".geojson").size());
      if (m == "GET" || m == "HEAD") {
        return run([admin, venue_id, floor, version, geojson] {
          return Floor(admin, venue_id, floor, version, geojson);
        });
      }
      if (m == "PUT") {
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
        f->set_venue_id(venue_id);
        f->set_name(floor);
        return run([admin, put] { return JsonOr(admin->PutFloor(put)); });
      }
      if (m == "DELETE") {
        v1::DeleteFloorRequest del;
        del.set_venue_id(venue_id);
        del.set_floor(floor);
        return run([admin, del] { return JsonOr(admin->DeleteFloor(del)); });
      }
      return respond(MethodNotAllowed("GET, PUT, DELETE", req.path));
    }
    if (what == "publish" && s.size() == 4) {
      if (m != "POST") return respond(MethodNotAllowed("POST", req.path));
      v1::PublishRequest publish;
      if (req.body.find_first_not_of(" \t\r\n") != std::string::npos) {
        if (auto st = ParseBody(req, &publish); !st.ok()) return respond(Error(st));
      }
      publish.set_venue_id(venue_id);
      return run([admin, publish] { return Created(admin->Publish(publish)); });
    }
    if (what == "versions" && s.size() == 4) {
      if (m != "GET") return respond(MethodNotAllowed("GET", req.path));
      v1::ListVersionsRequest list;
      list.set_venue_id(venue_id);
      return run([admin, list] { return JsonOr(admin->ListVersions(list)); });
    }
    if (what == "landmarks" && s.size() == 4) {
      if (m == "POST" || m == "PUT") {
        v1::PutLandmarkRequest put;
        if (auto st = ParseBody(req, put.mutable_landmark()); !st.ok()) return respond(Error(st));
        put.mutable_landmark()->set_venue_id(venue_id);
        return run([admin, put] { return JsonOr(admin->PutLandmark(put)); });
      }
      if (m != "GET") return respond(MethodNotAllowed("GET, POST", req.path));
      v1::ListLandmarksRequest list;
      list.set_venue_id(venue_id);
      list.set_floor(QueryParam(req.query, "floor"));
      list.set_version(std::max<int64_t>(version, 0));
      return run([admin, list] { return JsonOr(admin->ListLandmarks(list)); });
    }
    if (what == "landmarks" && s.size() == 5) {
      if (m != "DELETE") return respond(MethodNotAllowed("DELETE", req.path));
      v1::DeleteLandmarkRequest del;
      del.set_venue_id(venue_id);
      del.set_landmark_id(s[4]);
      return run([admin, del] { return JsonOr(admin->DeleteLandmark(del)); });
    }
    if (what == "survey" && s.size() == 4) {
      if (m == "DELETE") {
        v1::DeleteSurveyRequest del;
        del.set_venue_id(venue_id);
        del.set_floor(QueryParam(req.query, "floor"));
        return run([admin, del] { return JsonOr(admin->DeleteSurvey(del)); });
      }
      if (m != "POST") return respond(MethodNotAllowed("POST, DELETE", req.path));
      // JSON lines, one Fingerprint each; all or nothing, like one UploadSurvey stream.
      v1::SurveyHeader header;
      header.set_venue_id(venue_id);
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
          return respond(Error(absl::InvalidArgumentError(
              absl::StrCat(st.message(), "; nothing was uploaded"))));
        }
        fingerprints.push_back(std::move(fp));
      }
      if (fingerprints.empty()) {
        return respond(Error(absl::InvalidArgumentError(
            "the body must hold fingerprints, one xins.v1.Fingerprint JSON object per line")));
      }
      return run([admin, header, fingerprints = std::move(fingerprints)] {
        return Created(admin->UploadSurvey(header, fingerprints));
      });
    }
    respond(Error(absl::NotFoundError("no such route under /v1/venues/{id}")));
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

  void Sessions(const HttpRequest& req, const std::vector<std::string>& s, HttpResponder respond) {
    if (s.size() == 2) {
      if (req.method == "GET" || req.method == "HEAD") {
        if (!Admin(req, respond)) return;
        return respond([&] {
          HttpResponse r;
          r.body = SessionsJson(*d_.registry, QueryParam(req.query, "venue_id"));
          r.headers["Cache-Control"] = "no-store";
          return r;
        }());
      }
      if (req.method != "POST") return respond(MethodNotAllowed("GET, POST", req.path));
      v1::TrackStart start;
      if (auto st = ParseBody(req, &start); !st.ok()) return respond(Error(st));
      return d_.sessions->Start(
          start, [respond = std::move(respond)](absl::StatusOr<v1::TrackStarted> started) {
            respond(JsonOr(started));
          });
    }
    const std::string id = s[2];
    const std::string authorization = req.Header("authorization");
    if (s.size() == 3) {
      if (req.method != "DELETE") return respond(MethodNotAllowed("DELETE", "/v1/sessions/{id}"));
      return d_.sessions->End(id, authorization,
                              [respond = std::move(respond)](
                                  absl::StatusOr<v1::TrackSmoothed> smoothed) {
                                respond(JsonOr(smoothed));
                              });
    }
    if (s.size() == 4 && s[3] == "track") {
      if (req.method != "GET") return respond(MethodNotAllowed("GET", "/v1/sessions/{id}/track"));
      return d_.sessions->Track(id, authorization,
                                [respond = std::move(respond)](
                                    absl::StatusOr<v1::TrackSmoothed> smoothed) {
                                  respond(JsonOr(smoothed));
                                });
    }
    if (s.size() == 4 && s[3] == "batches") {
      if (req.method != "POST") {
        return respond(MethodNotAllowed("POST", "/v1/sessions/{id}/batches"));
      }
      v1::SensorBatch batch;
      if (auto st = ParseBody(req, &batch); !st.ok()) return respond(Error(st));
      return d_.sessions->Batch(
          id, authorization, batch,
          [respond = std::move(respond)](absl::StatusOr<BatchResult> result) {
            respond(result.ok() ? BatchJson(*result) : Error(result.status()));
          });
    }
    respond(Error(absl::NotFoundError("no such route under /v1/sessions")));
  }

  void Locate(const HttpRequest& req, HttpResponder respond) {
    if (req.method != "POST") return respond(MethodNotAllowed("POST", req.path));
    v1::LocateRequest locate;
    if (auto st = ParseBody(req, &locate); !st.ok()) return respond(Error(st));
    LocatorCore* core = d_.locator;
    OnPool([core, locate] { return JsonOr(core->Locate(locate)); }, std::move(respond));
  }

  const HttpRouteDeps d_;
};

}  // namespace

AsyncHttpRouter MakeHttpRouter(HttpRouteDeps deps) {
  auto router = std::make_shared<Router>(deps);
  MetricsRegistry* metrics = deps.metrics;
  return [router, metrics](const HttpRequest& req, HttpResponder respond) {
    router->Route(req, [metrics, label = RouteLabel(req),
                        respond = std::move(respond)](HttpResponse r) {
      metrics->Add(metric::kHttpRequests, {{"route", label}, {"code", std::to_string(r.status)}});
      respond(std::move(r));
    });
  };
}

}  // namespace xins::server
