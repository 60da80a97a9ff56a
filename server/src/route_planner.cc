#include "xins/server/route_planner.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "xins/engine/map/places.h"

namespace xins::server {
namespace {

constexpr int kDefaultPlaces = 50;
constexpr int kMaxPlaces = 1000;
constexpr size_t kMaxQueryBytes = 256;

// INVALID_ARGUMENT unless `end` is on the venue's routing graph (as FindRoute says kOffMap).
absl::Status OnGraph(const engine::Venue& venue, const engine::RouteEnd& end, const char* which) {
  if (venue.routing()->OnGraph(end)) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(
      "the ", which, " is off the walkable area of floor ", venue.floors()[end.floor].name,
      ": no route node within ", venue.routing()->options().max_snap_m,
      " m that a straight walk reaches"));
}

// A resolved end: where on the venue, and the place it stands for (-1: a bare point).
struct End {
  engine::RouteEnd at;
  int place = -1;
};

// The venue's navigation; attached to every snapshot mapstore builds.
absl::Status Navigable(const engine::Venue& venue) {
  if (venue.routing() != nullptr && venue.places() != nullptr) return absl::OkStatus();
  return absl::FailedPreconditionError(
      absl::StrCat("venue '", venue.id(), "' version ", venue.version(), " has no routing graph"));
}

std::string CategoriesOf(const engine::PlaceIndex& places) {
  std::string names;
  for (const auto& [c, n] : places.Categories()) {
    absl::StrAppend(&names, names.empty() ? "" : ", ", c);
    if (names.size() > 400) return names + ", ...";
  }
  return names.empty() ? "none" : names;
}

absl::StatusOr<End> PlaceEnd(const engine::Venue& venue, const std::string& id, const char* which) {
  if (id.empty() || id.size() > kMaxQueryBytes) {
    return absl::InvalidArgumentError(absl::StrCat("route ", which, ".place: give a place id "
                                                   "(1 to ", kMaxQueryBytes, " bytes)"));
  }
  const engine::PlaceIndex& places = *venue.places();
  const int i = places.FindById(id);
  if (i < 0) {
    return absl::NotFoundError(absl::StrCat("venue '", venue.id(), "' has no place '", id,
                                            "'; FindPlaces lists them"));
  }
  const engine::Place& p = places.places()[i];
  if (!p.has_entrance) {
    return absl::NotFoundError(absl::StrCat("place '", id, "' on ", venue.floors()[p.floor].name,
                                            " is closed off: no walkable point is within ",
                                            venue.routing()->options().max_snap_m, " m of it"));
  }
  return End{{p.floor, p.entrance}, i};
}

absl::StatusOr<End> SessionEnd(const engine::Venue& venue, const RoutePlanner::SessionOf& session_of,
                               const v1::RouteEndpoint& e, double* walker_scale) {
  if (!session_of) return absl::NotFoundError("sessions are not routed from here");
  const std::string& id = e.session_id();
  auto s = session_of(id, e.resume_token());
  if (!s.ok()) return s.status();
  if (s->venue_id != venue.id()) {
    return absl::InvalidArgumentError(absl::StrCat("session '", id, "' tracks venue '",
                                                   s->venue_id, "', not '", venue.id(), "'"));
  }
  if (!s->estimate.has_value()) {
    return absl::FailedPreconditionError(
        absl::StrCat("session '", id, "' has no estimate yet; route from it once it has one"));
  }
  v1::FloorPoint p;
  p.set_floor(s->estimate->floor());
  p.set_x_m(s->estimate->x_m());
  p.set_y_m(s->estimate->y_m());
  auto at = FloorPointOn(venue, p, "from");
  if (!at.ok()) return at.status();
  *walker_scale = s->walker_scale;
  return End{*at, -1};
}

absl::StatusOr<End> StartOf(const engine::Venue& venue, const v1::RouteEndpoint& e,
                            const RoutePlanner::SessionOf& session_of, double* walker_scale) {
  switch (e.kind_case()) {
    case v1::RouteEndpoint::kPoint: {
      auto at = FloorPointOn(venue, e.point(), "from");
      if (!at.ok()) return at.status();
      return End{*at, -1};
    }
    case v1::RouteEndpoint::kPlace:
      return PlaceEnd(venue, e.place(), "from");
    case v1::RouteEndpoint::kSessionId:
      return SessionEnd(venue, session_of, e, walker_scale);
    case v1::RouteEndpoint::kCategory:
      return absl::InvalidArgumentError(
          "route from: a category is a goal only; start at a point, a place or a session_id");
    case v1::RouteEndpoint::KIND_NOT_SET:
      break;
  }
  return absl::InvalidArgumentError(
      "route from: set from.point {floor, x_m, y_m}, from.place or from.session_id");
}

// The place of `category` nearest to `from` by walking.
absl::StatusOr<End> NearestEnd(const engine::Venue& venue, const engine::RouteEnd& from,
                               const std::string& category, bool accessible) {
  std::string c;
  if (!engine::NormalizeCategory(category, &c)) {
    return absl::InvalidArgumentError(
        "route to.category: a category is a word of 1 to 64 letters, digits, '_' or '-'");
  }
  const engine::PlaceIndex& places = *venue.places();
  if (places.OfCategory(c).empty()) {
    return absl::NotFoundError(absl::StrCat("venue '", venue.id(), "' has no place of category '",
                                            c, "' (its categories: ", CategoriesOf(places), ")"));
  }
  if (absl::Status st = OnGraph(venue, from, "start"); !st.ok()) return st;
  const auto nearest =
      engine::NearestOfCategory(places, *venue.routing(), from, c, accessible, 1);
  if (nearest.empty()) {
    return absl::NotFoundError(absl::StrCat("no place of category '", c,
                                            "' can be reached from the start",
                                            accessible ? " by elevator" : ""));
  }
  const engine::Place& p = places.places()[nearest[0].first];
  return End{{p.floor, p.entrance}, nearest[0].first};
}

absl::StatusOr<End> GoalOf(const engine::Venue& venue, const v1::RouteEndpoint& e,
                           const engine::RouteEnd& from, bool accessible) {
  switch (e.kind_case()) {
    case v1::RouteEndpoint::kPoint: {
      auto at = FloorPointOn(venue, e.point(), "to");
      if (!at.ok()) return at.status();
      return End{*at, -1};
    }
    case v1::RouteEndpoint::kPlace:
      return PlaceEnd(venue, e.place(), "to");
    case v1::RouteEndpoint::kCategory:
      return NearestEnd(venue, from, e.category(), accessible);
    case v1::RouteEndpoint::kSessionId:
      return absl::InvalidArgumentError(
          "route to: a session is a start only; go to a point, a place or a category");
    case v1::RouteEndpoint::KIND_NOT_SET:
      break;
  }
  return absl::InvalidArgumentError(
      "route to: set to.point {floor, x_m, y_m}, to.place or to.category");
}

v1::Place PlaceProto(const engine::Venue& venue, const engine::Place& p) {
  v1::Place out;
  out.set_id(p.id);
  out.set_name(p.name);
  out.set_category(p.category);
  out.set_floor(venue.floors()[p.floor].name);
  out.set_kind(p.landmark >= 0 ? engine::LandmarkKindName(p.kind) : "feature");
  out.mutable_center()->set_x_m(p.center.x());
  out.mutable_center()->set_y_m(p.center.y());
  if (p.has_entrance) {
    out.mutable_entrance()->set_x_m(p.entrance.x());
    out.mutable_entrance()->set_y_m(p.entrance.y());
  }
  return out;
}

absl::StatusOr<PlannedRoute> Plan(const engine::Venue& venue, const End& from, const End& to,
                                  bool accessible, double speed_mps) {
  PlannedRoute planned;
  engine::Route& route = planned.route;
  std::string why;
  switch (venue.routing()->FindRoute(from.at, to.at, accessible, &route, &why)) {
    case engine::RouteError::kOk:
      break;
    case engine::RouteError::kOffMap:
      return absl::InvalidArgumentError(why);
    case engine::RouteError::kUnreachable:
      return absl::NotFoundError(why);
    case engine::RouteError::kNoConnector:
      return absl::FailedPreconditionError(why);
  }
  v1::RouteResponse& out = planned.response;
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
  planned.instructions = engine::DescribeRoute(route, venue);
  for (const engine::RouteInstruction& i : planned.instructions) {
    v1::RouteInstruction* o = out.add_instructions();
    o->set_kind(i.kind);
    o->set_text(i.text);
    o->set_leg(i.leg);
    o->set_point(i.point);
    o->set_at_m(i.at_m);
  }
  const auto& places = venue.places()->places();
  if (to.place >= 0) *out.mutable_to_place() = PlaceProto(venue, places[to.place]);
  if (from.place >= 0) *out.mutable_from_place() = PlaceProto(venue, places[from.place]);
  out.set_length_m(route.length_m);
  out.set_walking_speed_mps(speed_mps);
  out.set_eta_s(route.cost_m / speed_mps);
  out.set_map_version(venue.version());
  return planned;
}

}  // namespace

absl::StatusOr<engine::RouteEnd> FloorPointOn(const engine::Venue& venue, const v1::FloorPoint& p,
                                              const char* which) {
  if (!std::isfinite(p.x_m()) || !std::isfinite(p.y_m())) {
    return absl::InvalidArgumentError(absl::StrCat("route ", which, ": x_m and y_m must be finite"));
  }
  if (const engine::Floor* floor = venue.FindFloorByName(p.floor())) {
    return engine::RouteEnd{static_cast<int>(floor - venue.floors().data()),
                            engine::Vec2(p.x_m(), p.y_m())};
  }
  std::string names;
  for (const engine::Floor& f : venue.floors()) absl::StrAppend(&names, names.empty() ? "" : ", ", f.name);
  return absl::InvalidArgumentError(absl::StrCat("route ", which, ": venue '", venue.id(),
                                                 "' has no floor '", p.floor(), "' (its floors: ",
                                                 names, ")"));
}

absl::Status ValidateDestination(const v1::RouteEndpoint& to, const char* field,
                                 const engine::Venue* venue) {
  switch (to.kind_case()) {
    case v1::RouteEndpoint::kPoint:
      if (!std::isfinite(to.point().x_m()) || !std::isfinite(to.point().y_m())) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".point: x_m and y_m must be finite"));
      }
      if (venue != nullptr) return FloorPointOn(*venue, to.point(), field).status();
      return absl::OkStatus();
    case v1::RouteEndpoint::kPlace:
      if (to.place().empty() || to.place().size() > kMaxQueryBytes) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".place: a place id, 1 to ", kMaxQueryBytes, " bytes"));
      }
      if (venue != nullptr && Navigable(*venue).ok() && venue->places()->FindById(to.place()) < 0) {
        return absl::NotFoundError(absl::StrCat(field, ": venue '", venue->id(),
                                                "' has no place '", to.place(), "'"));
      }
      return absl::OkStatus();
    case v1::RouteEndpoint::kCategory: {
      std::string c;
      if (!engine::NormalizeCategory(to.category(), &c)) {
        return absl::InvalidArgumentError(absl::StrCat(
            field, ".category: a word of 1 to 64 letters, digits, '_' or '-'"));
      }
      if (venue != nullptr && Navigable(*venue).ok() && venue->places()->OfCategory(c).empty()) {
        return absl::NotFoundError(absl::StrCat(field, ": venue '", venue->id(),
                                                "' has no place of category '", c, "'"));
      }
      return absl::OkStatus();
    }
    case v1::RouteEndpoint::kSessionId:
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": a session is a start only; go to a point, a place or a category"));
    case v1::RouteEndpoint::KIND_NOT_SET:
      break;
  }
  return absl::InvalidArgumentError(absl::StrCat(field, ": set point, place or category"));
}

absl::StatusOr<PlannedRoute> PlanRoute(const engine::Venue& venue, const engine::RouteEnd& from,
                                       const v1::RouteEndpoint& to, bool accessible,
                                       double speed_mps) {
  if (absl::Status st = Navigable(venue); !st.ok()) return st;
  auto goal = GoalOf(venue, to, from, accessible);
  if (!goal.ok()) return goal.status();
  return Plan(venue, End{from, -1}, *goal, accessible, speed_mps);
}

absl::StatusOr<v1::RouteResponse> RoutePlanner::Route(const v1::RouteRequest& request) const {
  if (request.venue_id().empty()) return absl::InvalidArgumentError("venue_id is required");
  auto snapshot = snapshot_(request.venue_id());
  if (!snapshot.ok()) return snapshot.status();
  const engine::Venue& venue = **snapshot;
  if (absl::Status st = Navigable(venue); !st.ok()) return st;
  double walker_scale = 1.0;
  auto from = StartOf(venue, request.from(), session_, &walker_scale);
  if (!from.ok()) return from.status();
  auto to = GoalOf(venue, request.to(), from->at, request.accessible());
  if (!to.ok()) return to.status();
  auto planned = Plan(venue, *from, *to, request.accessible(), kWalkingSpeedMps * walker_scale);
  if (!planned.ok()) return planned.status();
  return std::move(planned->response);
}

absl::StatusOr<v1::FindPlacesResponse> RoutePlanner::FindPlaces(
    const v1::FindPlacesRequest& request) const {
  if (request.venue_id().empty()) return absl::InvalidArgumentError("venue_id is required");
  const int asked = (!request.id().empty()) + (!request.name_prefix().empty()) +
                    (!request.category().empty());
  if (asked > 1) {
    return absl::InvalidArgumentError("find places: give at most one of id, name_prefix, category");
  }
  for (const std::string* q : {&request.id(), &request.name_prefix(), &request.category()}) {
    if (q->size() > kMaxQueryBytes) {
      return absl::InvalidArgumentError(
          absl::StrCat("find places: a query is at most ", kMaxQueryBytes, " bytes"));
    }
  }
  if (request.limit() < 0 || request.limit() > kMaxPlaces) {
    return absl::InvalidArgumentError(absl::StrCat("find places: limit is 1 to ", kMaxPlaces,
                                                   " (0: ", kDefaultPlaces, ")"));
  }
  if (request.has_near() && request.category().empty()) {
    return absl::InvalidArgumentError("find places: near ranks a category; give category too");
  }
  const size_t limit = request.limit() == 0 ? kDefaultPlaces : request.limit();
  auto snapshot = snapshot_(request.venue_id());
  if (!snapshot.ok()) return snapshot.status();
  const engine::Venue& venue = **snapshot;
  if (absl::Status st = Navigable(venue); !st.ok()) return st;
  const engine::PlaceIndex& places = *venue.places();
  v1::FindPlacesResponse out;
  out.set_map_version(venue.version());
  for (const auto& [c, n] : places.Categories()) {
    v1::PlaceCategory* pc = out.add_categories();
    pc->set_category(c);
    pc->set_places(n);
  }
  auto add = [&](int i, double walk_m) {
    *out.add_places() = PlaceProto(venue, places.places()[i]);
    if (walk_m >= 0) out.mutable_places()->rbegin()->set_walk_m(walk_m);
  };
  if (!request.id().empty()) {
    const int i = places.FindById(request.id());
    if (i < 0) {
      return absl::NotFoundError(
          absl::StrCat("venue '", venue.id(), "' has no place '", request.id(), "'"));
    }
    add(i, -1);
  } else if (!request.name_prefix().empty()) {
    for (int i : places.FindByNamePrefix(request.name_prefix(), limit)) add(i, -1);
  } else if (!request.category().empty()) {
    std::string c;
    if (!engine::NormalizeCategory(request.category(), &c)) {
      return absl::InvalidArgumentError(
          "find places: a category is a word of 1 to 64 letters, digits, '_' or '-'");
    }
    if (places.OfCategory(c).empty()) {
      return absl::NotFoundError(absl::StrCat("venue '", venue.id(),
                                              "' has no place of category '", c,
                                              "' (its categories: ", CategoriesOf(places), ")"));
    }
    if (request.has_near()) {
      double unused = 1.0;
      auto from = StartOf(venue, request.near(), session_, &unused);
      if (!from.ok()) return from.status();
      if (absl::Status st = OnGraph(venue, from->at, "near point"); !st.ok()) return st;
      for (const auto& [i, cost] : engine::NearestOfCategory(
               places, *venue.routing(), from->at, c, request.accessible(), limit)) {
        add(i, cost);
      }
    } else {
      for (int i : places.OfCategory(c)) {
        if (static_cast<size_t>(out.places_size()) >= limit) break;
        add(i, -1);
      }
    }
  } else {
    for (size_t i = 0; i < places.places().size() && i < limit; ++i) add(static_cast<int>(i), -1);
  }
  return out;
}

}  // namespace xins::server
