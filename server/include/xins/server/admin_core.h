// MapAdmin's logic, shared by the gRPC service and the HTTP JSON mirror: protobuf request in,
// protobuf response or absl::Status out. Authentication happens in the adapters, before this.
// Calls may block on SQLite; adapters run them on the worker pool, never on gRPC threads.
#ifndef XINS_SERVER_ADMIN_CORE_H_
#define XINS_SERVER_ADMIN_CORE_H_

#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "xins/mapstore/snapshot.h"
#include "xins/mapstore/store.h"
#include "xins/server/peer_limits.h"
#include "xins/server/session_registry.h"
#include "xins/v1/admin.pb.h"

namespace xins::server {

class AdminCore {
 public:
  // `snapshots` (may be null): the serving snapshot cache: a publish builds the new version's
  // snapshot in it before answering, and a deleted venue's is released. `keys` (may be null):
  // the app keys the locator checks, reloaded from the store after each change.
  AdminCore(mapstore::Store* store, SessionRegistry* sessions,
            mapstore::VenueCache* snapshots = nullptr, AppKeys* keys = nullptr,
            mapstore::SnapshotOptions snapshot_options = {})
      : store_(store),
        sessions_(sessions),
        snapshots_(snapshots),
        keys_(keys),
        snapshot_options_(std::move(snapshot_options)) {}

  absl::StatusOr<v1::Venue> CreateVenue(const v1::CreateVenueRequest& req);
  absl::StatusOr<v1::Venue> GetVenue(const v1::GetVenueRequest& req);
  absl::StatusOr<v1::ListVenuesResponse> ListVenues(const v1::ListVenuesRequest& req);
  absl::StatusOr<v1::Venue> UpdateVenue(const v1::UpdateVenueRequest& req);
  absl::StatusOr<v1::DeleteVenueResponse> DeleteVenue(const v1::DeleteVenueRequest& req);
  absl::StatusOr<v1::MapVersion> Publish(const v1::PublishRequest& req);
  absl::StatusOr<v1::ListVersionsResponse> ListVersions(const v1::ListVersionsRequest& req);

  // Fleets. ExportVersion: a published version (req.version, 0 = the newest) as a
  // VersionExport, encoded. ImportVersion: writes one into this store (Store::ImportVersion:
  // idempotent, never lowers the published version) and builds its snapshot, so that new
  // sessions get it; the venue deleted on the source (RemoveVenue) ends its sessions here.
  absl::StatusOr<std::string> ExportVersion(const v1::ExportVersionRequest& req);
  absl::Status ImportVersion(const v1::VersionExport& exported);
  absl::Status RemoveVenue(const std::string& venue_id);
  // Every venue's app keys with their hashes; and a replica's copy of them (Store::
  // ReplaceApiKeys, then reloaded into the cache the locator checks).
  absl::StatusOr<v1::ExportApiKeysResponse> ExportApiKeys(const v1::ExportApiKeysRequest& req);
  absl::Status ImportApiKeys(const v1::ExportApiKeysResponse& keys);
  // A replica copies its maps from `source`: every write (venues, floors, landmarks, surveys,
  // publishes, keys) is then FAILED_PRECONDITION naming it. Call before serving.
  void SetReadOnly(std::string source) { read_only_source_ = std::move(source); }
  // Called after each change that replicas must copy: a publish (its version), a delete
  // (version 0), an app key created or revoked (version -1). Set before serving.
  using ChangeListener = std::function<void(const std::string& venue_id, int64_t version)>;
  void SetChangeListener(ChangeListener listener) { on_change_ = std::move(listener); }

  // Floors: the GeoJSON is imported (validated, walls and walkable area counted) before it is
  // stored; broken GeoJSON is INVALID_ARGUMENT saying where, and the draft is unchanged.
  absl::StatusOr<v1::Floor> PutFloor(const v1::PutFloorRequest& req);
  absl::StatusOr<v1::Floor> GetFloor(const v1::GetFloorRequest& req);
  absl::StatusOr<v1::ListFloorsResponse> ListFloors(const v1::ListFloorsRequest& req);
  absl::StatusOr<v1::DeleteFloorResponse> DeleteFloor(const v1::DeleteFloorRequest& req);

  absl::StatusOr<v1::Landmark> PutLandmark(const v1::PutLandmarkRequest& req);
  absl::StatusOr<v1::ListLandmarksResponse> ListLandmarks(const v1::ListLandmarksRequest& req);
  absl::StatusOr<v1::DeleteLandmarkResponse> DeleteLandmark(
      const v1::DeleteLandmarkRequest& req);

  // One UploadSurvey stream, complete: added all or nothing.
  absl::StatusOr<v1::UploadSurveyResponse> UploadSurvey(
      const v1::SurveyHeader& header, const std::vector<v1::Fingerprint>& fingerprints);
  absl::StatusOr<v1::DeleteSurveyResponse> DeleteSurvey(const v1::DeleteSurveyRequest& req);

  // App keys (admin.proto): CreateApiKey draws the id and the secret (128 random bits) and
  // stores the secret's SHA-256; the answer is the only place the secret appears.
  absl::StatusOr<v1::CreateApiKeyResponse> CreateApiKey(const v1::CreateApiKeyRequest& req);
  absl::StatusOr<v1::ListApiKeysResponse> ListApiKeys(const v1::ListApiKeysRequest& req);
  absl::StatusOr<v1::ApiKey> RevokeApiKey(const v1::RevokeApiKeyRequest& req);
  // Loads every stored key into `keys` (server start, and after each change).
  absl::Status LoadApiKeys();

 private:
  v1::Venue ToProto(const mapstore::Venue& v) const;
  static v1::Floor ToProto(const mapstore::FloorRecord& f);
  static v1::MapVersion ToProto(const mapstore::MapVersion& v);
  static v1::ApiKey ToProto(const mapstore::ApiKeyRecord& k);
  // A landmark as the store keeps it, in `venue_id`.
  static mapstore::LandmarkRecord FromProto(const v1::Landmark& in, const std::string& venue_id);
  static v1::Landmark ToProto(const mapstore::LandmarkRecord& r);
  // OK, or FAILED_PRECONDITION on a replica (SetReadOnly).
  absl::Status Writable() const;
  // The snapshot of a venue's version, built into the cache now; logged if it does not load.
  void WarmSnapshot(const std::string& venue_id, int64_t version, const char* what);

  mapstore::Store* store_;
  SessionRegistry* sessions_;
  mapstore::VenueCache* snapshots_;
  AppKeys* keys_;
  const mapstore::SnapshotOptions snapshot_options_;
  std::string read_only_source_;
  ChangeListener on_change_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_ADMIN_CORE_H_
