// Fuzz target: the admin upload path, survey fingerprints then publish, against a temporary
// SQLite store (fuzz_venue.h, SharedStore). The input is an UploadSurvey stream as gRPC
// carries it: length-delimited xins.v1.UploadSurveyRequest messages, the header first (its venue pinned to venue
// "upload" of the fuzz store), then chunks; collected and added all or nothing as AdminService
// does. Checked: a failed upload leaves the published version serving and the draft as it was;
// a successful one publishes a version whose snapshot builds. Venue "upload" is one rectangle
// the size of site2 F1 (so the real seed fingerprints land on it) and no survey; it is created
// again every kRecreateEvery inputs, so the store stays small over a long run.
#include <cstdint>

#include "fuzz_check.h"
#include "fuzz_venue.h"
#include "xins/server/admin_service.h"

namespace {

using xins::fuzz::Must;

constexpr char kUploadVenue[] = "upload";
constexpr int kRecreateEvery = 256;

// site2 F1's extent (floor_info.json) as one walkable rectangle.
constexpr char kRectangle[] = R"({"type":"FeatureCollection","features":[
  {"type":"Feature","properties":{"type":"floor"},"geometry":{"type":"Polygon",
   "coordinates":[[[0,0],[0.002,0],[0.002,0.002],[0,0.002],[0,0]]]}}]})";

// Creates venue "upload" (deleting an old one) with its floor, published; its version.
int64_t RecreateVenue(xins::server::AdminCore* admin) {
  xins::v1::DeleteVenueRequest del;
  del.set_venue_id(kUploadVenue);
  del.set_force(true);
  (void)admin->DeleteVenue(del);  // NOT_FOUND the first time
  xins::v1::CreateVenueRequest create;
  create.mutable_venue()->set_id(kUploadVenue);
  create.mutable_venue()->set_name("upload fuzz");
  Must(admin->CreateVenue(create));
  xins::v1::PutFloorRequest floor;
  floor.mutable_floor()->set_venue_id(kUploadVenue);
  floor.mutable_floor()->set_name(xins::fuzz::kFloor);
  floor.mutable_floor()->set_geojson(kRectangle);
  floor.mutable_floor()->mutable_extent()->set_width_m(236.71181213998395);
  floor.mutable_floor()->mutable_extent()->set_height_m(219.74676479990106);
  Must(admin->PutFloor(floor));
  xins::v1::PublishRequest publish;
  publish.set_venue_id(kUploadVenue);
  return Must(admin->Publish(publish)).version();
}

int64_t PublishedVersion(xins::server::AdminCore* admin) {
  xins::v1::GetVenueRequest get;
  get.set_venue_id(kUploadVenue);
  return Must(admin->GetVenue(get)).published_version();
}

// The version's snapshot builds (a fresh cache: the shared one keeps every version). Without
// derived corridor junctions: on one big open rectangle they cost most of the run.
void CheckServes(xins::fuzz::FuzzVenue& venue, int64_t version) {
  xins::mapstore::SnapshotOptions options;
  options.import.derive_junctions = false;
  xins::mapstore::VenueCache cache(venue.store.get(), options);
  Must(cache.Get(kUploadVenue, version));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  xins::fuzz::FuzzVenue& venue = xins::fuzz::SharedStore();
  xins::server::AdminCore* admin = venue.admin.get();
  static int inputs = 0;
  if (inputs++ % kRecreateEvery == 0) RecreateVenue(admin);

  auto stream = xins::fuzz::ParseDelimited<xins::v1::UploadSurveyRequest>(data, size, 256);
  if (stream.empty() || !stream[0].has_header()) return 0;
  xins::v1::SurveyHeader header = stream[0].header();
  header.set_venue_id(kUploadVenue);
  std::vector<xins::v1::Fingerprint> fingerprints;
  for (size_t i = 1; i < stream.size(); ++i) {
    if (!stream[i].has_chunk()) return 0;  // the service refuses the stream
    const auto& fps = stream[i].chunk().fingerprints();
    if (fingerprints.size() + fps.size() > xins::server::AdminService::kMaxSurveyFingerprints) {
      return 0;
    }
    fingerprints.insert(fingerprints.end(), fps.begin(), fps.end());
  }

  const int64_t before = PublishedVersion(admin);
  auto uploaded = admin->UploadSurvey(header, fingerprints);
  if (!uploaded.ok()) {
    XINS_FUZZ_CHECK(!uploaded.status().message().empty(), "an error says what");
    XINS_FUZZ_CHECK(PublishedVersion(admin) == before, "a failed upload changed the venue");
    CheckServes(venue, before);
    return 0;
  }
  XINS_FUZZ_CHECK(uploaded->fingerprints() <= static_cast<int64_t>(fingerprints.size()),
                  uploaded->ShortDebugString());
  xins::v1::PublishRequest publish;
  publish.set_venue_id(kUploadVenue);
  auto version = admin->Publish(publish);
  if (version.ok()) {
    XINS_FUZZ_CHECK(version->version() > before, version->ShortDebugString());
    CheckServes(venue, version->version());
  } else {
    XINS_FUZZ_CHECK(!version.status().message().empty(), "an error says what");
    XINS_FUZZ_CHECK(PublishedVersion(admin) == before, "a failed publish changed the venue");
    CheckServes(venue, before);
  }
  xins::v1::DeleteSurveyRequest del;
  del.set_venue_id(kUploadVenue);
  Must(admin->DeleteSurvey(del));
  return 0;
}
