// The MapAdmin steps the survey/admin command line (xins-survey) is built from: one typed call
// per step (create a venue, upload a floor, upload survey fingerprints, publish, list, ...),
// and the readers of the local files those steps upload.
//
// Every call carries `authorization: Bearer TOKEN` and a deadline; each returns the call's
// grpc::Status unchanged, so the caller decides how to report it. Nothing here prints.
//
//   MapAdminClient admin(grpc::CreateChannel(server, grpc::InsecureChannelCredentials()), token);
//   v1::Venue venue;
//   grpc::Status st = admin.CreateVenue("mall", "The Mall", "", &venue);
#ifndef XINS_CLIENT_MAP_ADMIN_H_
#define XINS_CLIENT_MAP_ADMIN_H_

#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"
#include "xins/v1/admin.grpc.pb.h"

namespace xins::client {

// The admin token from FILE: its content with trailing whitespace removed. NotFound when the
// file cannot be read, InvalidArgument when it holds no token.
absl::StatusOr<std::string> ReadAdminToken(const std::string& path);

// A floor laid out as the ILC 2.0 data lays one out: DIR/geojson_map.json (the GeoJSON) and,
// if present, DIR/floor_info.json ({"map_info": {"width": W, "height": H}}, meters, which
// becomes the extent). The floor is named `name`, or DIR's last component when empty.
// Errors (InvalidArgument) name the file.
absl::StatusOr<v1::Floor> FloorFromIlcDir(const std::string& dir, const std::string& venue_id,
                                          const std::string& name = "");

// Survey fingerprints from a JSON-lines file: one xins.v1.Fingerprint per line in protobuf's
// JSON mapping (e.g. {"floor":"F1","xM":3,"yM":4,"wifi":{"tUs":"1","aps":[...]}}); blank
// lines are skipped. The whole file is read before anything is returned, so a caller that
// uploads only on success uploads nothing from a broken file. Errors (InvalidArgument) are
// "FILE:LINE: ..." for the first malformed line.
absl::StatusOr<std::vector<v1::Fingerprint>> ReadFingerprintsJsonl(const std::string& path);

// One xins.v1.Landmark in protobuf's JSON mapping from FILE. Errors (InvalidArgument) name it.
absl::StatusOr<v1::Landmark> ReadLandmarkJson(const std::string& path);

class MapAdminClient {
 public:
  // Fingerprints per UploadSurvey chunk (the server takes up to 1000).
  static constexpr size_t kSurveyChunk = 500;

  MapAdminClient(std::shared_ptr<grpc::ChannelInterface> channel, std::string token,
                 std::chrono::seconds deadline = std::chrono::minutes(10));

  // Venues.
  grpc::Status CreateVenue(const std::string& id, const std::string& name,
                           const std::string& description, v1::Venue* out);
  grpc::Status GetVenue(const std::string& id, v1::Venue* out);
  // Every venue, following next_page_token to the last page.
  grpc::Status ListVenues(std::vector<v1::Venue>* out);
  grpc::Status DeleteVenue(const std::string& id, bool force, v1::DeleteVenueResponse* out);

  // Floors and landmarks of the draft (version 0) or of a published version.
  grpc::Status PutFloor(const v1::Floor& floor, v1::Floor* out);
  grpc::Status ListFloors(const std::string& venue_id, int64_t version,
                          v1::ListFloorsResponse* out);
  grpc::Status PutLandmark(const v1::Landmark& landmark, v1::Landmark* out);
  grpc::Status ListLandmarks(const std::string& venue_id, const std::string& floor,
                             int64_t version, v1::ListLandmarksResponse* out);
  grpc::Status DeleteLandmark(const std::string& venue_id, const std::string& landmark_id);

  // One UploadSurvey stream: the header, then the fingerprints in chunks of kSurveyChunk.
  // progress(sent, total) runs after each chunk is written. All or nothing on the server: a
  // stream that fails adds nothing to the draft.
  using Progress = std::function<void(size_t sent, size_t total)>;
  grpc::Status UploadSurvey(const v1::SurveyHeader& header,
                            const std::vector<v1::Fingerprint>& fingerprints,
                            const Progress& progress, v1::UploadSurveyResponse* out);

  // Versions.
  grpc::Status Publish(const std::string& venue_id, const std::string& note, v1::MapVersion* out);
  grpc::Status ListVersions(const std::string& venue_id, v1::ListVersionsResponse* out);

  // App keys (out->secret() is the key, shown only by CreateApiKey).
  grpc::Status CreateApiKey(const v1::CreateApiKeyRequest& req, v1::CreateApiKeyResponse* out);
  grpc::Status ListApiKeys(const std::string& venue_id, v1::ListApiKeysResponse* out);
  grpc::Status RevokeApiKey(const std::string& venue_id, const std::string& key_id,
                            v1::ApiKey* out);

 private:
  void Prepare(grpc::ClientContext* context) const;

  std::unique_ptr<v1::MapAdmin::Stub> stub_;
  std::string token_;
  std::chrono::seconds deadline_;
};

}  // namespace xins::client

#endif  // XINS_CLIENT_MAP_ADMIN_H_
