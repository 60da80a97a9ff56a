// A guided Track session (issue 33, TrackStart.destination, SensorBatch.destination): each live
// estimate gets its Guidance (locator.proto) from an engine::RouteGuide (engine/map/guidance.h)
// on the route planned from the session's estimate (route_planner.h PlanRoute), on the map
// version the session pinned. The first estimate plans the first route; an estimate the guide
// finds off the route long enough plans the next one from there (a reroute, said in
// Guidance.rerouted). A destination that cannot be routed to (an estimate off the walkable
// area, a goal closed off, no place of the category within reach) is a REASON_NO_ROUTE
// warning, and is tried again kRetryS of sensor time later; a route is planned at most that often.
#ifndef XINS_SERVER_SESSION_GUIDE_H_
#define XINS_SERVER_SESSION_GUIDE_H_

#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "xins/engine/map/guidance.h"
#include "xins/engine/map/venue.h"
#include "xins/v1/locator.pb.h"

namespace xins::server {

class SessionGuide {
 public:
  static constexpr double kRetryS = 3.0;

  SessionGuide(v1::RouteEndpoint destination, bool accessible, double speed_mps)
      : destination_(std::move(destination)), accessible_(accessible), speed_mps_(speed_mps) {}

  // Sets estimate->guidance (a live estimate of this session's venue), or adds a warning.
  void Guide(const engine::Venue& venue, v1::TrackEstimate* estimate,
             std::vector<v1::TrackWarning>* warnings);
  // The route followed, or nullptr before the first.
  const v1::RouteResponse* route() const { return guide_.has_value() ? &route_ : nullptr; }

 private:
  // A route from the estimate; false (and a warning) when there is none.
  bool Plan(const engine::Venue& venue, const v1::TrackEstimate& estimate,
            std::vector<v1::TrackWarning>* warnings);

  const v1::RouteEndpoint destination_;
  const bool accessible_;
  const double speed_mps_;
  std::optional<engine::RouteGuide> guide_;
  v1::RouteResponse route_;
  uint32_t route_seq_ = 0;
  bool announce_ = false;  // the next guidance carries route_
  bool rerouted_ = false;
  int64_t next_try_us_ = std::numeric_limits<int64_t>::min();
};

}  // namespace xins::server

#endif  // XINS_SERVER_SESSION_GUIDE_H_
