#include "xins/client/track_client.h"

#include <algorithm>
#include <condition_variable>
#include <thread>

namespace xins::client {

// One Track stream on gRPC's callback API. The reactions (gRPC's threads) and the owner's
// calls (the caller's thread) meet under sync_->mu. Writes go out one at a time from queue_;
// a hold keeps the call from completing while the owner may still write, and is released once
// the writes are over (half-close, a break, a cancel) and none is in flight. OnDone is the last
// reaction: the owner deletes the Call once it has seen done_, so OnDone touches no member
// after it has released the (shared) mutex.
class TrackClient::Call final
    : public grpc::ClientBidiReactor<v1::TrackRequest, v1::TrackResponse> {
 public:
  Call(TrackClient* owner, const Options& options)
      : owner_(owner), max_queued_(std::max<size_t>(1, options.max_queued_writes)) {
    if (options.stream_deadline.count() > 0) {
      ctx_.set_deadline(std::chrono::system_clock::now() + options.stream_deadline);
    }
  }

  // Starts the call: a read, and `first` (the TrackStart request) as the first write.
  void Begin(v1::Locator::Stub* stub, std::shared_ptr<const v1::TrackRequest> first) {
    stub->async()->Track(&ctx_, this);
    AddHold();
    StartRead(&response_);
    Write(std::move(first));
    StartCall();
  }

  // Queues a write; false once the stream takes no more (broken, cancelled, half-closed).
  // Waits while max_queued_ writes are pending.
  bool Write(std::shared_ptr<const v1::TrackRequest> request) {
    const v1::TrackRequest* start = nullptr;
    {
      std::unique_lock<std::mutex> lock(sync_->mu);
      sync_->cv.wait(lock, [&] { return closed_ || queue_.size() < max_queued_; });
      if (closed_) return false;
      queue_.push_back(std::move(request));
      if (!writing_) {
        writing_ = true;
        start = queue_.front().get();
      }
    }
    if (start != nullptr) StartWrite(start);
    return true;
  }

  // Waits for TrackStarted; false if the stream ended (or answered otherwise) first.
  bool AwaitStarted() {
    std::unique_lock<std::mutex> lock(sync_->mu);
    sync_->cv.wait(lock, [&] { return started_ || done_; });
    return started_;
  }
  bool bad_first() const {
    std::lock_guard<std::mutex> lock(sync_->mu);
    return bad_first_;
  }

  void HalfClose() { Close(/*half_close=*/true); }
  void Cancel() {
    ctx_.TryCancel();
    Close(/*half_close=*/false);
  }

  grpc::Status AwaitDone() {
    std::unique_lock<std::mutex> lock(sync_->mu);
    sync_->cv.wait(lock, [&] { return done_; });
    return status_;
  }

  void OnWriteDone(bool ok) override {
    const v1::TrackRequest* next = nullptr;
    Settled after;
    {
      std::lock_guard<std::mutex> lock(sync_->mu);
      queue_.pop_front();
      if (!ok) {  // broken: nothing more goes out on this stream
        closed_ = broken_ = true;
        queue_.clear();
      }
      if (!queue_.empty()) {
        next = queue_.front().get();
      } else {
        writing_ = false;
        after = Settle();
      }
      sync_->cv.notify_all();
    }
    if (next != nullptr) StartWrite(next);
    Apply(after);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {  // the stream is over (ended by the server, or broken)
      Settled after;
      {
        std::lock_guard<std::mutex> lock(sync_->mu);
        if (!closed_) closed_ = broken_ = true;
        after = Settle();
        sync_->cv.notify_all();
      }
      Apply(after);
      return;
    }
    bool first;
    {
      std::lock_guard<std::mutex> lock(sync_->mu);
      first = !started_;
    }
    if (first) {
      if (!response_.has_started()) {
        {
          std::lock_guard<std::mutex> lock(sync_->mu);
          bad_first_ = true;
        }
        Cancel();
        return;  // no more reads: OnDone follows
      }
      owner_->OnStarted(response_.started());
      std::lock_guard<std::mutex> lock(sync_->mu);
      started_ = true;
      sync_->cv.notify_all();
    } else {
      owner_->OnResponse(response_);
    }
    StartRead(&response_);
  }

  void OnDone(const grpc::Status& status) override {
    const std::shared_ptr<Sync> sync = sync_;
    std::lock_guard<std::mutex> lock(sync->mu);
    status_ = status;
    done_ = true;
    sync->cv.notify_all();
  }

 private:
  struct Sync {
    std::mutex mu;
    std::condition_variable cv;
  };
  struct Settled {
    bool writes_done = false;
    bool remove_hold = false;
  };

  void Close(bool half_close) {
    Settled after;
    {
      std::lock_guard<std::mutex> lock(sync_->mu);
      if (!closed_) {
        closed_ = true;
        half_close_ = half_close;
        broken_ = !half_close;
      }
      after = Settle();
      sync_->cv.notify_all();
    }
    Apply(after);
  }
  // Under sync_->mu: once writes are over and none is in flight, the half-close (if that is
  // how they ended) and the hold's release, each once.
  Settled Settle() {
    Settled s;
    if (hold_ && closed_ && !writing_) {
      hold_ = false;
      s.remove_hold = true;
      s.writes_done = half_close_ && !broken_;
    }
    return s;
  }
  void Apply(const Settled& s) {
    if (s.writes_done) StartWritesDone();
    if (s.remove_hold) RemoveHold();
  }

  TrackClient* const owner_;
  const size_t max_queued_;
  grpc::ClientContext ctx_;
  v1::TrackResponse response_;  // the read in flight (reactions only)
  const std::shared_ptr<Sync> sync_ = std::make_shared<Sync>();
  // Under sync_->mu:
  std::deque<std::shared_ptr<const v1::TrackRequest>> queue_;  // front: the write in flight
  bool writing_ = false;
  bool closed_ = false;      // no more writes
  bool half_close_ = false;  // closed by HalfClose
  bool broken_ = false;      // closed by a break or a cancel
  bool hold_ = true;
  bool started_ = false;
  bool bad_first_ = false;
  bool done_ = false;
  grpc::Status status_;
};

std::unique_ptr<TrackClient> TrackClient::Start(std::shared_ptr<grpc::Channel> channel,
                                                const v1::TrackStart& start, Callbacks callbacks,
                                                grpc::Status* status) {
  return Start(std::move(channel), start, std::move(callbacks), Options(), status);
}

std::unique_ptr<TrackClient> TrackClient::Start(std::shared_ptr<grpc::Channel> channel,
                                                const v1::TrackStart& start, Callbacks callbacks,
                                                const Options& options, grpc::Status* status) {
  std::unique_ptr<TrackClient> client(
      new TrackClient(std::move(channel), start, std::move(callbacks), options));
  *status = client->Connect(/*resume=*/false);
  if (!status->ok()) return nullptr;
  return client;
}

TrackClient::TrackClient(std::shared_ptr<grpc::Channel> channel, v1::TrackStart start,
                         Callbacks callbacks, Options options)
    : channel_(channel),
      stub_(v1::Locator::NewStub(channel)),
      start_(std::move(start)),
      callbacks_(std::move(callbacks)),
      options_(options) {}

TrackClient::~TrackClient() {
  if (call_ && !finished_) {
    call_->Cancel();
    EndStream();
  }
}

v1::TrackStarted TrackClient::started() const {
  std::lock_guard<std::mutex> lock(mu_);
  return started_;
}

int TrackClient::reconnects() const {
  std::lock_guard<std::mutex> lock(mu_);
  return reconnects_;
}

grpc::Status TrackClient::OpenOnce(bool resume) {
  auto first = std::make_shared<v1::TrackRequest>();
  if (resume) {
    std::lock_guard<std::mutex> lock(mu_);
    first->mutable_start()->set_resume_session_id(started_.session_id());
    first->mutable_start()->set_resume_token(started_.resume_token());
  } else {
    *first->mutable_start() = start_;
  }
  auto call = std::make_unique<Call>(this, options_);
  call->Begin(stub_.get(), std::move(first));
  if (!call->AwaitStarted()) {
    const grpc::Status st = call->AwaitDone();
    if (call->bad_first()) {
      return grpc::Status(grpc::StatusCode::INTERNAL,
                          "the server's first Track response was not TrackStarted");
    }
    return st.ok() ? grpc::Status(grpc::StatusCode::UNAVAILABLE, "the stream ended before start")
                   : st;
  }
  std::deque<std::shared_ptr<const v1::TrackRequest>> resend;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (resume) {
      ++reconnects_;
      redelivered_until_ = answered_seq_;
      // What the resumed session holds is settled; it continues from there.
      checkpointed_seq_ = std::max(checkpointed_seq_, started_.resume_from_seq());
    }
    for (const auto& r : unanswered_) {
      if (!resume || r->batch().seq() > started_.resume_from_seq()) resend.push_back(r);
    }
  }
  call_ = std::move(call);
  for (const auto& r : resend) {
    if (!call_->Write(r)) break;  // broken again: the next Send or Finish sees it
  }
  return grpc::Status::OK;
}

bool TrackClient::Broken(const grpc::Status& status) {
  // This client cancels a stream only in its destructor, after which no status is read: a
  // CANCELLED stream was reset on the way (HAProxy sends RST_STREAM CANCEL when a replica
  // drops or drains a stream), not given up.
  return status.error_code() == grpc::StatusCode::UNAVAILABLE ||
         status.error_code() == grpc::StatusCode::CANCELLED;
}

grpc::Status TrackClient::Connect(bool resume) {
  const auto t0 = std::chrono::steady_clock::now();
  std::chrono::milliseconds backoff = options_.initial_backoff;
  grpc::Status st;
  for (int attempt = 0; attempt <= options_.max_reconnects; ++attempt) {
    if (attempt > 0) {
      std::this_thread::sleep_for(backoff);
      backoff = std::min(options_.max_backoff, backoff * 2);
    }
    st = OpenOnce(resume);
    if (!Broken(st)) break;
  }
  if (resume && st.ok()) {
    std::lock_guard<std::mutex> lock(mu_);
    resume_ms_.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return st;
}

std::vector<double> TrackClient::resume_ms() const {
  std::lock_guard<std::mutex> lock(mu_);
  return resume_ms_;
}

grpc::Status TrackClient::EndStream() {
  const grpc::Status st = call_->AwaitDone();
  call_.reset();
  return st;
}

void TrackClient::OnStarted(const v1::TrackStarted& started) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    started_ = started;
  }
  if (callbacks_.on_started) callbacks_.on_started(started);
}

void TrackClient::OnResponse(const v1::TrackResponse& response) {
  auto delivered_before = [this](uint64_t seq) {
    std::lock_guard<std::mutex> lock(mu_);
    return seq <= redelivered_until_;
  };
  if (response.has_estimate()) {
    const uint64_t seq = response.estimate().batch_seq();
    const bool again = delivered_before(seq);
    Answered(seq);
    if (callbacks_.on_estimate && !again) callbacks_.on_estimate(response.estimate());
  } else if (response.has_warning()) {
    const uint64_t seq = response.warning().batch_seq();
    const bool again = delivered_before(seq);
    Answered(seq);
    if (callbacks_.on_warning && !again) callbacks_.on_warning(response.warning());
  } else if (response.has_checkpoint()) {
    std::lock_guard<std::mutex> lock(mu_);
    checkpointed_seq_ = std::max(checkpointed_seq_, response.checkpoint().batch_seq());
    DropSettledLocked();
  } else if (response.has_smoothed()) {
    if (callbacks_.on_smoothed) callbacks_.on_smoothed(response.smoothed());
  }
}

void TrackClient::Answered(uint64_t seq) {
  std::lock_guard<std::mutex> lock(mu_);
  answered_seq_ = std::max(answered_seq_, seq);
  DropSettledLocked();
}

void TrackClient::DropSettledLocked() {
  const uint64_t settled = started_.checkpoint_interval_ms() > 0
                               ? std::min(answered_seq_, checkpointed_seq_)
                               : answered_seq_;
  while (!unanswered_.empty() && unanswered_.front()->batch().seq() <= settled) {
    unanswered_.pop_front();
  }
}

grpc::Status TrackClient::Send(const v1::SensorBatch& batch) {
  auto request = std::make_shared<v1::TrackRequest>();
  *request->mutable_batch() = batch;
  return Send(std::move(request));
}

grpc::Status TrackClient::Send(std::shared_ptr<const v1::TrackRequest> request) {
  if (finished_ || !call_) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "the Track stream has ended");
  }
  if (!request || !request->has_batch()) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "Send needs a request with a batch");
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    unanswered_.push_back(request);
    while (unanswered_.size() > options_.max_unanswered) unanswered_.pop_front();
  }
  if (call_->Write(request)) return grpc::Status::OK;

  grpc::Status st = EndStream();
  if (!Broken(st)) {
    finished_ = true;
    return st.ok() ? grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                  "the server ended the Track stream")
                   : st;
  }
  // Connect resends the unanswered batches, this one included.
  st = Connect(/*resume=*/true);
  if (!st.ok()) finished_ = true;
  return st;
}

grpc::Status TrackClient::Finish() {
  if (finished_ || !call_) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "the Track stream has ended");
  }
  for (;;) {
    call_->HalfClose();
    grpc::Status st = EndStream();
    bool pending;
    {
      std::lock_guard<std::mutex> lock(mu_);
      pending = !unanswered_.empty();
    }
    if (!Broken(st) || !pending) {
      finished_ = true;
      return st;
    }
    st = Connect(/*resume=*/true);
    if (!st.ok()) {
      finished_ = true;
      return st;
    }
  }
}

}  // namespace xins::client
