// Immutable map snapshots: a venue is its floors, each a floor plan
// (XINS "Indoor Map": walls and GetCrossPossibility) and its landmarks
// (Algorithm 1). The map store builds one Venue per published version; every
// session holds a std::shared_ptr<const Venue> of the version it pinned, so
// nothing here changes after construction and all of it is safe to share
// between threads.
//
// Floor ordinals follow the ILC 2.0 metric: B1 = -1, B2 = -2, F1 = 0,
// F2 = 1, ... (the competition metric penalises 15 m per ordinal of error).
#ifndef XINS_ENGINE_MAP_VENUE_H_
#define XINS_ENGINE_MAP_VENUE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "xins/engine/map/floor_plan.h"
#include "xins/engine/map/landmarks.h"
#include "xins/engine/x/wifi_model.h"

namespace xins::engine {

class WifiModel;  // x/wifi_model.h: the venue's WiFi heat maps (XINS Alg. 2).
class RoutingGraph;  // map/routing.h: routes across the floors.
class PlaceIndex;    // map/places.h: what routes go to.

// Ordinal from a floor name, case-insensitive, surrounding spaces ignored:
//   "B1" / "B-1" / "1B" / "-1" -> -1 (basements: Bn -> -n),
//   "F1" / "1F" / "L1" / "G" / "GF" / "1" -> 0 (ground floor),
//   "F2" / "2F" / "L2" / "2" -> 1, ... (Fn, nF, Ln, n -> n - 1),
//   "F0" / "L0" / "0" are rejected (ambiguous), as is anything else.
// Accepts |n| <= 200. False (and *ordinal untouched) when not recognised.
bool FloorOrdinalFromName(const std::string& name, int* ordinal);

struct Floor {
  std::string name;  // As uploaded, e.g. "F1".
  int ordinal = 0;
  // The floor's local frame is [0, width_m] x [0, height_m] (ILC extent);
  // 0 when unknown.
  double width_m = 0.0;
  double height_m = 0.0;
  FloorPlan plan;
  LandmarkIndex landmarks;
};

class Venue {
 public:
  Venue() = default;
  // Floors are kept in the given order; names must be unique (the store
  // checks; FindFloorByName returns the first match otherwise). The WiFi
  // model (heat maps per floor, in the same floor order) may be null.
  Venue(std::string id, int64_t version, std::vector<Floor> floors,
        std::shared_ptr<const WifiModel> wifi_model = nullptr)
      : id_(std::move(id)),
        version_(version),
        floors_(std::move(floors)),
        wifi_model_(std::move(wifi_model)) {}

  const std::string& id() const { return id_; }
  int64_t version() const { return version_; }
  const std::vector<Floor>& floors() const { return floors_; }
  // nullptr when the venue has no WiFi survey.
  const WifiModel* wifi_model() const { return wifi_model_.get(); }

  // nullptr when absent.
  const Floor* FindFloorByName(const std::string& name) const;
  const Floor* FindFloorByOrdinal(int ordinal) const;

  // Navigation: the routing graph and places of this venue, nullptr until attached.
  const RoutingGraph* routing() const { return routing_.get(); }
  const PlaceIndex* places() const { return places_.get(); }
  // Called once by whoever builds the venue, before it is shared: `routing` was built (or
  // loaded) on this very venue, `places` from it.
  void AttachNavigation(std::shared_ptr<const RoutingGraph> routing,
                        std::shared_ptr<const PlaceIndex> places) {
    routing_ = std::move(routing);
    places_ = std::move(places);
  }

 private:
  std::string id_;
  int64_t version_ = 0;
  std::vector<Floor> floors_;
  std::shared_ptr<const WifiModel> wifi_model_;
  std::shared_ptr<const RoutingGraph> routing_;
  std::shared_ptr<const PlaceIndex> places_;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_MAP_VENUE_H_
