#include "xins/server/checkpoints.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include "absl/strings/str_cat.h"
#include "xins/server/log.h"

namespace xins::server {
namespace {

constexpr char kMagic[] = "XCP1";
constexpr size_t kMagicBytes = 4;
constexpr size_t kMacBytes = 32;

std::string Mac(const std::string& key, const std::string& session_id,
                const std::string& payload) {
  std::string message = session_id + "\n" + payload;
  unsigned char out[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()),
       reinterpret_cast<const unsigned char*>(message.data()), message.size(), out, &len);
  return std::string(reinterpret_cast<const char*>(out), len);
}

}  // namespace

std::string Checkpoints::Seal(const std::string& key, const std::string& session_id,
                              const std::string& payload) {
  return std::string(kMagic, kMagicBytes) + Mac(key, session_id, payload) + payload;
}

absl::StatusOr<std::string> Checkpoints::Unseal(const std::string& key,
                                                const std::string& session_id,
                                                const std::string& sealed) {
  if (sealed.size() < kMagicBytes + kMacBytes ||
      sealed.compare(0, kMagicBytes, kMagic, kMagicBytes) != 0) {
    return absl::PermissionDeniedError("the session's checkpoint is not one of xins'");
  }
  std::string payload = sealed.substr(kMagicBytes + kMacBytes);
  const std::string expected = Mac(key, session_id, payload);
  if (CRYPTO_memcmp(expected.data(), sealed.data() + kMagicBytes, kMacBytes) != 0) {
    return absl::PermissionDeniedError(
        "the session's checkpoint fails its HMAC check (changed, or sealed under another "
        "--checkpoint-key-file); it is not used");
  }
  return payload;
}

Checkpoints::Checkpoints(Redis* redis, CheckpointOptions options, MetricsRegistry* metrics)
    : redis_(redis), options_(std::move(options)), metrics_(metrics) {
  writer_ = std::thread([this] { Run(); });
}

Checkpoints::~Checkpoints() { Stop(); }

void Checkpoints::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return;
    stopping_ = true;
  }
  cv_.notify_all();
  if (writer_.joinable()) writer_.join();
}

void Checkpoints::Enqueue(const std::string& session_id, v1::SessionCheckpoint checkpoint,
                          Written written) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return;
    Pending& p = pending_[session_id];
    p.erase = false;
    p.checkpoint = std::move(checkpoint);
    p.written = std::move(written);
  }
  cv_.notify_one();
}

void Checkpoints::EnqueueErase(const std::string& session_id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return;
    Pending& p = pending_[session_id];
    p.erase = true;
    p.written = nullptr;
  }
  cv_.notify_one();
}

absl::Status Checkpoints::Write(const std::string& session_id,
                                const v1::SessionCheckpoint& checkpoint) {
  std::string payload;
  checkpoint.SerializeToString(&payload);
  const std::string sealed = Seal(options_.key, session_id, payload);
  const std::string ttl_ms = std::to_string(
      std::chrono::duration_cast<std::chrono::milliseconds>(options_.ttl).count());
  auto reply = redis_->Command({"SET", std::string(kKeyPrefix) + session_id, sealed, "PX", ttl_ms});
  metrics_->Add(metric::kCheckpoints, {{"result", reply.ok() ? "ok" : "error"}});
  if (reply.ok()) metrics_->Observe(metric::kCheckpointBytes, {}, static_cast<double>(sealed.size()));
  return reply.status();
}

absl::StatusOr<v1::SessionCheckpoint> Checkpoints::Read(const std::string& session_id) {
  auto reply = redis_->Command({"GET", std::string(kKeyPrefix) + session_id});
  if (!reply.ok()) {
    return absl::UnavailableError(absl::StrCat(
        "cannot resume this session here: the fleet's session store (Redis) is unavailable (",
        reply.status().message(), "); retry in a few seconds"));
  }
  if (reply->type != RedisReply::Type::kString) {
    return absl::NotFoundError("no checkpoint of this session in the fleet");
  }
  auto payload = Unseal(options_.key, session_id, reply->str);
  if (!payload.ok()) return payload.status();
  v1::SessionCheckpoint checkpoint;
  if (!checkpoint.ParseFromString(*payload)) {
    return absl::PermissionDeniedError("the session's checkpoint does not decode");
  }
  return checkpoint;
}

void Checkpoints::Flush(std::chrono::milliseconds limit) {
  std::unique_lock<std::mutex> lock(mu_);
  idle_cv_.wait_for(lock, limit, [this] { return pending_.empty() && !writing_; });
}

void Checkpoints::Run() {
  for (;;) {
    std::string id;
    Pending p;
    {
      std::unique_lock<std::mutex> lock(mu_);
      writing_ = false;
      if (pending_.empty()) idle_cv_.notify_all();
      cv_.wait(lock, [this] { return stopping_ || !pending_.empty(); });
      if (pending_.empty()) return;  // stopping, nothing left
      auto it = pending_.begin();
      id = it->first;
      p = std::move(it->second);
      pending_.erase(it);
      writing_ = true;
    }
    if (p.erase) {
      (void)redis_->Command({"DEL", std::string(kKeyPrefix) + id});
    } else if (Write(id, p.checkpoint).ok() && p.written) {
      p.written(p.checkpoint.batch_seq());
    }
  }
}

}  // namespace xins::server
