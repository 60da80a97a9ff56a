#include "xins/server/locator_service.h"

#include <algorithm>
#include <chrono>
#include <deque>
#include <mutex>
#include <optional>
#include <random>

#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>

#include "absl/strings/str_cat.h"
#include "xins/server/status.h"

namespace xins::server {

namespace {

constexpr size_t kMaxDeviceIdBytes = 128;

// Checks a start message on its own (no store access).
absl::Status ValidateStart(const v1::TrackStart& start) {
  if (!start.resume_session_id().empty() || !start.resume_token().empty()) {
    return absl::UnimplementedError(
        "resuming a session is not supported by this xinsd yet; start a new session");
  }
  if (start.venue_id().empty()) {
    return absl::InvalidArgumentError("start.venue_id is required");
  }
  if (start.device_id().empty() || start.device_id().size() > kMaxDeviceIdBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("start.device_id is required, 1 to ", kMaxDeviceIdBytes, " bytes"));
  }
  const auto& o = start.options();
  if (!v1::TrackMode_IsValid(o.mode())) {
    return absl::InvalidArgumentError(absl::StrCat("start.options.mode ", o.mode(), " is unknown"));
  }
  if (o.mode() == v1::TRACK_MODE_PDR_ONLY && !o.has_initial_position()) {
    return absl::InvalidArgumentError(
        "start.options.mode TRACK_MODE_PDR_ONLY needs start.options.initial_position");
  }
  if (o.min_particles() < 0 || o.max_particles() < 0 ||
      (o.max_particles() > 0 && o.min_particles() > o.max_particles())) {
    return absl::InvalidArgumentError(
        "start.options: particle bounds must be >= 0 and min_particles <= max_particles");
  }
  return absl::OkStatus();
}

}  // namespace

// A session's engine and the strand it runs on. Shared by the reactor and the batch tasks in
// flight, so it outlives whichever ends first.
struct TrackSession {
  TrackSession(boost::asio::thread_pool* pool, std::shared_ptr<const engine::Venue> v,
               const engine::SessionOptions& options)
      : strand(boost::asio::make_strand(*pool)),
        venue(v),
        engine(std::make_unique<engine::SessionEngine>(std::move(v), options)) {}
  boost::asio::strand<boost::asio::thread_pool::executor_type> strand;
  std::shared_ptr<const engine::Venue> venue;
  std::unique_ptr<engine::SessionEngine> engine;  // used on `strand` only
};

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
      boost::asio::post(*service_->pool_, [this, start = request_.start()] { HandleStart(start); });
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
  void OnBatchProcessed(std::vector<v1::TrackResponse> responses, double seconds) {
    service_->metrics_->Observe(metric::kBatchSeconds, {}, seconds);
    service_->metrics_->Add(metric::kBatches, {});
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
    absl::Status st = ToEngineBatch(batch, service_->limits_, &input, &warnings);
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
    boost::asio::post(session_->strand, [link = link_, session = session_,
                                         input = std::move(input)]() {
      const auto started = std::chrono::steady_clock::now();
      std::vector<engine::SessionEstimate> estimates;
      std::vector<engine::Warning> engine_warnings;
      session->engine->Process(input, &estimates, &engine_warnings);
      std::vector<v1::TrackResponse> responses;
      responses.reserve(estimates.size() + engine_warnings.size());
      for (const auto& w : engine_warnings) {
        v1::TrackResponse r;
        *r.mutable_warning() = ToProtoWarning(w, input.seq);
        responses.push_back(std::move(r));
      }
      for (const auto& e : estimates) {
        v1::TrackResponse r;
        ToProtoEstimate(e, *session->venue, r.mutable_estimate()->mutable_estimate());
        r.mutable_estimate()->set_batch_seq(input.seq);
        responses.push_back(std::move(r));
      }
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      std::lock_guard<std::mutex> link_lock(link->mu);
      if (link->reactor) link->reactor->OnBatchProcessed(std::move(responses), seconds);
    });
    ReadNextLocked();
  }

  void HandleStart(const v1::TrackStart& start) {
    absl::Status st = ValidateStart(start);
    absl::StatusOr<mapstore::Venue> venue;
    if (st.ok()) {
      venue = service_->store_->GetVenue(start.venue_id());
      st = venue.status();
    }
    if (st.ok() && venue->published_version == 0) {
      st = absl::FailedPreconditionError(
          absl::StrCat("venue '", start.venue_id(),
                       "' has no published map version yet; upload its floors and call "
                       "MapAdmin.Publish"));
    }
    absl::StatusOr<std::shared_ptr<const engine::Venue>> snapshot;
    if (st.ok()) {
      snapshot = service_->venues_(venue->id, venue->published_version);
      st = snapshot.status();
    }
    engine::SessionOptions options;
    if (st.ok()) {
      const auto& o = start.options();
      options.mode = ToEngineMode(o.mode());
      options.seed = o.seed() != 0 ? o.seed() : (std::random_device{}() | 1u);
      if (o.min_particles() > 0) options.filter.min_particles = o.min_particles();
      if (o.max_particles() > 0) options.filter.max_particles = o.max_particles();
      options.filter.initial_particles = std::clamp(options.filter.initial_particles,
                                                    options.filter.min_particles,
                                                    options.filter.max_particles);
      if (o.has_initial_position()) {
        const v1::Estimate& p = o.initial_position();
        const engine::Floor* floor = (*snapshot)->FindFloorByName(p.floor());
        if (!floor) {
          st = absl::InvalidArgumentError(absl::StrCat(
              "start.options.initial_position.floor '", p.floor(), "' is not a floor of venue '",
              venue->id, "'"));
        } else {
          engine::InitialPosition init;
          init.floor = static_cast<int>(floor - (*snapshot)->floors().data());
          init.position = engine::Vec2(p.x_m(), p.y_m());
          init.sigma_m = p.uncertainty_m() > 0 ? p.uncertainty_m() : 2.0;
          options.initial_position = init;
        }
      }
      std::string why;
      if (st.ok() && !options.IsValid(&why)) {
        st = absl::InvalidArgumentError(absl::StrCat("start.options: ", why));
      }
    }
    if (!st.ok()) {
      FinishOnce(ToGrpcStatus(st));
      return;
    }
    session_ = std::make_shared<TrackSession>(service_->pool_, *snapshot, options);

    SessionRegistry::Entry entry;
    entry.venue_id = venue->id;
    entry.map_version = venue->published_version;
    entry.terminate = [this](const absl::Status& s) { FinishOnce(ToGrpcStatus(s)); };
    session_id_ = service_->sessions_->Add(std::move(entry));
    service_->metrics_->Set(metric::kSessions, {}, service_->sessions_->size());

    v1::TrackResponse response;
    auto* started = response.mutable_started();
    started->set_session_id(session_id_);
    started->set_resume_token(RandomHexId());
    started->set_venue_id(venue->id);
    started->set_map_version(venue->published_version);
    started->set_mode(start.options().mode() == v1::TRACK_MODE_UNSPECIFIED
                          ? v1::TRACK_MODE_FULL
                          : start.options().mode());
    started->set_seed(options.seed);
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

}  // namespace xins::server
