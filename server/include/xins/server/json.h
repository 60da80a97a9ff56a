// Small JSON helpers for hand-written bodies (log lines, error bodies). Message bodies of the
// API use protobuf's own JSON mapping instead (google/protobuf/util/json_util.h).
#ifndef XINS_SERVER_JSON_H_
#define XINS_SERVER_JSON_H_

#include <string>
#include <string_view>

namespace xins::server {

// `s` as a JSON string literal, quotes included; control characters escaped (RFC 8259). The
// result is always valid JSON text: `s` may echo client bytes (an error message quoting a bad
// line), so each byte that is not part of well-formed UTF-8 becomes U+FFFD.
std::string JsonQuote(std::string_view s);

}  // namespace xins::server

#endif  // XINS_SERVER_JSON_H_
