// The map content of xins::mapstore::Store: the draft (floors, landmarks,
// fingerprints), Publish and LoadVersion, and the per-device state. The file,
// schema, venues and ListVersions are in store.cc.
#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "sqlite_util.h"
#include "store_internal.h"
#include "xins/engine/map/landmarks.h"
#include "xins/engine/map/places.h"
#include "xins/mapstore/store.h"

namespace xins::mapstore {
namespace {

using internal::AbslView;
using internal::ReadVenueById;
using internal::Statement;
using internal::Transaction;
using internal::ValidateText;

constexpr int kMinLandmarkKind =
    static_cast<int>(engine::LandmarkKind::kUnspecified);
constexpr int kMaxLandmarkKind = static_cast<int>(engine::LandmarkKind::kOther);
constexpr size_t kMaxModelKindBytes = 64;

// Shows an untrusted identifier in a message: escaped and cut at 80 bytes.
std::string Shown(std::string_view s) {
  std::string shown = absl::CHexEscape(AbslView(s.substr(0, 80)));
  if (s.size() > 80) shown += "...";
  return shown;
}

bool IsIdChar(char c, bool allow_dot) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
         (c >= '0' && c <= '9') || c == '_' || c == '-' ||
         (allow_dot && c == '.');
}

absl::Status ValidateLandmarkId(std::string_view id) {
  bool ok = !id.empty() && id.size() <= kMaxLandmarkIdBytes;
  for (char c : id) ok = ok && IsIdChar(c, /*allow_dot=*/true);
  if (ok) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(
      "invalid landmark id '", Shown(id),
      "': a landmark id is 1 to 64 characters from [A-Za-z0-9_.-]"));
}

absl::Status ValidateDeviceKey(absl::string_view field, std::string_view value,
                               size_t max_bytes) {
  if (value.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " is empty; it must be 1 to ", max_bytes,
                     " bytes of UTF-8 text"));
  }
  return ValidateText(field, AbslView(value), max_bytes);
}

// INVALID_ARGUMENT for a negative version; 0 is the draft.
absl::Status ValidateVersionArg(int64_t version) {
  if (version >= 0) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("version ", version,
                   " is negative; pass 0 for the draft or a published "
                   "version (1, 2, ...)"));
}

std::string Where(int64_t version) {
  return version == 0 ? std::string("its draft")
                      : absl::StrCat("version ", version);
}

// OK if the venue exists and, for version > 0, has that published version.
absl::Status CheckVenueVersion(sqlite3* db, std::string_view venue_id,
                               int64_t version) {
  XINS_RETURN_IF_ERROR(ValidateVersionArg(version));
  XINS_RETURN_IF_ERROR(ReadVenueById(db, venue_id).status());
  if (version == 0) return absl::OkStatus();
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db,
                         "SELECT 1 FROM map_versions WHERE venue_id = ?1 AND "
                         "version = ?2"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(2, version));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  if (row) return absl::OkStatus();
  return absl::NotFoundError(
      absl::StrCat("venue '", AbslView(venue_id), "' has no published version ",
                   version, "; ListVersions shows which exist"));
}

absl::Status FloorNotFound(std::string_view venue_id, std::string_view floor,
                           int64_t version) {
  return absl::NotFoundError(
      absl::StrCat("venue '", AbslView(venue_id), "' has no floor '",
                   AbslView(floor), "' in ", Where(version),
                   "; ListFloors shows which exist (upload it with PutFloor)"));
}

// ---- Floors ---------------------------------------------------------------

constexpr char kDraftFloorSelect[] =
    "SELECT venue_id, name, ordinal, geojson, width_m, height_m, "
    "wall_segments, walkable_area_m2, updated_unix_ms, "
    "(SELECT count(*) FROM fingerprints f WHERE f.venue_id = floors.venue_id "
    "AND f.floor = floors.name) "
    "FROM floors WHERE venue_id = ?1 AND (?2 = '' OR name = ?2) "
    "ORDER BY ordinal, name";
constexpr char kVersionFloorSelect[] =
    "SELECT venue_id, name, ordinal, geojson, width_m, height_m, "
    "wall_segments, walkable_area_m2, updated_unix_ms, fingerprints "
    "FROM version_floors WHERE venue_id = ?1 AND (?2 = '' OR name = ?2) "
    "AND version = ?3 ORDER BY ordinal, name";

// The floors of the draft (version 0) or of a version; `name` "" = all. The
// caller has checked the venue and version.
absl::StatusOr<std::vector<FloorRecord>> ReadFloors(sqlite3* db,
                                                    std::string_view venue_id,
                                                    int64_t version,
                                                    std::string_view name) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(
          db, version == 0 ? kDraftFloorSelect : kVersionFloorSelect));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, AbslView(name)));
  if (version != 0) XINS_RETURN_IF_ERROR(stmt.BindInt64(3, version));
  std::vector<FloorRecord> floors;
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
    if (!row) break;
    FloorRecord floor;
    floor.venue_id = stmt.ColumnText(0);
    floor.name = stmt.ColumnText(1);
    floor.ordinal = static_cast<int>(stmt.ColumnInt64(2));
    floor.geojson = stmt.ColumnText(3);
    floor.width_m = stmt.ColumnDouble(4);
    floor.height_m = stmt.ColumnDouble(5);
    floor.wall_segments = stmt.ColumnInt64(6);
    floor.walkable_area_m2 = stmt.ColumnDouble(7);
    floor.updated_unix_ms = stmt.ColumnInt64(8);
    floor.fingerprints = stmt.ColumnInt64(9);
    floors.push_back(std::move(floor));
  }
  return floors;
}

// True if the draft (version 0) or the version has the floor.
absl::StatusOr<bool> HasFloor(sqlite3* db, std::string_view venue_id,
                              int64_t version, std::string_view name) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(
          db, version == 0
                  ? "SELECT 1 FROM floors WHERE venue_id = ?1 AND name = ?2"
                  : "SELECT 1 FROM version_floors WHERE venue_id = ?1 AND "
                    "name = ?2 AND version = ?3"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, AbslView(name)));
  if (version != 0) XINS_RETURN_IF_ERROR(stmt.BindInt64(3, version));
  return stmt.Step();
}

absl::Status ValidateFloorRecord(const FloorRecord& floor) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(floor.venue_id));
  XINS_RETURN_IF_ERROR(ValidateFloorName(floor.name));
  const std::string field = absl::StrCat("floor '", floor.name, "': geojson");
  if (floor.geojson.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " is empty; upload the floor's GeoJSON plan"));
  }
  XINS_RETURN_IF_ERROR(
      ValidateText(field, floor.geojson, kMaxFloorGeojsonBytes));
  auto check = [&](const char* name, double value) -> absl::Status {
    if (std::isfinite(value) && value >= 0) return absl::OkStatus();
    return absl::InvalidArgumentError(
        absl::StrCat("floor '", floor.name, "': ", name, " is ", value,
                     "; it must be a finite number >= 0"));
  };
  XINS_RETURN_IF_ERROR(check("width_m", floor.width_m));
  XINS_RETURN_IF_ERROR(check("height_m", floor.height_m));
  XINS_RETURN_IF_ERROR(check("walkable_area_m2", floor.walkable_area_m2));
  if (floor.wall_segments < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("floor '", floor.name, "': wall_segments is ",
                     floor.wall_segments, "; it must be >= 0"));
  }
  return absl::OkStatus();
}

// ---- Landmarks ------------------------------------------------------------

std::vector<std::string> SplitConnects(const std::string& connects) {
  return absl::StrSplit(connects, ',', absl::SkipEmpty());
}

absl::StatusOr<std::vector<LandmarkRecord>> ReadLandmarks(
    sqlite3* db, std::string_view venue_id, int64_t version,
    std::string_view floor) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(
          db, version == 0
                  ? "SELECT venue_id, id, floor, kind, geojson, name, connects, category "
                    "FROM landmarks WHERE venue_id = ?1 AND "
                    "(?2 = '' OR floor = ?2) ORDER BY floor, id"
                  : "SELECT venue_id, id, floor, kind, geojson, name, connects, category "
                    "FROM version_landmarks WHERE venue_id = ?1 AND "
                    "(?2 = '' OR floor = ?2) AND version = ?3 "
                    "ORDER BY floor, id"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, AbslView(floor)));
  if (version != 0) XINS_RETURN_IF_ERROR(stmt.BindInt64(3, version));
  std::vector<LandmarkRecord> landmarks;
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
    if (!row) break;
    LandmarkRecord landmark;
    landmark.venue_id = stmt.ColumnText(0);
    landmark.id = stmt.ColumnText(1);
    landmark.floor = stmt.ColumnText(2);
    landmark.kind = static_cast<int>(stmt.ColumnInt64(3));
    landmark.geojson = stmt.ColumnText(4);
    landmark.name = stmt.ColumnText(5);
    landmark.connects_floors = SplitConnects(stmt.ColumnText(6));
    landmark.category = stmt.ColumnText(7);
    landmarks.push_back(std::move(landmark));
  }
  return landmarks;
}

absl::Status ValidateLandmarkRecord(const LandmarkRecord& landmark) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(landmark.venue_id));
  XINS_RETURN_IF_ERROR(ValidateLandmarkId(landmark.id));
  XINS_RETURN_IF_ERROR(ValidateFloorName(landmark.floor));
  const std::string prefix = absl::StrCat("landmark '", landmark.id, "': ");
  if (landmark.kind < kMinLandmarkKind || landmark.kind > kMaxLandmarkKind) {
    return absl::InvalidArgumentError(absl::StrCat(
        prefix, "kind ", landmark.kind, " is unknown; it must be ",
        kMinLandmarkKind, " to ", kMaxLandmarkKind,
        " (xins.v1.Landmark.Kind: unspecified, aisle_junction, door, stairs, "
        "elevator, escalator, other)"));
  }
  if (landmark.geojson.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(prefix, "geojson is empty; send the landmark's polygon"));
  }
  XINS_RETURN_IF_ERROR(ValidateText(absl::StrCat(prefix, "geojson"),
                                    landmark.geojson,
                                    kMaxLandmarkGeojsonBytes));
  XINS_RETURN_IF_ERROR(ValidateText(absl::StrCat(prefix, "name"), landmark.name,
                                    kMaxLandmarkNameBytes));
  if (landmark.connects_floors.size() > kMaxLandmarkConnects) {
    return absl::InvalidArgumentError(
        absl::StrCat(prefix, "connects ", landmark.connects_floors.size(),
                     " floors; the limit is ", kMaxLandmarkConnects));
  }
  for (const std::string& floor : landmark.connects_floors) {
    absl::Status status = ValidateFloorName(floor);
    if (!status.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, "connects_floors: ", status.message()));
    }
  }
  if (std::string c; !landmark.category.empty() &&
                     (!engine::NormalizeCategory(landmark.category, &c) || c != landmark.category)) {
    return absl::InvalidArgumentError(absl::StrCat(
        prefix, "category '", Shown(landmark.category),
        "' is not a lower-case word of 1 to 64 letters, digits, '_' or '-' (e.g. toilet)"));
  }
  return absl::OkStatus();
}

// A floor's columns from name to walkable_area_m2 (name, ordinal, geojson, width_m, height_m,
// wall_segments, walkable_area_m2), bound from parameter `first` on: the draft's floors and
// a version's share them.
absl::Status BindFloorColumns(Statement& stmt, int first, const FloorRecord& f) {
  XINS_RETURN_IF_ERROR(stmt.BindText(first, f.name));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(first + 1, f.ordinal));
  XINS_RETURN_IF_ERROR(stmt.BindText(first + 2, f.geojson));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(first + 3, f.width_m));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(first + 4, f.height_m));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(first + 5, f.wall_segments));
  return stmt.BindDouble(first + 6, f.walkable_area_m2);
}

// A landmark's columns (id, floor, kind, geojson, name, connects, category), bound from
// parameter `first` on: the draft's landmarks and a version's share them.
absl::Status BindLandmarkColumns(Statement& stmt, int first, const LandmarkRecord& l) {
  XINS_RETURN_IF_ERROR(stmt.BindText(first, l.id));
  XINS_RETURN_IF_ERROR(stmt.BindText(first + 1, l.floor));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(first + 2, l.kind));
  XINS_RETURN_IF_ERROR(stmt.BindText(first + 3, l.geojson));
  XINS_RETURN_IF_ERROR(stmt.BindText(first + 4, l.name));
  XINS_RETURN_IF_ERROR(stmt.BindText(first + 5, absl::StrJoin(l.connects_floors, ",")));
  return stmt.BindText(first + 6, l.category);
}

// ---- Fingerprints ---------------------------------------------------------

void PutLe(uint64_t value, int bytes, std::string* out) {
  for (int i = 0; i < bytes; ++i) {
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  }
}

uint64_t GetLe(const char* p, int bytes) {
  uint64_t value = 0;
  for (int i = 0; i < bytes; ++i) {
    value |= uint64_t{static_cast<unsigned char>(p[i])} << (8 * i);
  }
  return value;
}

std::string EncodeEntries(const std::vector<engine::WifiEntry>& entries) {
  std::string blob;
  blob.reserve(1 + kFingerprintEntryBytes * entries.size());
  blob.push_back(static_cast<char>(kFingerprintEntriesFormat));
  for (const engine::WifiEntry& entry : entries) {
    uint32_t rssi_bits;
    static_assert(sizeof(rssi_bits) == sizeof(entry.rssi_dbm));
    std::memcpy(&rssi_bits, &entry.rssi_dbm, sizeof(rssi_bits));
    PutLe(entry.id, 8, &blob);
    PutLe(rssi_bits, 4, &blob);
    PutLe(static_cast<uint32_t>(entry.frequency_mhz), 4, &blob);
    PutLe(static_cast<uint32_t>(entry.age_ms), 4, &blob);
  }
  return blob;
}

absl::StatusOr<std::vector<engine::WifiEntry>> DecodeEntries(
    const std::string& blob, int64_t row_id, std::string_view venue_id) {
  auto corrupt = [&](absl::string_view why) {
    return absl::DataLossError(absl::StrCat(
        "fingerprint row ", row_id, " of venue '", AbslView(venue_id),
        "' has a corrupt entries blob (", why,
        "); delete that floor's fingerprints (DeleteFingerprints) and upload "
        "them again"));
  };
  if (blob.empty()) return corrupt("it is empty, without its format byte");
  if (static_cast<uint8_t>(blob[0]) != kFingerprintEntriesFormat) {
    return corrupt(absl::StrCat(
        "format byte ", static_cast<int>(static_cast<uint8_t>(blob[0])),
        ", expected ", static_cast<int>(kFingerprintEntriesFormat)));
  }
  if ((blob.size() - 1) % kFingerprintEntryBytes != 0) {
    return corrupt(absl::StrCat(blob.size(), " bytes is not 1 + ",
                                kFingerprintEntryBytes, " per entry"));
  }
  const size_t n = (blob.size() - 1) / kFingerprintEntryBytes;
  std::vector<engine::WifiEntry> entries(n);
  for (size_t i = 0; i < n; ++i) {
    const char* p = blob.data() + 1 + i * kFingerprintEntryBytes;
    engine::WifiEntry& entry = entries[i];
    entry.id = GetLe(p, 8);
    uint32_t rssi_bits = static_cast<uint32_t>(GetLe(p + 8, 4));
    std::memcpy(&entry.rssi_dbm, &rssi_bits, sizeof(rssi_bits));
    entry.frequency_mhz = static_cast<int32_t>(GetLe(p + 12, 4));
    entry.age_ms = static_cast<int32_t>(GetLe(p + 16, 4));
    if (!std::isfinite(entry.rssi_dbm)) {
      return corrupt(absl::StrCat("entry ", i, " has a non-finite RSSI"));
    }
  }
  return entries;
}

// Checks what can be checked without the database. `index` names the record.
absl::Status ValidateFingerprint(const FingerprintRecord& fp, size_t index) {
  const std::string prefix = absl::StrCat("fingerprint #", index, " (floor '",
                                          Shown(fp.floor), "'): ");
  absl::Status name = ValidateFloorName(fp.floor);
  if (!name.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, name.message()));
  }
  if (!std::isfinite(fp.x_m) || !std::isfinite(fp.y_m)) {
    return absl::InvalidArgumentError(absl::StrCat(
        prefix, "position (", fp.x_m, ", ", fp.y_m,
        ") is not finite; positions are meters in the floor frame"));
  }
  if (!std::isfinite(fp.sigma_m) || fp.sigma_m < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        prefix, "sigma_m is ", fp.sigma_m, "; it must be finite and >= 0"));
  }
  if (fp.entries.size() > kMaxEntriesPerFingerprint) {
    return absl::InvalidArgumentError(
        absl::StrCat(prefix, fp.entries.size(), " entries; the limit is ",
                     kMaxEntriesPerFingerprint, " per fingerprint"));
  }
  for (size_t i = 0; i < fp.entries.size(); ++i) {
    const engine::WifiEntry& entry = fp.entries[i];
    if (!std::isfinite(entry.rssi_dbm) || entry.frequency_mhz < 0 ||
        entry.age_ms < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, "entry ", i, " (", engine::FormatMac(entry.id),
                       ") has rssi ", entry.rssi_dbm, " dBm, frequency ",
                       entry.frequency_mhz, " MHz, age ", entry.age_ms,
                       " ms; the RSSI must be finite, frequency and age >= 0"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<FingerprintRecord>> ReadDraftFingerprints(
    sqlite3* db, std::string_view venue_id) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db,
                         "SELECT id, floor, x_m, y_m, sigma_m, t_us, entries "
                         "FROM fingerprints WHERE venue_id = ?1 ORDER BY id"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  std::vector<FingerprintRecord> fingerprints;
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
    if (!row) break;
    FingerprintRecord fp;
    fp.floor = stmt.ColumnText(1);
    fp.x_m = stmt.ColumnDouble(2);
    fp.y_m = stmt.ColumnDouble(3);
    fp.sigma_m = stmt.ColumnDouble(4);
    fp.t_us = stmt.ColumnInt64(5);
    XINS_ASSIGN_OR_RETURN(
        fp.entries,
        DecodeEntries(stmt.ColumnBlob(6), stmt.ColumnInt64(0), venue_id));
    fingerprints.push_back(std::move(fp));
  }
  return fingerprints;
}

// ---- Models ---------------------------------------------------------------

absl::StatusOr<std::map<std::string, std::string>> ReadModels(
    sqlite3* db, std::string_view venue_id, int64_t version) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db,
                         "SELECT kind, blob FROM version_models WHERE "
                         "venue_id = ?1 AND version = ?2 ORDER BY kind"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(2, version));
  std::map<std::string, std::string> models;
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
    if (!row) break;
    models.emplace(stmt.ColumnText(0), stmt.ColumnBlob(1));
  }
  return models;
}

bool IsValidModelKind(const std::string& kind) {
  if (kind.empty() || kind.size() > kMaxModelKindBytes) return false;
  for (char c : kind) {
    if (!IsIdChar(c, /*allow_dot=*/true)) return false;
  }
  return true;
}

// ---- Device state ---------------------------------------------------------

// The fit and the sets (the device id is the caller's, validated before the read).
absl::Status ValidateCalibration(const DeviceCalibration& c) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(c.fit.bias[i]) || !std::isfinite(c.fit.scale[i]) ||
        c.fit.scale[i] <= 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "calibration of device '", c.device_id, "': axis ", i, " has bias ",
          c.fit.bias[i], " and scale ", c.fit.scale[i],
          "; the bias must be finite and the scale finite and > 0"));
    }
  }
  if (c.static_sets < 0 || !std::isfinite(c.residual) || c.residual < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("calibration of device '", c.device_id, "': static_sets ",
                     c.static_sets, " and residual ", c.residual,
                     " must both be >= 0 (and the residual finite)"));
  }
  if (c.sets.size() > kMaxCalibrationSets) {
    return absl::InvalidArgumentError(
        absl::StrCat("calibration of device '", c.device_id, "': ", c.sets.size(),
                     " quasi-static sets; at most ", kMaxCalibrationSets, " are kept"));
  }
  for (size_t i = 0; i < c.sets.size(); ++i) {
    const engine::CalibrationSet& set = c.sets[i];
    if (!set.mean.allFinite() || !set.stddev.allFinite() || set.num_samples < 1 ||
        set.end_us < set.start_us) {
      return absl::InvalidArgumentError(absl::StrCat(
          "calibration of device '", c.device_id, "': set ", i,
          " needs a finite mean and spread, num_samples >= 1 and start_us <= end_us"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateDeviceModelState(const DeviceModelState& m) {
  XINS_RETURN_IF_ERROR(
      ValidateDeviceKey("device model", m.model, kMaxDeviceModelBytes));
  if (!std::isfinite(m.rssi_offset_db) || !std::isfinite(m.weight) ||
      m.weight < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "device model '", m.model, "': rssi_offset_db ", m.rssi_offset_db,
        " and weight ", m.weight, " must be finite, and the weight >= 0"));
  }
  return absl::OkStatus();
}

absl::Status ValidateDeviceWalkerState(const DeviceWalkerState& w) {
  XINS_RETURN_IF_ERROR(ValidateDeviceKey("device_id", w.device_id, kMaxDeviceIdBytes));
  if (!w.ValuesInRange()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "device '", w.device_id, "': step_scale ", w.step_scale, " must be in [",
        DeviceWalkerState::kMinStepScale, ", ", DeviceWalkerState::kMaxStepScale,
        "] and steps ", w.steps, " finite and >= 0"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateFloorName(std::string_view name) {
  bool ok = !name.empty() && name.size() <= kMaxFloorNameBytes;
  for (char c : name) ok = ok && IsIdChar(c, /*allow_dot=*/false);
  if (ok) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(
      "invalid floor name '", Shown(name),
      "': a floor name is 1 to 32 characters from [A-Za-z0-9_-] (e.g. F1, "
      "B1)"));
}

// ---- Floors ---------------------------------------------------------------

absl::StatusOr<FloorRecord> Store::PutFloor(const FloorRecord& floor) {
  XINS_RETURN_IF_ERROR(ValidateFloorRecord(floor));
  const int64_t now = NowUnixMs();
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_RETURN_IF_ERROR(ReadVenueById(db_, floor.venue_id).status());
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(
          db_,
          "INSERT INTO floors(venue_id, name, ordinal, geojson, width_m, "
          "height_m, wall_segments, walkable_area_m2, updated_unix_ms) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9) "
          "ON CONFLICT(venue_id, name) DO UPDATE SET "
          "ordinal = excluded.ordinal, geojson = excluded.geojson, "
          "width_m = excluded.width_m, height_m = excluded.height_m, "
          "wall_segments = excluded.wall_segments, "
          "walkable_area_m2 = excluded.walkable_area_m2, "
          "updated_unix_ms = excluded.updated_unix_ms"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, floor.venue_id));
  XINS_RETURN_IF_ERROR(BindFloorColumns(stmt, 2, floor));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(9, now));
  XINS_RETURN_IF_ERROR(stmt.Run());
  XINS_ASSIGN_OR_RETURN(std::vector<FloorRecord> stored,
                        ReadFloors(db_, floor.venue_id, 0, floor.name));
  if (stored.size() != 1) {
    return absl::InternalError("a floor just written could not be read back");
  }
  XINS_RETURN_IF_ERROR(transaction->Commit());
  return std::move(stored[0]);
}

absl::StatusOr<FloorRecord> Store::GetFloor(std::string_view venue_id,
                                            std::string_view floor,
                                            int64_t version) const {
  XINS_RETURN_IF_ERROR(ValidateFloorName(floor));
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> snapshot,
                        Transaction::BeginRead(read_db_));
  XINS_RETURN_IF_ERROR(CheckVenueVersion(read_db_, venue_id, version));
  XINS_ASSIGN_OR_RETURN(std::vector<FloorRecord> floors,
                        ReadFloors(read_db_, venue_id, version, floor));
  if (floors.empty()) return FloorNotFound(venue_id, floor, version);
  return std::move(floors[0]);
}

absl::StatusOr<std::vector<FloorRecord>> Store::ListFloors(
    std::string_view venue_id, int64_t version) const {
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> snapshot,
                        Transaction::BeginRead(read_db_));
  XINS_RETURN_IF_ERROR(CheckVenueVersion(read_db_, venue_id, version));
  return ReadFloors(read_db_, venue_id, version, "");
}

absl::Status Store::DeleteFloor(std::string_view venue_id,
                                std::string_view floor) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(venue_id));
  XINS_RETURN_IF_ERROR(ValidateFloorName(floor));
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_RETURN_IF_ERROR(ReadVenueById(db_, venue_id).status());
  bool deleted = false;
  for (const char* sql :
       {"DELETE FROM floors WHERE venue_id = ?1 AND name = ?2",
        "DELETE FROM landmarks WHERE venue_id = ?1 AND floor = ?2",
        "DELETE FROM fingerprints WHERE venue_id = ?1 AND floor = ?2"}) {
    XINS_ASSIGN_OR_RETURN(Statement stmt, Statement::Prepare(db_, sql));
    XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
    XINS_RETURN_IF_ERROR(stmt.BindText(2, AbslView(floor)));
    XINS_RETURN_IF_ERROR(stmt.Run());
    if (!deleted) {
      // The first statement deletes the floor itself.
      if (sqlite3_changes(db_) == 0) return FloorNotFound(venue_id, floor, 0);
      deleted = true;
    }
  }
  return transaction->Commit();
}

// ---- Landmarks ------------------------------------------------------------

absl::StatusOr<LandmarkRecord> Store::PutLandmark(
    const LandmarkRecord& landmark) {
  XINS_RETURN_IF_ERROR(ValidateLandmarkRecord(landmark));
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_RETURN_IF_ERROR(ReadVenueById(db_, landmark.venue_id).status());
  XINS_ASSIGN_OR_RETURN(bool has_floor,
                        HasFloor(db_, landmark.venue_id, 0, landmark.floor));
  if (!has_floor) return FloorNotFound(landmark.venue_id, landmark.floor, 0);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_,
                         "INSERT OR REPLACE INTO landmarks(venue_id, id, "
                         "floor, kind, geojson, name, connects, category) "
                         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, landmark.venue_id));
  XINS_RETURN_IF_ERROR(BindLandmarkColumns(stmt, 2, landmark));
  XINS_RETURN_IF_ERROR(stmt.Run());
  XINS_RETURN_IF_ERROR(transaction->Commit());
  return landmark;
}

absl::StatusOr<std::vector<LandmarkRecord>> Store::ListLandmarks(
    std::string_view venue_id, std::string_view floor, int64_t version) const {
  if (!floor.empty()) XINS_RETURN_IF_ERROR(ValidateFloorName(floor));
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> snapshot,
                        Transaction::BeginRead(read_db_));
  XINS_RETURN_IF_ERROR(CheckVenueVersion(read_db_, venue_id, version));
  if (!floor.empty()) {
    XINS_ASSIGN_OR_RETURN(bool has_floor,
                          HasFloor(read_db_, venue_id, version, floor));
    if (!has_floor) return FloorNotFound(venue_id, floor, version);
  }
  return ReadLandmarks(read_db_, venue_id, version, floor);
}

absl::Status Store::DeleteLandmark(std::string_view venue_id,
                                   std::string_view landmark_id) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(venue_id));
  XINS_RETURN_IF_ERROR(ValidateLandmarkId(landmark_id));
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_RETURN_IF_ERROR(ReadVenueById(db_, venue_id).status());
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(
          db_, "DELETE FROM landmarks WHERE venue_id = ?1 AND id = ?2"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, AbslView(landmark_id)));
  XINS_RETURN_IF_ERROR(stmt.Run());
  if (sqlite3_changes(db_) == 0) {
    return absl::NotFoundError(
        absl::StrCat("venue '", AbslView(venue_id), "' has no landmark '",
                     AbslView(landmark_id),
                     "' in its draft; ListLandmarks shows which exist"));
  }
  return transaction->Commit();
}

// ---- Fingerprints ---------------------------------------------------------

absl::StatusOr<int64_t> Store::AddFingerprints(
    std::string_view venue_id, std::string_view device_model,
    std::string_view source,
    const std::vector<FingerprintRecord>& fingerprints) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(venue_id));
  XINS_RETURN_IF_ERROR(ValidateText("device model", AbslView(device_model),
                                    kMaxDeviceModelBytes));
  XINS_RETURN_IF_ERROR(ValidateText("fingerprint source", AbslView(source),
                                    kMaxFingerprintSourceBytes));
  if (fingerprints.size() > kMaxFingerprintsPerCall) {
    return absl::InvalidArgumentError(absl::StrCat(
        fingerprints.size(), " fingerprints in one call; the limit is ",
        kMaxFingerprintsPerCall, ": send them in several calls"));
  }
  for (size_t i = 0; i < fingerprints.size(); ++i) {
    XINS_RETURN_IF_ERROR(ValidateFingerprint(fingerprints[i], i));
  }

  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_RETURN_IF_ERROR(ReadVenueById(db_, venue_id).status());
  XINS_ASSIGN_OR_RETURN(std::vector<FloorRecord> floors,
                        ReadFloors(db_, venue_id, 0, ""));
  std::map<std::string, const FloorRecord*, std::less<>> by_name;
  for (const FloorRecord& floor : floors) by_name[floor.name] = &floor;
  // Check every record against the draft before writing any.
  for (size_t i = 0; i < fingerprints.size(); ++i) {
    const FingerprintRecord& fp = fingerprints[i];
    auto it = by_name.find(fp.floor);
    if (it == by_name.end()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "fingerprint #", i, ": venue '", AbslView(venue_id),
          "' has no floor '", fp.floor,
          "' in its draft; upload the floor plan (PutFloor) first. Nothing "
          "was added"));
    }
    const FloorRecord& floor = *it->second;
    const double tol = kFingerprintOffFloorToleranceM;
    bool off = (floor.width_m > 0 &&
                (fp.x_m < -tol || fp.x_m > floor.width_m + tol)) ||
               (floor.height_m > 0 &&
                (fp.y_m < -tol || fp.y_m > floor.height_m + tol));
    if (off) {
      return absl::InvalidArgumentError(absl::StrCat(
          "fingerprint #", i, " (floor '", fp.floor, "'): position (", fp.x_m,
          ", ", fp.y_m, ") is off the floor, whose extent is [0, ",
          floor.width_m, "] x [0, ", floor.height_m, "] m (tolerance ", tol,
          " m); check the survey's coordinates. Nothing was added"));
    }
  }
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_,
                         "INSERT INTO fingerprints(venue_id, floor, x_m, y_m, "
                         "sigma_m, t_us, device_model, source, entries) "
                         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)"));
  for (const FingerprintRecord& fp : fingerprints) {
    stmt.Reset();
    XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
    XINS_RETURN_IF_ERROR(stmt.BindText(2, fp.floor));
    XINS_RETURN_IF_ERROR(stmt.BindDouble(3, fp.x_m));
    XINS_RETURN_IF_ERROR(stmt.BindDouble(4, fp.y_m));
    XINS_RETURN_IF_ERROR(stmt.BindDouble(5, fp.sigma_m));
    XINS_RETURN_IF_ERROR(stmt.BindInt64(6, fp.t_us));
    XINS_RETURN_IF_ERROR(stmt.BindText(7, AbslView(device_model)));
    XINS_RETURN_IF_ERROR(stmt.BindText(8, AbslView(source)));
    XINS_RETURN_IF_ERROR(stmt.BindBlob(9, EncodeEntries(fp.entries)));
    XINS_RETURN_IF_ERROR(stmt.Run());
  }
  XINS_RETURN_IF_ERROR(transaction->Commit());
  return static_cast<int64_t>(fingerprints.size());
}

absl::StatusOr<int64_t> Store::DeleteFingerprints(std::string_view venue_id,
                                                  std::string_view floor) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(venue_id));
  if (!floor.empty()) XINS_RETURN_IF_ERROR(ValidateFloorName(floor));
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_RETURN_IF_ERROR(ReadVenueById(db_, venue_id).status());
  if (!floor.empty()) {
    XINS_ASSIGN_OR_RETURN(bool has_floor, HasFloor(db_, venue_id, 0, floor));
    if (!has_floor) return FloorNotFound(venue_id, floor, 0);
  }
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_,
                         "DELETE FROM fingerprints WHERE venue_id = ?1 AND "
                         "(?2 = '' OR floor = ?2)"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, AbslView(floor)));
  XINS_RETURN_IF_ERROR(stmt.Run());
  const int64_t deleted = sqlite3_changes64(db_);
  XINS_RETURN_IF_ERROR(transaction->Commit());
  return deleted;
}

// ---- Versions -------------------------------------------------------------

namespace {

// Publish's models (the heat maps): `build` on the draft with its fingerprints read into it;
// an error leaves everything as it was.
absl::StatusOr<std::map<std::string, std::string>> BuildVersionModels(
    sqlite3* db, std::string_view venue_id, const Venue& venue, const ModelBuilder& build,
    MapContent* draft_out) {
  MapContent& draft = *draft_out;
  if (draft.floors.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "venue '", AbslView(venue_id),
        "' has no floors in its draft, so there is nothing to publish; "
        "upload its floor plans (PutFloor) first"));
  }
  XINS_ASSIGN_OR_RETURN(draft.fingerprints,
                        ReadDraftFingerprints(db, venue_id));
  absl::StatusOr<std::map<std::string, std::string>> built = build(draft);
  if (!built.ok()) {
    return absl::Status(
        built.status().code(),
        absl::StrCat("building the map models of venue '", AbslView(venue_id),
                     "' failed, so nothing was published (version ",
                     venue.published_version,
                     " keeps serving and the draft is unchanged): ",
                     built.status().message()));
  }
  for (const auto& [kind, blob] : *built) {
    if (!IsValidModelKind(kind)) {
      return absl::InternalError(absl::StrCat(
          "the model builder returned an invalid model kind '", Shown(kind),
          "' (1 to 64 characters from [A-Za-z0-9_.-]); nothing was "
          "published"));
    }
  }
  return built;
}

// A version's map_versions row; within the caller's transaction.
absl::Status InsertVersionRow(sqlite3* db, const MapVersion& version) {
  XINS_ASSIGN_OR_RETURN(
      Statement insert,
      Statement::Prepare(db,
                         "INSERT INTO map_versions(venue_id, version, "
                         "created_unix_ms, note, floors, fingerprints) "
                         "VALUES (?1, ?2, ?3, ?4, ?5, ?6)"));
  XINS_RETURN_IF_ERROR(insert.BindText(1, version.venue_id));
  XINS_RETURN_IF_ERROR(insert.BindInt64(2, version.version));
  XINS_RETURN_IF_ERROR(insert.BindInt64(3, version.created_unix_ms));
  XINS_RETURN_IF_ERROR(insert.BindText(4, version.note));
  XINS_RETURN_IF_ERROR(insert.BindInt64(5, version.floors));
  XINS_RETURN_IF_ERROR(insert.BindInt64(6, version.fingerprints));
  return insert.Run();
}

// A version's models, and the venue's published version raised to it (never lowered: an
// imported older version leaves the newer one published); within the caller's transaction.
absl::Status InsertModelsAndPublish(sqlite3* db, const MapVersion& version,
                                    const std::map<std::string, std::string>& models,
                                    int64_t now) {
  XINS_ASSIGN_OR_RETURN(
      Statement model,
      Statement::Prepare(db,
                         "INSERT INTO version_models(venue_id, version, kind, "
                         "blob) VALUES (?1, ?2, ?3, ?4)"));
  for (const auto& [kind, blob] : models) {
    model.Reset();
    XINS_RETURN_IF_ERROR(model.BindText(1, version.venue_id));
    XINS_RETURN_IF_ERROR(model.BindInt64(2, version.version));
    XINS_RETURN_IF_ERROR(model.BindText(3, kind));
    XINS_RETURN_IF_ERROR(model.BindBlob(4, blob));
    XINS_RETURN_IF_ERROR(model.Run());
  }
  XINS_ASSIGN_OR_RETURN(
      Statement update,
      Statement::Prepare(
          db,
          "UPDATE venues SET published_version = max(published_version, ?2), "
          "updated_unix_ms = max(?3, created_unix_ms) WHERE id = ?1"));
  XINS_RETURN_IF_ERROR(update.BindText(1, version.venue_id));
  XINS_RETURN_IF_ERROR(update.BindInt64(2, version.version));
  XINS_RETURN_IF_ERROR(update.BindInt64(3, now));
  return update.Run();
}

// Publish's rows: the version, its copies of the draft's floors and landmarks, its models, and
// the venue's published version; within the caller's transaction.
absl::Status InsertVersion(sqlite3* db, const MapVersion& version,
                           const std::map<std::string, std::string>& models, int64_t now) {
  XINS_RETURN_IF_ERROR(InsertVersionRow(db, version));
  for (const char* sql : {
           "INSERT INTO version_floors(venue_id, version, name, ordinal, "
           "geojson, width_m, height_m, wall_segments, walkable_area_m2, "
           "updated_unix_ms, fingerprints) "
           "SELECT venue_id, ?2, name, ordinal, geojson, width_m, height_m, "
           "wall_segments, walkable_area_m2, updated_unix_ms, "
           "(SELECT count(*) FROM fingerprints f WHERE f.venue_id = "
           "floors.venue_id AND f.floor = floors.name) "
           "FROM floors WHERE venue_id = ?1",
           "INSERT INTO version_landmarks(venue_id, version, id, floor, kind, "
           "geojson, name, connects, category) "
           "SELECT venue_id, ?2, id, floor, kind, geojson, name, connects, category "
           "FROM landmarks WHERE venue_id = ?1",
       }) {
    XINS_ASSIGN_OR_RETURN(Statement copy, Statement::Prepare(db, sql));
    XINS_RETURN_IF_ERROR(copy.BindText(1, version.venue_id));
    XINS_RETURN_IF_ERROR(copy.BindInt64(2, version.version));
    XINS_RETURN_IF_ERROR(copy.Run());
  }
  return InsertModelsAndPublish(db, version, models, now);
}

// ImportVersion's floor and landmark rows, from the records; within the caller's transaction.
absl::Status InsertVersionRecords(sqlite3* db, const MapVersion& version,
                                  const MapContent& content) {
  XINS_ASSIGN_OR_RETURN(
      Statement floor,
      Statement::Prepare(db,
                         "INSERT INTO version_floors(venue_id, version, name, ordinal, "
                         "geojson, width_m, height_m, wall_segments, walkable_area_m2, "
                         "updated_unix_ms, fingerprints) "
                         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)"));
  for (const FloorRecord& f : content.floors) {
    floor.Reset();
    XINS_RETURN_IF_ERROR(floor.BindText(1, version.venue_id));
    XINS_RETURN_IF_ERROR(floor.BindInt64(2, version.version));
    XINS_RETURN_IF_ERROR(BindFloorColumns(floor, 3, f));
    XINS_RETURN_IF_ERROR(floor.BindInt64(10, f.updated_unix_ms));
    XINS_RETURN_IF_ERROR(floor.BindInt64(11, f.fingerprints));
    XINS_RETURN_IF_ERROR(floor.Run());
  }
  XINS_ASSIGN_OR_RETURN(
      Statement landmark,
      Statement::Prepare(db,
                         "INSERT INTO version_landmarks(venue_id, version, id, floor, kind, "
                         "geojson, name, connects, category) "
                         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)"));
  for (const LandmarkRecord& l : content.landmarks) {
    landmark.Reset();
    XINS_RETURN_IF_ERROR(landmark.BindText(1, version.venue_id));
    XINS_RETURN_IF_ERROR(landmark.BindInt64(2, version.version));
    XINS_RETURN_IF_ERROR(BindLandmarkColumns(landmark, 3, l));
    XINS_RETURN_IF_ERROR(landmark.Run());
  }
  return absl::OkStatus();
}

// What ImportVersion checks before it writes anything.
absl::Status ValidateImport(const Venue& venue, const MapVersion& version,
                            const MapContent& content) {
  XINS_RETURN_IF_ERROR(internal::ValidateVenueFields(venue));
  if (version.venue_id != venue.id || content.venue_id != venue.id ||
      content.version != version.version || version.version < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "an imported version must be one published version (>= 1) of one venue; got venue '",
        Shown(venue.id), "', version ", version.version, " of '", Shown(version.venue_id),
        "', content of version ", content.version, " of '", Shown(content.venue_id), "'"));
  }
  XINS_RETURN_IF_ERROR(ValidateText("version note", AbslView(version.note), kMaxVersionNoteBytes));
  for (const FloorRecord& f : content.floors) {
    if (f.venue_id != venue.id) return absl::InvalidArgumentError("a floor of another venue");
    XINS_RETURN_IF_ERROR(ValidateFloorRecord(f));
  }
  for (const LandmarkRecord& l : content.landmarks) {
    if (l.venue_id != venue.id) return absl::InvalidArgumentError("a landmark of another venue");
    XINS_RETURN_IF_ERROR(ValidateLandmarkRecord(l));
  }
  for (const auto& [kind, blob] : content.models) {
    if (!IsValidModelKind(kind)) {
      return absl::InvalidArgumentError(absl::StrCat("invalid model kind '", Shown(kind), "'"));
    }
  }
  if (!content.fingerprints.empty()) {
    return absl::InvalidArgumentError("a published version carries no fingerprints");
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<MapVersion> Store::Publish(std::string_view venue_id,
                                          std::string_view note,
                                          const ModelBuilder& build) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(venue_id));
  XINS_RETURN_IF_ERROR(
      ValidateText("version note", AbslView(note), kMaxVersionNoteBytes));
  const int64_t now = NowUnixMs();

  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_ASSIGN_OR_RETURN(Venue venue, ReadVenueById(db_, venue_id));

  // 1. The draft.
  MapContent draft;
  draft.venue_id = std::string(venue_id);
  draft.version = 0;
  XINS_ASSIGN_OR_RETURN(draft.floors, ReadFloors(db_, venue_id, 0, ""));
  XINS_ASSIGN_OR_RETURN(draft.landmarks, ReadLandmarks(db_, venue_id, 0, ""));
  int64_t fingerprints = 0;
  for (const FloorRecord& floor : draft.floors) {
    fingerprints += floor.fingerprints;
  }

  // 2. The models.
  std::map<std::string, std::string> models;
  if (build) {
    XINS_ASSIGN_OR_RETURN(models, BuildVersionModels(db_, venue_id, venue, build, &draft));
  }

  // 3. The version.
  XINS_ASSIGN_OR_RETURN(
      Statement next,
      Statement::Prepare(db_,
                         "SELECT coalesce(max(version), 0) + 1 FROM "
                         "map_versions WHERE venue_id = ?1"));
  XINS_RETURN_IF_ERROR(next.BindText(1, AbslView(venue_id)));
  XINS_ASSIGN_OR_RETURN(bool row, next.Step());
  if (!row) return absl::InternalError("max(version) returned no row");

  MapVersion version;
  version.venue_id = std::string(venue_id);
  version.version = std::max(next.ColumnInt64(0), venue.published_version + 1);
  version.created_unix_ms = now;
  version.note = std::string(note);
  version.floors = static_cast<int32_t>(draft.floors.size());
  version.fingerprints = fingerprints;

  XINS_RETURN_IF_ERROR(InsertVersion(db_, version, models, now));
  XINS_RETURN_IF_ERROR(transaction->Commit());
  return version;
}

absl::Status Store::ImportVersion(const Venue& venue, const MapVersion& version,
                                  const MapContent& content) {
  XINS_RETURN_IF_ERROR(ValidateImport(venue, version, content));
  const int64_t now = NowUnixMs();
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_ASSIGN_OR_RETURN(
      Statement upsert,
      Statement::Prepare(db_,
                         "INSERT INTO venues(id, name, description, created_unix_ms, "
                         "updated_unix_ms, published_version) VALUES (?1, ?2, ?3, ?4, ?4, 0) "
                         "ON CONFLICT(id) DO UPDATE SET name = ?2, description = ?3"));
  XINS_RETURN_IF_ERROR(upsert.BindText(1, venue.id));
  XINS_RETURN_IF_ERROR(upsert.BindText(2, venue.name));
  XINS_RETURN_IF_ERROR(upsert.BindText(3, venue.description));
  XINS_RETURN_IF_ERROR(upsert.BindInt64(4, venue.created_unix_ms));
  XINS_RETURN_IF_ERROR(upsert.Run());
  XINS_ASSIGN_OR_RETURN(
      Statement has,
      Statement::Prepare(db_, "SELECT 1 FROM map_versions WHERE venue_id = ?1 AND version = ?2"));
  XINS_RETURN_IF_ERROR(has.BindText(1, venue.id));
  XINS_RETURN_IF_ERROR(has.BindInt64(2, version.version));
  XINS_ASSIGN_OR_RETURN(bool present, has.Step());
  if (!present) {  // versions never change: one already here stays as it is
    XINS_RETURN_IF_ERROR(InsertVersionRow(db_, version));
    XINS_RETURN_IF_ERROR(InsertVersionRecords(db_, version, content));
    XINS_RETURN_IF_ERROR(InsertModelsAndPublish(db_, version, content.models, now));
  }
  return transaction->Commit();
}

absl::StatusOr<MapContent> Store::LoadVersion(std::string_view venue_id,
                                              int64_t version) const {
  if (version <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "version ", version,
        " is not a published version (1, 2, ...); read the draft with "
        "ListFloors and ListLandmarks"));
  }
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> snapshot,
                        Transaction::BeginRead(read_db_));
  XINS_RETURN_IF_ERROR(CheckVenueVersion(read_db_, venue_id, version));
  MapContent content;
  content.venue_id = std::string(venue_id);
  content.version = version;
  XINS_ASSIGN_OR_RETURN(content.floors,
                        ReadFloors(read_db_, venue_id, version, ""));
  XINS_ASSIGN_OR_RETURN(content.landmarks,
                        ReadLandmarks(read_db_, venue_id, version, ""));
  XINS_ASSIGN_OR_RETURN(content.models,
                        ReadModels(read_db_, venue_id, version));
  return content;
}

// ---- Device state ---------------------------------------------------------

namespace {

// A device's calibration as `db` sees it (inside the caller's transaction).
absl::StatusOr<std::optional<DeviceCalibration>> ReadDeviceCalibration(
    sqlite3* db, std::string_view device_id) {
  DeviceCalibration c;
  c.device_id = std::string(device_id);
  XINS_ASSIGN_OR_RETURN(
      Statement fit,
      Statement::Prepare(db,
                         "SELECT bias_x, bias_y, bias_z, scale_x, "
                         "scale_y, scale_z, static_sets, residual, "
                         "updated_unix_ms FROM device_calibrations "
                         "WHERE device_id = ?1"));
  XINS_RETURN_IF_ERROR(fit.BindText(1, AbslView(device_id)));
  XINS_ASSIGN_OR_RETURN(c.fitted, fit.Step());
  if (c.fitted) {
    for (int i = 0; i < 3; ++i) {
      c.fit.bias[i] = fit.ColumnDouble(i);
      c.fit.scale[i] = fit.ColumnDouble(3 + i);
    }
    c.static_sets = static_cast<int>(fit.ColumnInt64(6));
    c.residual = fit.ColumnDouble(7);
    c.updated_unix_ms = fit.ColumnInt64(8);
  }
  XINS_ASSIGN_OR_RETURN(
      Statement sets,
      Statement::Prepare(db,
                         "SELECT mean_x, mean_y, mean_z, stddev_x, stddev_y, "
                         "stddev_z, num_samples, start_us, end_us FROM "
                         "device_calibration_sets WHERE device_id = ?1 "
                         "ORDER BY idx LIMIT ?2"));
  XINS_RETURN_IF_ERROR(sets.BindText(1, AbslView(device_id)));
  XINS_RETURN_IF_ERROR(sets.BindInt64(2, static_cast<int64_t>(kMaxCalibrationSets)));
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, sets.Step());
    if (!row) break;
    engine::CalibrationSet set;
    for (int i = 0; i < 3; ++i) {
      set.mean[i] = sets.ColumnDouble(i);
      set.stddev[i] = sets.ColumnDouble(3 + i);
    }
    set.num_samples = static_cast<int>(sets.ColumnInt64(6));
    set.start_us = sets.ColumnInt64(7);
    set.end_us = sets.ColumnInt64(8);
    c.sets.push_back(set);
  }
  if (!c.fitted && c.sets.empty()) return std::optional<DeviceCalibration>();
  return std::optional<DeviceCalibration>(std::move(c));
}

// Replaces a device's calibration rows with `c` (inside the caller's write transaction).
absl::Status WriteDeviceCalibration(sqlite3* db, const DeviceCalibration& c, int64_t now) {
  for (const char* sql : {"DELETE FROM device_calibrations WHERE device_id = ?1",
                          "DELETE FROM device_calibration_sets WHERE device_id = ?1"}) {
    XINS_ASSIGN_OR_RETURN(Statement stmt, Statement::Prepare(db, sql));
    XINS_RETURN_IF_ERROR(stmt.BindText(1, c.device_id));
    XINS_RETURN_IF_ERROR(stmt.Run());
  }
  if (c.fitted) {
    XINS_ASSIGN_OR_RETURN(
        Statement stmt,
        Statement::Prepare(db,
                           "INSERT INTO device_calibrations("
                           "device_id, bias_x, bias_y, bias_z, scale_x, "
                           "scale_y, scale_z, static_sets, residual, "
                           "updated_unix_ms) VALUES "
                           "(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)"));
    XINS_RETURN_IF_ERROR(stmt.BindText(1, c.device_id));
    for (int i = 0; i < 3; ++i) {
      XINS_RETURN_IF_ERROR(stmt.BindDouble(2 + i, c.fit.bias[i]));
      XINS_RETURN_IF_ERROR(stmt.BindDouble(5 + i, c.fit.scale[i]));
    }
    XINS_RETURN_IF_ERROR(stmt.BindInt64(8, c.static_sets));
    XINS_RETURN_IF_ERROR(stmt.BindDouble(9, c.residual));
    XINS_RETURN_IF_ERROR(stmt.BindInt64(10, now));
    XINS_RETURN_IF_ERROR(stmt.Run());
  }
  XINS_ASSIGN_OR_RETURN(
      Statement insert,
      Statement::Prepare(db,
                         "INSERT INTO device_calibration_sets(device_id, idx, "
                         "mean_x, mean_y, mean_z, stddev_x, stddev_y, stddev_z, "
                         "num_samples, start_us, end_us) VALUES "
                         "(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)"));
  for (size_t k = 0; k < c.sets.size(); ++k) {
    const engine::CalibrationSet& set = c.sets[k];
    insert.Reset();
    XINS_RETURN_IF_ERROR(insert.BindText(1, c.device_id));
    XINS_RETURN_IF_ERROR(insert.BindInt64(2, static_cast<int64_t>(k)));
    for (int i = 0; i < 3; ++i) {
      XINS_RETURN_IF_ERROR(insert.BindDouble(3 + i, set.mean[i]));
      XINS_RETURN_IF_ERROR(insert.BindDouble(6 + i, set.stddev[i]));
    }
    XINS_RETURN_IF_ERROR(insert.BindInt64(9, set.num_samples));
    XINS_RETURN_IF_ERROR(insert.BindInt64(10, set.start_us));
    XINS_RETURN_IF_ERROR(insert.BindInt64(11, set.end_us));
    XINS_RETURN_IF_ERROR(insert.Run());
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::optional<DeviceCalibration>> Store::GetDeviceCalibration(
    std::string_view device_id) const {
  XINS_RETURN_IF_ERROR(
      ValidateDeviceKey("device_id", device_id, kMaxDeviceIdBytes));
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> snapshot,
                        Transaction::BeginRead(read_db_));
  return ReadDeviceCalibration(read_db_, device_id);
}

absl::Status Store::PutDeviceCalibration(const DeviceCalibration& c) {
  return UpdateDeviceCalibration(
      c.device_id, [&c](const std::optional<DeviceCalibration>&) { return c; });
}

absl::Status Store::UpdateDeviceCalibration(std::string_view device_id,
                                            const CalibrationUpdate& update) {
  XINS_RETURN_IF_ERROR(ValidateDeviceKey("device_id", device_id, kMaxDeviceIdBytes));
  const int64_t now = NowUnixMs();
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_ASSIGN_OR_RETURN(std::optional<DeviceCalibration> stored,
                        ReadDeviceCalibration(db_, device_id));
  std::optional<DeviceCalibration> next = update(stored);
  if (!next) return absl::OkStatus();  // nothing to write (rolled back)
  next->device_id = std::string(device_id);
  XINS_RETURN_IF_ERROR(ValidateCalibration(*next));
  XINS_RETURN_IF_ERROR(WriteDeviceCalibration(db_, *next, now));
  return transaction->Commit();
}

absl::StatusOr<std::optional<DeviceModelState>> Store::GetDeviceModel(
    std::string_view model) const {
  XINS_RETURN_IF_ERROR(
      ValidateDeviceKey("device model", model, kMaxDeviceModelBytes));
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(
          read_db_,
          "SELECT model, rssi_offset_db, weight, "
          "updated_unix_ms FROM device_models WHERE model = ?1"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(model)));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  if (!row) return std::optional<DeviceModelState>();
  DeviceModelState m;
  m.model = stmt.ColumnText(0);
  m.rssi_offset_db = stmt.ColumnDouble(1);
  m.weight = stmt.ColumnDouble(2);
  m.updated_unix_ms = stmt.ColumnInt64(3);
  return std::optional<DeviceModelState>(std::move(m));
}

absl::Status Store::PutDeviceModel(const DeviceModelState& m) {
  XINS_RETURN_IF_ERROR(ValidateDeviceModelState(m));
  const int64_t now = NowUnixMs();
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_,
                         "INSERT OR REPLACE INTO device_models(model, "
                         "rssi_offset_db, weight, updated_unix_ms) VALUES "
                         "(?1, ?2, ?3, ?4)"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, m.model));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(2, m.rssi_offset_db));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(3, m.weight));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(4, now));
  return stmt.Run();
}

absl::StatusOr<std::optional<DeviceWalkerState>> Store::GetDeviceWalker(
    std::string_view device_id) const {
  XINS_RETURN_IF_ERROR(ValidateDeviceKey("device_id", device_id, kMaxDeviceIdBytes));
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(read_db_,
                         "SELECT device_id, step_scale, steps, updated_unix_ms "
                         "FROM device_walkers WHERE device_id = ?1"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(device_id)));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  if (!row) return std::optional<DeviceWalkerState>();
  DeviceWalkerState w;
  w.device_id = stmt.ColumnText(0);
  w.step_scale = stmt.ColumnDouble(1);
  w.steps = stmt.ColumnDouble(2);
  w.updated_unix_ms = stmt.ColumnInt64(3);
  return std::optional<DeviceWalkerState>(std::move(w));
}

absl::Status Store::PutDeviceWalker(const DeviceWalkerState& w) {
  XINS_RETURN_IF_ERROR(ValidateDeviceWalkerState(w));
  const int64_t now = NowUnixMs();
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_,
                         "INSERT OR REPLACE INTO device_walkers(device_id, step_scale, "
                         "steps, updated_unix_ms) VALUES (?1, ?2, ?3, ?4)"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, w.device_id));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(2, w.step_scale));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(3, w.steps));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(4, now));
  return stmt.Run();
}

}  // namespace xins::mapstore
