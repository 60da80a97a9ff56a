// Redis 7 through hiredis (Debian's 0.14, the synchronous API): a fleet's shared session
// checkpoints and its map notifications (pub/sub, map_sync.h). Every call has a timeout, and
// no error is fatal: Redis down means UNAVAILABLE with a message, and the caller goes on
// without it (docs/design.md, "The fleet").
#ifndef XINS_SERVER_REDIS_H_
#define XINS_SERVER_REDIS_H_

#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "xins/server/metrics.h"

struct redisContext;

namespace xins::server {

struct RedisOptions {
  std::string host = "127.0.0.1";
  int port = 6379;
  std::string password;  // sent with AUTH on connect (requirepass); empty: none
  std::chrono::milliseconds timeout{500};  // connecting, and each command
  std::string address() const;             // host:port, for messages
};

struct RedisReply {
  enum class Type { kNil, kString, kStatus, kInteger, kArray };
  Type type = Type::kNil;
  std::string str;  // kString, kStatus
  long long integer = 0;
  std::vector<RedisReply> elements;  // kArray
};

// One connection. Not thread-safe. After an I/O error it is broken: open a new one.
class RedisConnection {
 public:
  // Connects and authenticates. UNAVAILABLE when Redis cannot be reached;
  // FAILED_PRECONDITION when it refuses the password (saying which flag gives it).
  static absl::StatusOr<std::unique_ptr<RedisConnection>> Open(const RedisOptions& options);
  ~RedisConnection();
  RedisConnection(const RedisConnection&) = delete;
  RedisConnection& operator=(const RedisConnection&) = delete;

  // One command, its arguments binary-safe. An error reply is FAILED_PRECONDITION with
  // Redis' message; an I/O error or a timeout is UNAVAILABLE and breaks the connection.
  absl::StatusOr<RedisReply> Command(const std::vector<std::string_view>& args);
  // Pub/sub, after a SUBSCRIBE: the next message pushed, or nullopt when none came within
  // `wait` (the connection stays usable).
  absl::StatusOr<std::optional<RedisReply>> Next(std::chrono::milliseconds wait);
  bool broken() const { return broken_; }

 private:
  RedisConnection(redisContext* context, RedisOptions options)
      : context_(context), options_(std::move(options)) {}
  absl::Status IoError(const char* doing);

  redisContext* context_;
  const RedisOptions options_;
  bool broken_ = false;
};

// A connection that threads share, opened on demand: a command takes the mutex; one that
// fails on I/O drops the connection, and the next command reopens it, at most once per
// kReopenInterval (in between, commands fail at once with the last error). Tracks whether
// Redis is up (xins_redis_up) and logs each change.
class Redis {
 public:
  static constexpr std::chrono::seconds kReopenInterval{1};
  Redis(RedisOptions options, MetricsRegistry* metrics);
  ~Redis();

  absl::StatusOr<RedisReply> Command(const std::vector<std::string_view>& args);
  bool up() const;
  const RedisOptions& options() const { return options_; }

 private:
  void SetUp(bool up, const absl::Status& why);

  const RedisOptions options_;
  MetricsRegistry* metrics_;
  mutable std::mutex mu_;
  std::unique_ptr<RedisConnection> connection_;
  std::chrono::steady_clock::time_point next_open_{};
  absl::Status last_error_;
  bool up_ = false;
  bool ever_tried_ = false;
};

}  // namespace xins::server

#endif  // XINS_SERVER_REDIS_H_
