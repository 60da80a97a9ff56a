#include "xins/client/map_admin.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include <google/protobuf/util/json_util.h>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace xins::client {
namespace {

namespace fs = std::filesystem;

bool ReadWholeFile(const fs::path& p, std::string* out) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return false;
  std::stringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  return true;
}

// The first line of a protobuf JSON parse error (the rest is a caret under the input).
std::string JsonError(const google::protobuf::util::Status& st) {
  std::string m(st.message().data(), st.message().size());
  return m.substr(0, m.find('\n'));
}

}  // namespace

absl::StatusOr<std::string> ReadAdminToken(const std::string& path) {
  std::string token;
  if (!ReadWholeFile(path, &token)) {
    return absl::NotFoundError(absl::StrCat("cannot read token file '", path, "'"));
  }
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) {
    token.pop_back();
  }
  if (token.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("token file '", path, "' is empty"));
  }
  return token;
}

absl::StatusOr<v1::Floor> FloorFromIlcDir(const std::string& dir, const std::string& venue_id,
                                          const std::string& name) {
  const fs::path d(dir);
  v1::Floor floor;
  floor.set_venue_id(venue_id);
  std::string base = fs::path(dir).lexically_normal().filename().string();
  if (base.empty()) base = fs::path(dir).lexically_normal().parent_path().filename().string();
  floor.set_name(name.empty() ? base : name);
  if (!ReadWholeFile(d / "geojson_map.json", floor.mutable_geojson())) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot read ", (d / "geojson_map.json").string()));
  }
  const fs::path info_path = d / "floor_info.json";
  if (fs::exists(info_path)) {
    std::string text;
    if (!ReadWholeFile(info_path, &text)) {
      return absl::InvalidArgumentError(absl::StrCat("cannot read ", info_path.string()));
    }
    auto info = nlohmann::json::parse(text, nullptr, false);
    if (info.is_discarded() || !info.is_object() || !info.contains("map_info") ||
        !info["map_info"].is_object()) {
      return absl::InvalidArgumentError(
          absl::StrCat(info_path.string(), " is not {\"map_info\": {...}}"));
    }
    const auto& m = info["map_info"];
    auto number = [&](const char* key) {
      return m.contains(key) && m[key].is_number() ? m[key].get<double>() : 0.0;
    };
    floor.mutable_extent()->set_width_m(number("width"));
    floor.mutable_extent()->set_height_m(number("height"));
  }
  return floor;
}

absl::StatusOr<std::vector<v1::Fingerprint>> ReadFingerprintsJsonl(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::InvalidArgumentError(absl::StrCat("cannot read ", path));
  std::vector<v1::Fingerprint> out;
  std::string line;
  for (int64_t number = 1; std::getline(in, line); ++number) {
    if (std::all_of(line.begin(), line.end(),
                    [](unsigned char c) { return std::isspace(c); })) {
      continue;
    }
    v1::Fingerprint fp;
    const auto st = google::protobuf::util::JsonStringToMessage(line, &fp);
    if (!st.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", number, ": not an xins.v1.Fingerprint in protobuf JSON: ",
                       JsonError(st)));
    }
    out.push_back(std::move(fp));
  }
  if (in.bad()) return absl::InvalidArgumentError(absl::StrCat("error reading ", path));
  return out;
}

absl::StatusOr<v1::Landmark> ReadLandmarkJson(const std::string& path) {
  std::string text;
  if (!ReadWholeFile(path, &text)) {
    return absl::InvalidArgumentError(absl::StrCat("cannot read ", path));
  }
  v1::Landmark landmark;
  const auto st = google::protobuf::util::JsonStringToMessage(text, &landmark);
  if (!st.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not an xins.v1.Landmark in protobuf JSON: ", JsonError(st)));
  }
  return landmark;
}

MapAdminClient::MapAdminClient(std::shared_ptr<grpc::ChannelInterface> channel,
                               std::string token, std::chrono::seconds deadline)
    : stub_(v1::MapAdmin::NewStub(std::move(channel))),
      token_(std::move(token)),
      deadline_(deadline) {}

void MapAdminClient::Prepare(grpc::ClientContext* context) const {
  context->AddMetadata("authorization", "Bearer " + token_);
  context->set_deadline(std::chrono::system_clock::now() + deadline_);
}

grpc::Status MapAdminClient::CreateVenue(const std::string& id, const std::string& name,
                                         const std::string& description, v1::Venue* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::CreateVenueRequest req;
  req.mutable_venue()->set_id(id);
  req.mutable_venue()->set_name(name);
  req.mutable_venue()->set_description(description);
  return stub_->CreateVenue(&c, req, out);
}

grpc::Status MapAdminClient::GetVenue(const std::string& id, v1::Venue* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::GetVenueRequest req;
  req.set_venue_id(id);
  return stub_->GetVenue(&c, req, out);
}

grpc::Status MapAdminClient::ListVenues(std::vector<v1::Venue>* out) {
  std::string page;
  do {
    grpc::ClientContext c;
    Prepare(&c);
    v1::ListVenuesRequest req;
    req.set_page_token(page);
    v1::ListVenuesResponse resp;
    grpc::Status st = stub_->ListVenues(&c, req, &resp);
    if (!st.ok()) return st;
    for (auto& v : *resp.mutable_venues()) out->push_back(std::move(v));
    page = resp.next_page_token();
  } while (!page.empty());
  return grpc::Status::OK;
}

grpc::Status MapAdminClient::DeleteVenue(const std::string& id, bool force,
                                         v1::DeleteVenueResponse* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::DeleteVenueRequest req;
  req.set_venue_id(id);
  req.set_force(force);
  return stub_->DeleteVenue(&c, req, out);
}

grpc::Status MapAdminClient::PutFloor(const v1::Floor& floor, v1::Floor* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::PutFloorRequest req;
  *req.mutable_floor() = floor;
  return stub_->PutFloor(&c, req, out);
}

grpc::Status MapAdminClient::ListFloors(const std::string& venue_id, int64_t version,
                                        v1::ListFloorsResponse* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::ListFloorsRequest req;
  req.set_venue_id(venue_id);
  req.set_version(version);
  return stub_->ListFloors(&c, req, out);
}

grpc::Status MapAdminClient::PutLandmark(const v1::Landmark& landmark, v1::Landmark* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::PutLandmarkRequest req;
  *req.mutable_landmark() = landmark;
  return stub_->PutLandmark(&c, req, out);
}

grpc::Status MapAdminClient::ListLandmarks(const std::string& venue_id, const std::string& floor,
                                           int64_t version, v1::ListLandmarksResponse* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::ListLandmarksRequest req;
  req.set_venue_id(venue_id);
  req.set_floor(floor);
  req.set_version(version);
  return stub_->ListLandmarks(&c, req, out);
}

grpc::Status MapAdminClient::DeleteLandmark(const std::string& venue_id,
                                            const std::string& landmark_id) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::DeleteLandmarkRequest req;
  req.set_venue_id(venue_id);
  req.set_landmark_id(landmark_id);
  v1::DeleteLandmarkResponse resp;
  return stub_->DeleteLandmark(&c, req, &resp);
}

grpc::Status MapAdminClient::CreateApiKey(const v1::CreateApiKeyRequest& req,
                                          v1::CreateApiKeyResponse* out) {
  grpc::ClientContext c;
  Prepare(&c);
  return stub_->CreateApiKey(&c, req, out);
}

grpc::Status MapAdminClient::ListApiKeys(const std::string& venue_id,
                                         v1::ListApiKeysResponse* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::ListApiKeysRequest req;
  req.set_venue_id(venue_id);
  return stub_->ListApiKeys(&c, req, out);
}

grpc::Status MapAdminClient::RevokeApiKey(const std::string& venue_id, const std::string& key_id,
                                          v1::ApiKey* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::RevokeApiKeyRequest req;
  req.set_venue_id(venue_id);
  req.set_key_id(key_id);
  return stub_->RevokeApiKey(&c, req, out);
}

grpc::Status MapAdminClient::UploadSurvey(const v1::SurveyHeader& header,
                                          const std::vector<v1::Fingerprint>& fingerprints,
                                          const Progress& progress,
                                          v1::UploadSurveyResponse* out) {
  grpc::ClientContext c;
  Prepare(&c);
  auto writer = stub_->UploadSurvey(&c, out);
  v1::UploadSurveyRequest first;
  *first.mutable_header() = header;
  // A failed Write means the server has ended the stream; Finish() then says why.
  bool ok = writer->Write(first);
  for (size_t k = 0; ok && k < fingerprints.size(); k += kSurveyChunk) {
    v1::UploadSurveyRequest chunk;
    const size_t end = std::min(fingerprints.size(), k + kSurveyChunk);
    for (size_t j = k; j < end; ++j) *chunk.mutable_chunk()->add_fingerprints() = fingerprints[j];
    ok = writer->Write(chunk);
    if (ok && progress) progress(end, fingerprints.size());
  }
  if (ok) writer->WritesDone();
  return writer->Finish();
}

grpc::Status MapAdminClient::Publish(const std::string& venue_id, const std::string& note,
                                     v1::MapVersion* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::PublishRequest req;
  req.set_venue_id(venue_id);
  req.set_note(note);
  return stub_->Publish(&c, req, out);
}

grpc::Status MapAdminClient::ListVersions(const std::string& venue_id,
                                          v1::ListVersionsResponse* out) {
  grpc::ClientContext c;
  Prepare(&c);
  v1::ListVersionsRequest req;
  req.set_venue_id(venue_id);
  return stub_->ListVersions(&c, req, out);
}

}  // namespace xins::client
