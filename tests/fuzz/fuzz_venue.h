// The fuzz targets' server state: a temporary SQLite store (its own directory under $TMPDIR)
// with the worker pool, metrics, registry, AdminCore and LocatorCore xinsd builds on it
// (SharedStore), and, for the targets that need a live venue (SharedVenue), venue "site2" in
// it = the recorded data's site2 F1 (its real GeoJSON plan and the WiFi fingerprints of its
// first survey traces, through AdminCore as an upload would go), published. Each is built once
// per process; SharedVenue aborts saying what is missing when the shared data is absent
// (fuzzing needs it for its seeds anyway).
#ifndef XINS_TESTS_FUZZ_FUZZ_VENUE_H_
#define XINS_TESTS_FUZZ_FUZZ_VENUE_H_

#include <boost/asio/thread_pool.hpp>
#include <memory>
#include <string>
#include <vector>

#include "xins/mapstore/snapshot.h"
#include "xins/mapstore/store.h"
#include "xins/server/admin_core.h"
#include "xins/server/locator_core.h"
#include "xins/server/metrics.h"
#include "xins/server/session_registry.h"

namespace xins::fuzz {

inline constexpr char kVenueId[] = "site2";
inline constexpr char kFloor[] = "F1";
// The admin token of the fuzz store's routes (seeds carry it).
inline constexpr char kAdminToken[] = "fuzz-admin-token-0123456789";

// Few sessions: fuzzed starts that are never ended must not fill memory.
inline server::RegistryOptions FuzzRegistryOptions() {
  server::RegistryOptions options;
  options.max_sessions = 16;
  return options;
}

struct FuzzVenue {
  std::string dir;
  std::unique_ptr<mapstore::Store> store;
  server::MetricsRegistry metrics;
  server::SessionRegistry registry{FuzzRegistryOptions()};
  boost::asio::thread_pool pool{2};
  server::SessionLanes lanes{&pool, 1};
  std::unique_ptr<server::AdminCore> admin;
  std::unique_ptr<mapstore::VenueCache> cache;
  std::unique_ptr<server::LocatorCore> locator;
};

// The process's store, without venues (built on the first call).
FuzzVenue& SharedStore();
// The same, with venue "site2" published (built on the first call).
FuzzVenue& SharedVenue();

// The first `n` survey traces of site2/F1 (split.tsv order), as paths.
std::vector<std::string> SurveyTracePaths(int n);

}  // namespace xins::fuzz

#endif  // XINS_TESTS_FUZZ_FUZZ_VENUE_H_
