#include "fuzz_venue.h"

#include "fuzz_check.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "xins/client/ilc_trace.h"
#include "xins/client/map_admin.h"
#include "xins/client/survey.h"

namespace xins::fuzz {
namespace {

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "fuzz venue: %s\n", what.c_str());
  std::abort();
}

template <typename T>
T Check(absl::StatusOr<T> v, const char* what) {
  return Must(std::move(v), std::string("fuzz venue: ") + what);
}

std::string IlcDir() { return std::string(XINS_SHARED_DIR) + "/data/ilc20"; }

}  // namespace

std::vector<std::string> SurveyTracePaths(int n) {
  const std::string split = IlcDir() + "/split.tsv";
  std::ifstream in(split);
  if (!in) Die("cannot read " + split + " (configure with -DXINS_SHARED_DIR=<dir with data/ilc20>)");
  std::vector<std::string> paths;
  std::string line;
  while (static_cast<int>(paths.size()) < n && std::getline(in, line)) {
    std::istringstream f(line);
    std::string site, floor, trace, role;
    f >> site >> floor >> trace >> role;
    if (site == kVenueId && floor == kFloor && role == "survey") {
      paths.push_back(IlcDir() + "/site2/F1/traces/" + trace + ".txt.gz");
    }
  }
  return paths;
}

FuzzVenue& SharedStore() {
  static FuzzVenue* store = [] {
    auto* v = new FuzzVenue;
    const char* tmp = std::getenv("TMPDIR");
    v->dir = std::string(tmp ? tmp : "/tmp") + "/xins-fuzz-" + std::to_string(getpid());
    std::filesystem::remove_all(v->dir);
    std::filesystem::create_directories(v->dir);
    v->store = Check(mapstore::Store::Open(v->dir + "/xins.db"), "open store");
    server::DeclareServerMetrics(&v->metrics, "fuzz");
    v->admin = std::make_unique<server::AdminCore>(v->store.get(), &v->registry);
    v->cache = std::make_unique<mapstore::VenueCache>(v->store.get(), mapstore::SnapshotOptions());
    v->locator = std::make_unique<server::LocatorCore>(
        v->store.get(),
        [v](const std::string& id, int64_t version) { return v->cache->Get(id, version); },
        &v->metrics, &v->lanes);
    std::atexit([] { std::filesystem::remove_all(SharedStore().dir); });
    return v;
  }();
  return *store;
}

FuzzVenue& SharedVenue() {
  static FuzzVenue* venue = [] {
    FuzzVenue* v = &SharedStore();
    v1::CreateVenueRequest create;
    create.mutable_venue()->set_id(kVenueId);
    create.mutable_venue()->set_name("site2 (fuzz)");
    Check(v->admin->CreateVenue(create), "create venue");
    v1::PutFloorRequest floor;
    *floor.mutable_floor() =
        Check(client::FloorFromIlcDir(IlcDir() + "/site2/F1", kVenueId), "read site2/F1");
    Check(v->admin->PutFloor(floor), "put floor");

    std::vector<v1::Fingerprint> fingerprints;
    for (const std::string& path : SurveyTracePaths(3)) {
      const client::Trace trace = Check(client::ReadTrace(path), "read survey trace");
      for (auto& fp : client::FingerprintsFromTrace(trace, kFloor, {}).fingerprints) {
        fingerprints.push_back(std::move(fp));
      }
    }
    v1::SurveyHeader header;
    header.set_venue_id(kVenueId);
    header.set_source("fuzz-seed");
    Check(v->admin->UploadSurvey(header, fingerprints), "upload survey");
    v1::PublishRequest publish;
    publish.set_venue_id(kVenueId);
    Check(v->admin->Publish(publish), "publish");
    return v;
  }();
  return *venue;
}

}  // namespace xins::fuzz
