#include "xins/server/locator_service.h"

#include <deque>
#include <mutex>
#include <optional>
#include <random>

#include <boost/asio/post.hpp>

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

class TrackReactor final : public grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse> {
 public:
  explicit TrackReactor(LocatorService* service) : service_(service) {
    if (service_->shutting_down_) {
      FinishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
      return;
    }
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      // The client half-closed (or the call was cancelled): nothing more to do.
      FinishOnce(grpc::Status::OK);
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
        FinishOnce(grpc::Status(
            grpc::StatusCode::UNIMPLEMENTED,
            "sensor batches are not processed by this xinsd yet (the positioning engine is not "
            "wired in); no estimates are produced"));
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
    if (!ok) {
      writes_.clear();  // the stream is broken; OnDone follows after Finish
    }
    if (!writes_.empty()) {
      StartWrite(&writes_.front());
    } else if (pending_finish_) {
      Finish(*pending_finish_);
      pending_finish_.reset();
    }
  }

  void OnDone() override {
    if (!session_id_.empty()) {
      service_->sessions_->Remove(session_id_);
      service_->metrics_->Set(metric::kSessions, {}, service_->sessions_->size());
    }
    delete this;
  }

  // Ends the stream with `status` once queued writes are out. Safe from any thread, once or more.
  void FinishOnce(const grpc::Status& status) {
    std::lock_guard<std::mutex> lock(mu_);
    if (finishing_) return;
    finishing_ = true;
    if (writes_.empty()) {
      Finish(status);
    } else {
      pending_finish_ = status;
    }
  }

 private:
  void Write(v1::TrackResponse response) {
    std::lock_guard<std::mutex> lock(mu_);
    if (finishing_) return;
    writes_.push_back(std::move(response));
    if (writes_.size() == 1) StartWrite(&writes_.front());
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
    if (!st.ok()) {
      FinishOnce(ToGrpcStatus(st));
      return;
    }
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
    started->set_seed(start.options().seed() != 0 ? start.options().seed()
                                                   : std::random_device{}() | 1u);
    Write(std::move(response));
    StartRead(&request_);
  }

  LocatorService* service_;
  v1::TrackRequest request_;
  std::string session_id_;  // set once, on the pool, before the next read is issued

  std::mutex mu_;
  std::deque<v1::TrackResponse> writes_;  // front() is in flight
  bool finishing_ = false;
  std::optional<grpc::Status> pending_finish_;
};

grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse>* LocatorService::Track(
    grpc::CallbackServerContext* ctx) {
  return new TrackReactor(this);
}

}  // namespace xins::server
