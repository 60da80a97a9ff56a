// xins::mapstore::Store: the SQLite map store that holds venues and their
// published map versions.
//
// # The file
// One SQLite file (xinsd's `--db`, default `var/xins.db`). The store opens it
// with:
//   - `PRAGMA journal_mode=WAL`: readers do not block the writer. The file gets
//   `-wal` and
//     `-shm` companions while open; back up all three, or use the SQLite backup
//     API.
//   - `PRAGMA foreign_keys=ON`: deleting a venue deletes its map versions (ON
//   DELETE CASCADE).
//   - `sqlite3_busy_timeout(StoreOptions::busy_timeout_ms)`: a write that finds
//   another
//     connection (another process, or the sqlite3 shell) holding the lock waits
//     that long, then fails with UNAVAILABLE.
//   - `PRAGMA quick_check` before anything else reads the file. A file that is
//   not a SQLite
//     database, or whose pages are damaged, is refused with DATA_LOSS naming
//     the file; restore it from a backup or move it aside (xinsd then creates a
//     fresh, empty store). quick_check reads the whole file, so opening costs
//     O(file size).
// The directory of the file must exist: the store creates the file, never its
// directory.
//
// # Schema and versioning
// A `meta(key, value)` table holds two integers, with the semantics of
// Chromium's sql::MetaTable:
//   - 'version': the schema version of the file;
//   - 'last_compatible_version': the oldest schema version of code that can
//   still read and
//     write the file correctly.
// Opening a file:
//   - with no tables at all (a new or empty file): creates the schema by
//   running every
//     migration from version 0;
//   - with version < kCurrentSchemaVersion: upgrades it one step at a time.
//   Each step runs in
//     its own `BEGIN IMMEDIATE ... COMMIT` transaction together with the update
//     of 'version' and 'last_compatible_version', so a failed step rolls back
//     completely and leaves the file at the previous version;
//   - with last_compatible_version > kCurrentSchemaVersion: refused with
//   FAILED_PRECONDITION
//     ("written by a newer xins; upgrade xinsd"). A newer file whose
//     last_compatible_version is
//     <= kCurrentSchemaVersion is opened as is (never downgraded);
//     schema_version() reports the file's version;
//   - that has tables but no meta table: refused with FAILED_PRECONDITION (it
//   is some other
//     SQLite database, not a map store).
//
// Schema v1:
//   CREATE TABLE meta(key LONGVARCHAR NOT NULL UNIQUE PRIMARY KEY,
//                     value LONGVARCHAR);
//   CREATE TABLE venues(id TEXT PRIMARY KEY, name TEXT NOT NULL,
//                       description TEXT NOT NULL DEFAULT '',
//                       created_unix_ms INTEGER NOT NULL,
//                       updated_unix_ms INTEGER NOT NULL);
// Schema v2 (last_compatible_version 2: v1 code would not maintain
// map_versions):
//   ALTER TABLE venues ADD COLUMN published_version INTEGER NOT NULL DEFAULT 0;
//   CREATE TABLE map_versions(
//       venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,
//       version INTEGER NOT NULL, created_unix_ms INTEGER NOT NULL,
//       note TEXT NOT NULL DEFAULT '', PRIMARY KEY(venue_id, version));
// Schema v3 (the draft and the content of published versions):
//   ALTER TABLE map_versions ADD COLUMN floors INTEGER NOT NULL DEFAULT 0;
//   ALTER TABLE map_versions ADD COLUMN fingerprints INTEGER NOT NULL
//       DEFAULT 0;
//   -- The draft: what uploads write and Publish reads.
//   CREATE TABLE floors(
//       venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,
//       name TEXT NOT NULL, ordinal INTEGER NOT NULL, geojson TEXT NOT NULL,
//       width_m REAL NOT NULL DEFAULT 0, height_m REAL NOT NULL DEFAULT 0,
//       wall_segments INTEGER NOT NULL DEFAULT 0,
//       walkable_area_m2 REAL NOT NULL DEFAULT 0,
//       updated_unix_ms INTEGER NOT NULL, PRIMARY KEY(venue_id, name));
//   CREATE TABLE landmarks(
//       venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,
//       id TEXT NOT NULL, floor TEXT NOT NULL, kind INTEGER NOT NULL,
//       geojson TEXT NOT NULL, name TEXT NOT NULL DEFAULT '',
//       connects TEXT NOT NULL DEFAULT '',  -- comma-separated floor names
//       category TEXT NOT NULL DEFAULT '',  -- v7: its place category ('' = its kind)
//       PRIMARY KEY(venue_id, id));
//   CREATE TABLE fingerprints(
//       id INTEGER PRIMARY KEY,
//       venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,
//       floor TEXT NOT NULL, x_m REAL, y_m REAL, sigma_m REAL, t_us INTEGER,
//       device_model TEXT, source TEXT, entries BLOB NOT NULL);
//   CREATE INDEX fingerprints_by_floor ON fingerprints(venue_id, floor);
//   -- Published versions: immutable copies, deleted with their map_versions
//   -- row (and so with the venue).
//   CREATE TABLE version_floors(venue_id TEXT NOT NULL,
//       version INTEGER NOT NULL, <the columns of floors after venue_id>,
//       fingerprints INTEGER NOT NULL DEFAULT 0,  -- the count it was built on
//       PRIMARY KEY(venue_id, version, name),
//       FOREIGN KEY(venue_id, version) REFERENCES map_versions(venue_id,
//           version) ON DELETE CASCADE);
//   CREATE TABLE version_landmarks(venue_id TEXT NOT NULL,
//       version INTEGER NOT NULL, <the columns of landmarks after venue_id>,
//       PRIMARY KEY(venue_id, version, id), FOREIGN KEY ... as above);
//   CREATE TABLE version_models(venue_id TEXT NOT NULL,
//       version INTEGER NOT NULL, kind TEXT NOT NULL, blob BLOB NOT NULL,
//       PRIMARY KEY(venue_id, version, kind), FOREIGN KEY ... as above);
//   -- Per-device state, improved over sessions (not per venue).
//   CREATE TABLE device_calibrations(device_id TEXT PRIMARY KEY,
//       bias_x REAL NOT NULL, bias_y REAL NOT NULL, bias_z REAL NOT NULL,
//       scale_x REAL NOT NULL, scale_y REAL NOT NULL, scale_z REAL NOT NULL,
//       static_sets INTEGER NOT NULL, residual REAL NOT NULL,
//       updated_unix_ms INTEGER NOT NULL);
//   CREATE TABLE device_models(model TEXT PRIMARY KEY,
//       rssi_offset_db REAL NOT NULL, weight REAL NOT NULL,
//       updated_unix_ms INTEGER NOT NULL);
// Schema v4 (last_compatible_version 2, as v3: older code ignores the table):
//   CREATE TABLE device_calibration_sets(device_id TEXT NOT NULL,
//       idx INTEGER NOT NULL, mean_x REAL NOT NULL, mean_y REAL NOT NULL,
//       mean_z REAL NOT NULL, stddev_x REAL NOT NULL, stddev_y REAL NOT NULL,
//       stddev_z REAL NOT NULL, num_samples INTEGER NOT NULL,
//       start_us INTEGER NOT NULL, end_us INTEGER NOT NULL,
//       PRIMARY KEY(device_id, idx));
//   A device_calibrations row exists only for a fitted calibration; a device
//   that is still collecting has sets only.
// Schema v5 (last_compatible_version 2, as v4: older code ignores the table):
//   CREATE TABLE device_walkers(device_id TEXT PRIMARY KEY,
//       step_scale REAL NOT NULL, steps REAL NOT NULL,
//       updated_unix_ms INTEGER NOT NULL);
// Schema v6 (last_compatible_version 2: older code ignores the table):
//   CREATE TABLE api_keys(id TEXT PRIMARY KEY, venue_id TEXT NOT NULL
//       REFERENCES venues(id) ON DELETE CASCADE, name TEXT NOT NULL,
//       secret_sha256 TEXT NOT NULL, max_sessions INTEGER NOT NULL,
//       session_starts_per_min REAL NOT NULL, requests_per_s REAL NOT NULL,
//       bytes_per_s REAL NOT NULL, created_unix_ms INTEGER NOT NULL,
//       revoked_unix_ms INTEGER NOT NULL);
//   CREATE INDEX api_keys_by_venue ON api_keys(venue_id);
// v3 keeps last_compatible_version 2. v2 code sees only the tables it knows,
// all unchanged except map_versions, which gained two columns with defaults
// (SQLite lets code that names its columns ignore new ones). v2 code can
// therefore read the file correctly, and what it writes stays consistent:
// DeleteVenue still cascades to every v3 table (the cascades are in the
// file's schema), and a v2 Publish records a version with no floors, no
// landmarks and no models, counts 0 -- the same as a v3 Publish of an empty
// draft without a model builder. Nothing v2 can do breaks a v3 invariant, so
// a rolled-back xinsd may keep using an upgraded file.
//
// ## Fingerprint entries
// fingerprints.entries is a compact little-endian encoding of the scan's
// engine::WifiEntry values: one format byte (kFingerprintEntriesFormat = 1),
// then 20 bytes per entry: uint64 id, float32 rssi_dbm (IEEE 754 bits),
// int32 frequency_mhz, int32 age_ms. A blob with another format byte, a length
// that is not 1 + 20 n, or a non-finite RSSI is refused on read with DATA_LOSS
// naming the row.
//
// # The draft and published versions
// A venue has one draft (floors, landmarks, fingerprints: the Put*/Add*/
// Delete* methods edit it, and nothing else reads it at run time) and
// published versions 1, 2, ... Publish reads the draft, hands it to a
// ModelBuilder (which computes e.g. the WiFi heat maps), and stores the
// floors, landmarks and models as a new version, all in one transaction: a
// failing builder, a crash or a kill leaves the previous version serving and
// the draft as it was. A version never changes after Publish: later edits of
// the draft do not touch it. Versions keep no fingerprints (the models
// summarise them); the draft keeps them for the next Publish.
//
// # Errors
// Every method returns absl::Status / absl::StatusOr; untrusted input never
// crashes:
//   INVALID_ARGUMENT    a bad venue id, name, description, note, page token,
//                       floor, landmark, fingerprint or device record (the
//                       message names the field and the rule);
//   NOT_FOUND           no venue, floor, landmark or version with that key;
//   ALREADY_EXISTS      CreateVenue with an id in use;
//   UNAVAILABLE         the database stayed locked by another connection for
//                       longer than busy_timeout_ms; retrying may succeed;
//   DATA_LOSS           the file is corrupt or not a SQLite database, or a
//                       stored fingerprint blob is damaged;
//   FAILED_PRECONDITION the file cannot be used as is (newer schema, not a map
//                       store, read-only, directory missing), or Publish with
//                       a model builder of a draft without floors;
//   other codes         returned by a ModelBuilder, passed through by Publish.
//
// # Thread-safety and the two connections
// Every method may be called concurrently from any thread. A file store owns
// two SQLite connections to the file:
//   - the write connection, guarded by one mutex: every method that changes
//     the file (Create*/Update*/Delete*/Put*/Add*/Publish) and
//     GetConnectionInfo run on it, one at a time;
//   - the read connection (PRAGMA query_only), guarded by its own mutex:
//     GetVenue, ListVenues, ListVersions, GetFloor, ListFloors, ListLandmarks,
//     LoadVersion, GetDeviceCalibration and GetDeviceModel run on it, one at
//     a time. WAL lets it read the last committed state while the writer
//     works, so a Publish whose builder computes heat maps for seconds blocks
//     other writes for that long but never the reads: they keep seeing the
//     previous version until Publish commits. A read that spans several
//     statements runs in one read transaction (one snapshot).
// A read started after a write returned sees that write. A ":memory:" store
// has a single connection (a second one would open another, empty database),
// so its reads wait for its writes.
#ifndef XINS_MAPSTORE_INCLUDE_XINS_MAPSTORE_STORE_H_
#define XINS_MAPSTORE_INCLUDE_XINS_MAPSTORE_STORE_H_

#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "xins/engine/ins/calibration.h"
#include "xins/engine/x/wifi_types.h"

struct sqlite3;

namespace xins::mapstore {

// A venue: one building (or site) with its floor plans and survey data.
struct Venue {
  // Stable identifier, used in URLs and on the command line: 1 to 63 bytes,
  // matching [a-z0-9][a-z0-9_-]{0,62} (lowercase ASCII letters, digits, '_' and
  // '-', not starting with
  // '_' or '-'). Anything else is INVALID_ARGUMENT.
  std::string id;
  // Display name: valid UTF-8 without NUL bytes, at most kMaxVenueNameBytes
  // bytes. May be empty.
  std::string name;
  // Free text: valid UTF-8 without NUL bytes, at most kMaxVenueDescriptionBytes
  // bytes.
  std::string description;
  // Set by the store (milliseconds since the Unix epoch, from
  // StoreOptions::now_unix_ms); ignored on input.
  int64_t created_unix_ms = 0;
  // Set by the store on CreateVenue, UpdateVenue and Publish; never less than
  // created_unix_ms. Ignored on input.
  int64_t updated_unix_ms = 0;
  // The latest published map version; 0 = never published. Set by Publish;
  // ignored on input.
  int64_t published_version = 0;
};

inline constexpr size_t kMaxVenueIdBytes = 63;
inline constexpr size_t kMaxVenueNameBytes = 200;
inline constexpr size_t kMaxVenueDescriptionBytes = 4000;
inline constexpr size_t kMaxVersionNoteBytes = 4000;

// One published map version of a venue. Versions of a venue are numbered 1, 2,
// 3, ... in publication order; a number is never reused while the venue exists.
struct MapVersion {
  std::string venue_id;
  int64_t version = 0;
  int64_t created_unix_ms = 0;
  std::string note;  // Valid UTF-8 without NUL bytes, at most
                     // kMaxVersionNoteBytes bytes.
  // What the version was built from: its floors, and the draft's
  // fingerprints at Publish (0 for versions published before schema v3).
  int32_t floors = 0;
  int64_t fingerprints = 0;
};

// Limits of the draft's records (INVALID_ARGUMENT beyond them).
inline constexpr size_t kMaxFloorNameBytes = 32;
inline constexpr size_t kMaxFloorGeojsonBytes = size_t{64} << 20;  // 64 MiB
inline constexpr size_t kMaxLandmarkIdBytes = 64;
inline constexpr size_t kMaxLandmarkNameBytes = 200;
inline constexpr size_t kMaxLandmarkGeojsonBytes = size_t{1} << 20;  // 1 MiB
inline constexpr size_t kMaxLandmarkConnects = 64;
inline constexpr size_t kMaxFingerprintsPerCall = 100000;
inline constexpr size_t kMaxEntriesPerFingerprint = 2000;
inline constexpr size_t kMaxDeviceModelBytes = 200;
inline constexpr size_t kMaxFingerprintSourceBytes = 200;
inline constexpr size_t kMaxDeviceIdBytes = 128;
// Quasi-static sets kept per device (engine MergeOptions::max_sets is 50).
inline constexpr size_t kMaxCalibrationSets = 200;
// A fingerprint may lie this far outside its floor's [0, width_m] x
// [0, height_m] extent (positions interpolated along detected steps can
// overshoot a little); farther is INVALID_ARGUMENT ("off the floor").
inline constexpr double kFingerprintOffFloorToleranceM = 2.0;
// The format byte of fingerprints.entries (see the file comment).
inline constexpr uint8_t kFingerprintEntriesFormat = 1;
inline constexpr size_t kFingerprintEntryBytes = 20;

// One floor of a venue, in the draft or in a published version. The caller
// (the GeoJSON importer) has validated the GeoJSON and computed the ordinal
// and the statistics; the store checks only what it can check cheaply.
struct FloorRecord {
  std::string venue_id;
  // 1 to kMaxFloorNameBytes bytes from [A-Za-z0-9_-] ("F1", "B1", "LG").
  std::string name;
  int ordinal = 0;      // B1 = -1, F1 = 0, F2 = 1, ...
  std::string geojson;  // Non-empty, valid UTF-8, <= kMaxFloorGeojsonBytes.
  // The floor frame's extent in meters (x east, y north); finite and >= 0.
  // 0 x 0 = unknown (then fingerprint positions are not bounds-checked).
  double width_m = 0, height_m = 0;
  int64_t wall_segments = 0;    // >= 0.
  double walkable_area_m2 = 0;  // Finite, >= 0.
  // Set by the store (PutFloor); ignored on input.
  int64_t updated_unix_ms = 0;
  // Set by the store on reads, ignored on input: the draft's fingerprints on
  // this floor; for a published version, how many it was built from.
  int64_t fingerprints = 0;
};

// A landmark polygon (XINS "Indoor Map": aisle junctions, doors, stairs,
// elevators).
struct LandmarkRecord {
  std::string venue_id;
  // Unique in the venue: 1 to kMaxLandmarkIdBytes bytes from [A-Za-z0-9_.-].
  std::string id;
  std::string floor;  // Must exist in the draft when put.
  // An engine::LandmarkKind number (0..6, as xins.v1.Landmark.Kind).
  int kind = 0;
  std::string geojson;  // Non-empty, valid UTF-8, <= kMaxLandmarkGeojsonBytes.
  std::string name;     // Valid UTF-8, <= kMaxLandmarkNameBytes bytes.
  // Floors a stair, elevator or escalator joins (valid floor names, which
  // need not exist yet); at most kMaxLandmarkConnects.
  std::vector<std::string> connects_floors;
  // Its place category (engine/map/places.h NormalizeCategory: a lower-case word), "" for
  // its kind's name.
  std::string category;
};

// A survey fingerprint: a scan at a known position on a floor of the draft.
struct FingerprintRecord {
  std::string floor;
  // Floor frame, meters; finite and within the floor's extent (see
  // kFingerprintOffFloorToleranceM). sigma_m (1-sigma position uncertainty)
  // is finite and >= 0.
  double x_m = 0, y_m = 0, sigma_m = 0;
  int64_t t_us = 0;  // Scan time, microseconds (any epoch).
  // At most kMaxEntriesPerFingerprint; rssi_dbm finite, frequency_mhz >= 0,
  // age_ms >= 0.
  std::vector<engine::WifiEntry> entries;
};

// The draft as Publish hands it to the model builder (version 0, with
// fingerprints, no models), and a published version as LoadVersion returns it
// (no fingerprints, with models). Floors are ordered by ordinal, then name;
// landmarks by floor, then id; fingerprints in upload order.
struct MapContent {
  std::string venue_id;
  int64_t version = 0;  // 0 = draft.
  std::vector<FloorRecord> floors;
  std::vector<LandmarkRecord> landmarks;
  std::vector<FingerprintRecord> fingerprints;  // Draft only.
  // kind -> blob, built by the ModelBuilder at Publish (e.g. "wifi"). Kinds
  // are 1 to 64 bytes from [A-Za-z0-9_.-]. Versions only.
  std::map<std::string, std::string> models;
};

// Computes a version's derived models from the draft. Called by Publish
// inside its write transaction, so it blocks other writes (not reads) while it
// runs; it must not call back into the Store. An error aborts the Publish.
using ModelBuilder =
    std::function<absl::StatusOr<std::map<std::string, std::string>>(
        const MapContent& draft)>;

// A phone's accelerometer calibration a_c = S (a_raw - b) (XINS eq. 1),
// improved over sessions: the quasi-static sets its sessions found, and the
// eq. (3) fit once they were enough (engine OnlineCalibrator).
struct DeviceCalibration {
  // 1 to kMaxDeviceIdBytes bytes of valid UTF-8 without NUL bytes.
  std::string device_id;
  // Whether fit, static_sets and residual hold a fit; false while the sets
  // are still too few (then those three are not stored).
  bool fitted = true;
  // The engine's calibration: bias finite (m/s^2), scale finite and > 0.
  engine::AccelCalibration fit;
  int static_sets = 0;          // Quasi-static sets it was fitted on; >= 0.
  double residual = 0;          // Cost eq. 3 at the optimum; finite, >= 0.
  // The sets kept for later refits (raw means; at most kMaxCalibrationSets,
  // each finite, num_samples >= 1, start_us <= end_us). A put replaces them.
  std::vector<engine::CalibrationSet> sets;
  int64_t updated_unix_ms = 0;  // Set by the store; ignored on input.
};

// A phone model's RSSI offset (XINS "device differences"), pooled over the
// sessions of that model.
struct DeviceModelState {
  // 1 to kMaxDeviceModelBytes bytes of valid UTF-8 without NUL bytes.
  std::string model;
  double rssi_offset_db = 0;    // Finite.
  double weight = 0;            // Evidence behind the offset; finite, >= 0.
  int64_t updated_unix_ms = 0;  // Set by the store; ignored on input.
};

// The step-length scale of a phone's walker (engine SessionOptions::walker_scale),
// pooled over the device's sessions: a returning walker's first straight walk
// starts from it instead of everyone's step-length model.
struct DeviceWalkerState {
  // 1 to kMaxDeviceIdBytes bytes of valid UTF-8 without NUL bytes.
  std::string device_id;
  double step_scale = 1.0;      // Finite, in [kMinStepScale, kMaxStepScale].
  double steps = 0;             // Evidence: the steps behind it; finite, >= 0.
  int64_t updated_unix_ms = 0;  // Set by the store; ignored on input.
  static constexpr double kMinStepScale = 0.3, kMaxStepScale = 3.0;
  // step_scale and steps as above (PutDeviceWalker refuses others).
  bool ValuesInRange() const {
    return step_scale >= kMinStepScale && step_scale <= kMaxStepScale && steps >= 0 &&
           steps < std::numeric_limits<double>::infinity();
  }
};

// An app key of a venue (MapAdmin.CreateApiKey): its operator hands the key to an app, and the
// visitor calls that carry it count against the key's quotas instead of their address's
// (server/.../peer_limits.h). The store keeps the secret's SHA-256 only.
struct ApiKeyRecord {
  std::string id;             // 16 lowercase hex characters; unique
  std::string venue_id;       // an existing venue; its delete deletes its keys
  std::string name;           // what the operator calls it: up to 200 bytes of UTF-8
  std::string secret_sha256;  // 64 lowercase hex characters
  // The key's quotas; 0 = the server's default (each >= 0 and finite).
  int64_t max_sessions = 0;
  double session_starts_per_min = 0;
  double requests_per_s = 0;
  double bytes_per_s = 0;
  int64_t created_unix_ms = 0;  // Set by the store; ignored on input.
  int64_t revoked_unix_ms = 0;  // 0 while the key works; set by RevokeApiKey
};

// One page of ListVenues. next_page_token is empty on the last page.
struct VenuePage {
  std::vector<Venue> venues;
  std::string next_page_token;
};

struct StoreOptions {
  // How long a write waits for a lock held by another connection before failing
  // with UNAVAILABLE (sqlite3_busy_timeout). 0 = fail at once. Must be in [0,
  // 600000].
  int busy_timeout_ms = 5000;
  // The wall clock, in milliseconds since the Unix epoch. Empty =
  // std::chrono::system_clock. Tests inject a fake clock here.
  std::function<int64_t()> now_unix_ms;

  // True if the options can be used; otherwise false, and *why (if not null)
  // says which field is wrong and what is allowed.
  bool IsValid(std::string* why) const;
};

// How the connection is configured, as reported by SQLite itself (PRAGMA
// journal_mode, PRAGMA foreign_keys, PRAGMA busy_timeout). For health checks
// and tests.
struct ConnectionInfo {
  std::string journal_mode;  // "wal" for a file store.
  bool foreign_keys = false;
  int busy_timeout_ms = 0;
};

// Returns OK if `id` is a valid venue id (see Venue::id), else INVALID_ARGUMENT
// stating the rule.
absl::Status ValidateVenueId(std::string_view id);
// Returns OK if `name` is a valid floor name (see FloorRecord::name), else
// INVALID_ARGUMENT stating the rule.
absl::Status ValidateFloorName(std::string_view name);

class Store {
 public:
  // The schema version this code writes.
  static constexpr int kCurrentSchemaVersion = 7;
  // The oldest code (schema) version that can read what this code writes
  // (Chromium sql::MetaTable semantics). Stored as meta
  // 'last_compatible_version'. 2: see "Schema v3" to "Schema v6" above.
  static constexpr int kCompatibleSchemaVersion = 2;
  // Page sizes of ListVenues.
  static constexpr int kDefaultPageSize = 100;
  static constexpr int kMaxPageSize = 1000;

  // Opens (creating if needed) the store at `path` and brings its schema up to
  // kCurrentSchemaVersion, as described at the top of this file. ":memory:"
  // opens a private in-memory store (journal mode "memory"; for tests).
  static absl::StatusOr<std::unique_ptr<Store>> Open(
      const std::string& path, const StoreOptions& options = {});

  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;
  ~Store();

  // The file's schema version (kCurrentSchemaVersion after an upgrade; larger
  // for a newer but compatible file).
  int schema_version() const;
  const std::string& path() const { return path_; }

  absl::StatusOr<ConnectionInfo> GetConnectionInfo() const;

  // Creates a venue from venue.id, .name and .description; the store sets the
  // timestamps and published_version = 0, and returns the stored venue.
  // ALREADY_EXISTS if the id is taken.
  absl::StatusOr<Venue> CreateVenue(const Venue& venue);
  // NOT_FOUND if there is no such venue; INVALID_ARGUMENT for a malformed id.
  absl::StatusOr<Venue> GetVenue(std::string_view id) const;
  // Venues ordered by id. page_size <= 0 means kDefaultPageSize; it is capped
  // at kMaxPageSize. Pass an empty page_token for the first page, then the
  // previous page's next_page_token. Tokens are opaque; one not returned by
  // ListVenues is INVALID_ARGUMENT. Pagination is by key, so venues created or
  // deleted between calls never cause skips or repeats of the others.
  absl::StatusOr<VenuePage> ListVenues(int page_size,
                                       std::string_view page_token) const;
  // Replaces name and description of the venue venue.id and bumps
  // updated_unix_ms; other fields of `venue` are ignored. Returns the stored
  // venue. NOT_FOUND if there is no such venue.
  absl::StatusOr<Venue> UpdateVenue(const Venue& venue);
  // Deletes the venue and (by ON DELETE CASCADE) its draft, its map versions
  // and their content. NOT_FOUND if absent.
  absl::Status DeleteVenue(std::string_view id);

  // ---- The draft ----------------------------------------------------------
  // Creates or replaces the draft floor (floor.venue_id, floor.name) and
  // returns it as stored (updated_unix_ms = now, fingerprints = the count
  // already on it). Replacing a floor keeps its fingerprints and landmarks.
  // NOT_FOUND if the venue does not exist.
  absl::StatusOr<FloorRecord> PutFloor(const FloorRecord& floor);
  // A floor of the draft (version 0) or of a published version. NOT_FOUND if
  // the venue, the version or the floor does not exist.
  absl::StatusOr<FloorRecord> GetFloor(std::string_view venue_id,
                                       std::string_view floor,
                                       int64_t version = 0) const;
  // The floors of the draft (version 0) or of a published version, ordered by
  // ordinal, then name. NOT_FOUND if the venue or the version does not exist.
  absl::StatusOr<std::vector<FloorRecord>> ListFloors(
      std::string_view venue_id, int64_t version = 0) const;
  // Deletes a draft floor together with its draft fingerprints and landmarks,
  // in one transaction. Published versions keep their copies. NOT_FOUND if
  // absent.
  absl::Status DeleteFloor(std::string_view venue_id, std::string_view floor);

  // Creates or replaces the draft landmark (venue_id, id); returns it as
  // stored. NOT_FOUND if the venue or landmark.floor is not in the draft.
  absl::StatusOr<LandmarkRecord> PutLandmark(const LandmarkRecord& landmark);
  // The landmarks of one floor ("" = all floors) of the draft (version 0) or
  // of a published version, ordered by floor, then id. NOT_FOUND if the
  // venue, the version or the (non-empty) floor does not exist.
  absl::StatusOr<std::vector<LandmarkRecord>> ListLandmarks(
      std::string_view venue_id, std::string_view floor,
      int64_t version = 0) const;
  // NOT_FOUND if the venue or the draft landmark does not exist.
  absl::Status DeleteLandmark(std::string_view venue_id,
                              std::string_view landmark_id);

  // Adds survey fingerprints to the draft, all or nothing in one transaction,
  // tagged with the phone model and a free-text source (e.g. the trace file);
  // both are valid UTF-8, at most kMaxDeviceModelBytes /
  // kMaxFingerprintSourceBytes bytes. Every record is checked before anything
  // is written: its floor must exist in the draft, its numbers must be finite
  // and its position on the floor (see FingerprintRecord); the first bad one
  // is INVALID_ARGUMENT naming its index and floor, and nothing is added. At
  // most kMaxFingerprintsPerCall per call (send more in several calls).
  // Returns how many were added. NOT_FOUND if the venue does not exist.
  absl::StatusOr<int64_t> AddFingerprints(
      std::string_view venue_id, std::string_view device_model,
      std::string_view source,
      const std::vector<FingerprintRecord>& fingerprints);
  // Deletes the draft fingerprints of one floor ("" = all floors); returns
  // how many. NOT_FOUND if the venue or the (non-empty) floor does not exist.
  absl::StatusOr<int64_t> DeleteFingerprints(std::string_view venue_id,
                                             std::string_view floor);

  // ---- Versions -----------------------------------------------------------
  // Publishes the draft as the venue's next map version (1 for the first),
  // in ONE write transaction (BEGIN IMMEDIATE):
  //   1. reads the draft (floors with their fingerprint counts, landmarks,
  //      fingerprints) into a MapContent with version 0;
  //   2. if `build` is set: FAILED_PRECONDITION if the draft has no floors
  //      (upload floor plans first); else calls build(draft). If it fails,
  //      Publish returns its error (same code, message prefixed with the
  //      venue) and changes nothing: the previous version keeps serving and
  //      the draft stays as it was;
  //   3. inserts the map_versions row (with the floor and fingerprint
  //      counts), copies the draft's floors and landmarks into the version,
  //      stores the models, and sets the venue's published_version to the new
  //      version and its updated_unix_ms to now.
  // An empty `build` publishes no models, and then allows an empty draft (a
  // version with no floors): the server publishes this way until it builds
  // the WiFi models. The builder runs while the write lock is held, so other
  // writes wait for it; reads do not (see Thread-safety). NOT_FOUND if there
  // is no such venue; INVALID_ARGUMENT for a bad id or note; INTERNAL if the
  // builder returns a malformed model kind.
  absl::StatusOr<MapVersion> Publish(std::string_view venue_id,
                                     std::string_view note,
                                     const ModelBuilder& build);
  // The venue's map versions, oldest first. NOT_FOUND if there is no such venue
  // (a venue that was never published gives an empty list).
  absl::StatusOr<std::vector<MapVersion>> ListVersions(
      std::string_view venue_id) const;
  // The floors, landmarks and models of a published version (version >= 1),
  // read in one snapshot. NOT_FOUND if the venue or the version does not
  // exist; INVALID_ARGUMENT for version <= 0 (the draft is read with
  // ListFloors/ListLandmarks).
  absl::StatusOr<MapContent> LoadVersion(std::string_view venue_id,
                                         int64_t version) const;
  // Writes a published version read from another store (its GetVenue, ListVersions and
  // LoadVersion: how a fleet's replicas copy the admin instance's versions), in one
  // transaction: the venue is created if missing (else its name and description are taken),
  // the version's rows are written as they are, and the venue's published version becomes at
  // least this one (an older version imported later does not lower it). A version the store
  // already has is left as it is, and OK: versions never change. INVALID_ARGUMENT for
  // records that do not fit, before anything is written.
  absl::Status ImportVersion(const Venue& venue, const MapVersion& version,
                             const MapContent& content);

  // ---- Device state -------------------------------------------------------
  // std::nullopt if the device / model has none stored yet. Put* create or
  // replace the row and set updated_unix_ms to now; PutDeviceCalibration
  // replaces the device's fit (or removes it, !fitted) and its sets in one
  // transaction. updated_unix_ms is that of the fit (0 while collecting).
  absl::StatusOr<std::optional<DeviceCalibration>> GetDeviceCalibration(
      std::string_view device_id) const;
  absl::Status PutDeviceCalibration(const DeviceCalibration& calibration);
  // Read, change and write a device's calibration in one write transaction: `update` gets
  // what is stored (nullopt if nothing) and returns what to store (its device_id is set to
  // `device_id`), or nullopt to leave it. Two sessions of one device that end together each
  // see the other's sets, where a Get then a Put would drop the first writer's.
  using CalibrationUpdate = std::function<std::optional<DeviceCalibration>(
      const std::optional<DeviceCalibration>& stored)>;
  absl::Status UpdateDeviceCalibration(std::string_view device_id,
                                       const CalibrationUpdate& update);
  absl::StatusOr<std::optional<DeviceModelState>> GetDeviceModel(
      std::string_view model) const;
  absl::Status PutDeviceModel(const DeviceModelState& state);
  absl::StatusOr<std::optional<DeviceWalkerState>> GetDeviceWalker(
      std::string_view device_id) const;
  absl::Status PutDeviceWalker(const DeviceWalkerState& state);

  // App keys (ApiKeyRecord). CreateApiKey: a new key (ALREADY_EXISTS for a used id, NOT_FOUND
  // for an unknown venue, INVALID_ARGUMENT for fields out of range); returns it as stored.
  // ListApiKeys: the keys of a venue (all venues when venue_id is empty), revoked ones too,
  // oldest first. RevokeApiKey: the key stops working; NOT_FOUND if the venue has no such key;
  // revoking twice keeps the first time.
  absl::StatusOr<ApiKeyRecord> CreateApiKey(const ApiKeyRecord& key);
  absl::StatusOr<std::vector<ApiKeyRecord>> ListApiKeys(std::string_view venue_id) const;
  absl::StatusOr<ApiKeyRecord> RevokeApiKey(std::string_view venue_id, std::string_view key_id);
  // A fleet replica's copy of the admin instance's keys (every venue's, as ListApiKeys gives
  // them): replaces all stored keys in one transaction, keeping each record's times. Keys of
  // venues this store does not have are skipped. INVALID_ARGUMENT for a malformed record,
  // before anything changes.
  absl::Status ReplaceApiKeys(const std::vector<ApiKeyRecord>& keys);

 private:
  Store(std::string path, StoreOptions options, sqlite3* db, sqlite3* read_db,
        int schema_version);

  int64_t NowUnixMs() const;

  const std::string path_;
  const StoreOptions options_;
  // The write connection (see Thread-safety).
  mutable std::mutex mu_;
  sqlite3* const db_;  // Owned; guarded by mu_.
  // The read connection. For ":memory:" there is none: read_db_ == db_ and
  // read_mu_ points at mu_.
  mutable std::mutex own_read_mu_;
  std::mutex* const read_mu_;
  sqlite3* const read_db_;  // Owned unless == db_; guarded by *read_mu_.
  const int schema_version_;
};

}  // namespace xins::mapstore

#endif  // XINS_MAPSTORE_INCLUDE_XINS_MAPSTORE_STORE_H_
