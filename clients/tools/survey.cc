// xins-survey: uploads a venue's floor plans and survey fingerprints to xinsd, then publishes.
//
//   xins-survey import-ilc --server HOST:PORT --token-file FILE --venue ID [--name NAME]
//                          [--split split.tsv --role survey] [--no-publish]
//                          [--interpolate steps|time] DIR
//
// DIR is laid out as the ILC 2.0 sample data: FLOOR/geojson_map.json, FLOOR/floor_info.json
// ({"map_info": {"width": W, "height": H}}, meters) and FLOOR/traces/*.txt[.gz] (the original
// path_data_files/ too). The venue is created if missing. Each floor is uploaded with
// MapAdmin.PutFloor; each trace's WiFi scans and iBeacon readings become fingerprints
// (positions interpolated between waypoints along the detected steps, see
// clients/include/xins/client/survey.h) streamed with MapAdmin.UploadSurvey, one stream per
// trace; then MapAdmin.Publish builds the heat maps. With --split/--role only the traces of
// that role are used (e.g. the `survey` role, keeping `test` traces out of the heat maps).
// Progress goes to stderr; the last line on stdout is a JSON summary.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/survey.h"
#include "xins/v1/admin.grpc.pb.h"

namespace {

namespace fs = std::filesystem;
namespace v1 = xins::v1;

constexpr char kUsage[] =
    "usage: xins-survey import-ilc --server HOST:PORT --token-file FILE --venue ID\n"
    "                   [--name NAME] [--split split.tsv --role ROLE] [--no-publish]\n"
    "                   [--interpolate steps|time] DIR\n";
constexpr int kChunk = 500;

std::string ReadFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string CodeName(const grpc::Status& st) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(st.error_code()));
}

int Fail(const std::string& what, const grpc::Status& st) {
  std::fprintf(stderr, "\nxins-survey: %s: %s: %s\n", what.c_str(), CodeName(st).c_str(),
               st.error_message().c_str());
  return 1;
}

void Progress(const std::string& line, bool final_line = false) {
  static const bool tty = isatty(2);
  if (tty) {
    std::fprintf(stderr, "\r\033[K%s%s", line.c_str(), final_line ? "\n" : "");
  } else if (final_line) {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
}

std::string Bar(size_t done, size_t total) {
  const int width = 30;
  const int filled = total ? static_cast<int>(width * done / total) : width;
  return "[" + std::string(filled, '#') + std::string(width - filled, '.') + "]";
}

}  // namespace

int main(int argc, char** argv) {
  std::string server = "127.0.0.1:50051", token_file = "var/admin-token", venue, name, split,
              role, dir;
  bool publish = true;
  xins::client::SurveyOptions survey_options;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&](std::string* out) {
      if (i + 1 >= argc) return false;
      *out = argv[++i];
      return true;
    };
    bool ok = true;
    if (a == "--server") ok = next(&server);
    else if (a == "--token-file") ok = next(&token_file);
    else if (a == "--venue") ok = next(&venue);
    else if (a == "--name") ok = next(&name);
    else if (a == "--split") ok = next(&split);
    else if (a == "--role") ok = next(&role);
    else if (a == "--no-publish") publish = false;
    else if (a == "--interpolate") {
      std::string v;
      ok = next(&v) && (v == "steps" || v == "time");
      survey_options.interpolate_along_steps = v == "steps";
    }
    else if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a.rfind("--", 0) == 0) {
      std::fprintf(stderr, "xins-survey: unknown flag %s\n%s", a.c_str(), kUsage);
      return 2;
    } else {
      positional.push_back(a);
    }
    if (!ok) {
      std::fprintf(stderr, "xins-survey: %s needs a value\n", a.c_str());
      return 2;
    }
  }
  if (positional.size() != 2 || positional[0] != "import-ilc" || venue.empty()) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  dir = positional[1];
  if (!fs::is_directory(dir)) {
    std::fprintf(stderr, "xins-survey: %s is not a directory\n", dir.c_str());
    return 2;
  }
  std::string token = ReadFile(token_file);
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) token.pop_back();
  if (token.empty()) {
    std::fprintf(stderr, "xins-survey: cannot read a token from '%s' (see --token-file)\n",
                 token_file.c_str());
    return 2;
  }
  std::set<std::string> allowed;
  if (!split.empty()) {
    std::ifstream in(split);
    if (!in) {
      std::fprintf(stderr, "xins-survey: cannot read %s\n", split.c_str());
      return 2;
    }
    std::string line;
    while (std::getline(in, line)) {
      std::vector<std::string> cols;
      std::stringstream ss(line);
      std::string c;
      while (std::getline(ss, c, '\t')) cols.push_back(c);
      if (cols.size() >= 4 && (role.empty() || cols[3] == role)) allowed.insert(cols[2]);
    }
  }

  auto stub = v1::MapAdmin::NewStub(grpc::CreateChannel(server, grpc::InsecureChannelCredentials()));
  auto ctx = [&](grpc::ClientContext* c) {
    c->AddMetadata("authorization", "Bearer " + token);
    c->set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(10));
  };
  {
    grpc::ClientContext c;
    ctx(&c);
    v1::CreateVenueRequest req;
    req.mutable_venue()->set_id(venue);
    req.mutable_venue()->set_name(name.empty() ? venue : name);
    v1::Venue resp;
    grpc::Status st = stub->CreateVenue(&c, req, &resp);
    if (!st.ok() && st.error_code() != grpc::ALREADY_EXISTS) return Fail("create venue", st);
  }

  // Floors.
  std::vector<fs::path> floors;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_directory() && fs::exists(e.path() / "geojson_map.json")) floors.push_back(e.path());
  }
  std::sort(floors.begin(), floors.end());
  if (floors.empty()) {
    std::fprintf(stderr, "xins-survey: no FLOOR/geojson_map.json under %s\n", dir.c_str());
    return 2;
  }
  struct Job {
    std::string floor;
    fs::path trace;
  };
  std::vector<Job> jobs;
  for (size_t i = 0; i < floors.size(); ++i) {
    const std::string floor = floors[i].filename().string();
    Progress(absl::StrCat("floors ", Bar(i, floors.size()), " ", floor));
    v1::PutFloorRequest req;
    v1::Floor* f = req.mutable_floor();
    f->set_venue_id(venue);
    f->set_name(floor);
    f->set_geojson(ReadFile(floors[i] / "geojson_map.json"));
    if (fs::exists(floors[i] / "floor_info.json")) {
      auto info = nlohmann::json::parse(ReadFile(floors[i] / "floor_info.json"), nullptr, false);
      if (info.is_discarded() || !info.contains("map_info")) {
        std::fprintf(stderr, "\nxins-survey: %s/floor_info.json is not {\"map_info\": {...}}\n",
                     floor.c_str());
        return 2;
      }
      f->mutable_extent()->set_width_m(info["map_info"].value("width", 0.0));
      f->mutable_extent()->set_height_m(info["map_info"].value("height", 0.0));
    }
    grpc::ClientContext c;
    ctx(&c);
    v1::Floor resp;
    grpc::Status st = stub->PutFloor(&c, req, &resp);
    if (!st.ok()) return Fail(absl::StrCat("upload floor ", floor), st);
    for (const char* sub : {"traces", "path_data_files"}) {
      const fs::path tdir = floors[i] / sub;
      if (!fs::is_directory(tdir)) continue;
      for (const auto& t : fs::directory_iterator(tdir)) {
        const std::string id = xins::client::TraceIdFromPath(t.path().string());
        if (!allowed.empty() && !allowed.count(id)) continue;
        jobs.push_back({floor, t.path()});
      }
    }
  }
  Progress(absl::StrCat("floors ", Bar(floors.size(), floors.size()), " ", floors.size(),
                        " uploaded"),
           true);
  std::sort(jobs.begin(), jobs.end(), [](const Job& a, const Job& b) { return a.trace < b.trace; });

  // Fingerprints, one UploadSurvey stream per trace.
  int64_t fingerprints = 0, stale = 0, skipped_traces = 0;
  for (size_t i = 0; i < jobs.size(); ++i) {
    Progress(absl::StrCat("survey ", Bar(i, jobs.size()), " ", i, "/", jobs.size(), " traces, ",
                          fingerprints, " fingerprints"));
    auto trace = xins::client::ReadTrace(jobs[i].trace.string());
    if (!trace.ok()) {
      std::fprintf(stderr, "\nxins-survey: skipping %s: %s\n", jobs[i].trace.c_str(),
                   std::string(trace.status().message()).c_str());
      ++skipped_traces;
      continue;
    }
    xins::client::SurveyResult sr =
        xins::client::FingerprintsFromTrace(*trace, jobs[i].floor, survey_options);
    stale += sr.dropped_stale_entries;
    if (sr.fingerprints.empty()) continue;
    grpc::ClientContext c;
    ctx(&c);
    v1::UploadSurveyResponse resp;
    auto writer = stub->UploadSurvey(&c, &resp);
    v1::UploadSurveyRequest header;
    header.mutable_header()->set_venue_id(venue);
    header.mutable_header()->set_source(xins::client::TraceIdFromPath(jobs[i].trace.string()));
    header.mutable_header()->set_device_model(trace->header.model);
    bool ok = writer->Write(header);
    for (size_t k = 0; ok && k < sr.fingerprints.size(); k += kChunk) {
      v1::UploadSurveyRequest chunk;
      for (size_t j = k; j < std::min(sr.fingerprints.size(), k + kChunk); ++j) {
        *chunk.mutable_chunk()->add_fingerprints() = sr.fingerprints[j];
      }
      ok = writer->Write(chunk);
    }
    writer->WritesDone();
    grpc::Status st = writer->Finish();
    if (!st.ok()) return Fail(absl::StrCat("upload survey of ", jobs[i].trace.string()), st);
    fingerprints += resp.fingerprints();
  }
  Progress(absl::StrCat("survey ", Bar(jobs.size(), jobs.size()), " ", jobs.size(), " traces, ",
                        fingerprints, " fingerprints"),
           true);

  int64_t version = 0;
  if (publish) {
    Progress("publishing (building heat maps)...");
    grpc::ClientContext c;
    ctx(&c);
    v1::PublishRequest req;
    req.set_venue_id(venue);
    req.set_note(absl::StrCat("xins-survey import-ilc ", dir));
    v1::MapVersion resp;
    grpc::Status st = stub->Publish(&c, req, &resp);
    if (!st.ok()) return Fail("publish", st);
    version = resp.version();
    Progress(absl::StrCat("published version ", version), true);
  }
  std::printf(
      "{\"venue\":\"%s\",\"floors\":%zu,\"traces\":%zu,\"skipped_traces\":%lld,"
      "\"fingerprints\":%lld,\"dropped_stale_entries\":%lld,\"version\":%lld}\n",
      venue.c_str(), floors.size(), jobs.size(), static_cast<long long>(skipped_traces),
      static_cast<long long>(fingerprints), static_cast<long long>(stale),
      static_cast<long long>(version));
  return 0;
}
