#include "xins/server/locator_service.h"

#include <algorithm>
#include <chrono>
#include <deque>
#include <mutex>
#include <functional>
#include <memory>
#include <optional>

#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>

#include "absl/strings/str_cat.h"
#include "google/protobuf/arena.h"
#include "xins/server/status.h"

namespace xins::server {

class TrackReactor;

namespace {
// A reader's arena block: a 200 ms batch (about 120 motion samples and a scan of 100 APs) fits
// in it; a larger one takes more blocks, which each Reset frees.
constexpr size_t kArenaBlockBytes = 16 * 1024;
google::protobuf::ArenaOptions ArenaOptionsFor(char* block) {
  google::protobuf::ArenaOptions o;
  o.initial_block = block;
  o.initial_block_size = kArenaBlockBytes;
  return o;
}
}  // namespace

// The tasks' way back to the reactor: null once the reactor is done.
struct ReactorLink {
  std::mutex mu;
  TrackReactor* reactor = nullptr;
};

class TrackReactor final : public grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse> {
 public:
  TrackReactor(LocatorService* service, grpc::CallbackServerContext* ctx)
      : service_(service), ctx_(ctx), link_(std::make_shared<ReactorLink>()) {
    link_->reactor = this;
    if (service_->shutting_down_) {
      FinishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
      return;
    }
    absl::StatusOr<Caller> caller = service_->CallerOf(*ctx);
    if (!caller.ok()) {
      FinishOnce(ToGrpcStatus(caller.status()));
      return;
    }
    caller_ = *std::move(caller);
    // A stream must start (or resume) within start_timeout. The timer is cancelled when the
    // start arrives or the stream is done (a pending wait would hold up the pool's join).
    start_timer_ = std::make_shared<boost::asio::steady_timer>(*service_->core_->pool(),
                                                               service_->start_timeout_);
    start_timer_->async_wait([timer = start_timer_, link = link_](boost::system::error_code ec) {
      if (ec) return;
      std::lock_guard<std::mutex> lock(link->mu);
      if (link->reactor) link->reactor->OnStartTimeout();
    });
    StartRead(request_);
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
    if (absl::Status st = service_->limits_->TakeBytes(caller_, request_->ByteSizeLong());
        !st.ok()) {
      FinishOnce(ToGrpcStatus(st, ctx_));
      return;
    }
    if (!start_received_) {
      if (!request_->has_start()) {
        FinishOnce(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                "the first TrackRequest must be a start message"));
        return;
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        start_received_ = true;
        starting_ = true;
      }
      start_timer_->cancel();
      // The store lookup may block: do it on the worker pool. The next read is issued there.
      boost::asio::post(*service_->core_->pool(),
                        [this, start = request_->start()] { HandleStart(start); });
      return;
    }
    switch (request_->kind_case()) {
      case v1::TrackRequest::kStart:
        FinishOnce(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                "a session takes one start message; this stream already started"));
        return;
      case v1::TrackRequest::kBatch:
        HandleBatch(request_->batch());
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
    if (start_timer_) start_timer_->cancel();
    if (!session_id_.empty()) {
      // A clean end (the client half-closed and got its status) or a terminated session ends
      // it; a broken stream leaves it detached, for a resume.
      bool end;
      {
        std::lock_guard<std::mutex> lock(mu_);
        end = end_session_ || (client_done_ && !ctx_->IsCancelled());
      }
      Checkpoints* checkpoints = service_->core_->checkpoints();
      if (end) {
        service_->sessions_->Remove(session_id_, attachment_);
        // A session the client ended needs no checkpoint any more (one a drain or a takeover
        // ended does).
        if (checkpoints && !end_session_) checkpoints->EnqueueErase(session_id_);
      } else {
        service_->sessions_->Detach(session_id_, attachment_);
        service_->core_->Checkpoint(session_, /*sync=*/false, nullptr);
      }
    }
    delete this;
  }

  // Ends the stream with `status` once queued writes are out. Safe from any thread, once or more.
  void FinishOnce(const grpc::Status& status) {
    std::lock_guard<std::mutex> lock(mu_);
    FinishLocked(status);
  }

  // Queues `last` as the stream's last response, then ends it with `status` (FinishOnce).
  void WriteAndFinish(v1::TrackResponse last, const grpc::Status& status) {
    std::lock_guard<std::mutex> lock(mu_);
    WriteLocked(std::move(last));
    FinishLocked(status);
  }

  // The registry's terminate: stop reading, answer the batches already accepted, then end the
  // stream with `status`, and the session with it.
  // A drain (shutdown) checkpoints the session after those batches, so that it resumes on
  // another replica where it stopped here.
  void EndAfterDrain(const grpc::Status& status) {
    std::lock_guard<std::mutex> lock(mu_);
    end_session_ = true;
    if (!drain_status_) {
      drain_status_ = status;
      checkpoint_before_finish_ =
          service_->shutting_down_ && service_->core_->checkpoints() != nullptr;
    }
    // While HandleStart is still filling in the session, it finishes the stream itself.
    if (!starting_) MaybeFinishAfterDrainLocked();
  }

  // Called by the checkpoint writer (under the link lock): tell the client what is stored.
  void OnCheckpointed(uint64_t batch_seq) {
    std::lock_guard<std::mutex> lock(mu_);
    v1::TrackResponse r;
    r.mutable_checkpoint()->set_batch_seq(batch_seq);
    WriteLocked(std::move(r));
  }

  void OnStartTimeout() {
    std::lock_guard<std::mutex> lock(mu_);
    if (start_received_) return;
    FinishLocked(grpc::Status(
        grpc::StatusCode::DEADLINE_EXCEEDED,
        absl::StrCat("no start message within ",
                     std::chrono::duration_cast<std::chrono::seconds>(service_->start_timeout_)
                         .count(),
                     " s of opening the stream")));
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
    if (pending_batches_ != 0) return;
    // (Only a session with its checkpoint identity: without one, Checkpoint would run the
    // finish at once, here, under mu_.)
    if (drain_status_ && checkpoint_before_finish_ && session_ &&
        session_->checkpoint_identity) {
      if (drain_checkpointing_) return;
      drain_checkpointing_ = true;
      service_->core_->Checkpoint(session_, /*sync=*/true,
                                  [link = link_, status = *drain_status_] {
        std::lock_guard<std::mutex> link_lock(link->mu);
        if (link->reactor) link->reactor->FinishOnce(status);
      });
    } else if (drain_status_) {
      FinishLocked(*drain_status_);
    } else if (client_done_ && session_ && !finishing_ && !ctx_->IsCancelled()) {
      // A clean end: the session's device state is written (in its queue, after its last
      // batch) before the final status, so the client's next session starts from it.
      if (saving_) return;
      saving_ = true;
      // The whole smoothed trajectory is the stream's last response.
      session_->queue->Post([link = link_, session = session_] {
        session->SaveDeviceState();
        v1::TrackResponse smoothed;
        *smoothed.mutable_smoothed() = session->SmoothedTrack();
        std::lock_guard<std::mutex> link_lock(link->mu);
        if (link->reactor) link->reactor->WriteAndFinish(std::move(smoothed), grpc::Status::OK);
      });
    } else if (client_done_) {
      FinishLocked(grpc::Status::OK);
    }
  }

  void WriteLocked(v1::TrackResponse response) {
    if (finishing_) return;
    writes_.push_back(std::move(response));
    if (writes_.size() == 1) StartWrite(&writes_.front());
  }

  // Issues the next read unless back-pressure holds it (see the header).
  void ReadNextLocked() {
    if (finishing_ || client_done_ || drain_status_) return;
    if (pending_batches_ >= LocatorService::kMaxPendingBatches ||
        writes_.size() >= LocatorService::kMaxQueuedWrites) {
      reading_paused_ = true;
      return;
    }
    reading_paused_ = false;
    // The last request was converted (or copied) before this: its arena starts over, so a
    // batch's hundreds of samples and APs cost no malloc and free each (only their BSSIDs'
    // buffers, which std::string allocates).
    arena_.Reset();
    request_ = google::protobuf::Arena::CreateMessage<v1::TrackRequest>(&arena_);
    StartRead(request_);
  }

  void MaybeResumeReadingLocked() {
    if (reading_paused_) ReadNextLocked();
  }

  void HandleBatch(const v1::SensorBatch& batch) {
    engine::SensorBatchInput input;
    std::vector<v1::TrackWarning> warnings;
    std::optional<DestinationChange> change;
    absl::Status st = service_->core_->ConvertBatch(batch, &input, &warnings, &change);
    if (!st.ok()) {
      FinishOnce(ToGrpcStatus(st));
      return;
    }
    std::optional<v1::SensorBatch> raw;
    if (service_->core_->recording()) raw = batch;
    std::lock_guard<std::mutex> lock(mu_);
    for (auto& w : warnings) {
      v1::TrackResponse r;
      *r.mutable_warning() = std::move(w);
      WriteLocked(std::move(r));
    }
    ++pending_batches_;
    service_->core_->PostBatch(session_, std::move(input), std::move(raw), std::move(change),
                               [link = link_](BatchResult result) {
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

  // On the worker pool: a new session, or a resumed one.
  void HandleStart(const v1::TrackStart& start) {
    auto terminator = [this] {
      return SessionRegistry::Terminate(
          [this](const absl::Status& s) { EndAfterDrain(ToGrpcStatus(s)); });
    };
    SessionRegistry::Terminate terminate = terminator();
    absl::StatusOr<SessionRegistry::Attached> attached;
    if (!start.resume_session_id().empty() || !start.resume_token().empty()) {
      attached = service_->sessions_->Resume(start.resume_session_id(), start.resume_token(),
                                             "grpc", std::move(terminate));
      if (attached.ok()) {
        attached->started.set_resume_from_seq(attached->session->last_batch_seq);
        service_->metrics_->Add(metric::kResumes, {});
      } else if (absl::IsNotFound(attached.status()) && service_->core_->checkpoints()) {
        attached = RestoreFromCheckpoint(start, terminator(), attached.status());
      }
    } else if (absl::Status admitted =
                   service_->sessions_->AdmitNewSession(start, caller_, service_->limits_);
               !admitted.ok()) {
      attached = admitted;
    } else {
      absl::StatusOr<StartedSession> started = service_->core_->StartSession(start);
      if (!started.ok()) {
        StartFailed(ToGrpcStatus(started.status()));
        return;
      }
      SessionRegistry::Entry entry;
      entry.transport = "grpc";
      entry.client = start.device_id();
      entry.caller = caller_;
      entry.session = started->session;
      entry.started = std::move(started->started);
      entry.terminate = std::move(terminate);
      attached = service_->sessions_->Add(std::move(entry));
    }
    if (!attached.ok()) {
      StartFailed(ToGrpcStatus(attached.status(), ctx_));
      return;
    }
    session_ = attached->session;
    session_id_ = attached->started.session_id();
    attachment_ = attached->attachment;
    session_->Touch();
    if (service_->core_->checkpoints()) {
      service_->core_->IdentifyForCheckpoints(session_.get(), start, attached->started);
      session_->SetCheckpointListener([link = link_](uint64_t seq) {
        std::lock_guard<std::mutex> link_lock(link->mu);
        if (link->reactor) link->reactor->OnCheckpointed(seq);
      });
    }

    v1::TrackResponse response;
    *response.mutable_started() = std::move(attached->started);
    std::lock_guard<std::mutex> lock(mu_);
    starting_ = false;
    WriteLocked(std::move(response));
    if (drain_status_) {
      FinishLocked(*drain_status_);  // terminated while starting
    } else {
      ReadNextLocked();
    }
  }

  // A resume of a session this replica does not hold: from its checkpoint in the fleet's
  // Redis, registered under its own id and token. `not_here` (the registry's NOT_FOUND) when
  // there is no checkpoint either.
  absl::StatusOr<SessionRegistry::Attached> RestoreFromCheckpoint(
      const v1::TrackStart& start, SessionRegistry::Terminate terminate,
      const absl::Status& not_here) {
    absl::StatusOr<StartedSession> restored =
        service_->core_->RestoreSession(start.resume_session_id(), start.resume_token());
    if (!restored.ok()) return absl::IsNotFound(restored.status()) ? not_here : restored.status();
    SessionRegistry::Entry entry;
    entry.transport = "grpc";
    entry.client = restored->session->device_id;
    entry.caller = caller_;
    entry.session = restored->session;
    entry.started = std::move(restored->started);
    entry.terminate = std::move(terminate);
    auto attached = service_->sessions_->Add(std::move(entry));
    if (attached.ok()) service_->metrics_->Add(metric::kResumes, {});
    return attached;
  }

  void StartFailed(const grpc::Status& status) {
    std::lock_guard<std::mutex> lock(mu_);
    starting_ = false;
    FinishLocked(status);
  }

  LocatorService* service_;
  grpc::CallbackServerContext* ctx_;
  std::shared_ptr<ReactorLink> link_;
  Caller caller_;  // set in the constructor, before the first read
  std::shared_ptr<boost::asio::steady_timer> start_timer_;  // null if refused at once
  // The message each read parses into, on arena_ (the reads are one at a time).
  std::unique_ptr<char[]> arena_block_ = std::make_unique<char[]>(kArenaBlockBytes);
  google::protobuf::Arena arena_{ArenaOptionsFor(arena_block_.get())};
  v1::TrackRequest* request_ = google::protobuf::Arena::CreateMessage<v1::TrackRequest>(&arena_);
  // Set once, on the pool, before the next read is issued.
  std::string session_id_;
  uint64_t attachment_ = 0;
  std::shared_ptr<TrackSession> session_;

  std::mutex mu_;
  std::deque<v1::TrackResponse> writes_;  // front() is in flight
  bool start_received_ = false;  // written under mu_, read unlocked on the reading thread
  // From the start's arrival until HandleStart is done: no Finish may run meanwhile, since
  // OnDone (and the delete) would race HandleStart's writes.
  bool starting_ = false;
  bool finishing_ = false;
  bool client_done_ = false;
  bool saving_ = false;  // a clean end's device-state write is in the session's queue
  bool reading_paused_ = false;
  bool end_session_ = false;
  bool checkpoint_before_finish_ = false;  // a drain: checkpoint, then finish
  bool drain_checkpointing_ = false;       // that checkpoint is in the session's queue
  int pending_batches_ = 0;
  std::optional<grpc::Status> drain_status_;  // set by EndAfterDrain
  std::optional<grpc::Status> pending_finish_;
};

absl::StatusOr<Caller> LocatorService::CallerOf(const grpc::CallbackServerContext& ctx) const {
  const auto& metadata = ctx.client_metadata();
  auto value = [&metadata](const char* name) {
    const auto it = metadata.find(name);
    return it == metadata.end() ? std::string_view()
                                : std::string_view(it->second.data(), it->second.size());
  };
  return limits_->Identify(GrpcPeerAddress(ctx.peer()), value("x-forwarded-for"),
                           value("x-api-key"));
}

grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse>* LocatorService::Track(
    grpc::CallbackServerContext* ctx) {
  return new TrackReactor(this, ctx);
}

// A visitor's one-shot call (Locate, Route, FindPlaces): the caller's quotas and the venue's app key, then
// `run` on the worker pool (the store lookup may block), its result into *resp.
template <typename Response>
grpc::ServerUnaryReactor* LocatorService::Unary(
    grpc::CallbackServerContext* ctx, const std::string& venue_id, size_t request_bytes,
    Response* resp, std::function<absl::StatusOr<Response>()> run) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  if (shutting_down_) {
    reactor->Finish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
    return reactor;
  }
  const absl::StatusOr<Caller> caller = CallerOf(*ctx);
  absl::Status quota = caller.status();
  if (quota.ok()) quota = CheckVenue(*caller, venue_id);
  if (quota.ok()) quota = limits_->TakeRequest(*caller);
  if (quota.ok()) quota = limits_->TakeBytes(*caller, request_bytes);
  if (!quota.ok()) {
    reactor->Finish(ToGrpcStatus(quota, ctx));
    return reactor;
  }
  boost::asio::post(*core_->pool(), [reactor, resp, run = std::move(run)] {
    absl::StatusOr<Response> result = run();
    if (result.ok()) *resp = *std::move(result);
    reactor->Finish(ToGrpcStatus(result.status()));
  });
  return reactor;
}

grpc::ServerUnaryReactor* LocatorService::Locate(grpc::CallbackServerContext* ctx,
                                                 const v1::LocateRequest* req,
                                                 v1::LocateResponse* resp) {
  return Unary<v1::LocateResponse>(ctx, req->venue_id(), req->ByteSizeLong(), resp,
                                   [core = core_, req] { return core->Locate(*req); });
}

grpc::ServerUnaryReactor* LocatorService::Route(grpc::CallbackServerContext* ctx,
                                                const v1::RouteRequest* req,
                                                v1::RouteResponse* resp) {
  return Unary<v1::RouteResponse>(ctx, req->venue_id(), req->ByteSizeLong(), resp,
                                  [core = core_, req] { return core->Route(*req); });
}

grpc::ServerUnaryReactor* LocatorService::FindPlaces(grpc::CallbackServerContext* ctx,
                                                     const v1::FindPlacesRequest* req,
                                                     v1::FindPlacesResponse* resp) {
  return Unary<v1::FindPlacesResponse>(ctx, req->venue_id(), req->ByteSizeLong(), resp,
                                       [core = core_, req] { return core->FindPlaces(*req); });
}

}  // namespace xins::server
