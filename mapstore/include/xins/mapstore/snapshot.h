// From stored map content to what sessions use (docs/design.md "Sessions share nothing mutable"):
//
//   BuildModels   the derived models of a draft, computed once at publish time inside the
//                 publish transaction: "wifi" = the engine WifiModel (per floor and per AP heat
//                 maps of RSSI mean, spread and probability of being heard, XINS "X Signals")
//                 built from the draft's fingerprints, serialised; "routing" = the engine
//                 RoutingGraph of its floors (engine/map/routing.h), serialised.
//   BuildVenue    the immutable engine::Venue of a published version: each floor's GeoJSON
//                 imported into its FloorPlan (walls, walkable area) and landmarks (declared
//                 ones, GeoJSON ones, derived corridor junctions), the WiFi model loaded, and
//                 its navigation attached: the stored routing graph (built anew for a version
//                 that has none, or one this build does not read) and the places from it.
//   VenueCache    one shared snapshot per (venue, version), built on first use; admin uploads
//                 never touch it. It holds the newest version asked for of each venue; an
//                 older one lives only while a session pins it (and a second session asking
//                 for it meanwhile shares it), so a venue republished all day keeps one
//                 snapshot plus those its running sessions use.
#ifndef XINS_MAPSTORE_SNAPSHOT_H_
#define XINS_MAPSTORE_SNAPSHOT_H_

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "xins/engine/map/routing.h"
#include "xins/engine/map/venue.h"
#include "xins/engine/x/wifi_model.h"
#include "xins/mapstore/geojson.h"
#include "xins/mapstore/store.h"

namespace xins::mapstore {

struct SnapshotOptions {
  engine::WifiModelOptions wifi;
  ImportOptions import;
  engine::RoutingOptions routing;
  // Stored content imports leniently: a version an older importer accepted still loads.
  SnapshotOptions() {
    import.derive_junctions = true;
    import.strict_places = false;
  }
};

// Model kinds stored in version_models.
inline constexpr char kWifiModelKind[] = "wifi";
inline constexpr char kRoutingModelKind[] = "routing";

absl::StatusOr<std::map<std::string, std::string>> BuildModels(const MapContent& draft,
                                                               const SnapshotOptions& options);

absl::StatusOr<std::shared_ptr<const engine::Venue>> BuildVenue(const MapContent& version,
                                                                const SnapshotOptions& options);

// Imports one floor record's GeoJSON with its extent (none when width or height is 0).
absl::StatusOr<ImportedFloor> ImportFloorRecord(const FloorRecord& floor,
                                                const ImportOptions& options);

class VenueCache {
 public:
  VenueCache(const Store* store, SnapshotOptions options)
      : store_(store), options_(std::move(options)) {}

  // The snapshot of (venue, version), built once. Thread-safe; concurrent first calls for
  // the same version build it once.
  absl::StatusOr<std::shared_ptr<const engine::Venue>> Get(const std::string& venue_id,
                                                           int64_t version);
  // Versions with a snapshot alive (held, or pinned by a session), for tests and metrics.
  size_t live() const;
  // A deleted venue: its newest snapshot is no longer held (sessions still pinning one keep it).
  void Forget(const std::string& venue_id);

 private:
  struct Slot {
    std::mutex build_mu;
    std::weak_ptr<const engine::Venue> venue;
  };
  const Store* store_;
  const SnapshotOptions options_;
  mutable std::mutex mu_;
  std::map<std::pair<std::string, int64_t>, std::shared_ptr<Slot>> slots_;
  // Per venue: its newest version asked for, held.
  std::map<std::string, std::pair<int64_t, std::shared_ptr<const engine::Venue>>> newest_;
};

}  // namespace xins::mapstore

#endif  // XINS_MAPSTORE_SNAPSHOT_H_
