// xins_client's typed wrapper of Locator.Track, with reconnect-and-resume.
//
//   auto client = TrackClient::Start(channel, start, callbacks);   // blocks for TrackStarted
//   client->Send(batch);  ...                                       // from one thread
//   grpc::Status st = client->Finish();                             // half-close, wait
//
// When the stream breaks with UNAVAILABLE (connection lost, server restarting its listener or
// draining) or CANCELLED (a proxy reset it, e.g. HAProxy when its replica went away), the client reconnects with exponential backoff and resumes the session with its
// session_id and resume_token (TrackStart.resume_*, session_registry.h on the server). It then
// resends the batches the resumed session has not seen: those after TrackStarted.resume_from_seq,
// from a resend window of at most Options::max_unanswered batches. The window keeps each batch
// until an estimate or warning answered it and, when the server checkpoints the session
// (TrackStarted.checkpoint_interval_ms > 0, a fleet), until a TrackCheckpoint covers it: a
// resume on another replica continues from the newest checkpoint, so the batches after it are
// sent again. Their answers, already delivered once, are not passed to the callbacks again.
//
// Other statuses are final: Send and Finish return them (e.g. NOT_FOUND when the session
// expired while disconnected, ABORTED when another stream took the session over).
//
// The stream runs on gRPC's callback API: no thread of its own. Send queues the batch and
// returns (it waits only while Options::max_queued_writes batches are still unwritten, the
// back-pressure of a server that stops reading). Callbacks run on gRPC's threads, one at a time,
// in stream order, and must not block for long or call back into the client. Start, Send and
// Finish must be called from one thread (or serialised by the caller); they are where a broken
// stream is noticed and resumed, on the caller's thread.
#ifndef XINS_CLIENT_TRACK_CLIENT_H_
#define XINS_CLIENT_TRACK_CLIENT_H_

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "xins/v1/locator.grpc.pb.h"

namespace xins::client {

class TrackClient {
 public:
  struct Callbacks {
    std::function<void(const v1::TrackStarted&)> on_started;  // also after each resume
    std::function<void(const v1::TrackEstimate&)> on_estimate;
    std::function<void(const v1::TrackWarning&)> on_warning;
    // The whole smoothed trajectory, the last response of a stream Finish half-closed.
    std::function<void(const v1::TrackSmoothed&)> on_smoothed;
  };
  struct Options {
    int max_reconnects = 8;  // per break; then the broken stream's status is returned
    std::chrono::milliseconds initial_backoff{100};
    std::chrono::milliseconds max_backoff{5000};
    size_t max_unanswered = 256;  // resend window, batches
    size_t max_queued_writes = 64;  // Send waits while this many are not yet written
    // Per stream; zero = none. A deadline ends the stream with DEADLINE_EXCEEDED (final).
    std::chrono::milliseconds stream_deadline{0};
  };

  // Opens the stream, sends `start` and waits for TrackStarted. A refused start returns its
  // status (NOT_FOUND unknown venue, INVALID_ARGUMENT ...), after the same reconnect policy
  // for a broken stream.
  static std::unique_ptr<TrackClient> Start(std::shared_ptr<grpc::Channel> channel,
                                            const v1::TrackStart& start, Callbacks callbacks,
                                            grpc::Status* status);
  static std::unique_ptr<TrackClient> Start(std::shared_ptr<grpc::Channel> channel,
                                            const v1::TrackStart& start, Callbacks callbacks,
                                            const Options& options, grpc::Status* status);
  ~TrackClient();  // cancels the stream if Finish was not called

  // Sends one batch, reconnecting first if the stream broke. OK, or the final status.
  grpc::Status Send(const v1::SensorBatch& batch);
  // The same for a request holding a batch, kept (not copied) until the server answers it: a
  // caller that sends the same batches again and again (a load test) builds each once.
  grpc::Status Send(std::shared_ptr<const v1::TrackRequest> request);
  // Half-closes and waits until the server has answered and ended the stream (reconnecting
  // to deliver unanswered batches if it broke). Returns the final status.
  grpc::Status Finish();

  // The newest TrackStarted (session_id, resume_token, map_version, seed ...).
  v1::TrackStarted started() const;
  int reconnects() const;
  // How long each resume took, ms: from the broken stream noticed to the new TrackStarted
  // (backoff included).
  std::vector<double> resume_ms() const;

 private:
  class Call;  // one stream: a grpc::ClientBidiReactor (track_client.cc)

  TrackClient(std::shared_ptr<grpc::Channel> channel, v1::TrackStart start, Callbacks callbacks,
              Options options);
  // Opens a stream with `start_` (or the resume of started_), waits for TrackStarted and
  // queues the unanswered batches again. Retries a Broken() stream with backoff.
  grpc::Status Connect(bool resume);
  // UNAVAILABLE or CANCELLED: the stream broke on the way; resume it (see the file comment).
  static bool Broken(const grpc::Status& status);
  grpc::Status OpenOnce(bool resume);
  // Waits until the stream has ended and returns its final status.
  grpc::Status EndStream();
  // From the stream's reactions.
  void OnStarted(const v1::TrackStarted& started);
  void OnResponse(const v1::TrackResponse& response);
  void Answered(uint64_t seq);
  // Drops the window's batches that are answered and (with checkpoints) checkpointed.
  void DropSettledLocked();

  const std::shared_ptr<grpc::Channel> channel_;
  const std::unique_ptr<v1::Locator::Stub> stub_;
  const v1::TrackStart start_;
  const Callbacks callbacks_;
  const Options options_;

  std::unique_ptr<Call> call_;  // the current stream; null once ended
  bool finished_ = false;

  mutable std::mutex mu_;
  v1::TrackStarted started_;
  std::deque<std::shared_ptr<const v1::TrackRequest>> unanswered_;  // each holds a batch
  uint64_t answered_seq_ = 0;
  uint64_t checkpointed_seq_ = 0;  // the newest TrackCheckpoint
  uint64_t redelivered_until_ = 0;  // answers up to this batch were delivered before a resume
  int reconnects_ = 0;
  std::vector<double> resume_ms_;
};

}  // namespace xins::client

#endif  // XINS_CLIENT_TRACK_CLIENT_H_
