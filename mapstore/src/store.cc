#include "xins/mapstore/store.h"

#include <sqlite3.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "sqlite_util.h"
#include "store_internal.h"

namespace xins::mapstore {
namespace {

using internal::AbslView;
using internal::DbHandle;
using internal::Exec;
using internal::SqliteError;
using internal::Statement;
using internal::Transaction;
using internal::ValidateText;

constexpr char kPageTokenPrefix[] = "venues-after:";
constexpr char kMemoryPath[] = ":memory:";

// One step of the schema history: the SQL that takes a file from version - 1 to
// `version`, and the last_compatible_version to record with it. kMigrations[i]
// has version i + 1.
struct Migration {
  int version;
  int compatible_version;
  const char* sql;
};

constexpr Migration kMigrations[] = {
    {1, 1,
     "CREATE TABLE meta(key LONGVARCHAR NOT NULL UNIQUE PRIMARY KEY,"
     "                  value LONGVARCHAR);"
     "CREATE TABLE venues(id TEXT PRIMARY KEY, name TEXT NOT NULL,"
     "                    description TEXT NOT NULL DEFAULT '',"
     "                    created_unix_ms INTEGER NOT NULL,"
     "                    updated_unix_ms INTEGER NOT NULL);"},
    {2, 2,
     "ALTER TABLE venues ADD COLUMN published_version INTEGER NOT NULL "
     "DEFAULT 0;"
     "CREATE TABLE map_versions("
     "    venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,"
     "    version INTEGER NOT NULL, created_unix_ms INTEGER NOT NULL,"
     "    note TEXT NOT NULL DEFAULT '', PRIMARY KEY(venue_id, version));"},
    {3, 2,
     "ALTER TABLE map_versions ADD COLUMN floors INTEGER NOT NULL DEFAULT 0;"
     "ALTER TABLE map_versions ADD COLUMN fingerprints INTEGER NOT NULL "
     "DEFAULT 0;"
     "CREATE TABLE floors("
     "    venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,"
     "    name TEXT NOT NULL, ordinal INTEGER NOT NULL, geojson TEXT NOT NULL,"
     "    width_m REAL NOT NULL DEFAULT 0, height_m REAL NOT NULL DEFAULT 0,"
     "    wall_segments INTEGER NOT NULL DEFAULT 0,"
     "    walkable_area_m2 REAL NOT NULL DEFAULT 0,"
     "    updated_unix_ms INTEGER NOT NULL, PRIMARY KEY(venue_id, name));"
     "CREATE TABLE landmarks("
     "    venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,"
     "    id TEXT NOT NULL, floor TEXT NOT NULL, kind INTEGER NOT NULL,"
     "    geojson TEXT NOT NULL, name TEXT NOT NULL DEFAULT '',"
     "    connects TEXT NOT NULL DEFAULT '', PRIMARY KEY(venue_id, id));"
     "CREATE TABLE fingerprints("
     "    id INTEGER PRIMARY KEY,"
     "    venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,"
     "    floor TEXT NOT NULL, x_m REAL, y_m REAL, sigma_m REAL, t_us INTEGER,"
     "    device_model TEXT, source TEXT, entries BLOB NOT NULL);"
     "CREATE INDEX fingerprints_by_floor ON fingerprints(venue_id, floor);"
     "CREATE TABLE version_floors("
     "    venue_id TEXT NOT NULL, version INTEGER NOT NULL,"
     "    name TEXT NOT NULL, ordinal INTEGER NOT NULL, geojson TEXT NOT NULL,"
     "    width_m REAL NOT NULL DEFAULT 0, height_m REAL NOT NULL DEFAULT 0,"
     "    wall_segments INTEGER NOT NULL DEFAULT 0,"
     "    walkable_area_m2 REAL NOT NULL DEFAULT 0,"
     "    updated_unix_ms INTEGER NOT NULL,"
     "    fingerprints INTEGER NOT NULL DEFAULT 0,"
     "    PRIMARY KEY(venue_id, version, name),"
     "    FOREIGN KEY(venue_id, version) REFERENCES map_versions(venue_id,"
     "        version) ON DELETE CASCADE);"
     "CREATE TABLE version_landmarks("
     "    venue_id TEXT NOT NULL, version INTEGER NOT NULL,"
     "    id TEXT NOT NULL, floor TEXT NOT NULL, kind INTEGER NOT NULL,"
     "    geojson TEXT NOT NULL, name TEXT NOT NULL DEFAULT '',"
     "    connects TEXT NOT NULL DEFAULT '',"
     "    PRIMARY KEY(venue_id, version, id),"
     "    FOREIGN KEY(venue_id, version) REFERENCES map_versions(venue_id,"
     "        version) ON DELETE CASCADE);"
     "CREATE TABLE version_models("
     "    venue_id TEXT NOT NULL, version INTEGER NOT NULL,"
     "    kind TEXT NOT NULL, blob BLOB NOT NULL,"
     "    PRIMARY KEY(venue_id, version, kind),"
     "    FOREIGN KEY(venue_id, version) REFERENCES map_versions(venue_id,"
     "        version) ON DELETE CASCADE);"
     "CREATE TABLE device_calibrations("
     "    device_id TEXT PRIMARY KEY,"
     "    bias_x REAL NOT NULL, bias_y REAL NOT NULL, bias_z REAL NOT NULL,"
     "    scale_x REAL NOT NULL, scale_y REAL NOT NULL, scale_z REAL NOT NULL,"
     "    static_sets INTEGER NOT NULL, residual REAL NOT NULL,"
     "    updated_unix_ms INTEGER NOT NULL);"
     "CREATE TABLE device_models("
     "    model TEXT PRIMARY KEY, rssi_offset_db REAL NOT NULL,"
     "    weight REAL NOT NULL, updated_unix_ms INTEGER NOT NULL);"},
    {4, 2,
     "CREATE TABLE device_calibration_sets("
     "    device_id TEXT NOT NULL, idx INTEGER NOT NULL,"
     "    mean_x REAL NOT NULL, mean_y REAL NOT NULL, mean_z REAL NOT NULL,"
     "    stddev_x REAL NOT NULL, stddev_y REAL NOT NULL,"
     "    stddev_z REAL NOT NULL, num_samples INTEGER NOT NULL,"
     "    start_us INTEGER NOT NULL, end_us INTEGER NOT NULL,"
     "    PRIMARY KEY(device_id, idx));"},
    {5, 2,
     "CREATE TABLE device_walkers("
     "    device_id TEXT PRIMARY KEY, step_scale REAL NOT NULL,"
     "    steps REAL NOT NULL, updated_unix_ms INTEGER NOT NULL);"},
    {6, 2,
     "CREATE TABLE api_keys("
     "    id TEXT PRIMARY KEY,"
     "    venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,"
     "    name TEXT NOT NULL, secret_sha256 TEXT NOT NULL,"
     "    max_sessions INTEGER NOT NULL, session_starts_per_min REAL NOT NULL,"
     "    requests_per_s REAL NOT NULL, bytes_per_s REAL NOT NULL,"
     "    created_unix_ms INTEGER NOT NULL, revoked_unix_ms INTEGER NOT NULL);"
     "CREATE INDEX api_keys_by_venue ON api_keys(venue_id);"},
    {7, 2,
     "ALTER TABLE landmarks ADD COLUMN category TEXT NOT NULL DEFAULT '';"
     "ALTER TABLE version_landmarks ADD COLUMN category TEXT NOT NULL DEFAULT '';"},
};
static_assert(sizeof(kMigrations) / sizeof(kMigrations[0]) ==
                  Store::kCurrentSchemaVersion,
              "one migration per schema version");
static_assert(kMigrations[Store::kCurrentSchemaVersion - 1]
                      .compatible_version == Store::kCompatibleSchemaVersion,
              "kCompatibleSchemaVersion must match the last migration");

constexpr char kVenueColumns[] =
    "id, name, description, created_unix_ms, updated_unix_ms, "
    "published_version";

Venue ReadVenue(const Statement& stmt) {
  Venue venue;
  venue.id = stmt.ColumnText(0);
  venue.name = stmt.ColumnText(1);
  venue.description = stmt.ColumnText(2);
  venue.created_unix_ms = stmt.ColumnInt64(3);
  venue.updated_unix_ms = stmt.ColumnInt64(4);
  venue.published_version = stmt.ColumnInt64(5);
  return venue;
}

std::string EncodePageToken(absl::string_view last_id) {
  return absl::WebSafeBase64Escape(absl::StrCat(kPageTokenPrefix, last_id));
}

// Returns the id after which the page starts ("" for the first page).
absl::StatusOr<std::string> DecodePageToken(absl::string_view token) {
  if (token.empty()) return std::string();
  std::string decoded;
  auto bad = [] {
    return absl::InvalidArgumentError(
        "page_token was not returned by ListVenues; pass an empty token to "
        "start from the first page");
  };
  if (!absl::WebSafeBase64Unescape(token, &decoded)) return bad();
  if (!absl::StartsWith(decoded, kPageTokenPrefix)) return bad();
  std::string id = decoded.substr(sizeof(kPageTokenPrefix) - 1);
  if (!ValidateVenueId(id).ok()) return bad();
  return id;
}

// The corruption error for `path`; `detail` says what SQLite found.
absl::Status CorruptFileError(const std::string& path,
                              absl::string_view detail) {
  return absl::DataLossError(absl::StrCat(
      "map store file '", path, "' is corrupt or is not a SQLite database (",
      detail,
      "). Restore it from a backup, or move it aside so that xinsd starts "
      "with an empty store"));
}

bool IsCorruptionCode(int rc) {
  return (rc & 0xff) == SQLITE_CORRUPT || (rc & 0xff) == SQLITE_NOTADB;
}

// Runs PRAGMA quick_check, the first statement that reads the file.
absl::Status QuickCheck(sqlite3* db, const std::string& path) {
  sqlite3_stmt* raw = nullptr;
  int rc = sqlite3_prepare_v2(db, "PRAGMA quick_check", -1, &raw, nullptr);
  auto fail = [&](int code) {
    std::string message = sqlite3_errmsg(db);
    sqlite3_finalize(raw);
    if (IsCorruptionCode(code)) {
      return CorruptFileError(path,
                              absl::StrCat("PRAGMA quick_check: ", message));
    }
    return SqliteError(code, db,
                       absl::StrCat("checking map store file '", path, "'"));
  };
  if (rc != SQLITE_OK) return fail(rc);
  std::vector<std::string> problems;
  while ((rc = sqlite3_step(raw)) == SQLITE_ROW) {
    const unsigned char* text = sqlite3_column_text(raw, 0);
    std::string row =
        text != nullptr ? reinterpret_cast<const char*>(text) : "";
    if (row == "ok") continue;
    if (problems.size() < 5) {
      problems.push_back(absl::StrReplaceAll(row, {{"\n", "; "}}));
    }
  }
  // SQLite 3.40 returns SQLITE_CORRUPT after reporting the problems as rows:
  // the rows are the more useful message.
  if (rc != SQLITE_DONE && problems.empty()) return fail(rc);
  sqlite3_finalize(raw);
  if (!problems.empty()) {
    return CorruptFileError(path, absl::StrCat("PRAGMA quick_check found: ",
                                               absl::StrJoin(problems, "; ")));
  }
  return absl::OkStatus();
}

struct FileVersion {
  int64_t version = 0;
  int64_t compatible_version = 0;
};

absl::StatusOr<int64_t> ReadMetaInt(sqlite3* db, const std::string& path,
                                    absl::string_view key, bool* present) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db, "SELECT value FROM meta WHERE key = ?1"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, key));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  *present = row;
  if (!row) return 0;
  int64_t value = 0;
  if (stmt.ColumnType(0) == SQLITE_INTEGER) {
    value = stmt.ColumnInt64(0);
  } else if (stmt.ColumnType(0) != SQLITE_TEXT ||
             !absl::SimpleAtoi(stmt.ColumnText(0), &value)) {
    value = -1;
  }
  if (value < 0 || value > 1000000) {
    return CorruptFileError(
        path, absl::StrCat("meta '", key, "' is not a schema version: '",
                           stmt.ColumnText(0), "'"));
  }
  return value;
}

absl::StatusOr<FileVersion> ReadFileVersion(sqlite3* db,
                                            const std::string& path) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db,
                         "SELECT count(*), count(CASE WHEN type = 'table' AND "
                         "name = 'meta' THEN 1 END) FROM sqlite_schema"));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  if (!row) return absl::InternalError("sqlite_schema count returned no row");
  int64_t objects = stmt.ColumnInt64(0);
  bool has_meta = stmt.ColumnInt64(1) > 0;
  FileVersion file;
  if (!has_meta) {
    if (objects > 0) {
      return absl::FailedPreconditionError(absl::StrCat(
          "'", path,
          "' is a SQLite database but not a xins map store (it has no meta "
          "table); pass another --db file"));
    }
    return file;  // A new, empty file: version 0.
  }
  bool present = false;
  XINS_ASSIGN_OR_RETURN(file.version,
                        ReadMetaInt(db, path, "version", &present));
  if (!present) {
    return CorruptFileError(path, "the meta table has no 'version' row");
  }
  // Missing last_compatible_version = 0, as in Chromium's sql::MetaTable.
  XINS_ASSIGN_OR_RETURN(
      file.compatible_version,
      ReadMetaInt(db, path, "last_compatible_version", &present));
  return file;
}

absl::Status CheckCompatible(const FileVersion& file, const std::string& path) {
  if (file.compatible_version > Store::kCurrentSchemaVersion) {
    return absl::FailedPreconditionError(absl::StrCat(
        "map store file '", path, "' was written by a newer xins (schema ",
        file.version, ", readable by schema ", file.compatible_version,
        " and later; this xinsd knows up to schema ",
        Store::kCurrentSchemaVersion, "); upgrade xinsd"));
  }
  return absl::OkStatus();
}

absl::Status WriteMetaVersion(sqlite3* db, int version,
                              int compatible_version) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db,
                         "INSERT OR REPLACE INTO meta(key, value) VALUES "
                         "('version', ?1), ('last_compatible_version', ?2)"));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(1, version));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(2, compatible_version));
  return stmt.Run();
}

// Brings the file to kCurrentSchemaVersion; returns the resulting file version.
absl::StatusOr<int> Migrate(sqlite3* db, const std::string& path) {
  // Fast path without the write lock: an up-to-date file.
  XINS_ASSIGN_OR_RETURN(FileVersion file, ReadFileVersion(db, path));
  XINS_RETURN_IF_ERROR(CheckCompatible(file, path));
  if (file.version >= Store::kCurrentSchemaVersion) {
    return static_cast<int>(file.version);
  }
  while (true) {
    XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                          Transaction::BeginImmediate(db));
    // Re-read under the lock: another process may have migrated meanwhile.
    XINS_ASSIGN_OR_RETURN(file, ReadFileVersion(db, path));
    XINS_RETURN_IF_ERROR(CheckCompatible(file, path));
    if (file.version >= Store::kCurrentSchemaVersion) {
      XINS_RETURN_IF_ERROR(transaction->Commit());
      return static_cast<int>(file.version);
    }
    const Migration& step = kMigrations[file.version];
    absl::Status status = Exec(db, step.sql);
    if (status.ok()) {
      status = WriteMetaVersion(db, step.version, step.compatible_version);
    }
    if (status.ok()) status = transaction->Commit();
    if (!status.ok()) {
      // ~Transaction rolls the step back.
      return absl::Status(
          status.code(),
          absl::StrCat("upgrading map store file '", path, "' from schema ",
                       file.version, " to ", step.version,
                       " failed and was rolled back (the file is unchanged at "
                       "schema ",
                       file.version, "): ", status.message()));
    }
  }
}

std::string DirectoryOf(const std::string& path) {
  size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

absl::StatusOr<std::string> QueryPragmaText(sqlite3* db, const char* sql) {
  XINS_ASSIGN_OR_RETURN(Statement stmt, Statement::Prepare(db, sql));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  if (!row) return absl::InternalError(absl::StrCat(sql, " returned no row"));
  return stmt.ColumnText(0);
}

}  // namespace

namespace internal {

absl::Status ValidateVenueFields(const Venue& venue) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(venue.id));
  XINS_RETURN_IF_ERROR(
      ValidateText("venue name", venue.name, kMaxVenueNameBytes));
  return ValidateText("venue description", venue.description,
                      kMaxVenueDescriptionBytes);
}

bool IsValidUtf8(absl::string_view s) {
  size_t i = 0;
  while (i < s.size()) {
    unsigned char c = static_cast<unsigned char>(s[i]);
    size_t extra;
    uint32_t code;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xE0) == 0xC0) {
      extra = 1;
      code = c & 0x1F;
    } else if ((c & 0xF0) == 0xE0) {
      extra = 2;
      code = c & 0x0F;
    } else if ((c & 0xF8) == 0xF0) {
      extra = 3;
      code = c & 0x07;
    } else {
      return false;
    }
    if (i + extra >= s.size()) return false;  // Truncated sequence.
    for (size_t k = 1; k <= extra; ++k) {
      unsigned char cc = static_cast<unsigned char>(s[i + k]);
      if ((cc & 0xC0) != 0x80) return false;
      code = (code << 6) | (cc & 0x3F);
    }
    // Reject overlong forms, surrogates and code points beyond U+10FFFF.
    if ((extra == 1 && code < 0x80) || (extra == 2 && code < 0x800) ||
        (extra == 3 && code < 0x10000) || code > 0x10FFFF ||
        (code >= 0xD800 && code <= 0xDFFF)) {
      return false;
    }
    i += extra + 1;
  }
  return true;
}

absl::Status ValidateText(absl::string_view field, absl::string_view value,
                          size_t max_bytes) {
  if (value.size() > max_bytes) {
    return absl::InvalidArgumentError(absl::StrCat(field, " is ", value.size(),
                                                   " bytes long; the limit is ",
                                                   max_bytes, " bytes"));
  }
  if (value.find('\0') != absl::string_view::npos || !IsValidUtf8(value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " must be valid UTF-8 text without NUL bytes"));
  }
  return absl::OkStatus();
}

absl::Status VenueNotFound(absl::string_view id) {
  return absl::NotFoundError(absl::StrCat(
      "no venue with id '", id, "'; list the venues to see which exist"));
}

absl::StatusOr<Venue> ReadVenueById(sqlite3* db, std::string_view id) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(id));
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db, absl::StrCat("SELECT ", kVenueColumns,
                                          " FROM venues WHERE id = ?1")));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(id)));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  if (!row) return VenueNotFound(AbslView(id));
  return ReadVenue(stmt);
}

}  // namespace internal

absl::Status ValidateVenueId(std::string_view id) {
  auto allowed_first = [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9');
  };
  bool ok = !id.empty() && id.size() <= kMaxVenueIdBytes &&
            allowed_first(id[0]) &&
            std::all_of(id.begin() + 1, id.end(), [&](char c) {
              return allowed_first(c) || c == '_' || c == '-';
            });
  if (ok) return absl::OkStatus();
  std::string shown(id.substr(0, 80));
  return absl::InvalidArgumentError(absl::StrCat(
      "invalid venue id '", absl::CHexEscape(shown),
      id.size() > 80 ? "...'" : "'",
      ": a venue id is 1 to 63 characters from [a-z0-9_-] starting with a "
      "lowercase letter or digit (regex [a-z0-9][a-z0-9_-]{0,62})"));
}

bool StoreOptions::IsValid(std::string* why) const {
  if (busy_timeout_ms < 0 || busy_timeout_ms > 600000) {
    if (why != nullptr) {
      *why = absl::StrCat("busy_timeout_ms is ", busy_timeout_ms,
                          "; it must be in [0, 600000] milliseconds");
    }
    return false;
  }
  return true;
}

absl::StatusOr<std::unique_ptr<Store>> Store::Open(
    const std::string& path, const StoreOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) {
    return absl::InvalidArgumentError(absl::StrCat("StoreOptions: ", why));
  }
  if (path.empty()) {
    return absl::InvalidArgumentError(
        "the map store path is empty; pass a file path such as var/xins.db");
  }
  const bool in_memory = path == kMemoryPath;
  if (!in_memory) {
    std::string dir = DirectoryOf(path);
    struct stat st;
    if (stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
      return absl::FailedPreconditionError(absl::StrCat(
          "cannot open map store '", path, "': directory '", dir,
          "' does not exist; create it first or choose another path"));
    }
    if (stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
      return absl::FailedPreconditionError(
          absl::StrCat("cannot open map store '", path,
                       "': it is a directory; pass a file path"));
    }
  }

  sqlite3* raw = nullptr;
  int rc = sqlite3_open_v2(
      path.c_str(), &raw,
      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
      nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) {
    return SqliteError(rc, db.get(),
                       absl::StrCat("cannot open map store '", path, "'"));
  }
  if (sqlite3_db_readonly(db.get(), "main") == 1) {
    return absl::FailedPreconditionError(absl::StrCat(
        "map store '", path,
        "' can only be opened read-only; give xinsd write permission on the "
        "file and its directory"));
  }
  rc = sqlite3_busy_timeout(db.get(), options.busy_timeout_ms);
  if (rc != SQLITE_OK) {
    return SqliteError(rc, db.get(), "setting the busy timeout");
  }
  XINS_RETURN_IF_ERROR(Exec(db.get(), "PRAGMA foreign_keys = ON"));
  XINS_RETURN_IF_ERROR(QuickCheck(db.get(), path));

  XINS_ASSIGN_OR_RETURN(std::string mode,
                        QueryPragmaText(db.get(), "PRAGMA journal_mode = WAL"));
  const char* expected_mode = in_memory ? "memory" : "wal";
  if (mode != expected_mode) {
    return absl::FailedPreconditionError(absl::StrCat(
        "map store '", path, "': could not switch to WAL journal mode (got '",
        mode, "'); put the file on a local file system that supports it"));
  }
  XINS_ASSIGN_OR_RETURN(int version, Migrate(db.get(), path));

  // The read connection (see "Thread-safety" in store.h), opened after the
  // migration so that it never sees an older schema.
  DbHandle read_db;
  if (!in_memory) {
    raw = nullptr;
    rc = sqlite3_open_v2(path.c_str(), &raw,
                         SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX, nullptr);
    read_db.reset(raw);
    if (rc != SQLITE_OK) {
      return SqliteError(
          rc, read_db.get(),
          absl::StrCat("cannot open the read connection to map store '", path,
                       "'"));
    }
    rc = sqlite3_busy_timeout(read_db.get(), options.busy_timeout_ms);
    if (rc != SQLITE_OK) {
      return SqliteError(rc, read_db.get(), "setting the busy timeout");
    }
    XINS_RETURN_IF_ERROR(Exec(read_db.get(), "PRAGMA query_only = ON"));
  }
  sqlite3* read = read_db != nullptr ? read_db.release() : db.get();
  return std::unique_ptr<Store>(
      new Store(path, options, db.release(), read, version));
}

Store::Store(std::string path, StoreOptions options, sqlite3* db,
             sqlite3* read_db, int schema_version)
    : path_(std::move(path)),
      options_(std::move(options)),
      db_(db),
      read_mu_(read_db == db ? &mu_ : &own_read_mu_),
      read_db_(read_db),
      schema_version_(schema_version) {}

Store::~Store() {
  // The write connection closes last: as the last connection to the file, it
  // checkpoints the WAL and removes it.
  if (read_db_ != db_) internal::DbCloser()(read_db_);
  internal::DbCloser()(db_);
}

int Store::schema_version() const { return schema_version_; }

int64_t Store::NowUnixMs() const {
  if (options_.now_unix_ms) return options_.now_unix_ms();
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

absl::StatusOr<ConnectionInfo> Store::GetConnectionInfo() const {
  std::lock_guard<std::mutex> lock(mu_);
  ConnectionInfo info;
  XINS_ASSIGN_OR_RETURN(info.journal_mode,
                        QueryPragmaText(db_, "PRAGMA journal_mode"));
  XINS_ASSIGN_OR_RETURN(std::string fk,
                        QueryPragmaText(db_, "PRAGMA foreign_keys"));
  info.foreign_keys = fk == "1";
  XINS_ASSIGN_OR_RETURN(std::string timeout,
                        QueryPragmaText(db_, "PRAGMA busy_timeout"));
  if (!absl::SimpleAtoi(timeout, &info.busy_timeout_ms)) {
    return absl::InternalError(
        absl::StrCat("PRAGMA busy_timeout returned '", timeout, "'"));
  }
  return info;
}

absl::StatusOr<Venue> Store::CreateVenue(const Venue& venue) {
  XINS_RETURN_IF_ERROR(internal::ValidateVenueFields(venue));
  Venue stored;
  stored.id = venue.id;
  stored.name = venue.name;
  stored.description = venue.description;
  stored.created_unix_ms = NowUnixMs();
  stored.updated_unix_ms = stored.created_unix_ms;
  stored.published_version = 0;

  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_,
                         "INSERT INTO venues(id, name, description, "
                         "created_unix_ms, updated_unix_ms, published_version) "
                         "VALUES (?1, ?2, ?3, ?4, ?5, 0)"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, stored.id));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, stored.name));
  XINS_RETURN_IF_ERROR(stmt.BindText(3, stored.description));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(4, stored.created_unix_ms));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(5, stored.updated_unix_ms));
  absl::Status status = stmt.Run();
  if (!status.ok()) {
    if ((sqlite3_errcode(db_) & 0xff) == SQLITE_CONSTRAINT) {
      return absl::AlreadyExistsError(absl::StrCat(
          "a venue with id '", stored.id,
          "' already exists; choose another id or update that venue"));
    }
    return status;
  }
  return stored;
}

absl::StatusOr<Venue> Store::GetVenue(std::string_view id) const {
  std::lock_guard<std::mutex> lock(*read_mu_);
  return internal::ReadVenueById(read_db_, id);
}

absl::StatusOr<VenuePage> Store::ListVenues(int page_size,
                                            std::string_view page_token) const {
  if (page_size <= 0) page_size = kDefaultPageSize;
  page_size = std::min(page_size, kMaxPageSize);
  XINS_ASSIGN_OR_RETURN(std::string after,
                        DecodePageToken(AbslView(page_token)));

  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(read_db_, absl::StrCat("SELECT ", kVenueColumns,
                                                " FROM venues WHERE id > ?1 "
                                                "ORDER BY id LIMIT ?2")));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, after));
  // One extra row tells whether there is a next page.
  XINS_RETURN_IF_ERROR(stmt.BindInt64(2, page_size + 1));
  VenuePage page;
  bool more = false;
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
    if (!row) break;
    if (static_cast<int>(page.venues.size()) == page_size) {
      more = true;
      break;
    }
    page.venues.push_back(ReadVenue(stmt));
  }
  if (more) page.next_page_token = EncodePageToken(page.venues.back().id);
  return page;
}

absl::StatusOr<Venue> Store::UpdateVenue(const Venue& venue) {
  XINS_RETURN_IF_ERROR(internal::ValidateVenueFields(venue));
  const int64_t now = NowUnixMs();
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(
          db_,
          "UPDATE venues SET name = ?2, description = ?3, "
          "updated_unix_ms = max(?4, created_unix_ms) WHERE id = ?1"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, venue.id));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, venue.name));
  XINS_RETURN_IF_ERROR(stmt.BindText(3, venue.description));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(4, now));
  XINS_RETURN_IF_ERROR(stmt.Run());
  if (sqlite3_changes(db_) == 0) return internal::VenueNotFound(venue.id);
  return internal::ReadVenueById(db_, venue.id);
}

absl::Status Store::DeleteVenue(std::string_view id) {
  XINS_RETURN_IF_ERROR(ValidateVenueId(id));
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_, "DELETE FROM venues WHERE id = ?1"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(id)));
  XINS_RETURN_IF_ERROR(stmt.Run());
  if (sqlite3_changes(db_) == 0) return internal::VenueNotFound(AbslView(id));
  return absl::OkStatus();
}

absl::StatusOr<std::vector<MapVersion>> Store::ListVersions(
    std::string_view venue_id) const {
  std::lock_guard<std::mutex> lock(*read_mu_);
  // Both reads in one transaction, so the venue cannot vanish between them.
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> snapshot,
                        Transaction::BeginRead(read_db_));
  XINS_RETURN_IF_ERROR(internal::ReadVenueById(read_db_, venue_id).status());
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(read_db_,
                         "SELECT venue_id, version, created_unix_ms, note, "
                         "floors, fingerprints FROM map_versions "
                         "WHERE venue_id = ?1 ORDER BY version"));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  std::vector<MapVersion> versions;
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
    if (!row) break;
    MapVersion version;
    version.venue_id = stmt.ColumnText(0);
    version.version = stmt.ColumnInt64(1);
    version.created_unix_ms = stmt.ColumnInt64(2);
    version.note = stmt.ColumnText(3);
    version.floors = static_cast<int32_t>(stmt.ColumnInt64(4));
    version.fingerprints = stmt.ColumnInt64(5);
    versions.push_back(std::move(version));
  }
  return versions;
}

}  // namespace xins::mapstore
