#include "xins/server/redis.h"

#include <poll.h>
#include <sys/time.h>

#include <hiredis/hiredis.h>

#include "absl/strings/str_cat.h"
#include "xins/server/log.h"

namespace xins::server {
namespace {

timeval ToTimeval(std::chrono::milliseconds ms) {
  timeval tv;
  tv.tv_sec = static_cast<time_t>(ms.count() / 1000);
  tv.tv_usec = static_cast<suseconds_t>((ms.count() % 1000) * 1000);
  return tv;
}

RedisReply Convert(const redisReply* r) {
  RedisReply out;
  switch (r->type) {
    case REDIS_REPLY_STRING:
      out.type = RedisReply::Type::kString;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_STATUS:
      out.type = RedisReply::Type::kStatus;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_INTEGER:
      out.type = RedisReply::Type::kInteger;
      out.integer = r->integer;
      break;
    case REDIS_REPLY_ARRAY:
      out.type = RedisReply::Type::kArray;
      for (size_t i = 0; i < r->elements; ++i) out.elements.push_back(Convert(r->element[i]));
      break;
    default:
      out.type = RedisReply::Type::kNil;
  }
  return out;
}

// The reply, or its error reply as FAILED_PRECONDITION; frees it.
absl::StatusOr<RedisReply> TakeReply(redisReply* r, const RedisOptions& options) {
  if (r->type == REDIS_REPLY_ERROR) {
    std::string message(r->str, r->len);
    freeReplyObject(r);
    return absl::FailedPreconditionError(
        absl::StrCat("redis at ", options.address(), " answered: ", message));
  }
  RedisReply out = Convert(r);
  freeReplyObject(r);
  return out;
}

}  // namespace

std::string RedisOptions::address() const { return absl::StrCat(host, ":", port); }

absl::StatusOr<std::unique_ptr<RedisConnection>> RedisConnection::Open(
    const RedisOptions& options) {
  redisContext* c = redisConnectWithTimeout(options.host.c_str(), options.port,
                                            ToTimeval(options.timeout));
  if (c == nullptr || c->err) {
    std::string why = c ? c->errstr : "out of memory";
    if (c) redisFree(c);
    return absl::UnavailableError(
        absl::StrCat("cannot connect to redis at ", options.address(), ": ", why));
  }
  redisSetTimeout(c, ToTimeval(options.timeout));
  std::unique_ptr<RedisConnection> conn(new RedisConnection(c, options));
  if (!options.password.empty()) {
    auto auth = conn->Command({"AUTH", options.password});
    if (!auth.ok()) {
      if (absl::IsFailedPrecondition(auth.status())) {
        return absl::FailedPreconditionError(absl::StrCat(
            "redis at ", options.address(),
            " refused the password in --redis-password-file (check it matches requirepass)"));
      }
      return auth.status();
    }
  }
  return conn;
}

RedisConnection::~RedisConnection() { redisFree(context_); }

absl::Status RedisConnection::IoError(const char* doing) {
  broken_ = true;
  return absl::UnavailableError(absl::StrCat("redis at ", options_.address(), ": ", doing,
                                             " failed: ", context_->errstr));
}

absl::StatusOr<RedisReply> RedisConnection::Command(const std::vector<std::string_view>& args) {
  if (broken_) return absl::UnavailableError("redis connection is broken");
  std::vector<const char*> argv;
  std::vector<size_t> lens;
  for (std::string_view a : args) {
    argv.push_back(a.data());
    lens.push_back(a.size());
  }
  void* r = redisCommandArgv(context_, static_cast<int>(argv.size()), argv.data(), lens.data());
  if (r == nullptr) return IoError(args.empty() ? "a command" : std::string(args[0]).c_str());
  return TakeReply(static_cast<redisReply*>(r), options_);
}

absl::StatusOr<std::optional<RedisReply>> RedisConnection::Next(std::chrono::milliseconds wait) {
  if (broken_) return absl::UnavailableError("redis connection is broken");
  void* r = nullptr;
  // A message already read into the buffer comes first; else wait on the socket, so that a
  // quiet channel is not mistaken for a timeout (which would break the context).
  if (redisReaderGetReply(context_->reader, &r) != REDIS_OK) return IoError("reading");
  if (r == nullptr) {
    pollfd p{context_->fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, static_cast<int>(wait.count()));
    if (ready == 0) return std::optional<RedisReply>();
    if (ready < 0) return IoError("poll");
    if (redisGetReply(context_, &r) != REDIS_OK || r == nullptr) return IoError("reading");
  }
  auto reply = TakeReply(static_cast<redisReply*>(r), options_);
  if (!reply.ok()) return reply.status();
  return std::optional<RedisReply>(*std::move(reply));
}

Redis::Redis(RedisOptions options, MetricsRegistry* metrics)
    : options_(std::move(options)), metrics_(metrics) {
  if (metrics_) metrics_->Set(metric::kRedisUp, {}, 0);
}

Redis::~Redis() = default;

void Redis::SetUp(bool up, const absl::Status& why) {
  if (metrics_) metrics_->Set(metric::kRedisUp, {}, up ? 1 : 0);
  if (up == up_ && ever_tried_) return;
  const bool first = !ever_tried_;
  ever_tried_ = true;
  up_ = up;
  if (up) {
    Log(LogLevel::kInfo, first ? "redis connected" : "redis is back",
        {{"redis", options_.address()}});
  } else {
    Log(LogLevel::kWarning, "redis unavailable; going on without it",
        {{"redis", options_.address()}, {"error", std::string(why.message())}});
  }
}

absl::StatusOr<RedisReply> Redis::Command(const std::vector<std::string_view>& args) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!connection_ || connection_->broken()) {
    connection_.reset();
    const auto now = std::chrono::steady_clock::now();
    if (now < next_open_) return last_error_;
    next_open_ = now + kReopenInterval;
    auto opened = RedisConnection::Open(options_);
    if (!opened.ok()) {
      last_error_ = opened.status();
      SetUp(false, last_error_);
      return last_error_;
    }
    connection_ = *std::move(opened);
  }
  auto reply = connection_->Command(args);
  if (!reply.ok() && connection_->broken()) {
    last_error_ = reply.status();
    SetUp(false, last_error_);
    return reply;
  }
  SetUp(true, absl::OkStatus());
  return reply;
}

bool Redis::up() const {
  std::lock_guard<std::mutex> lock(mu_);
  return up_;
}

}  // namespace xins::server
