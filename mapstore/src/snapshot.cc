#include "xins/mapstore/snapshot.h"

#include <iterator>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "xins/engine/fusion/session.h"
#include "xins/engine/map/places.h"
#include "xins/engine/map/routing.h"
#include "xins/engine/x/wifi_locate.h"

namespace xins::mapstore {

absl::StatusOr<ImportedFloor> ImportFloorRecord(const FloorRecord& floor,
                                                const ImportOptions& options) {
  std::optional<Extent> extent;
  if (floor.width_m > 0 && floor.height_m > 0) extent = Extent{floor.width_m, floor.height_m};
  ImportOptions o = options;
  o.derived_id_prefix = floor.name + "-";
  return ImportFloorGeoJson(floor.geojson, extent, o);
}

namespace {

// The engine floors of a version (or a draft): each floor's GeoJSON imported, its landmarks
// from the GeoJSON and the admin API together.
absl::StatusOr<std::vector<engine::Floor>> BuildFloors(const MapContent& version,
                                                       const SnapshotOptions& options);

// The serialised WiFi heat maps of a draft's fingerprints (none without fingerprints).
absl::StatusOr<std::optional<std::string>> BuildWifiModel(const MapContent& draft,
                                                          const SnapshotOptions& options) {
  if (draft.fingerprints.empty()) return std::nullopt;
  std::vector<engine::WifiFloorSpec> floors;
  std::map<std::string, int> index;
  for (const FloorRecord& f : draft.floors) {
    engine::WifiFloorSpec spec;
    spec.name = f.name;
    spec.ordinal = f.ordinal;
    spec.width_m = f.width_m;
    spec.height_m = f.height_m;
    if (!(spec.width_m > 0 && spec.height_m > 0)) {
      // No extent: the heat map covers the plan's bounds.
      auto imported = ImportFloorRecord(f, options.import);
      if (!imported.ok()) return imported.status();
      spec.width_m = std::max(1.0, imported->plan.bounds().max.x());
      spec.height_m = std::max(1.0, imported->plan.bounds().max.y());
    }
    index[f.name] = static_cast<int>(floors.size());
    floors.push_back(spec);
  }
  std::vector<engine::Fingerprint> fps;
  fps.reserve(draft.fingerprints.size());
  for (const FingerprintRecord& r : draft.fingerprints) {
    auto it = index.find(r.floor);
    if (it == index.end()) continue;  // the store keeps fingerprints on existing floors only
    engine::Fingerprint fp;
    fp.floor_index = it->second;
    const auto& spec = floors[it->second];
    // The store accepts positions up to 2 m off the floor; the model takes its [0, W] x [0, H].
    fp.x_m = std::clamp(r.x_m, 0.0, spec.width_m);
    fp.y_m = std::clamp(r.y_m, 0.0, spec.height_m);
    fp.position_sigma_m = r.sigma_m;
    fp.scan.t_us = r.t_us;
    fp.scan.entries = r.entries;
    fps.push_back(std::move(fp));
  }
  engine::WifiModel model;
  std::string why;
  if (!engine::WifiModel::Build(floors, fps, options.wifi, &model, &why)) {
    return absl::InvalidArgumentError(absl::StrCat("cannot build the WiFi heat maps: ", why));
  }
  return model.Serialize();
}

absl::StatusOr<std::vector<engine::Floor>> BuildFloors(const MapContent& version,
                                                       const SnapshotOptions& options) {
  std::vector<engine::Floor> floors;
  for (const FloorRecord& f : version.floors) {
    auto imported = ImportFloorRecord(f, options.import);
    if (!imported.ok()) {
      return absl::DataLossError(absl::StrCat("stored floor '", f.name, "' of venue '",
                                              version.venue_id, "' version ", version.version,
                                              " no longer imports: ", imported.status().message()));
    }
    engine::Floor floor;
    floor.name = f.name;
    floor.ordinal = f.ordinal;
    floor.width_m = f.width_m;
    floor.height_m = f.height_m;
    floor.plan = std::move(imported->plan);
    std::vector<engine::Landmark> landmarks = std::move(imported->landmarks);
    for (const LandmarkRecord& l : version.landmarks) {
      if (l.floor != f.name) continue;
      auto polygon = ParsePolygonGeoJson(l.geojson, imported->transform, options.import);
      if (!polygon.ok()) continue;  // validated at upload; a bad one is skipped, not fatal
      engine::Landmark lm;
      lm.id = l.id;
      lm.kind = static_cast<engine::LandmarkKind>(l.kind);
      lm.name = l.name;
      lm.area = *std::move(polygon);
      lm.connects_floors = l.connects_floors;
      lm.category = l.category;
      landmarks.push_back(std::move(lm));
    }
    // Every aisle junction, from the GeoJSON or the admin API, gets its corridors here, once
    // its floor's landmarks are all known (the turn constraint uses them).
    engine::FillCorridorAxes(floor.plan, options.import.junctions, &landmarks);
    std::string why;
    if (!engine::LandmarkIndex::Build(std::move(landmarks), engine::LandmarkIndexOptions(),
                                      &floor.landmarks, &why)) {
      return absl::DataLossError(
          absl::StrCat("landmarks of floor '", f.name, "' do not index: ", why));
    }
    floors.push_back(std::move(floor));
  }
  return floors;
}

}  // namespace

absl::StatusOr<std::map<std::string, std::string>> BuildModels(const MapContent& draft,
                                                               const SnapshotOptions& options) {
  std::map<std::string, std::string> models;
  auto wifi = BuildWifiModel(draft, options);
  if (!wifi.ok()) return wifi.status();
  if (wifi->has_value()) models[kWifiModelKind] = **wifi;
  // The routing graph, on the venue the version will be.
  auto floors = BuildFloors(draft, options);
  if (!floors.ok()) return floors.status();
  const engine::Venue venue(draft.venue_id, draft.version, *std::move(floors));
  engine::RoutingGraph graph;
  std::string why;
  if (!engine::RoutingGraph::Build(venue, options.routing, &graph, &why)) {
    return absl::InvalidArgumentError(absl::StrCat("cannot build the routing graph: ", why));
  }
  models[kRoutingModelKind] = graph.Serialize();
  return models;
}

absl::StatusOr<std::shared_ptr<const engine::Venue>> BuildVenue(const MapContent& version,
                                                                const SnapshotOptions& options) {
  auto built_floors = BuildFloors(version, options);
  if (!built_floors.ok()) return built_floors.status();
  std::vector<engine::Floor> floors = *std::move(built_floors);
  std::shared_ptr<const engine::WifiModel> wifi;
  if (auto it = version.models.find(kWifiModelKind); it != version.models.end()) {
    auto model = std::make_shared<engine::WifiModel>();
    std::string why;
    if (!engine::WifiModel::Deserialize(it->second, model.get(), &why)) {
      return absl::DataLossError(absl::StrCat("the WiFi model of venue '", version.venue_id,
                                              "' version ", version.version,
                                              " is corrupt: ", why, "; publish again"));
    }
    if (model->num_floors() != static_cast<int>(floors.size())) {
      return absl::DataLossError("the WiFi model's floors do not match the version's floors");
    }
    // The grids of Locate (the Locate RPC, wifi_only) and of the sessions' hypothesis search.
    engine::PrepareSearch(*model);
    engine::PrepareSearch(*model, engine::SessionOptions().hypothesis_search);
    wifi = std::move(model);
  }
  auto venue = std::make_shared<engine::Venue>(version.venue_id, version.version,
                                               std::move(floors), std::move(wifi));
  // The routing graph stored at publish; a version published before graphs were stored, or
  // whose graph this build no longer reads, gets one built now.
  auto graph = std::make_shared<engine::RoutingGraph>();
  auto stored = version.models.find(kRoutingModelKind);
  std::string why;
  if (stored == version.models.end() ||
      !engine::RoutingGraph::Deserialize(stored->second, *venue, graph.get(), &why)) {
    if (!engine::RoutingGraph::Build(*venue, options.routing, graph.get(), &why)) {
      return absl::InvalidArgumentError(absl::StrCat("cannot build the routing graph: ", why));
    }
  }
  auto places = std::make_shared<const engine::PlaceIndex>(engine::PlaceIndex::Build(*venue, *graph));
  venue->AttachNavigation(std::move(graph), std::move(places));
  return venue;
}

absl::StatusOr<std::shared_ptr<const engine::Venue>> VenueCache::Get(const std::string& venue_id,
                                                                     int64_t version) {
  std::shared_ptr<Slot> slot;
  {
    std::lock_guard<std::mutex> lock(mu_);
    // Forget the versions nobody uses any more (the one asked for, if among them, is
    // rebuilt below either way).
    for (auto it = slots_.begin(); it != slots_.end();) {
      it = it->second->venue.expired() && it->second.use_count() == 1 ? slots_.erase(it)
                                                                       : std::next(it);
    }
    auto& s = slots_[{venue_id, version}];
    if (!s) s = std::make_shared<Slot>();
    slot = s;
  }
  std::shared_ptr<const engine::Venue> venue;
  {
    std::lock_guard<std::mutex> build(slot->build_mu);
    venue = slot->venue.lock();
    if (!venue) {
      auto content = store_->LoadVersion(venue_id, version);
      if (!content.ok()) return content.status();
      auto built = BuildVenue(*content, options_);
      if (!built.ok()) return built.status();
      venue = *built;
      slot->venue = venue;
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  auto [it, fresh] = newest_.try_emplace(venue_id, version, venue);
  if (!fresh && version >= it->second.first) it->second = {version, venue};
  return venue;
}

void VenueCache::Forget(const std::string& venue_id) {
  std::lock_guard<std::mutex> lock(mu_);
  newest_.erase(venue_id);
}

size_t VenueCache::live() const {
  std::lock_guard<std::mutex> lock(mu_);
  size_t n = 0;
  for (const auto& [key, slot] : slots_) n += !slot->venue.expired();
  return n;
}

}  // namespace xins::mapstore
