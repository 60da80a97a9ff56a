// clang-format off
// xinsd's HTTP routes. Bodies use protobuf's JSON mapping of the xins.v1 messages
// (google/protobuf/util/json_util.h: lowerCamelCase field names, enums by name, int64 as
// strings); unknown fields in a request body are an error. Errors:
//   {"error":{"code":HTTP,"status":"NOT_FOUND","message":"..."}}
// with the HTTP status of status.cc (ToHttpStatus); a malformed JSON body is 400 saying where
// (line and column).
//
// Operations and health
//   GET /healthz            200 {"status":"ok"} once ready, 503 before and while shutting down
//   GET /metrics            Prometheus text format (xins_http_requests_total{route,code} counts
//                           every request by route pattern, never by id)
// Web viewer (server/src/web/, embedded in the binary; no external resources)
//   GET /                   the viewer page; GET /viewer.js, /viewer.css its assets
// Admin: the MapAdmin calls a curl user makes, through the same AdminCore as gRPC
// (authorization: Bearer <admin token>; failures counted in xins_auth_failures_total).
// Creations answer 201.
//   GET    /v1/venues          ListVenuesResponse; query page_size, page_token
//   POST   /v1/venues          Venue -> Venue (CreateVenue)
//   GET    /v1/venues/{id}     Venue, plus "floors": [Floor...] without GeoJSON (names, ordinals,
//                              extents) of the published version ("floorsVersion"; the draft's,
//                              floorsVersion 0, when nothing is published yet)
//   PATCH  /v1/venues/{id}     Venue (name, description) -> Venue (UpdateVenue); PUT too
//   DELETE /v1/venues/{id}     ?force=true ends the sessions pinning it -> DeleteVenueResponse
//   GET    /v1/venues/{id}/floors  ListFloorsResponse of the published version or ?version=N
//   GET    /v1/venues/{id}/floors/{floor}.geojson
//                              the floor's stored GeoJSON (application/geo+json) of the published
//                              version, or of ?version=N (0 = the draft)
//   GET    /v1/venues/{id}/floors/{floor}
//                              Floor (with its GeoJSON), same ?version
//   PUT    /v1/venues/{id}/floors/{floor}.geojson?width_m=W&height_m=H[&ordinal=N]
//                              the raw GeoJSON as the body -> Floor, into the draft (PutFloor;
//                              broken GeoJSON is 400 and the draft is unchanged)
//   PUT    /v1/venues/{id}/floors/{floor}   Floor JSON -> Floor (PutFloor)
//   DELETE /v1/venues/{id}/floors/{floor}   from the draft
//   POST   /v1/venues/{id}/survey[?source=S&device_model=M]
//                              JSON lines, one Fingerprint each -> UploadSurveyResponse; all or
//                              nothing (a bad line is 400 naming it)
//   DELETE /v1/venues/{id}/survey[?floor=F]  DeleteSurveyResponse
//   GET    /v1/venues/{id}/landmarks[?floor=F&version=N]   ListLandmarksResponse (0 = draft)
//   POST   /v1/venues/{id}/landmarks        Landmark -> Landmark (PutLandmark)
//   DELETE /v1/venues/{id}/landmarks/{landmark}
//   GET    /v1/venues/{id}/keys             ListApiKeysResponse (no secrets)
//   POST   /v1/venues/{id}/keys             {"name", "quota": ApiKeyQuota} -> CreateApiKeyResponse
//                                           (201; its "secret" is shown only here)
//   DELETE /v1/venues/{id}/keys/{key}       revokes it -> ApiKey
//   POST   /v1/venues/{id}/publish          optional {"note": "..."} -> MapVersion
//   GET    /v1/venues/{id}/versions         ListVersionsResponse
//   GET /v1/sessions        live sessions (Track streams and HTTP sessions) with their last
//                           estimate: {"sessions":[{"sessionId","venueId","mapVersion",
//                           "transport","deviceModel","startedUnixMs","lastEstimateUnixMs",
//                           "lastEstimate":Estimate, "guidance":Guidance}]} (guidance: a
//                           guided session's, with its route); query venue_id filters
//   GET /v1/sessions/stream the same as server-sent events: "data: {...}\n\n" every
//                           interval_ms (200..10000, default 1000); at most 64 at once (503)
// Positioning (no admin token; the same LocatorCore, limits and errors as Locator over gRPC).
// Each call counts against its caller's quotas (peer_limits.h; the caller is its x-api-key's
// app key, else the connection's peer, or the last X-Forwarded-For hop from a
// --trusted-proxy): its body's bytes, a locate one request, a new session one session start
// and one live session. Past one: 429 with Retry-After (seconds). A bad key is 401, a key of
// another venue 403; with --require-api-key a call without one is 401.
//   POST   /v1/locate                 LocateRequest -> LocateResponse
//   POST   /v1/venues/{id}/route      RouteRequest (no venueId) -> RouteResponse
//   GET    /v1/venues/{id}/places     ?id= | name_prefix= | category= [&floor=&x_m=&y_m= |
//                                     &place=] [&limit=&accessible=] ->
//                                     FindPlacesResponse
//   POST   /v1/sessions               TrackStart -> TrackStarted (sessionId, resumeToken)
//   POST   /v1/sessions/{id}/batches  SensorBatch, authorization: Bearer <resumeToken> ->
//                                     {"estimates":[TrackEstimate...],"warnings":[TrackWarning...]}
//                                     (estimates with "revised": true are fixed-lag revisions)
//   GET    /v1/sessions/{id}/track    authorization: Bearer <resumeToken> -> TrackSmoothed
//                                     {"estimates":[Estimate...]}: the trajectory so far, smoothed
//   DELETE /v1/sessions/{id}          authorization: Bearer <resumeToken> -> TrackSmoothed: ends
//                                     the session, answering its whole trajectory smoothed
// e.g.
//   curl -s -XPOST localhost:8080/v1/sessions -d '{"venueId":"mall","deviceId":"d1"}'
//   curl -s -XPOST localhost:8080/v1/sessions/$ID/batches -H "authorization: Bearer $TOKEN"
//        -d '{"seq":"1","wifi":[{"tUs":"1000000","aps":[{"bssid":"aa:bb:cc:dd:ee:01","rssiDbm":-50}]}]}'
//   curl -s -XDELETE localhost:8080/v1/sessions/$ID -H "authorization: Bearer $TOKEN"
//   curl -s -XPOST localhost:8080/v1/locate -d '{"venueId":"mall","wifi":{"aps":[...]}}'
//   curl -s -XPOST localhost:8080/v1/venues/mall/route
//        -d '{"from":{"point":{"floor":"F1","xM":3,"yM":10}},"to":{"category":"toilet"}}'
//   curl -s 'localhost:8080/v1/venues/mall/places?name_prefix=tea'
//   curl -sN -H "$A" localhost:8080/v1/sessions/stream
//   A="authorization: Bearer $(cat var/admin-token)"
//   curl -s -H "$A" -XPOST localhost:8080/v1/venues -d '{"id":"mall","name":"The Mall"}'
//   curl -s -H "$A" -XPUT --data-binary @F1.geojson
//        'localhost:8080/v1/venues/mall/floors/F1.geojson?width_m=120&height_m=80'
//   curl -s -H "$A" -XPOST --data-binary @survey.jsonl localhost:8080/v1/venues/mall/survey
//   curl -s -H "$A" -XPOST localhost:8080/v1/venues/mall/publish -d '{"note":"first map"}'
// Store and engine work runs on the worker pool; the io thread only parses and writes.
// clang-format on
#ifndef XINS_SERVER_HTTP_ROUTES_H_
#define XINS_SERVER_HTTP_ROUTES_H_

#include <atomic>
#include <string>
#include <utility>
#include <vector>
#include <boost/asio/thread_pool.hpp>

#include "xins/server/admin_core.h"
#include "xins/server/auth.h"
#include "xins/server/http_server.h"
#include "xins/server/http_sessions.h"
#include "xins/server/locator_core.h"
#include "xins/server/metrics.h"
#include "xins/server/peer_limits.h"
#include "xins/server/session_registry.h"

namespace xins::server {

struct HttpRouteDeps {
  const std::atomic<bool>* ready;
  MetricsRegistry* metrics;
  const AdminAuth* auth;
  AdminCore* admin;
  LocatorCore* locator;
  HttpSessions* sessions;
  const SessionRegistry* registry;
  PeerLimits* limits;
  boost::asio::thread_pool* pool;
};

AsyncHttpRouter MakeHttpRouter(HttpRouteDeps deps);

// What the route table (http_routes.cc, kRoutes) says of a request.
struct RouteMatch {
  // The pattern that matches the path, e.g. "/v1/venues/{id}/floors/{floor}": the route's
  // metric label (never an id); "other" when no pattern does.
  std::string label = "other";
  // The methods the pattern's rows take, in table order ("GET, POST"); HEAD is taken as GET.
  std::string allowed;
  bool method_allowed = false;
  // Every row of the pattern needs the admin token (so a wrong method is refused after auth).
  bool admin_only = true;
};
RouteMatch MatchRoute(const HttpRequest& req);

// The table's rows as (method, pattern), in order.
std::vector<std::pair<std::string, std::string>> RouteTable();

}  // namespace xins::server

#endif  // XINS_SERVER_HTTP_ROUTES_H_
