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
//   CREATE TABLE meta(key LONGVARCHAR NOT NULL UNIQUE PRIMARY KEY, value
//   LONGVARCHAR); CREATE TABLE venues(id TEXT PRIMARY KEY, name TEXT NOT NULL,
//                       description TEXT NOT NULL DEFAULT '',
//                       created_unix_ms INTEGER NOT NULL, updated_unix_ms
//                       INTEGER NOT NULL);
// Schema v2 (last_compatible_version 2: v1 code would not maintain
// map_versions):
//   ALTER TABLE venues ADD COLUMN published_version INTEGER NOT NULL DEFAULT 0;
//   CREATE TABLE map_versions(
//       venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,
//       version INTEGER NOT NULL, created_unix_ms INTEGER NOT NULL,
//       note TEXT NOT NULL DEFAULT '', PRIMARY KEY(venue_id, version));
//
// # Errors
// Every method returns absl::Status / absl::StatusOr; untrusted input never
// crashes:
//   INVALID_ARGUMENT    a bad venue id, name, description, note or page token;
//   NOT_FOUND           no venue with that id;
//   ALREADY_EXISTS      CreateVenue with an id in use;
//   UNAVAILABLE         the database stayed locked by another connection for
//   longer than
//                       busy_timeout_ms; retrying may succeed;
//   DATA_LOSS           the file is corrupt or not a SQLite database;
//   FAILED_PRECONDITION the file cannot be used as is (newer schema, not a map
//   store,
//                       read-only, directory missing).
//
// # Thread-safety
// A Store owns one SQLite connection, guarded by an internal mutex: every
// method may be called concurrently from any thread, and calls are serialised.
// Operations are short (one row or one page), so the serialisation is not a
// bottleneck for admin traffic.
#ifndef XINS_MAPSTORE_INCLUDE_XINS_MAPSTORE_STORE_H_
#define XINS_MAPSTORE_INCLUDE_XINS_MAPSTORE_STORE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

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

class Store {
 public:
  // The schema version this code writes.
  static constexpr int kCurrentSchemaVersion = 2;
  // The oldest code (schema) version that can read what this code writes
  // (Chromium sql::MetaTable semantics). Stored as meta
  // 'last_compatible_version'.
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
  // Deletes the venue and (by ON DELETE CASCADE) all its map versions.
  // NOT_FOUND if absent.
  absl::Status DeleteVenue(std::string_view id);
  // Records the next map version (1 for the first) of the venue with `note`,
  // and sets the venue's published_version to it and its updated_unix_ms to
  // now, in one transaction. NOT_FOUND if there is no such venue.
  absl::StatusOr<MapVersion> Publish(std::string_view venue_id,
                                     std::string_view note);
  // The venue's map versions, oldest first. NOT_FOUND if there is no such venue
  // (a venue that was never published gives an empty list).
  absl::StatusOr<std::vector<MapVersion>> ListVersions(
      std::string_view venue_id) const;

 private:
  Store(std::string path, StoreOptions options, sqlite3* db,
        int schema_version);

  int64_t NowUnixMs() const;
  // Requires mu_ held.
  absl::StatusOr<Venue> GetVenueLocked(std::string_view id) const;

  const std::string path_;
  const StoreOptions options_;
  mutable std::mutex mu_;
  sqlite3* const db_;  // Owned; guarded by mu_.
  const int schema_version_;
};

}  // namespace xins::mapstore

#endif  // XINS_MAPSTORE_INCLUDE_XINS_MAPSTORE_STORE_H_
