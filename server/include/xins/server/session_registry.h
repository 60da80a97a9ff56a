// The live Track sessions of this process: which venue and map version each pins, and how to
// end it (for forced venue deletes and shutdown). Thread-safe.
#ifndef XINS_SERVER_SESSION_REGISTRY_H_
#define XINS_SERVER_SESSION_REGISTRY_H_

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace xins::server {

class TrackSession;  // locator_core.h

// 128 bits from the OS CSPRNG (std::random_device -> /dev/urandom), as 32 hex characters.
std::string RandomHexId();

class SessionRegistry {
 public:
  struct Entry {
    std::string venue_id;
    int64_t map_version = 0;
    // Ends the session's stream with `status`. Called with the registry lock held: it must
    // not block and must not call back into the registry.
    std::function<void(const absl::Status& status)> terminate;
    // "grpc" (Locator.Track) or "http" (the JSON session API); and the session's engine state,
    // for operators' listing (GET /v1/sessions). The session may be null in tests.
    std::string transport;
    std::shared_ptr<const TrackSession> session;
  };
  struct Listed {
    std::string id;
    std::string venue_id;
    int64_t map_version = 0;
    std::string transport;
    std::shared_ptr<const TrackSession> session;
  };

  // Registers a session under a fresh id, which it returns.
  std::string Add(Entry entry);
  void Remove(const std::string& id);

  size_t size() const;
  int CountForVenue(const std::string& venue_id) const;
  int CountForVersion(const std::string& venue_id, int64_t version) const;
  // A copy of the live sessions (of one venue, or all when venue_id is empty), by id.
  std::vector<Listed> List(const std::string& venue_id = "") const;

  // End sessions; return how many were told to end.
  int TerminateVenue(const std::string& venue_id, const absl::Status& status);
  int TerminateAll(const absl::Status& status);

 private:
  int Terminate(const std::function<bool(const Entry&)>& which, const absl::Status& status);

  mutable std::mutex mu_;
  std::map<std::string, Entry> sessions_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_SESSION_REGISTRY_H_
