#include "xins/server/route_planner.h"

#include <cmath>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace xins::server {
namespace {

// The floor index and point of an endpoint, or INVALID_ARGUMENT naming `which`.
absl::Status EndOf(const engine::Venue& venue, const v1::RouteEndpoint& e, const char* which,
                   engine::RouteEnd* out) {
  if (e.kind_case() != v1::RouteEndpoint::kPoint) {
    return absl::InvalidArgumentError(
        absl::StrCat("route ", which, ": set ", which, ".point {floor, x_m, y_m}"));
  }
  const v1::FloorPoint& p = e.point();
  if (!std::isfinite(p.x_m()) || !std::isfinite(p.y_m())) {
    return absl::InvalidArgumentError(absl::StrCat("route ", which, ": x_m and y_m must be finite"));
  }
  if (const engine::Floor* floor = venue.FindFloorByName(p.floor())) {
    out->floor = static_cast<int>(floor - venue.floors().data());
    out->point = engine::Vec2(p.x_m(), p.y_m());
    return absl::OkStatus();
  }
  std::string names;
  for (const engine::Floor& f : venue.floors()) absl::StrAppend(&names, names.empty() ? "" : ", ", f.name);
  return absl::InvalidArgumentError(absl::StrCat("route ", which, ": venue '", venue.id(),
                                                 "' has no floor '", p.floor(), "' (its floors: ",
                                                 names, ")"));
}

}  // namespace

std::shared_ptr<const RoutePlanner::Graph> RoutePlanner::GraphOf(
    std::shared_ptr<const engine::Venue> venue) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& g : graphs_) {
      if (g->venue == venue) return g;
    }
  }
  auto built = std::make_shared<Graph>();
  built->venue = std::move(venue);
  // Options are the defaults, which are valid: Build cannot fail.
  engine::RoutingGraph::Build(*built->venue, engine::RoutingOptions(), &built->graph, nullptr);
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& g : graphs_) {
    if (g->venue == built->venue) return g;  // another request built it meanwhile
  }
  graphs_.push_back(built);
  if (graphs_.size() > kMaxGraphs) graphs_.pop_front();
  return built;
}

absl::StatusOr<v1::RouteResponse> RoutePlanner::Route(const v1::RouteRequest& request) {
  if (request.venue_id().empty()) return absl::InvalidArgumentError("venue_id is required");
  auto snapshot = snapshot_(request.venue_id());
  if (!snapshot.ok()) return snapshot.status();
  const engine::Venue& venue = **snapshot;
  engine::RouteEnd from, to;
  if (absl::Status st = EndOf(venue, request.from(), "from", &from); !st.ok()) return st;
  if (absl::Status st = EndOf(venue, request.to(), "to", &to); !st.ok()) return st;
  const std::shared_ptr<const Graph> g = GraphOf(*snapshot);
  engine::Route route;
  std::string why;
  switch (g->graph.FindRoute(from, to, request.accessible(), &route, &why)) {
    case engine::RouteError::kOk:
      break;
    case engine::RouteError::kOffMap:
      return absl::InvalidArgumentError(why);
    case engine::RouteError::kUnreachable:
      return absl::NotFoundError(why);
    case engine::RouteError::kNoConnector:
      return absl::FailedPreconditionError(why);
  }
  v1::RouteResponse out;
  for (const engine::RouteLeg& leg : route.legs) {
    const engine::Floor& floor = venue.floors()[leg.floor];
    v1::RouteLeg* l = out.add_legs();
    l->set_floor(floor.name);
    for (const engine::Vec2& point : leg.points) {
      v1::RoutePoint* p = l->add_points();
      p->set_x_m(point.x());
      p->set_y_m(point.y());
    }
    l->set_length_m(leg.length_m);
    if (leg.via_landmark >= 0) {
      l->set_via_landmark_id(floor.landmarks.landmarks()[leg.via_landmark].id);
      l->set_via_kind(engine::LandmarkKindName(leg.via_kind));
    }
  }
  for (const engine::RouteInstruction& i : engine::DescribeRoute(route, venue)) {
    v1::RouteInstruction* o = out.add_instructions();
    o->set_kind(i.kind);
    o->set_text(i.text);
    o->set_leg(i.leg);
    o->set_point(i.point);
    o->set_at_m(i.at_m);
  }
  out.set_length_m(route.length_m);
  out.set_eta_s(route.cost_m / kWalkingSpeedMps);
  out.set_map_version(venue.version());
  return out;
}

}  // namespace xins::server
