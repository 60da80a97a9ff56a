// Structured logging: one JSON object per line on stderr (JSON lines), e.g.
//   {"ts_ms":1765650000000,"level":"info","msg":"listening","grpc":"127.0.0.1:50051"}
// Never log tokens or raw positions at info level.
#ifndef XINS_SERVER_LOG_H_
#define XINS_SERVER_LOG_H_

#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>

namespace xins::server {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };

void SetLogLevel(LogLevel level);

// Writes one line atomically. `fields` are extra string key/value pairs.
void Log(LogLevel level, std::string_view msg,
         std::initializer_list<std::pair<std::string_view, std::string_view>> fields = {});

}  // namespace xins::server

#endif  // XINS_SERVER_LOG_H_
