// Locator.Route's logic (issue 33), shared by the gRPC service and the HTTP mirror
// (POST /v1/venues/{id}/route): a route between two points of a venue's published map, from
// its engine::RoutingGraph (engine/map/routing.h). The graph of a map version is built on its
// first route (about 70 ms for ILC site2's 9 floors) and kept with the version's snapshot for
// the versions routed most recently.
#ifndef XINS_SERVER_ROUTE_PLANNER_H_
#define XINS_SERVER_ROUTE_PLANNER_H_

#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "xins/engine/map/routing.h"
#include "xins/engine/map/venue.h"
#include "xins/v1/locator.pb.h"

namespace xins::server {

class RoutePlanner {
 public:
  // The venue's published snapshot (NOT_FOUND, FAILED_PRECONDITION as LocatorCore gives them).
  using SnapshotOf =
      std::function<absl::StatusOr<std::shared_ptr<const engine::Venue>>(const std::string&)>;
  // Graphs of this many map versions are kept.
  static constexpr size_t kMaxGraphs = 8;
  // The walking speed of the ETA (m/s).
  static constexpr double kWalkingSpeedMps = 1.2;

  explicit RoutePlanner(SnapshotOf snapshot) : snapshot_(std::move(snapshot)) {}

  absl::StatusOr<v1::RouteResponse> Route(const v1::RouteRequest& request);

 private:
  struct Graph {
    std::shared_ptr<const engine::Venue> venue;  // the graph reads its plans
    engine::RoutingGraph graph;
  };
  std::shared_ptr<const Graph> GraphOf(std::shared_ptr<const engine::Venue> venue);

  SnapshotOf snapshot_;
  std::mutex mu_;
  std::deque<std::shared_ptr<const Graph>> graphs_;  // most recently built last
};

}  // namespace xins::server

#endif  // XINS_SERVER_ROUTE_PLANNER_H_
