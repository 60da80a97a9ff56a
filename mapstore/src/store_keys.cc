// The app keys of xins::mapstore::Store (ApiKeyRecord, schema v6's api_keys table).
#include <sqlite3.h>

#include <cmath>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "sqlite_util.h"
#include "store_internal.h"
#include "xins/mapstore/store.h"

namespace xins::mapstore {
namespace {

using internal::AbslView;
using internal::ReadVenueById;
using internal::Statement;
using internal::Transaction;

constexpr size_t kMaxKeyNameBytes = 200;
constexpr char kKeyColumns[] =
    "id, venue_id, name, secret_sha256, max_sessions, session_starts_per_min, requests_per_s, "
    "bytes_per_s, created_unix_ms, revoked_unix_ms";

bool IsLowerHex(std::string_view s, size_t size) {
  if (s.size() != size) return false;
  for (char c : s) {
    if (!absl::ascii_isdigit(c) && (c < 'a' || c > 'f')) return false;
  }
  return true;
}

absl::Status ValidateKey(const ApiKeyRecord& k) {
  if (!IsLowerHex(k.id, 16)) {
    return absl::InvalidArgumentError("an app key's id is 16 lowercase hex characters");
  }
  if (!IsLowerHex(k.secret_sha256, 64)) {
    return absl::InvalidArgumentError("an app key's secret_sha256 is 64 lowercase hex characters");
  }
  if (absl::Status st = internal::ValidateText("name", AbslView(k.name), kMaxKeyNameBytes);
      !st.ok()) {
    return st;
  }
  if (k.max_sessions < 0) return absl::InvalidArgumentError("max_sessions must be >= 0");
  for (const auto& [field, v] : {std::pair<const char*, double>{"session_starts_per_min",
                                                                 k.session_starts_per_min},
                                 {"requests_per_s", k.requests_per_s},
                                 {"bytes_per_s", k.bytes_per_s}}) {
    if (!(v >= 0) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(absl::StrCat(field, " must be a finite number >= 0"));
    }
  }
  return absl::OkStatus();
}

ApiKeyRecord ReadKey(const Statement& stmt) {
  ApiKeyRecord k;
  k.id = stmt.ColumnText(0);
  k.venue_id = stmt.ColumnText(1);
  k.name = stmt.ColumnText(2);
  k.secret_sha256 = stmt.ColumnText(3);
  k.max_sessions = stmt.ColumnInt64(4);
  k.session_starts_per_min = stmt.ColumnDouble(5);
  k.requests_per_s = stmt.ColumnDouble(6);
  k.bytes_per_s = stmt.ColumnDouble(7);
  k.created_unix_ms = stmt.ColumnInt64(8);
  k.revoked_unix_ms = stmt.ColumnInt64(9);
  return k;
}

// The key `key_id` of venue `venue_id` on `db` (its mutex held); NOT_FOUND if none.
absl::StatusOr<ApiKeyRecord> ReadKeyById(sqlite3* db, std::string_view venue_id,
                                         std::string_view key_id) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db, absl::StrCat("SELECT ", kKeyColumns,
                                          " FROM api_keys WHERE venue_id = ?1 AND id = ?2")));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, AbslView(key_id)));
  XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
  if (!row) {
    return absl::NotFoundError(absl::StrCat("venue '", AbslView(venue_id.substr(0, 64)),
                                            "' has no app key '", AbslView(key_id.substr(0, 64)),
                                            "'; ListApiKeys lists its keys"));
  }
  return ReadKey(stmt);
}

// Inserts `k` as it is, its times included, on `db` (its mutex held).
absl::Status InsertKey(sqlite3* db, const ApiKeyRecord& k) {
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db, absl::StrCat("INSERT INTO api_keys(", kKeyColumns,
                                          ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)")));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, k.id));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, k.venue_id));
  XINS_RETURN_IF_ERROR(stmt.BindText(3, k.name));
  XINS_RETURN_IF_ERROR(stmt.BindText(4, k.secret_sha256));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(5, k.max_sessions));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(6, k.session_starts_per_min));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(7, k.requests_per_s));
  XINS_RETURN_IF_ERROR(stmt.BindDouble(8, k.bytes_per_s));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(9, k.created_unix_ms));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(10, k.revoked_unix_ms));
  return stmt.Run();
}

}  // namespace

absl::Status Store::ReplaceApiKeys(const std::vector<ApiKeyRecord>& keys) {
  for (const ApiKeyRecord& k : keys) XINS_RETURN_IF_ERROR(ValidateKey(k));
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(std::unique_ptr<Transaction> transaction,
                        Transaction::BeginImmediate(db_));
  XINS_ASSIGN_OR_RETURN(Statement clear, Statement::Prepare(db_, "DELETE FROM api_keys"));
  XINS_RETURN_IF_ERROR(clear.Run());
  for (const ApiKeyRecord& k : keys) {
    if (!ReadVenueById(db_, k.venue_id).ok()) continue;  // a venue this replica lacks
    XINS_RETURN_IF_ERROR(InsertKey(db_, k));
  }
  return transaction->Commit();
}

absl::StatusOr<ApiKeyRecord> Store::CreateApiKey(const ApiKeyRecord& key) {
  XINS_RETURN_IF_ERROR(ValidateKey(key));
  ApiKeyRecord stored = key;
  stored.created_unix_ms = NowUnixMs();
  stored.revoked_unix_ms = 0;
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(Venue venue, ReadVenueById(db_, stored.venue_id));
  (void)venue;  // it exists
  absl::Status status = InsertKey(db_, stored);
  if (!status.ok() && (sqlite3_errcode(db_) & 0xff) == SQLITE_CONSTRAINT) {
    return absl::AlreadyExistsError(
        absl::StrCat("an app key with id '", stored.id, "' already exists"));
  }
  if (!status.ok()) return status;
  return stored;
}

absl::StatusOr<std::vector<ApiKeyRecord>> Store::ListApiKeys(std::string_view venue_id) const {
  std::lock_guard<std::mutex> lock(*read_mu_);
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(read_db_, absl::StrCat("SELECT ", kKeyColumns,
                                                " FROM api_keys WHERE ?1 = '' OR venue_id = ?1 "
                                                "ORDER BY created_unix_ms, id")));
  XINS_RETURN_IF_ERROR(stmt.BindText(1, AbslView(venue_id)));
  std::vector<ApiKeyRecord> out;
  while (true) {
    XINS_ASSIGN_OR_RETURN(bool row, stmt.Step());
    if (!row) break;
    out.push_back(ReadKey(stmt));
  }
  return out;
}

absl::StatusOr<ApiKeyRecord> Store::RevokeApiKey(std::string_view venue_id,
                                                 std::string_view key_id) {
  const int64_t now = NowUnixMs();
  std::lock_guard<std::mutex> lock(mu_);
  XINS_ASSIGN_OR_RETURN(ApiKeyRecord key, ReadKeyById(db_, venue_id, key_id));
  if (key.revoked_unix_ms != 0) return key;
  XINS_ASSIGN_OR_RETURN(
      Statement stmt,
      Statement::Prepare(db_, "UPDATE api_keys SET revoked_unix_ms = ?1 WHERE id = ?2"));
  XINS_RETURN_IF_ERROR(stmt.BindInt64(1, now));
  XINS_RETURN_IF_ERROR(stmt.BindText(2, key.id));
  XINS_RETURN_IF_ERROR(stmt.Run());
  key.revoked_unix_ms = now;
  return key;
}

}  // namespace xins::mapstore
