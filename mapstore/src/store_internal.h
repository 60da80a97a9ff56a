// Helpers shared by store.cc (file, schema, venues, versions) and
// store_maps.cc (floors, landmarks, fingerprints, publish content, device
// state), private to xins_mapstore.
#ifndef XINS_MAPSTORE_SRC_STORE_INTERNAL_H_
#define XINS_MAPSTORE_SRC_STORE_INTERNAL_H_

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sqlite_util.h"
#include "xins/mapstore/store.h"

// Early-return helpers (absl has no public ASSIGN_OR_RETURN).
#define XINS_RETURN_IF_ERROR(expr)               \
  do {                                           \
    absl::Status xins_status_ = (expr);          \
    if (!xins_status_.ok()) return xins_status_; \
  } while (false)

#define XINS_CONCAT_INNER(a, b) a##b
#define XINS_CONCAT(a, b) XINS_CONCAT_INNER(a, b)
#define XINS_ASSIGN_OR_RETURN(lhs, expr) \
  XINS_ASSIGN_OR_RETURN_IMPL(XINS_CONCAT(xins_statusor_, __LINE__), lhs, expr)
#define XINS_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                               \
  if (!tmp.ok()) return tmp.status();              \
  lhs = std::move(*tmp)

namespace xins::mapstore::internal {

// True if `s` is well-formed UTF-8 (no overlong forms, surrogates or code
// points beyond U+10FFFF).
bool IsValidUtf8(absl::string_view s);

// INVALID_ARGUMENT unless `value` is valid UTF-8 without NUL bytes and at most
// `max_bytes` long; the message names `field`.
absl::Status ValidateText(absl::string_view field, absl::string_view value,
                          size_t max_bytes);

// INVALID_ARGUMENT unless the venue's id, name and description fit (Venue).
absl::Status ValidateVenueFields(const Venue& venue);

// The NOT_FOUND error for a venue id.
absl::Status VenueNotFound(absl::string_view id);

// Reads the venue `id` on connection `db` (the caller holds its mutex).
// INVALID_ARGUMENT for a malformed id, NOT_FOUND if absent.
absl::StatusOr<Venue> ReadVenueById(sqlite3* db, std::string_view id);

}  // namespace xins::mapstore::internal

#endif  // XINS_MAPSTORE_SRC_STORE_INTERNAL_H_
