#include "xins/client/track_client.h"

#include <algorithm>

namespace xins::client {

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
  if (stream_ && !finished_) {
    ctx_->TryCancel();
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
  ctx_ = std::make_unique<grpc::ClientContext>();
  if (options_.stream_deadline.count() > 0) {
    ctx_->set_deadline(std::chrono::system_clock::now() + options_.stream_deadline);
  }
  stream_ = stub_->Track(ctx_.get());
  v1::TrackRequest request;
  if (resume) {
    std::lock_guard<std::mutex> lock(mu_);
    request.mutable_start()->set_resume_session_id(started_.session_id());
    request.mutable_start()->set_resume_token(started_.resume_token());
  } else {
    *request.mutable_start() = start_;
  }
  v1::TrackResponse response;
  if (!stream_->Write(request) || !stream_->Read(&response)) {
    grpc::Status st = stream_->Finish();
    stream_.reset();
    return st.ok() ? grpc::Status(grpc::StatusCode::UNAVAILABLE, "the stream ended before start")
                   : st;
  }
  if (!response.has_started()) {
    ctx_->TryCancel();
    stream_->Finish();
    stream_.reset();
    return grpc::Status(grpc::StatusCode::INTERNAL,
                        "the server's first Track response was not TrackStarted");
  }
  std::deque<std::shared_ptr<const v1::TrackRequest>> resend;
  {
    std::lock_guard<std::mutex> lock(mu_);
    started_ = response.started();
    reader_done_ = false;
    if (resume) ++reconnects_;
    resend = unanswered_;
  }
  if (callbacks_.on_started) callbacks_.on_started(response.started());
  reader_ = std::thread([this] { ReadLoop(); });
  for (const auto& r : resend) {
    if (!stream_->Write(*r)) break;  // broken again: the next Send or Finish sees it
  }
  return grpc::Status::OK;
}

grpc::Status TrackClient::Connect(bool resume) {
  std::chrono::milliseconds backoff = options_.initial_backoff;
  grpc::Status st;
  for (int attempt = 0; attempt <= options_.max_reconnects; ++attempt) {
    if (attempt > 0) {
      std::this_thread::sleep_for(backoff);
      backoff = std::min(options_.max_backoff, backoff * 2);
    }
    st = OpenOnce(resume);
    if (st.error_code() != grpc::StatusCode::UNAVAILABLE) return st;
  }
  return st;
}

grpc::Status TrackClient::EndStream() {
  if (reader_.joinable()) reader_.join();
  grpc::Status st = stream_->Finish();
  stream_.reset();
  return st;
}

void TrackClient::ReadLoop() {
  v1::TrackResponse response;
  while (stream_->Read(&response)) {
    if (response.has_estimate()) {
      Answered(response.estimate().batch_seq());
      if (callbacks_.on_estimate) callbacks_.on_estimate(response.estimate());
    } else if (response.has_warning()) {
      Answered(response.warning().batch_seq());
      if (callbacks_.on_warning) callbacks_.on_warning(response.warning());
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  reader_done_ = true;
}

void TrackClient::Answered(uint64_t seq) {
  std::lock_guard<std::mutex> lock(mu_);
  answered_seq_ = std::max(answered_seq_, seq);
  while (!unanswered_.empty() && unanswered_.front()->batch().seq() <= answered_seq_) {
    unanswered_.pop_front();
  }
}

grpc::Status TrackClient::Send(const v1::SensorBatch& batch) {
  auto request = std::make_shared<v1::TrackRequest>();
  *request->mutable_batch() = batch;
  return Send(std::move(request));
}

grpc::Status TrackClient::Send(std::shared_ptr<const v1::TrackRequest> request) {
  if (finished_ || !stream_) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "the Track stream has ended");
  }
  if (!request || !request->has_batch()) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "Send needs a request with a batch");
  }
  bool broken;
  {
    std::lock_guard<std::mutex> lock(mu_);
    unanswered_.push_back(request);
    while (unanswered_.size() > options_.max_unanswered) unanswered_.pop_front();
    broken = reader_done_;
  }
  if (!broken && stream_->Write(*request)) return grpc::Status::OK;

  grpc::Status st = EndStream();
  if (st.error_code() != grpc::StatusCode::UNAVAILABLE) {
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
  if (finished_ || !stream_) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "the Track stream has ended");
  }
  for (;;) {
    stream_->WritesDone();
    grpc::Status st = EndStream();
    bool pending;
    {
      std::lock_guard<std::mutex> lock(mu_);
      pending = !unanswered_.empty();
    }
    if (st.error_code() != grpc::StatusCode::UNAVAILABLE || !pending) {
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
