// Small RAII helpers around the SQLite C API, private to xins_mapstore.
//
// Nothing here is thread-safe by itself: callers (xins::mapstore::Store)
// serialise all use of a connection with their own mutex.
#ifndef XINS_MAPSTORE_SRC_SQLITE_UTIL_H_
#define XINS_MAPSTORE_SRC_SQLITE_UTIL_H_

#include <sqlite3.h>

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace xins::mapstore::internal {

// Debian's Abseil is built with its own absl::string_view
// (ABSL_USES_STD_STRING_VIEW is off), which does not convert implicitly from
// std::string_view. The public API uses std::string_view; internal code
// converts once with AbslView.
inline absl::string_view AbslView(std::string_view s) {
  return absl::string_view(s.data(), s.size());
}

// Closes a connection with sqlite3_close_v2 (which defers the close until every
// statement is finalised, so it never fails with SQLITE_BUSY).
struct DbCloser {
  void operator()(sqlite3* db) const;
};
using DbHandle = std::unique_ptr<sqlite3, DbCloser>;

// Maps a SQLite result code to an absl::Status. `what` says what was being done
// ("inserting venue 'x'"); the SQLite message of `db` (when given) and the code
// name are appended.
//   SQLITE_BUSY / SQLITE_LOCKED     -> UNAVAILABLE (another writer holds the
//   lock; retry) SQLITE_CORRUPT / SQLITE_NOTADB  -> DATA_LOSS SQLITE_FULL ->
//   RESOURCE_EXHAUSTED SQLITE_READONLY / SQLITE_PERM / SQLITE_CANTOPEN /
//   SQLITE_AUTH -> FAILED_PRECONDITION SQLITE_CONSTRAINT               ->
//   FAILED_PRECONDITION anything else                   -> INTERNAL
absl::Status SqliteError(int rc, sqlite3* db, absl::string_view what);

// Runs one or more SQL statements that return no rows of interest.
absl::Status Exec(sqlite3* db, const std::string& sql);

// A prepared statement. Move-only; finalised on destruction.
class Statement {
 public:
  static absl::StatusOr<Statement> Prepare(sqlite3* db, absl::string_view sql);

  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement();

  // Parameter indexes are 1-based, as in sqlite3_bind_*. Text is copied
  // (SQLITE_TRANSIENT).
  absl::Status BindText(int index, absl::string_view value);
  // Binds `value` as a BLOB (copied), not as text.
  absl::Status BindBlob(int index, absl::string_view value);
  absl::Status BindInt64(int index, int64_t value);
  absl::Status BindDouble(int index, double value);

  // Steps once: true if a row is available, false when the statement is done.
  absl::StatusOr<bool> Step();
  // Steps until done, ignoring any rows.
  absl::Status Run();
  // Resets the statement to run again and clears its bindings.
  void Reset();

  // Column indexes are 0-based, as in sqlite3_column_*.
  std::string ColumnText(int index) const;
  // The bytes of a BLOB (or TEXT) column; empty for NULL.
  std::string ColumnBlob(int index) const;
  int64_t ColumnInt64(int index) const;
  double ColumnDouble(int index) const;
  int ColumnType(int index) const;

 private:
  Statement(sqlite3* db, sqlite3_stmt* stmt) : db_(db), stmt_(stmt) {}

  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
};

// BEGIN IMMEDIATE ... COMMIT. The destructor rolls back if Commit() was not
// reached (or failed), so an early `return status;` leaves the database
// unchanged.
//
// BeginRead() starts a deferred transaction (plain BEGIN) for a group of
// reads that must see one snapshot; it takes no write lock, and its
// destructor simply ends it (a rollback of a read-only transaction).
class Transaction {
 public:
  static absl::StatusOr<std::unique_ptr<Transaction>> BeginImmediate(
      sqlite3* db);
  static absl::StatusOr<std::unique_ptr<Transaction>> BeginRead(sqlite3* db);
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  ~Transaction();

  absl::Status Commit();

 private:
  explicit Transaction(sqlite3* db) : db_(db) {}

  sqlite3* db_;
  bool done_ = false;
};

}  // namespace xins::mapstore::internal

#endif  // XINS_MAPSTORE_SRC_SQLITE_UTIL_H_
