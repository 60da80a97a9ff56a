// Locator.Route and Locator.FindPlaces (issue 33), shared by the gRPC service and the HTTP
// mirrors (POST /v1/venues/{id}/route, GET /v1/venues/{id}/places), on the navigation of a
// venue's published snapshot: its routing graph (stored with the map version at publish,
// engine/map/routing.h) and its places (engine/map/places.h), which mapstore's BuildVenue
// attaches to the snapshot. PlanRoute is the same route for a guided Track session, on the
// version that session pinned.
//
// Ends. A start is a point, a place (its entrance) or a live session's newest estimate; a goal
// a point, a place or a category (its place nearest by walking). Errors:
//   INVALID_ARGUMENT     an end off the walkable area, an unknown floor, a non-finite point, an
//                        end of the wrong kind (a category start, a session goal), a session
//                        of another venue
//   NOT_FOUND            unknown venue, place, category or session; a goal closed off from the
//                        start (no route, a place no walkable point is near)
//   UNAUTHENTICATED      a session start without its resume token
//   FAILED_PRECONDITION  no published map; floors that no connector joins; a session with no
//                        estimate yet
#ifndef XINS_SERVER_ROUTE_PLANNER_H_
#define XINS_SERVER_ROUTE_PLANNER_H_

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "xins/engine/map/routing.h"
#include "xins/engine/map/venue.h"
#include "xins/v1/locator.pb.h"

namespace xins::server {

// The walking speed of an ETA (m/s), before the walker's learnt scale.
inline constexpr double kWalkingSpeedMps = 1.2;

// A planned route: the engine's, its instructions, and the answer made of them.
struct PlannedRoute {
  engine::Route route;
  std::vector<engine::RouteInstruction> instructions;
  v1::RouteResponse response;
};

// A route on `venue` from `from` (a guided session's estimate) to `to`, at `speed_mps`.
absl::StatusOr<PlannedRoute> PlanRoute(const engine::Venue& venue, const engine::RouteEnd& from,
                                       const v1::RouteEndpoint& to, bool accessible,
                                       double speed_mps);

// A guided session's destination (`field`: "destination"), on its own: a point, a place or a
// category, well formed (INVALID_ARGUMENT otherwise). With a venue, also that its floor, place
// or category is there (INVALID_ARGUMENT, NOT_FOUND).
absl::Status ValidateDestination(const v1::RouteEndpoint& to, const char* field,
                                 const engine::Venue* venue = nullptr);

// The floor index and point of a FloorPoint on `venue`, or INVALID_ARGUMENT naming `which`.
absl::StatusOr<engine::RouteEnd> FloorPointOn(const engine::Venue& venue, const v1::FloorPoint& p,
                                              const char* which);

class RoutePlanner {
 public:
  // The venue's published snapshot (NOT_FOUND, FAILED_PRECONDITION as LocatorCore gives them).
  using SnapshotOf =
      std::function<absl::StatusOr<std::shared_ptr<const engine::Venue>>(const std::string&)>;
  // A live session, for a route or a search from it, given its id and resume token:
  // NOT_FOUND when it is not live here, UNAUTHENTICATED for a wrong token.
  struct SessionPosition {
    std::string venue_id;
    std::optional<v1::Estimate> estimate;  // its newest, nullopt before the first
    double walker_scale = 1.0;
  };
  using SessionOf = std::function<absl::StatusOr<SessionPosition>(const std::string& id,
                                                                   std::string_view token)>;

  RoutePlanner(SnapshotOf snapshot, SessionOf session)
      : snapshot_(std::move(snapshot)), session_(std::move(session)) {}

  absl::StatusOr<v1::RouteResponse> Route(const v1::RouteRequest& request) const;
  absl::StatusOr<v1::FindPlacesResponse> FindPlaces(const v1::FindPlacesRequest& request) const;

 private:
  SnapshotOf snapshot_;
  SessionOf session_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_ROUTE_PLANNER_H_
