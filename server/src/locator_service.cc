#include "xins/server/locator_service.h"

#include <algorithm>
#include <chrono>
#include <deque>
#include <mutex>
#include <optional>

#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>

#include "absl/strings/str_cat.h"
#include "xins/server/status.h"

namespace xins::server {

class TrackReactor;

// The tasks' way back to the reactor: null once the reactor is done.
struct ReactorLink {
  std::mutex mu;
  TrackReactor* reactor = nullptr;
};

class TrackReactor final : public grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse> {
 public:
  explicit TrackReactor(LocatorService* service)
      : service_(service), link_(std::make_shared<ReactorLink>()) {
    link_->reactor = this;
    if (service_->shutting_down_) {
      FinishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
      return;
    }
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      // The client half-closed (or the call was cancelled): finish once the batches in
      // flight have been answered.
      std::lock_guard<std::mutex> lock(mu_);
      client_done_ = true;
      MaybeFinishAfterDrainLocked();
      return;
    }
    if (session_id_.empty()) {
      if (!request_.has_start()) {
        FinishOnce(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                "the first TrackRequest must be a start message"));
        return;
      }
      // The store lookup may block: do it on the worker pool. The next read is issued there.
      boost::asio::post(*service_->core_->pool(), [this, start = request_.start()] { HandleStart(start); });
      return;
    }
    switch (request_.kind_case()) {
      case v1::TrackRequest::kStart:
        FinishOnce(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                "a session takes one start message; this stream already started"));
        return;
      case v1::TrackRequest::kBatch:
        HandleBatch(request_.batch());
        return;
      default:
        FinishOnce(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                "empty TrackRequest: set start or batch"));
        return;
    }
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    writes_.pop_front();
    if (!ok) writes_.clear();  // the stream is broken; OnDone follows after Finish
    if (!writes_.empty()) {
      StartWrite(&writes_.front());
    } else if (pending_finish_) {
      Finish(*pending_finish_);
      pending_finish_.reset();
    }
    MaybeResumeReadingLocked();
  }

  void OnDone() override {
    {
      std::lock_guard<std::mutex> lock(link_->mu);
      link_->reactor = nullptr;
    }
    if (!session_id_.empty()) {
      service_->sessions_->Remove(session_id_);
      service_->metrics_->Set(metric::kSessions, {}, service_->sessions_->size());
    }
    delete this;
  }

  // Ends the stream with `status` once queued writes are out. Safe from any thread, once or more.
  void FinishOnce(const grpc::Status& status) {
    std::lock_guard<std::mutex> lock(mu_);
    FinishLocked(status);
  }

  // Called by the batch task (under the link lock) with the batch's responses.
  void OnBatchProcessed(std::vector<v1::TrackResponse> responses) {
    std::lock_guard<std::mutex> lock(mu_);
    --pending_batches_;
    for (auto& r : responses) WriteLocked(std::move(r));
    MaybeFinishAfterDrainLocked();
    MaybeResumeReadingLocked();
  }

 private:
  void FinishLocked(const grpc::Status& status) {
    if (finishing_) return;
    finishing_ = true;
    if (writes_.empty()) {
      Finish(status);
    } else {
      pending_finish_ = status;
    }
  }

  void MaybeFinishAfterDrainLocked() {
    if (client_done_ && pending_batches_ == 0) FinishLocked(grpc::Status::OK);
  }

  void WriteLocked(v1::TrackResponse response) {
    if (finishing_) return;
    writes_.push_back(std::move(response));
    if (writes_.size() == 1) StartWrite(&writes_.front());
  }

  void Write(v1::TrackResponse response) {
    std::lock_guard<std::mutex> lock(mu_);
    WriteLocked(std::move(response));
  }

  // Issues the next read unless back-pressure holds it (see the header).
  void ReadNextLocked() {
    if (finishing_ || client_done_) return;
    if (pending_batches_ >= LocatorService::kMaxPendingBatches ||
        writes_.size() >= LocatorService::kMaxQueuedWrites) {
      reading_paused_ = true;
      return;
    }
    reading_paused_ = false;
    StartRead(&request_);
  }

  void MaybeResumeReadingLocked() {
    if (reading_paused_) ReadNextLocked();
  }

  void HandleBatch(const v1::SensorBatch& batch) {
    engine::SensorBatchInput input;
    std::vector<v1::TrackWarning> warnings;
    absl::Status st = ToEngineBatch(batch, service_->core_->limits(), &input, &warnings);
    if (!st.ok()) {
      FinishOnce(ToGrpcStatus(st));
      return;
    }
    std::lock_guard<std::mutex> lock(mu_);
    for (auto& w : warnings) {
      v1::TrackResponse r;
      *r.mutable_warning() = std::move(w);
      WriteLocked(std::move(r));
    }
    ++pending_batches_;
    boost::asio::post(session_->strand, [core = service_->core_, link = link_,
                                         session = session_, input = std::move(input)]() {
      BatchResult result = core->ProcessBatch(session.get(), input);
      std::vector<v1::TrackResponse> responses;
      responses.reserve(result.warnings.size() + result.estimates.size());
      for (auto& w : result.warnings) {
        v1::TrackResponse r;
        *r.mutable_warning() = std::move(w);
        responses.push_back(std::move(r));
      }
      for (auto& e : result.estimates) {
        v1::TrackResponse r;
        *r.mutable_estimate() = std::move(e);
        responses.push_back(std::move(r));
      }
      std::lock_guard<std::mutex> link_lock(link->mu);
      if (link->reactor) link->reactor->OnBatchProcessed(std::move(responses));
    });
    ReadNextLocked();
  }

  void HandleStart(const v1::TrackStart& start) {
    absl::StatusOr<StartedSession> started = service_->core_->StartSession(start);
    if (!started.ok()) {
      FinishOnce(ToGrpcStatus(started.status()));
      return;
    }
    session_ = started->session;

    SessionRegistry::Entry entry;
    entry.venue_id = started->started.venue_id();
    entry.map_version = started->started.map_version();
    entry.transport = "grpc";
    entry.session = session_;
    entry.terminate = [this](const absl::Status& s) { FinishOnce(ToGrpcStatus(s)); };
    session_id_ = service_->sessions_->Add(std::move(entry));
    service_->metrics_->Set(metric::kSessions, {}, service_->sessions_->size());

    v1::TrackResponse response;
    *response.mutable_started() = std::move(started->started);
    response.mutable_started()->set_session_id(session_id_);
    response.mutable_started()->set_resume_token(RandomHexId());
    std::lock_guard<std::mutex> lock(mu_);
    WriteLocked(std::move(response));
    ReadNextLocked();
  }

  LocatorService* service_;
  std::shared_ptr<ReactorLink> link_;
  v1::TrackRequest request_;
  std::string session_id_;  // set once, on the pool, before the next read is issued
  std::shared_ptr<TrackSession> session_;

  std::mutex mu_;
  std::deque<v1::TrackResponse> writes_;  // front() is in flight
  bool finishing_ = false;
  bool client_done_ = false;
  bool reading_paused_ = false;
  int pending_batches_ = 0;
  std::optional<grpc::Status> pending_finish_;
};

grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse>* LocatorService::Track(
    grpc::CallbackServerContext* ctx) {
  return new TrackReactor(this);
}

grpc::ServerUnaryReactor* LocatorService::Locate(grpc::CallbackServerContext* ctx,
                                                 const v1::LocateRequest* req,
                                                 v1::LocateResponse* resp) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  if (shutting_down_) {
    reactor->Finish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
    return reactor;
  }
  // The store lookup may block: run on the worker pool.
  boost::asio::post(*core_->pool(), [core = core_, reactor, req, resp] {
    absl::StatusOr<v1::LocateResponse> result = core->Locate(*req);
    if (result.ok()) *resp = *std::move(result);
    reactor->Finish(ToGrpcStatus(result.status()));
  });
  return reactor;
}

}  // namespace xins::server
