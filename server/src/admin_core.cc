#include "xins/server/admin_core.h"

#include <algorithm>
#include <unordered_map>

#include <cmath>

#include "absl/strings/str_cat.h"
#include "xins/engine/map/venue.h"
#include "xins/server/convert.h"
#include "xins/server/log.h"

namespace xins::server {

v1::Venue AdminCore::ToProto(const mapstore::Venue& v) const {
  v1::Venue out;
  out.set_id(v.id);
  out.set_name(v.name);
  out.set_description(v.description);
  out.set_created_unix_ms(v.created_unix_ms);
  out.set_updated_unix_ms(v.updated_unix_ms);
  out.set_published_version(v.published_version);
  out.set_active_sessions(sessions_->CountForVenue(v.id));
  return out;
}

namespace {

// A key's quota fields from their message (CreateApiKey, and a replica's copy of the keys).
void SetQuota(const v1::ApiKeyQuota& quota, mapstore::ApiKeyRecord* record) {
  record->max_sessions = quota.max_sessions();
  record->session_starts_per_min = quota.session_starts_per_min();
  record->requests_per_s = quota.requests_per_s();
  record->bytes_per_s = quota.bytes_per_s();
}

// The fields of a Venue that CreateVenue and UpdateVenue take from the caller.
absl::StatusOr<mapstore::Venue> VenueFields(const v1::Venue& in) {
  if (in.name().empty()) return absl::InvalidArgumentError("venue.name is required");
  mapstore::Venue v;
  v.id = in.id();
  v.name = in.name();
  v.description = in.description();
  return v;
}

}  // namespace

absl::StatusOr<v1::Venue> AdminCore::CreateVenue(const v1::CreateVenueRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  auto v = VenueFields(req.venue());
  if (!v.ok()) return v.status();
  auto created = store_->CreateVenue(*v);
  if (!created.ok()) return created.status();
  return ToProto(*created);
}

absl::StatusOr<v1::Venue> AdminCore::GetVenue(const v1::GetVenueRequest& req) {
  auto v = store_->GetVenue(req.venue_id());
  if (!v.ok()) return v.status();
  return ToProto(*v);
}

absl::StatusOr<v1::ListVenuesResponse> AdminCore::ListVenues(const v1::ListVenuesRequest& req) {
  auto page = store_->ListVenues(req.page_size(), req.page_token());
  if (!page.ok()) return page.status();
  v1::ListVenuesResponse out;
  for (const auto& v : page->venues) *out.add_venues() = ToProto(v);
  out.set_next_page_token(page->next_page_token);
  return out;
}

absl::StatusOr<v1::Venue> AdminCore::UpdateVenue(const v1::UpdateVenueRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  auto v = VenueFields(req.venue());
  if (!v.ok()) return v.status();
  auto updated = store_->UpdateVenue(*v);
  if (!updated.ok()) return updated.status();
  return ToProto(*updated);
}

absl::StatusOr<v1::DeleteVenueResponse> AdminCore::DeleteVenue(
    const v1::DeleteVenueRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  const int pinned = sessions_->CountForVenue(req.venue_id());
  if (pinned > 0 && !req.force()) {
    return absl::FailedPreconditionError(
        absl::StrCat("venue '", req.venue_id(), "' is pinned by ", pinned,
                     " live session(s); retry later or set force=true to end them"));
  }
  if (auto st = store_->DeleteVenue(req.venue_id()); !st.ok()) return st;
  if (snapshots_) snapshots_->Forget(req.venue_id());
  if (on_change_) on_change_(req.venue_id(), 0);
  if (absl::Status keys = LoadApiKeys(); !keys.ok()) return keys;  // its keys went with it
  v1::DeleteVenueResponse out;
  if (pinned > 0) {
    out.set_ended_sessions(sessions_->TerminateVenue(
        req.venue_id(),
        absl::UnavailableError(absl::StrCat("venue '", req.venue_id(), "' was deleted"))));
  }
  return out;
}

v1::ApiKey AdminCore::ToProto(const mapstore::ApiKeyRecord& k) {
  v1::ApiKey out;
  out.set_id(k.id);
  out.set_venue_id(k.venue_id);
  out.set_name(k.name);
  out.mutable_quota()->set_max_sessions(k.max_sessions);
  out.mutable_quota()->set_session_starts_per_min(k.session_starts_per_min);
  out.mutable_quota()->set_requests_per_s(k.requests_per_s);
  out.mutable_quota()->set_bytes_per_s(k.bytes_per_s);
  out.set_created_unix_ms(k.created_unix_ms);
  out.set_revoked_unix_ms(k.revoked_unix_ms);
  return out;
}

absl::Status AdminCore::LoadApiKeys() {
  if (!keys_) return absl::OkStatus();
  absl::StatusOr<std::vector<mapstore::ApiKeyRecord>> stored = store_->ListApiKeys("");
  if (!stored.ok()) return stored.status();
  std::unordered_map<std::string, AppKeys::Key> keys;
  for (const mapstore::ApiKeyRecord& k : *stored) {
    AppKeys::Key key;
    key.venue_id = k.venue_id;
    key.secret_sha256 = k.secret_sha256;
    key.quota.sessions_per_peer = static_cast<int>(std::min<int64_t>(k.max_sessions, 1 << 30));
    key.quota.session_starts_per_min = k.session_starts_per_min;
    key.quota.requests_per_s = k.requests_per_s;
    key.quota.bytes_per_s = k.bytes_per_s;
    key.revoked = k.revoked_unix_ms != 0;
    keys.emplace(k.id, std::move(key));
  }
  keys_->Replace(std::move(keys));
  return absl::OkStatus();
}

absl::StatusOr<v1::CreateApiKeyResponse> AdminCore::CreateApiKey(
    const v1::CreateApiKeyRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  mapstore::ApiKeyRecord record;
  record.id = RandomHexId().substr(0, 16);
  record.venue_id = req.venue_id();
  record.name = req.name();
  SetQuota(req.quota(), &record);
  const std::string secret = absl::StrCat("xk_", record.id, "_", RandomHexId());
  record.secret_sha256 = Sha256Hex(secret);
  absl::StatusOr<mapstore::ApiKeyRecord> stored = store_->CreateApiKey(record);
  if (!stored.ok()) return stored.status();
  if (absl::Status keys = LoadApiKeys(); !keys.ok()) return keys;
  if (on_change_) on_change_(stored->venue_id, -1);
  v1::CreateApiKeyResponse out;
  *out.mutable_key() = ToProto(*stored);
  out.set_secret(secret);
  return out;
}

absl::StatusOr<v1::ListApiKeysResponse> AdminCore::ListApiKeys(
    const v1::ListApiKeysRequest& req) {
  if (auto venue = store_->GetVenue(req.venue_id()); !venue.ok()) return venue.status();
  absl::StatusOr<std::vector<mapstore::ApiKeyRecord>> keys = store_->ListApiKeys(req.venue_id());
  if (!keys.ok()) return keys.status();
  v1::ListApiKeysResponse out;
  for (const mapstore::ApiKeyRecord& k : *keys) *out.add_keys() = ToProto(k);
  return out;
}

absl::StatusOr<v1::ApiKey> AdminCore::RevokeApiKey(const v1::RevokeApiKeyRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  absl::StatusOr<mapstore::ApiKeyRecord> revoked =
      store_->RevokeApiKey(req.venue_id(), req.key_id());
  if (!revoked.ok()) return revoked.status();
  if (absl::Status keys = LoadApiKeys(); !keys.ok()) return keys;
  if (on_change_) on_change_(revoked->venue_id, -1);
  return ToProto(*revoked);
}

v1::MapVersion AdminCore::ToProto(const mapstore::MapVersion& v) {
  v1::MapVersion out;
  out.set_venue_id(v.venue_id);
  out.set_version(v.version);
  out.set_created_unix_ms(v.created_unix_ms);
  out.set_note(v.note);
  out.set_floors(v.floors);
  out.set_fingerprints(v.fingerprints);
  return out;
}

absl::StatusOr<v1::MapVersion> AdminCore::Publish(const v1::PublishRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  const mapstore::SnapshotOptions& options = snapshot_options_;
  auto version = store_->Publish(
      req.venue_id(), req.note(),
      [&options](const mapstore::MapContent& draft) { return mapstore::BuildModels(draft, options); });
  if (!version.ok()) return version.status();
  // The new version's snapshot, built now: its first session does not wait for it, and a
  // publish's answer means the version is ready to serve. The version is committed either
  // way; a snapshot that does not build is logged, and its sessions get the error.
  WarmSnapshot(req.venue_id(), version->version, "published version does not load");
  if (on_change_) on_change_(req.venue_id(), version->version);
  return ToProto(*version);
}

absl::StatusOr<v1::ListVersionsResponse> AdminCore::ListVersions(
    const v1::ListVersionsRequest& req) {
  auto versions = store_->ListVersions(req.venue_id());
  if (!versions.ok()) return versions.status();
  v1::ListVersionsResponse out;
  for (const auto& v : *versions) {
    v1::MapVersion* p = out.add_versions();
    *p = ToProto(v);
    p->set_active_sessions(sessions_->CountForVersion(v.venue_id, v.version));
  }
  return out;
}

v1::Floor AdminCore::ToProto(const mapstore::FloorRecord& f) {
  v1::Floor out;
  out.set_venue_id(f.venue_id);
  out.set_name(f.name);
  out.mutable_ordinal()->set_value(f.ordinal);
  out.set_geojson(f.geojson);
  out.mutable_extent()->set_width_m(f.width_m);
  out.mutable_extent()->set_height_m(f.height_m);
  out.set_wall_segments(static_cast<int32_t>(f.wall_segments));
  out.set_walkable_area_m2(f.walkable_area_m2);
  out.set_fingerprints(f.fingerprints);
  return out;
}

absl::StatusOr<v1::Floor> AdminCore::PutFloor(const v1::PutFloorRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  const v1::Floor& in = req.floor();
  if (auto st = mapstore::ValidateFloorName(in.name()); !st.ok()) return st;
  mapstore::FloorRecord record;
  record.venue_id = in.venue_id();
  record.name = in.name();
  if (in.has_ordinal()) {
    record.ordinal = in.ordinal().value();
  } else if (!engine::FloorOrdinalFromName(in.name(), &record.ordinal)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "cannot derive an ordinal from floor name '", in.name(),
        "' (B1 = -1, F1 = 0, F2 = 1, ...); set floor.ordinal"));
  }
  record.geojson = in.geojson();
  record.width_m = in.extent().width_m();
  record.height_m = in.extent().height_m();
  if (!std::isfinite(record.width_m) || !std::isfinite(record.height_m) || record.width_m < 0 ||
      record.height_m < 0 || ((record.width_m > 0) != (record.height_m > 0))) {
    return absl::InvalidArgumentError(
        "floor.extent needs both width_m and height_m > 0 (meters), or neither");
  }
  mapstore::ImportOptions import = snapshot_options_.import;
  import.derive_junctions = false;  // only counting here; publish derives them
  import.strict_places = true;      // an upload's place properties must be well formed
  auto imported = mapstore::ImportFloorRecord(record, import);
  if (!imported.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("floor '", in.name(), "': ",
                                                   imported.status().message()));
  }
  record.wall_segments = static_cast<int64_t>(imported->plan.walls().size());
  record.walkable_area_m2 = imported->plan.walkable_area_m2();
  auto stored = store_->PutFloor(record);
  if (!stored.ok()) return stored.status();
  return ToProto(*stored);
}

absl::StatusOr<v1::Floor> AdminCore::GetFloor(const v1::GetFloorRequest& req) {
  auto f = store_->GetFloor(req.venue_id(), req.floor(), req.version());
  if (!f.ok()) return f.status();
  return ToProto(*f);
}

absl::StatusOr<v1::ListFloorsResponse> AdminCore::ListFloors(const v1::ListFloorsRequest& req) {
  auto floors = store_->ListFloors(req.venue_id(), req.version());
  if (!floors.ok()) return floors.status();
  v1::ListFloorsResponse out;
  for (const auto& f : *floors) {
    v1::Floor* p = out.add_floors();
    *p = ToProto(f);
    p->clear_geojson();  // listings stay small; GetFloor returns the GeoJSON
  }
  return out;
}

absl::StatusOr<v1::DeleteFloorResponse> AdminCore::DeleteFloor(const v1::DeleteFloorRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  if (auto st = store_->DeleteFloor(req.venue_id(), req.floor()); !st.ok()) return st;
  return v1::DeleteFloorResponse();
}

absl::StatusOr<v1::Landmark> AdminCore::PutLandmark(const v1::PutLandmarkRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  const v1::Landmark& in = req.landmark();
  auto floor = store_->GetFloor(in.venue_id(), in.floor(), 0);
  if (!floor.ok()) return floor.status();
  // The polygon must parse in the floor's frame.
  auto imported = mapstore::ImportFloorRecord(*floor, snapshot_options_.import);
  if (!imported.ok()) return imported.status();
  auto polygon = mapstore::ParsePolygonGeoJson(in.geojson(), imported->transform,
                                               snapshot_options_.import);
  if (!polygon.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("landmark '", in.id(), "' geojson: ", polygon.status().message()));
  }
  auto stored = store_->PutLandmark(FromProto(in, in.venue_id()));
  if (!stored.ok()) return stored.status();
  return in;
}

mapstore::LandmarkRecord AdminCore::FromProto(const v1::Landmark& in,
                                              const std::string& venue_id) {
  mapstore::LandmarkRecord r;
  r.venue_id = venue_id;
  r.id = in.id();
  r.floor = in.floor();
  r.kind = in.kind();
  r.geojson = in.geojson();
  r.name = in.name();
  r.connects_floors.assign(in.connects_floors().begin(), in.connects_floors().end());
  r.category = in.category();
  return r;
}

v1::Landmark AdminCore::ToProto(const mapstore::LandmarkRecord& r) {
  v1::Landmark l;
  l.set_venue_id(r.venue_id);
  l.set_id(r.id);
  l.set_floor(r.floor);
  l.set_kind(static_cast<v1::Landmark::Kind>(r.kind));
  l.set_geojson(r.geojson);
  l.set_name(r.name);
  for (const auto& f : r.connects_floors) l.add_connects_floors(f);
  l.set_category(r.category);
  return l;
}

absl::StatusOr<v1::ListLandmarksResponse> AdminCore::ListLandmarks(
    const v1::ListLandmarksRequest& req) {
  auto list = store_->ListLandmarks(req.venue_id(), req.floor(), req.version());
  if (!list.ok()) return list.status();
  v1::ListLandmarksResponse out;
  for (const auto& r : *list) *out.add_landmarks() = ToProto(r);
  return out;
}

absl::StatusOr<v1::DeleteLandmarkResponse> AdminCore::DeleteLandmark(
    const v1::DeleteLandmarkRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  if (auto st = store_->DeleteLandmark(req.venue_id(), req.landmark_id()); !st.ok()) return st;
  return v1::DeleteLandmarkResponse();
}

absl::StatusOr<v1::UploadSurveyResponse> AdminCore::UploadSurvey(
    const v1::SurveyHeader& header, const std::vector<v1::Fingerprint>& fingerprints) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  std::vector<mapstore::FingerprintRecord> records;
  records.reserve(fingerprints.size());
  int64_t dropped = 0;
  for (const v1::Fingerprint& fp : fingerprints) {
    mapstore::FingerprintRecord r;
    r.floor = fp.floor();
    r.x_m = fp.x_m();
    r.y_m = fp.y_m();
    r.sigma_m = fp.position_sigma_m();
    r.t_us = fp.wifi().t_us();
    engine::WifiScan scan;
    dropped += ToEngineScan(fp.wifi(), fp.beacons(), &scan);
    r.entries = std::move(scan.entries);
    if (r.entries.empty()) {
      ++dropped;
      continue;
    }
    records.push_back(std::move(r));
  }
  auto added = store_->AddFingerprints(header.venue_id(), header.device_model(), header.source(),
                                       records);
  if (!added.ok()) return added.status();
  v1::UploadSurveyResponse out;
  out.set_fingerprints(*added);
  out.set_dropped_entries(dropped);
  return out;
}

absl::StatusOr<v1::DeleteSurveyResponse> AdminCore::DeleteSurvey(
    const v1::DeleteSurveyRequest& req) {
  if (absl::Status st = Writable(); !st.ok()) return st;
  auto n = store_->DeleteFingerprints(req.venue_id(), req.floor());
  if (!n.ok()) return n.status();
  v1::DeleteSurveyResponse out;
  out.set_fingerprints(*n);
  return out;
}

absl::Status AdminCore::Writable() const {
  if (read_only_source_.empty()) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat(
      "this xinsd is a replica: it copies its maps from ", read_only_source_,
      " (--map-source); send MapAdmin writes there"));
}

void AdminCore::WarmSnapshot(const std::string& venue_id, int64_t version, const char* what) {
  if (snapshots_ == nullptr) return;
  if (auto snapshot = snapshots_->Get(venue_id, version); !snapshot.ok()) {
    Log(LogLevel::kWarning, what,
        {{"venue", venue_id}, {"version", std::to_string(version)},
         {"error", snapshot.status().ToString()}});
  }
}

absl::StatusOr<std::string> AdminCore::ExportVersion(const v1::ExportVersionRequest& req) {
  auto venue = store_->GetVenue(req.venue_id());
  if (!venue.ok()) return venue.status();
  const int64_t number = req.version() != 0 ? req.version() : venue->published_version;
  if (number <= 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("venue '", req.venue_id(), "' has no published version to export"));
  }
  auto versions = store_->ListVersions(req.venue_id());
  if (!versions.ok()) return versions.status();
  auto meta = std::find_if(versions->begin(), versions->end(),
                           [number](const mapstore::MapVersion& v) { return v.version == number; });
  if (meta == versions->end()) {
    return absl::NotFoundError(
        absl::StrCat("venue '", req.venue_id(), "' has no version ", number));
  }
  auto content = store_->LoadVersion(req.venue_id(), number);
  if (!content.ok()) return content.status();
  v1::VersionExport out;
  *out.mutable_venue() = ToProto(*venue);
  out.mutable_venue()->clear_active_sessions();
  *out.mutable_version() = ToProto(*meta);
  for (const auto& f : content->floors) *out.add_floors() = ToProto(f);
  for (const auto& l : content->landmarks) *out.add_landmarks() = ToProto(l);
  for (const auto& [kind, blob] : content->models) (*out.mutable_models())[kind] = blob;
  std::string encoded;
  if (!out.SerializeToString(&encoded)) {
    return absl::InternalError("cannot encode the version export (over 2 GiB?)");
  }
  return encoded;
}

absl::Status AdminCore::ImportVersion(const v1::VersionExport& in) {
  mapstore::Venue venue;
  venue.id = in.venue().id();
  venue.name = in.venue().name();
  venue.description = in.venue().description();
  venue.created_unix_ms = in.venue().created_unix_ms();
  mapstore::MapVersion version;
  version.venue_id = venue.id;
  version.version = in.version().version();
  version.created_unix_ms = in.version().created_unix_ms();
  version.note = in.version().note();
  version.floors = in.version().floors();
  version.fingerprints = in.version().fingerprints();
  mapstore::MapContent content;
  content.venue_id = venue.id;
  content.version = version.version;
  for (const v1::Floor& f : in.floors()) {
    mapstore::FloorRecord r;
    r.venue_id = venue.id;
    r.name = f.name();
    r.ordinal = f.ordinal().value();
    r.geojson = f.geojson();
    r.width_m = f.extent().width_m();
    r.height_m = f.extent().height_m();
    r.wall_segments = f.wall_segments();
    r.walkable_area_m2 = f.walkable_area_m2();
    r.fingerprints = f.fingerprints();
    content.floors.push_back(std::move(r));
  }
  for (const v1::Landmark& l : in.landmarks()) content.landmarks.push_back(FromProto(l, venue.id));
  content.models.insert(in.models().begin(), in.models().end());
  if (absl::Status st = store_->ImportVersion(venue, version, content); !st.ok()) return st;
  WarmSnapshot(venue.id, version.version, "imported version does not load");
  return absl::OkStatus();
}

absl::StatusOr<v1::ExportApiKeysResponse> AdminCore::ExportApiKeys(
    const v1::ExportApiKeysRequest&) {
  absl::StatusOr<std::vector<mapstore::ApiKeyRecord>> stored = store_->ListApiKeys("");
  if (!stored.ok()) return stored.status();
  v1::ExportApiKeysResponse out;
  for (const mapstore::ApiKeyRecord& k : *stored) {
    v1::ExportApiKeysResponse::Key* key = out.add_keys();
    *key->mutable_key() = ToProto(k);
    key->set_secret_sha256(k.secret_sha256);
  }
  return out;
}

absl::Status AdminCore::ImportApiKeys(const v1::ExportApiKeysResponse& in) {
  std::vector<mapstore::ApiKeyRecord> keys;
  for (const v1::ExportApiKeysResponse::Key& k : in.keys()) {
    mapstore::ApiKeyRecord r;
    r.id = k.key().id();
    r.venue_id = k.key().venue_id();
    r.name = k.key().name();
    r.secret_sha256 = k.secret_sha256();
    SetQuota(k.key().quota(), &r);
    r.created_unix_ms = k.key().created_unix_ms();
    r.revoked_unix_ms = k.key().revoked_unix_ms();
    keys.push_back(std::move(r));
  }
  if (absl::Status st = store_->ReplaceApiKeys(keys); !st.ok()) return st;
  return LoadApiKeys();
}

absl::Status AdminCore::RemoveVenue(const std::string& venue_id) {
  const int ended = sessions_->TerminateVenue(
      venue_id, absl::UnavailableError(absl::StrCat("venue '", venue_id, "' was deleted")));
  if (absl::Status st = store_->DeleteVenue(venue_id); !st.ok() && !absl::IsNotFound(st)) {
    return st;
  }
  if (snapshots_) snapshots_->Forget(venue_id);
  Log(LogLevel::kInfo, "venue deleted on the map source",
      {{"venue", venue_id}, {"ended_sessions", std::to_string(ended)}});
  return LoadApiKeys();
}

}  // namespace xins::server
