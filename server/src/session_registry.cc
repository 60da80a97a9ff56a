#include "xins/server/session_registry.h"

#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "xins/server/auth.h"
#include "xins/server/locator_core.h"
#include "xins/server/metrics.h"

namespace xins::server {
namespace {

// The retry delay a refusal for lack of room suggests: sessions end at their own pace.
constexpr std::chrono::milliseconds kFullRetryAfter{10000};

}  // namespace

std::string RandomHexId() {
  std::random_device rd;
  std::string out;
  for (int i = 0; i < 4; ++i) absl::StrAppendFormat(&out, "%08x", rd());
  return out;
}

bool RegistryOptions::IsValid(std::string* why) const {
  if (max_sessions < 1) {
    *why = "--max-sessions must be at least 1";
    return false;
  }
  if (idle_timeout.count() < 1) {
    *why = "--session-idle-timeout-s must be at least 1";
    return false;
  }
  if (max_sessions_per_client < 1) {
    *why = "--max-sessions-per-client must be at least 1";
    return false;
  }
  if (max_duration.count() < 0) {
    *why = "--session-max-duration-s must be >= 0 (0 = unlimited)";
    return false;
  }
  return true;
}

absl::Status SessionRegistry::CheckRoom(const std::string& client, const Caller& caller) const {
  std::lock_guard<std::mutex> lock(mu_);
  return CheckRoomLocked(client, caller);
}

absl::Status SessionRegistry::AdmitNewSession(const v1::TrackStart& start, const Caller& caller,
                                              PeerLimits* limits) const {
  if (absl::Status venue = CheckVenue(caller, start.venue_id()); !venue.ok()) return venue;
  if (absl::Status room = CheckRoom(start.device_id(), caller); !room.ok()) return room;
  return limits->TakeSessionStart(caller);
}

absl::Status SessionRegistry::CheckRoomLocked(const std::string& client,
                                              const Caller& caller) const {
  auto refuse = [this](const char* limit, std::string message) {
    if (metrics_) metrics_->Add(metric::kLimitRefusals, {{"limit", limit}});
    absl::Status refused = absl::ResourceExhaustedError(std::move(message));
    SetRetryAfter(&refused, kFullRetryAfter);
    return refused;
  };
  if (sessions_.size() >= options_.max_sessions) {
    return refuse("max_sessions", absl::StrCat("this xinsd holds its limit of ",
                                               options_.max_sessions,
                                               " sessions (--max-sessions); retry later or "
                                               "connect to another instance"));
  }
  size_t of_client = 0, of_caller = 0;
  for (const auto& [id, r] : sessions_) {
    of_client += r.entry.client == client;
    of_caller += r.entry.caller.key == caller.key;
  }
  if (of_caller >= static_cast<size_t>(caller.quota.sessions_per_peer)) {
    return refuse("sessions_per_peer",
                  absl::StrCat(caller.key, " already has ", of_caller,
                               " live sessions, its limit (sessions_per_peer, "
                               "--max-sessions-per-peer); end one, or resume it with its id and "
                               "token"));
  }
  if (of_client >= options_.max_sessions_per_client) {
    return refuse("sessions_per_client",
                  absl::StrCat("device '", client.substr(0, 64), "' already has ", of_client,
                               " live sessions, the limit per client (--max-sessions-per-client); "
                               "end one, or resume it with its id and token"));
  }
  return absl::OkStatus();
}

absl::StatusOr<SessionRegistry::Attached> SessionRegistry::Add(Entry entry, Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mu_);
  if (absl::Status room = CheckRoomLocked(entry.client, entry.caller); !room.ok()) return room;
  std::string id = entry.started.session_id();
  if (id.empty()) {
    do {
      id = RandomHexId();
    } while (sessions_.count(id));
    entry.started.set_session_id(id);
    entry.started.set_resume_token(RandomHexId());
  } else if (sessions_.count(id)) {
    return absl::AlreadyExistsError(absl::StrCat("session '", id.substr(0, 64),
                                                 "' is live here already; resume it"));
  }
  Record record;
  record.attachment = next_attachment_++;
  record.created = now;
  Attached out{entry.started, entry.session, record.attachment};
  record.entry = std::move(entry);
  sessions_.emplace(id, std::move(record));
  return out;
}

absl::StatusOr<SessionRegistry::Attached> SessionRegistry::Resume(const std::string& id,
                                                                  std::string_view token,
                                                                  std::string_view transport,
                                                                  Terminate terminate) {
  std::lock_guard<std::mutex> lock(mu_);
  if (absl::Status st = AuthorizeLocked(id, token, transport); !st.ok()) return st;
  Record& r = sessions_.at(id);
  if (r.entry.terminate) {
    r.entry.terminate(absl::AbortedError("this session was resumed on another stream"));
  }
  r.entry.terminate = std::move(terminate);
  r.attachment = next_attachment_++;
  Attached out{r.entry.started, r.entry.session, r.attachment};
  out.started.set_resumed(true);
  return out;
}

absl::Status SessionRegistry::AuthorizeLocked(const std::string& id, std::string_view token,
                                              std::string_view transport) const {
  auto it = sessions_.find(id);
  if (it == sessions_.end() || it->second.entry.transport != transport) {
    return absl::NotFoundError(absl::StrCat(
        "no session '", id.substr(0, 64), "' to resume: it ended, or was detached for more than ",
        options_.idle_timeout.count(), " s; start a new session"));
  }
  if (!ConstantTimeEquals(token, it->second.entry.started.resume_token())) {
    return absl::UnauthenticatedError("wrong resume_token for this session");
  }
  return absl::OkStatus();
}

absl::Status SessionRegistry::Authorize(const std::string& id, std::string_view token,
                                        std::string_view transport) const {
  std::lock_guard<std::mutex> lock(mu_);
  return AuthorizeLocked(id, token, transport);
}

void SessionRegistry::Detach(const std::string& id, uint64_t attachment, Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end() || it->second.attachment != attachment) return;
  it->second.entry.terminate = nullptr;
  it->second.detached_at = now;
}

void SessionRegistry::Remove(const std::string& id, uint64_t attachment) {
  std::shared_ptr<TrackSession> dropped;  // destroyed outside the lock
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end() || it->second.attachment != attachment) return;
  dropped = std::move(it->second.entry.session);
  sessions_.erase(it);
}

void SessionRegistry::Remove(const std::string& id) {
  std::shared_ptr<TrackSession> dropped;
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return;
  dropped = std::move(it->second.entry.session);
  sessions_.erase(it);
}

int SessionRegistry::Sweep(Clock::time_point now) {
  std::vector<std::shared_ptr<TrackSession>> dropped;  // destroyed outside the lock
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  const Clock::time_point idle_before = now - options_.idle_timeout;
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    Record& r = it->second;
    const bool too_old =
        options_.max_duration.count() > 0 && now - r.created > options_.max_duration;
    if (!r.entry.terminate) {
      if (too_old || r.detached_at < idle_before) {
        dropped.push_back(std::move(r.entry.session));
        it = sessions_.erase(it);
        ++n;
        continue;
      }
    } else if (too_old) {
      r.entry.terminate(absl::DeadlineExceededError(
          absl::StrCat("the session reached its maximum duration of ",
                       options_.max_duration.count(), " s (--session-max-duration-s)")));
      ++n;
    } else if (r.entry.transport == "grpc" && r.entry.session &&
               r.entry.session->last_active() < idle_before) {
      r.entry.terminate(absl::DeadlineExceededError(
          absl::StrCat("no batch for more than ", options_.idle_timeout.count(),
                       " s (--session-idle-timeout-s); the session ended")));
      ++n;
    }
    ++it;
  }
  return n;
}

size_t SessionRegistry::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sessions_.size();
}

size_t SessionRegistry::detached() const {
  std::lock_guard<std::mutex> lock(mu_);
  size_t n = 0;
  for (const auto& [id, r] : sessions_) n += !r.entry.terminate;
  return n;
}

int SessionRegistry::CountForVenue(const std::string& venue_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (const auto& [id, r] : sessions_) n += r.entry.started.venue_id() == venue_id;
  return n;
}

int SessionRegistry::CountForVersion(const std::string& venue_id, int64_t version) const {
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (const auto& [id, r] : sessions_) {
    n += r.entry.started.venue_id() == venue_id && r.entry.started.map_version() == version;
  }
  return n;
}

std::vector<SessionRegistry::Listed> SessionRegistry::List(const std::string& venue_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<Listed> out;
  for (const auto& [id, r] : sessions_) {
    if (!venue_id.empty() && r.entry.started.venue_id() != venue_id) continue;
    out.push_back(ListedOf(id, r));
  }
  return out;
}

SessionRegistry::Listed SessionRegistry::ListedOf(const std::string& id, const Record& r) {
  const v1::TrackStarted& s = r.entry.started;
  return {id, s.venue_id(), s.map_version(), r.entry.transport,
          static_cast<bool>(r.entry.terminate), r.entry.session};
}

absl::StatusOr<SessionRegistry::Listed> SessionRegistry::Find(const std::string& id,
                                                             std::string_view token) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) {
    return absl::NotFoundError(absl::StrCat("no live session '", id.substr(0, 64), "'"));
  }
  if (!ConstantTimeEquals(token, it->second.entry.started.resume_token())) {
    return absl::UnauthenticatedError("wrong resume_token for this session");
  }
  return ListedOf(id, it->second);
}

int SessionRegistry::TerminateWhere(const std::function<bool(const Record&)>& which,
                                    const absl::Status& status) {
  // Under the lock: an attached session detaches or removes itself (in its stream's OnDone)
  // before the stream is destroyed, so every terminate seen here is alive while it runs.
  std::vector<std::shared_ptr<TrackSession>> dropped;
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    if (!which(it->second)) {
      ++it;
      continue;
    }
    ++n;
    if (it->second.entry.terminate) {
      it->second.entry.terminate(status);
      ++it;
    } else {
      dropped.push_back(std::move(it->second.entry.session));
      it = sessions_.erase(it);
    }
  }
  return n;
}

int SessionRegistry::TerminateVenue(const std::string& venue_id, const absl::Status& status) {
  return TerminateWhere([&](const Record& r) { return r.entry.started.venue_id() == venue_id; },
                        status);
}

int SessionRegistry::TerminateAll(const absl::Status& status) {
  return TerminateWhere([](const Record&) { return true; }, status);
}

int SessionRegistry::Clear() {
  std::map<std::string, Record> gone;
  {
    std::lock_guard<std::mutex> lock(mu_);
    gone.swap(sessions_);
  }
  return static_cast<int>(gone.size());  // destroyed here, without the lock
}

}  // namespace xins::server
