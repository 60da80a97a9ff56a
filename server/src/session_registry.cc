#include "xins/server/session_registry.h"

#include <random>

#include "absl/strings/str_format.h"

namespace xins::server {

std::string RandomHexId() {
  std::random_device rd;
  std::string out;
  for (int i = 0; i < 4; ++i) absl::StrAppendFormat(&out, "%08x", rd());
  return out;
}

std::string SessionRegistry::Add(Entry entry) {
  std::lock_guard<std::mutex> lock(mu_);
  std::string id;
  do {
    id = RandomHexId();
  } while (sessions_.count(id));
  sessions_.emplace(id, std::move(entry));
  return id;
}

void SessionRegistry::Remove(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  sessions_.erase(id);
}

size_t SessionRegistry::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sessions_.size();
}

int SessionRegistry::CountForVenue(const std::string& venue_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (const auto& [id, e] : sessions_) n += e.venue_id == venue_id;
  return n;
}

int SessionRegistry::CountForVersion(const std::string& venue_id, int64_t version) const {
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (const auto& [id, e] : sessions_) n += e.venue_id == venue_id && e.map_version == version;
  return n;
}

std::vector<SessionRegistry::Listed> SessionRegistry::List(const std::string& venue_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<Listed> out;
  for (const auto& [id, e] : sessions_) {
    if (!venue_id.empty() && e.venue_id != venue_id) continue;
    out.push_back({id, e.venue_id, e.map_version, e.transport, e.session});
  }
  return out;
}

int SessionRegistry::Terminate(const std::function<bool(const Entry&)>& which,
                               const absl::Status& status) {
  // Under the lock: a session removes itself (in its OnDone) before it is destroyed, so every
  // entry seen here is alive while its terminate runs.
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (const auto& [id, e] : sessions_) {
    if (which(e) && e.terminate) {
      e.terminate(status);
      ++n;
    }
  }
  return n;
}

int SessionRegistry::TerminateVenue(const std::string& venue_id, const absl::Status& status) {
  return Terminate([&](const Entry& e) { return e.venue_id == venue_id; }, status);
}

int SessionRegistry::TerminateAll(const absl::Status& status) {
  return Terminate([](const Entry&) { return true; }, status);
}

}  // namespace xins::server
