#include "sqlite_util.h"

#include <utility>

#include "absl/strings/str_cat.h"

namespace xins::mapstore::internal {

void DbCloser::operator()(sqlite3* db) const { sqlite3_close_v2(db); }

absl::Status SqliteError(int rc, sqlite3* db, absl::string_view what) {
  std::string detail = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  std::string message =
      absl::StrCat(what, ": ", detail, " (sqlite code ", rc, ")");
  switch (rc & 0xff) {
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return absl::UnavailableError(absl::StrCat(
          message,
          "; another connection holds the database lock, retry later"));
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return absl::DataLossError(message);
    case SQLITE_FULL:
      return absl::ResourceExhaustedError(
          absl::StrCat(message, "; free some disk space"));
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_CANTOPEN:
    case SQLITE_AUTH:
    case SQLITE_CONSTRAINT:
      return absl::FailedPreconditionError(message);
    default:
      return absl::InternalError(message);
  }
}

absl::Status Exec(sqlite3* db, const std::string& sql) {
  char* error = nullptr;
  int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error);
  if (rc == SQLITE_OK) return absl::OkStatus();
  std::string what = absl::StrCat("executing \"", sql, "\"");
  sqlite3_free(error);  // sqlite3_errmsg(db) still holds the same message.
  return SqliteError(rc, db, what);
}

absl::StatusOr<Statement> Statement::Prepare(sqlite3* db,
                                             absl::string_view sql) {
  sqlite3_stmt* stmt = nullptr;
  int rc = sqlite3_prepare_v2(db, sql.data(), static_cast<int>(sql.size()),
                              &stmt, nullptr);
  if (rc != SQLITE_OK) {
    sqlite3_finalize(stmt);
    return SqliteError(rc, db, absl::StrCat("preparing \"", sql, "\""));
  }
  return Statement(db, stmt);
}

Statement::Statement(Statement&& other) noexcept
    : db_(other.db_), stmt_(std::exchange(other.stmt_, nullptr)) {}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(stmt_);
    db_ = other.db_;
    stmt_ = std::exchange(other.stmt_, nullptr);
  }
  return *this;
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

absl::Status Statement::BindText(int index, absl::string_view value) {
  int rc = sqlite3_bind_text64(stmt_, index, value.data(), value.size(),
                               SQLITE_TRANSIENT, SQLITE_UTF8);
  if (rc == SQLITE_OK) return absl::OkStatus();
  return SqliteError(rc, db_, absl::StrCat("binding parameter ", index));
}

absl::Status Statement::BindBlob(int index, absl::string_view value) {
  // sqlite3_bind_blob64 with a null pointer binds NULL: use a valid pointer
  // for an empty blob.
  static const char kEmpty = 0;
  int rc =
      sqlite3_bind_blob64(stmt_, index, value.empty() ? &kEmpty : value.data(),
                          value.size(), SQLITE_TRANSIENT);
  if (rc == SQLITE_OK) return absl::OkStatus();
  return SqliteError(rc, db_, absl::StrCat("binding parameter ", index));
}

absl::Status Statement::BindDouble(int index, double value) {
  int rc = sqlite3_bind_double(stmt_, index, value);
  if (rc == SQLITE_OK) return absl::OkStatus();
  return SqliteError(rc, db_, absl::StrCat("binding parameter ", index));
}

absl::Status Statement::BindInt64(int index, int64_t value) {
  int rc = sqlite3_bind_int64(stmt_, index, value);
  if (rc == SQLITE_OK) return absl::OkStatus();
  return SqliteError(rc, db_, absl::StrCat("binding parameter ", index));
}

absl::StatusOr<bool> Statement::Step() {
  int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  return SqliteError(rc, db_,
                     absl::StrCat("running \"", sqlite3_sql(stmt_), "\""));
}

absl::Status Statement::Run() {
  while (true) {
    absl::StatusOr<bool> row = Step();
    if (!row.ok()) return row.status();
    if (!*row) return absl::OkStatus();
  }
}

void Statement::Reset() {
  // sqlite3_reset repeats the error of the last step, already reported.
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

std::string Statement::ColumnText(int index) const {
  const unsigned char* text = sqlite3_column_text(stmt_, index);
  int size = sqlite3_column_bytes(stmt_, index);
  if (text == nullptr) return std::string();
  return std::string(reinterpret_cast<const char*>(text),
                     static_cast<size_t>(size));
}

std::string Statement::ColumnBlob(int index) const {
  const void* data = sqlite3_column_blob(stmt_, index);
  int size = sqlite3_column_bytes(stmt_, index);
  if (data == nullptr) return std::string();
  return std::string(static_cast<const char*>(data), static_cast<size_t>(size));
}

double Statement::ColumnDouble(int index) const {
  return sqlite3_column_double(stmt_, index);
}

int64_t Statement::ColumnInt64(int index) const {
  return sqlite3_column_int64(stmt_, index);
}

int Statement::ColumnType(int index) const {
  return sqlite3_column_type(stmt_, index);
}

absl::StatusOr<std::unique_ptr<Transaction>> Transaction::BeginImmediate(
    sqlite3* db) {
  absl::Status status = Exec(db, "BEGIN IMMEDIATE");
  if (!status.ok()) return status;
  return std::unique_ptr<Transaction>(new Transaction(db));
}

absl::StatusOr<std::unique_ptr<Transaction>> Transaction::BeginRead(
    sqlite3* db) {
  absl::Status status = Exec(db, "BEGIN");
  if (!status.ok()) return status;
  return std::unique_ptr<Transaction>(new Transaction(db));
}

Transaction::~Transaction() {
  if (!done_) {
    // Ignore the result: after some errors SQLite has already rolled back.
    sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }
}

absl::Status Transaction::Commit() {
  absl::Status status = Exec(db_, "COMMIT");
  if (status.ok()) done_ = true;
  return status;
}

}  // namespace xins::mapstore::internal
