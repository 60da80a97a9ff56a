// Places: what a visitor asks to be taken to (issue 33, "take me to shop X", "the nearest
// toilet"). The paper's map holds walls and landmarks; a navigation service also names them.
//
// What is a place. Every closed feature of a floor plan (a GeoJSON Polygon feature, a shop's
// outline: MapFeature) and every declared landmark (stairs, an elevator, a door; derived
// corridor junctions are not places: nobody asks for one).
//  - id: the feature's (GeoJSON "xins:id", else its "id"), else "<floor>-feature-<k>" (k its
//    index among the floor's features); a landmark's id. Unique within the venue: a later
//    duplicate becomes "<floor>/<id>" (and "<floor>/<id>#2", ... if that is taken too).
//  - name: as the map gives it, often "".
//  - category: a lower-case word (NormalizeCategory): "xins:category" in the GeoJSON; a
//    landmark without one has its kind's name ("stairs", "elevator", "door", ...).
//  - entrance: where a route to the place ends (RoutingGraph::EntranceOf). A feature's is at
//    the door landmark touching it (within kDoorReachM of its outline) when the map has one,
//    else at the walkable point next to the feature; a landmark's is at the point nearest to
//    its centroid. A place no route node is near has none, and routes to it fail (NOT_FOUND).
//
// Search: by id, by name prefix (case-insensitive ASCII, on the whole name or any word of it),
// and of a category; NearestOfCategory ranks a category's places by walking cost.
#ifndef XINS_ENGINE_MAP_PLACES_H_
#define XINS_ENGINE_MAP_PLACES_H_

#include <cstddef>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "xins/engine/map/geometry.h"
#include "xins/engine/map/landmarks.h"
#include "xins/engine/map/routing.h"
#include "xins/engine/map/venue.h"

namespace xins::engine {

// A category as places keep it: 1 to 64 ASCII letters, digits, '_' or '-', lower-cased, the
// surrounding spaces dropped. False for anything else.
bool NormalizeCategory(std::string_view in, std::string* out);

struct Place {
  std::string id;
  std::string name;
  std::string category;
  int floor = -1;     // index into Venue::floors()
  int landmark = -1;  // index into the floor's landmarks, or -1 for a map feature
  LandmarkKind kind = LandmarkKind::kUnspecified;  // a landmark's kind
  Polygon area;       // the feature's largest polygon, or the landmark's area
  Vec2 center = Vec2::Zero();  // PolygonCentroid(area)
  bool has_entrance = false;
  Vec2 entrance = Vec2::Zero();
};

class PlaceIndex {
 public:
  // A door landmark this near to a feature's outline (m) is the feature's door.
  static constexpr double kDoorReachM = 1.0;

  PlaceIndex() = default;
  // The places of `venue`, their entrances from `graph` (built on the same venue).
  static PlaceIndex Build(const Venue& venue, const RoutingGraph& graph);

  const std::vector<Place>& places() const { return places_; }
  // The index of the place with this id, or -1.
  int FindById(std::string_view id) const;
  // Places whose name, or a word of it, starts with `prefix` (case-insensitive; an empty
  // prefix matches nothing), by name, at most `limit`.
  std::vector<int> FindByNamePrefix(std::string_view prefix, size_t limit) const;
  // The places of a category (as NormalizeCategory gives it), in index order.
  std::vector<int> OfCategory(std::string_view category) const;
  // Every category with its number of places, sorted by name.
  std::vector<std::pair<std::string, int>> Categories() const;

 private:
  std::vector<Place> places_;
  std::unordered_map<std::string, int> by_id_;
  // (a lower-cased name or word suffix of it, place), sorted.
  std::vector<std::pair<std::string, int>> by_word_;
  std::unordered_map<std::string, std::vector<int>> by_category_;
};

// The places of `category` that `from` reaches, cheapest first, with their walking cost (m,
// RoutingGraph::CostsTo), at most `limit`. Places without an entrance are left out.
std::vector<std::pair<int, double>> NearestOfCategory(const PlaceIndex& places,
                                                      const RoutingGraph& graph,
                                                      const RouteEnd& from,
                                                      std::string_view category,
                                                      bool accessible, size_t limit);

}  // namespace xins::engine

#endif  // XINS_ENGINE_MAP_PLACES_H_
