// A fleet's session checkpoints in Redis (xinsd --redis with --checkpoint-key-file), so that a
// Track session resumes on any replica (docs/design.md, "The fleet").
//
// Each replica checkpoints every Track session it holds about every interval (after a batch,
// on the session's own queue: engine::SessionEngine::SaveState), when its stream breaks, and
// when the replica drains (SIGTERM). A checkpoint is a v1::SessionCheckpoint (the start, the
// pinned version, the engine state, the newest batch it holds, the resume token's SHA-256),
// stored under kKeyPrefix + session id with the idle timeout as its TTL and sealed:
//   "XCP1" | HMAC-SHA256(key, session id "\n" payload) | payload
// so a checkpoint that was changed, or written under another key, or copied to another
// session's id, is refused. Writes go through one writer thread, so a slow or stopped Redis
// never holds up a batch; a newer checkpoint of a session replaces one still waiting. With
// Redis down, sessions go on without checkpoints (counted, and logged by Redis).
#ifndef XINS_SERVER_CHECKPOINTS_H_
#define XINS_SERVER_CHECKPOINTS_H_

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "xins/server/metrics.h"
#include "xins/server/redis.h"
#include "xins/v1/checkpoint.pb.h"

namespace xins::server {

struct CheckpointOptions {
  std::string key;  // the HMAC key (--checkpoint-key-file)
  std::chrono::milliseconds interval{5000};
  std::chrono::seconds ttl{300};  // the session idle timeout
};

class Checkpoints {
 public:
  static constexpr char kKeyPrefix[] = "xins:session:";
  using Written = std::function<void(uint64_t batch_seq)>;

  Checkpoints(Redis* redis, CheckpointOptions options, MetricsRegistry* metrics);
  ~Checkpoints();  // Stop()

  const CheckpointOptions& options() const { return options_; }

  // Queues a session's checkpoint for the writer thread; `written` (may be empty) runs there
  // once it is stored. A newer checkpoint of the session replaces one not yet written.
  void Enqueue(const std::string& session_id, v1::SessionCheckpoint checkpoint,
               Written written);
  // Queues the removal of a session's checkpoint (it ended cleanly).
  void EnqueueErase(const std::string& session_id);
  // Stores a checkpoint now, on the caller's thread.
  absl::Status Write(const std::string& session_id, const v1::SessionCheckpoint& checkpoint);
  // The session's checkpoint: NOT_FOUND if Redis has none (it expired, or never was),
  // UNAVAILABLE when Redis cannot be asked, PERMISSION_DENIED when its seal does not verify.
  absl::StatusOr<v1::SessionCheckpoint> Read(const std::string& session_id);
  // Waits until the writer's queue is empty, at most `limit`.
  void Flush(std::chrono::milliseconds limit);
  void Stop();

  // The sealed form, and its check (PERMISSION_DENIED, saying why).
  static std::string Seal(const std::string& key, const std::string& session_id,
                          const std::string& payload);
  static absl::StatusOr<std::string> Unseal(const std::string& key,
                                            const std::string& session_id,
                                            const std::string& sealed);

 private:
  struct Pending {
    bool erase = false;
    v1::SessionCheckpoint checkpoint;
    Written written;
  };
  void Run();

  Redis* const redis_;
  const CheckpointOptions options_;
  MetricsRegistry* const metrics_;
  std::mutex mu_;
  std::condition_variable cv_;       // work for the writer, or stopping
  std::condition_variable idle_cv_;  // the queue went empty
  std::map<std::string, Pending> pending_;
  bool writing_ = false;
  bool stopping_ = false;
  std::thread writer_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_CHECKPOINTS_H_
