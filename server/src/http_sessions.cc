#include "xins/server/http_sessions.h"

#include <boost/asio/post.hpp>
#include <optional>
#include <vector>

#include "absl/strings/str_cat.h"
#include "xins/server/auth.h"

namespace xins::server {

bool HttpSessions::Options::IsValid(std::string* why) const {
  if (idle_timeout.count() < 1) {
    *why = "idle_timeout must be at least 1 s";
    return false;
  }
  if (start_timeout.count() < 1) {
    *why = "start_timeout must be at least 1 s";
    return false;
  }
  if (max_pending_batches < 1) {
    *why = "max_pending_batches must be at least 1";
    return false;
  }
  return true;
}

HttpSessions::HttpSessions(LocatorCore* core, SessionRegistry* registry, PeerLimits* limits,
                           Options options)
    : core_(core), registry_(registry), limits_(limits), options_(options) {}

HttpSessions::~HttpSessions() {
  alive_.reset();
  if (timer_) timer_->cancel();
  std::map<std::string, std::shared_ptr<Session>> sessions;
  {
    std::lock_guard<std::mutex> lock(mu_);
    sessions.swap(sessions_);
  }
  for (const auto& [id, s] : sessions) registry_->Remove(id);
}

size_t HttpSessions::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sessions_.size();
}

void HttpSessions::Start(const v1::TrackStart& start, const Caller& caller,
                         std::function<void(absl::StatusOr<v1::TrackStarted>)> done) {
  boost::asio::post(*core_->pool(), [this, start, caller, done = std::move(done)] {
    if (!start.resume_session_id().empty() || !start.resume_token().empty()) {
      done(absl::InvalidArgumentError(
          "HTTP sessions are not resumed: keep using /v1/sessions/{id} with its resumeToken, "
          "or start a new session without resumeSessionId"));
      return;
    }
    if (absl::Status admitted = registry_->AdmitNewSession(start, caller, limits_);
        !admitted.ok()) {
      done(admitted);
      return;
    }
    absl::StatusOr<StartedSession> started = core_->StartSession(start);
    if (!started.ok()) {
      done(started.status());
      return;
    }
    auto session = std::make_shared<Session>();
    session->track = started->session;
    session->Touch();
    session->started = session->last_used;

    SessionRegistry::Entry entry;
    entry.transport = "http";
    entry.client = start.device_id();
    entry.caller = caller;
    entry.session = session->track;
    entry.started = std::move(started->started);
    // Runs under the registry lock: only mark the session; its next request (or
    // the sweep) removes it.
    entry.terminate = [weak = std::weak_ptr<Session>(session)](const absl::Status& status) {
      if (auto s = weak.lock()) {
        std::lock_guard<std::mutex> lock(s->mu);
        s->ended = status;
      }
    };
    absl::StatusOr<SessionRegistry::Attached> added = registry_->Add(std::move(entry));
    if (!added.ok()) {
      done(added.status());
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      sessions_[added->started.session_id()] = session;
    }
    done(std::move(added->started));
  });
}

absl::StatusOr<std::shared_ptr<HttpSessions::Session>> HttpSessions::Find(
    const std::string& id, std::string_view authorization) {
  std::lock_guard<std::mutex> lock(mu_);
  return FindLocked(id, authorization);
}

absl::StatusOr<std::shared_ptr<HttpSessions::Session>> HttpSessions::FindLocked(
    const std::string& id, std::string_view authorization) {
  auto it = sessions_.find(id);
  if (it == sessions_.end()) {
    return absl::NotFoundError(absl::StrCat(
        "no live session '", id.substr(0, 64), "': it ended, was idle for more than ",
        options_.idle_timeout.count(), " s, or sent no batch within ",
        options_.start_timeout.count(), " s of its start; start a new one with POST /v1/sessions"));
  }
  const std::optional<std::string_view> presented = BearerToken(authorization);
  if (!presented) {
    return absl::UnauthenticatedError(
        "session calls need 'authorization: Bearer <resume_token>' with the "
        "resumeToken that "
        "POST /v1/sessions returned");
  }
  if (absl::Status st = registry_->Authorize(id, *presented, "http"); !st.ok()) return st;
  return it->second;
}

bool HttpSessions::Remove(const std::string& id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (sessions_.erase(id) == 0) return false;
  }
  registry_->Remove(id);
  return true;
}

void HttpSessions::Batch(const std::string& id, std::string_view authorization,
                         const v1::SensorBatch& batch,
                         std::function<void(absl::StatusOr<BatchResult>)> done) {
  absl::StatusOr<std::shared_ptr<Session>> found = Find(id, authorization);
  if (!found.ok()) {
    done(found.status());
    return;
  }
  std::shared_ptr<Session> session = *std::move(found);
  absl::Status ended;
  {
    std::lock_guard<std::mutex> lock(session->mu);
    ended = session->ended;
  }
  if (!ended.ok()) {
    Remove(id);
    done(ended);
    return;
  }
  session->Touch();
  session->batched = true;
  engine::SensorBatchInput input;
  std::vector<v1::TrackWarning> warnings;
  std::optional<DestinationChange> change;
  if (absl::Status st = core_->ConvertBatch(batch, &input, &warnings, &change); !st.ok()) {
    done(st);
    return;
  }
  if (session->pending.fetch_add(1) >= options_.max_pending_batches) {
    --session->pending;
    done(absl::ResourceExhaustedError(
        absl::StrCat("session '", id, "' already has ", options_.max_pending_batches,
                     " batches waiting for the engine; wait for their answers before "
                     "sending more")));
    return;
  }
  std::optional<v1::SensorBatch> raw;
  if (core_->recording()) raw = batch;
  core_->PostBatch(
      session->track, std::move(input), std::move(raw), std::move(change),
      [session, warnings = std::move(warnings), done = std::move(done)](BatchResult result) mutable {
        // Converter warnings first, as Track writes them.
        warnings.insert(warnings.end(), std::make_move_iterator(result.warnings.begin()),
                        std::make_move_iterator(result.warnings.end()));
        result.warnings = std::move(warnings);
        session->Touch();
        --session->pending;
        done(std::move(result));
      });
}

void HttpSessions::Track(const std::string& id, std::string_view authorization,
                         std::function<void(absl::StatusOr<v1::TrackSmoothed>)> done) {
  absl::StatusOr<std::shared_ptr<Session>> found = Find(id, authorization);
  if (!found.ok()) {
    done(found.status());
    return;
  }
  std::shared_ptr<Session> session = *std::move(found);
  std::shared_ptr<SessionQueue> queue = session->track->queue;
  queue->Post([session = std::move(session), done = std::move(done)] {
    session->Touch();
    done(session->track->SmoothedTrack());
  });
}

void HttpSessions::End(const std::string& id, std::string_view authorization,
                       std::function<void(absl::StatusOr<v1::TrackSmoothed>)> done) {
  absl::StatusOr<std::shared_ptr<Session>> found;
  {
    // Looked up and removed under one lock: of two racing DELETEs, one ends the session and
    // the other finds it gone.
    std::lock_guard<std::mutex> lock(mu_);
    found = FindLocked(id, authorization);
    if (found.ok()) sessions_.erase(id);
  }
  if (!found.ok()) {
    done(found.status());
    return;
  }
  registry_->Remove(id);
  std::shared_ptr<Session> session = *std::move(found);
  // After the batches already queued.
  std::shared_ptr<SessionQueue> queue = session->track->queue;
  queue->Post([session = std::move(session), done = std::move(done)] {
    session->track->SaveDeviceState();
    done(session->track->SmoothedTrack());
  });
}

int HttpSessions::Sweep(Clock::time_point now) {
  const Clock::rep oldest = (now - options_.idle_timeout).time_since_epoch().count();
  const Clock::rep unstarted = (now - options_.start_timeout).time_since_epoch().count();
  std::vector<std::string> drop;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& [id, s] : sessions_) {
      bool ended;
      {
        std::lock_guard<std::mutex> session_lock(s->mu);
        ended = !s->ended.ok();
      }
      const bool idle = s->pending.load() == 0 && s->last_used.load() < oldest;
      const bool never_batched = !s->batched.load() && s->started < unstarted;
      if (ended || idle || never_batched) drop.push_back(id);
    }
  }
  int n = 0;
  for (const auto& id : drop) n += Remove(id);
  return n;
}

void HttpSessions::StartSweeping(boost::asio::io_context* io) {
  timer_ = std::make_unique<boost::asio::steady_timer>(*io);
  ScheduleSweep();
}

void HttpSessions::ScheduleSweep() {
  const auto period = std::min<std::chrono::seconds>(
      std::chrono::seconds(5),
      std::max<std::chrono::seconds>(
          std::chrono::seconds(1), std::min(options_.idle_timeout, options_.start_timeout) / 4));
  timer_->expires_after(period);
  timer_->async_wait([this, alive = std::weak_ptr<bool>(alive_)](boost::system::error_code ec) {
    if (ec || alive.expired()) return;
    Sweep(Clock::now());
    ScheduleSweep();
  });
}

}  // namespace xins::server
