// xins-survey: the MapAdmin command line (survey uploads and venue administration).
//
//   xins-survey [--server HOST:PORT] [--token-file FILE] [--tls-ca FILE] COMMAND ...
//
// Every command is one step (one MapAdmin call, or one UploadSurvey stream) made by
// xins::client::MapAdminClient (clients/include/xins/client/map_admin.h); import-ilc is those
// same steps in a row. See kUsage for the commands.
//
// import-ilc DIR: DIR is laid out as the ILC 2.0 sample data: FLOOR/geojson_map.json,
// FLOOR/floor_info.json ({"map_info": {"width": W, "height": H}}, meters) and
// FLOOR/traces/*.txt[.gz] (the original path_data_files/ too). The venue is created if missing.
// Each floor is uploaded with PutFloor; each trace's WiFi scans and iBeacon readings become
// fingerprints (positions interpolated between waypoints along the detected steps, see
// clients/include/xins/client/survey.h) streamed with UploadSurvey, one stream per trace; then
// Publish builds the heat maps. With --split/--role only the traces of that role are used
// (e.g. the `survey` role, keeping `test` traces out of the heat maps). Its one stdout line is
// a JSON summary.
//
// Output: JSON lines on stdout, protobuf's JSON mapping of the responses (a Floor's geojson is
// left out: it is what was sent). Progress goes to stderr.
// Exit codes: 0 ok; 1 a call failed (the gRPC status name and message on stderr); 2 usage, or
// a local file that cannot be read or parsed (then nothing was sent).
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "xins/client/channel.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/map_admin.h"
#include "xins/client/survey.h"

namespace {

namespace fs = std::filesystem;
namespace v1 = xins::v1;
using xins::client::MapAdminClient;

constexpr char kUsage[] =
    "usage: xins-survey [--server HOST:PORT] [--token-file FILE] [--tls-ca FILE] COMMAND ...\n"
    "  import-ilc --venue ID [--name NAME] [--split split.tsv --role ROLE] [--no-publish]\n"
    "             [--interpolate steps|time] DIR\n"
    "  create-venue ID NAME [DESCRIPTION]\n"
    "  upload-floor --venue ID (FLOOR_DIR | --name F --geojson FILE [--width W --height H])\n"
    "               [--ordinal N]\n"
    "  upload-survey --venue ID [--source S] [--device-model M] FILE.jsonl\n"
    "  publish ID [NOTE]\n"
    "  list | get ID | versions ID | delete ID [--force]\n"
    "  list-floors ID [--version N]\n"
    "  list-landmarks ID [--floor F] [--version N]\n"
    "  put-landmark --venue ID FILE.json | delete-landmark ID LANDMARK_ID\n"
    "defaults: --server 127.0.0.1:50051 --token-file var/admin-token\n"
    "FLOOR_DIR holds geojson_map.json and floor_info.json (as in ILC 2.0); FILE.jsonl holds one\n"
    "xins.v1.Fingerprint per line and FILE.json one xins.v1.Landmark, in protobuf's JSON mapping.\n"
    "Prints JSON lines; exit 0 ok, 1 the call failed, 2 usage or a bad local file.\n";

// ---- output ------------------------------------------------------------------------------

void PrintJson(const google::protobuf::Message& m) {
  std::string out;
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(m, &out, options);
  std::puts(out.c_str());
}

void PrintFloor(v1::Floor floor) {
  floor.clear_geojson();
  PrintJson(floor);
}

int Usage(const std::string& why) {
  if (!why.empty()) std::fprintf(stderr, "xins-survey: %s\n", why.c_str());
  std::fputs(kUsage, stderr);
  return 2;
}

int BadInput(const absl::Status& st) {
  std::fprintf(stderr, "%sxins-survey: %s\n", isatty(2) ? "\n" : "",
               std::string(st.message()).c_str());
  return 2;
}

// Progress lines: on a terminal they redraw in place; otherwise only the final ones print.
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

int Fail(const std::string& what, const grpc::Status& st) {
  const std::string code =
      absl::StatusCodeToString(static_cast<absl::StatusCode>(st.error_code()));
  // \n first: a progress line may be open on a terminal.
  std::fprintf(stderr, "%sxins-survey: %s: %s%s: %s\n", isatty(2) ? "\n" : "", what.c_str(),
               code.c_str(), st.error_code() == grpc::UNAVAILABLE ? " (is xinsd running?)" : "",
               st.error_message().c_str());
  return 1;
}

// ---- command line ------------------------------------------------------------------------

// Flags that take a value, and flags that do not.
const std::set<std::string> kValueFlags = {
    "--server", "--token-file", "--tls-ca", "--venue",  "--name",   "--split",  "--role",
    "--interpolate", "--geojson", "--width", "--height", "--ordinal", "--source",
    "--device-model", "--floor", "--version"};
const std::set<std::string> kBoolFlags = {"--no-publish", "--force"};

struct Args {
  std::string server = "127.0.0.1:50051";
  std::string token_file = "var/admin-token";
  std::string tls_ca;  // empty: plain gRPC
  std::string command;
  std::vector<std::string> positional;  // after the command
  std::map<std::string, std::string> flags;

  bool Has(const std::string& f) const { return flags.count(f) > 0; }
  std::string Get(const std::string& f, const std::string& fallback = "") const {
    auto it = flags.find(f);
    return it == flags.end() ? fallback : it->second;
  }
};

struct Command {
  const char* name;
  size_t min_args, max_args;          // positional arguments after the command
  std::set<std::string> flags;        // allowed besides --server and --token-file
  int (*run)(const Args&);
};

std::optional<double> ParseDouble(const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0') return std::nullopt;
  return v;
}

std::optional<int64_t> ParseInt(const std::string& s) {
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0') return std::nullopt;
  return v;
}

// The admin client, or nullopt (after printing why) when the token cannot be read.
std::optional<MapAdminClient> Connect(const Args& a) {
  auto token = xins::client::ReadAdminToken(a.token_file);
  if (!token.ok()) {
    std::fprintf(stderr, "xins-survey: %s (see --token-file)\n",
                 std::string(token.status().message()).c_str());
    return std::nullopt;
  }
  auto credentials = xins::client::ChannelCredentialsFor(a.tls_ca);
  if (!credentials.ok()) {
    std::fprintf(stderr, "xins-survey: %s\n", std::string(credentials.status().message()).c_str());
    return std::nullopt;
  }
  return std::optional<MapAdminClient>(std::in_place, grpc::CreateChannel(a.server, *credentials),
                                       *token);
}

// ---- single steps ------------------------------------------------------------------------

int CreateVenue(const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::Venue venue;
  grpc::Status st = admin->CreateVenue(a.positional[0], a.positional[1],
                                       a.positional.size() > 2 ? a.positional[2] : "", &venue);
  if (!st.ok()) return Fail("create venue " + a.positional[0], st);
  PrintJson(venue);
  return 0;
}

int UploadFloor(const Args& a) {
  if (!a.Has("--venue")) return Usage("upload-floor needs --venue");
  v1::Floor floor;
  if (!a.positional.empty()) {
    if (a.Has("--geojson") || a.Has("--width") || a.Has("--height")) {
      return Usage("upload-floor: FLOOR_DIR or --geojson/--width/--height, not both");
    }
    auto f = xins::client::FloorFromIlcDir(a.positional[0], a.Get("--venue"), a.Get("--name"));
    if (!f.ok()) return BadInput(f.status());
    floor = *std::move(f);
  } else {
    if (!a.Has("--name") || !a.Has("--geojson")) {
      return Usage("upload-floor needs FLOOR_DIR, or --name and --geojson");
    }
    if (a.Has("--width") != a.Has("--height")) {
      return Usage("upload-floor: --width and --height go together");
    }
    floor.set_venue_id(a.Get("--venue"));
    floor.set_name(a.Get("--name"));
    std::ifstream in(a.Get("--geojson"), std::ios::binary);
    if (!in) return BadInput(absl::InvalidArgumentError("cannot read " + a.Get("--geojson")));
    std::stringstream ss;
    ss << in.rdbuf();
    floor.set_geojson(ss.str());
    if (a.Has("--width")) {
      auto w = ParseDouble(a.Get("--width")), h = ParseDouble(a.Get("--height"));
      if (!w || !h) return Usage("upload-floor: --width and --height are meters");
      floor.mutable_extent()->set_width_m(*w);
      floor.mutable_extent()->set_height_m(*h);
    }
  }
  if (a.Has("--ordinal")) {
    auto n = ParseInt(a.Get("--ordinal"));
    if (!n) return Usage("upload-floor: --ordinal is an integer (B1 = -1, F1 = 0, ...)");
    floor.mutable_ordinal()->set_value(static_cast<int32_t>(*n));
  }
  auto admin = Connect(a);
  if (!admin) return 2;
  Progress(absl::StrCat("uploading floor ", floor.name(), " (", floor.geojson().size(),
                        " bytes of GeoJSON)..."));
  v1::Floor out;
  grpc::Status st = admin->PutFloor(floor, &out);
  if (!st.ok()) return Fail("upload floor " + floor.name(), st);
  Progress(absl::StrCat("floor ", out.name(), ": ", out.wall_segments(), " wall segments, ",
                        static_cast<int64_t>(out.walkable_area_m2()), " m2 walkable"),
           true);
  PrintFloor(out);
  return 0;
}

int UploadSurvey(const Args& a) {
  if (!a.Has("--venue")) return Usage("upload-survey needs --venue");
  const std::string& file = a.positional[0];
  auto fps = xins::client::ReadFingerprintsJsonl(file);
  if (!fps.ok()) return BadInput(fps.status());
  if (fps->empty()) return BadInput(absl::InvalidArgumentError("no fingerprints in " + file));
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::SurveyHeader header;
  header.set_venue_id(a.Get("--venue"));
  header.set_source(a.Get("--source", fs::path(file).filename().string()));
  header.set_device_model(a.Get("--device-model"));
  v1::UploadSurveyResponse resp;
  Progress(absl::StrCat("survey ", Bar(0, fps->size()), " 0/", fps->size(), " fingerprints"));
  grpc::Status st = admin->UploadSurvey(header, *fps,
                                        [](size_t sent, size_t total) {
                                          Progress(absl::StrCat("survey ", Bar(sent, total), " ",
                                                                sent, "/", total,
                                                                " fingerprints"));
                                        },
                                        &resp);
  if (!st.ok()) return Fail("upload survey " + file, st);
  Progress(absl::StrCat("survey ", Bar(fps->size(), fps->size()), " ", resp.fingerprints(),
                        " fingerprints stored, ", resp.dropped_entries(), " entries dropped"),
           true);
  PrintJson(resp);
  return 0;
}

int Publish(const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  Progress("publishing (building heat maps)...");
  v1::MapVersion version;
  grpc::Status st =
      admin->Publish(a.positional[0], a.positional.size() > 1 ? a.positional[1] : "", &version);
  if (!st.ok()) return Fail("publish " + a.positional[0], st);
  Progress(absl::StrCat("published version ", version.version()), true);
  PrintJson(version);
  return 0;
}

int List(const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  std::vector<v1::Venue> venues;
  grpc::Status st = admin->ListVenues(&venues);
  if (!st.ok()) return Fail("list venues", st);
  for (const auto& v : venues) PrintJson(v);
  return 0;
}

int Get(const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::Venue venue;
  grpc::Status st = admin->GetVenue(a.positional[0], &venue);
  if (!st.ok()) return Fail("get venue " + a.positional[0], st);
  PrintJson(venue);
  return 0;
}

int Versions(const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ListVersionsResponse resp;
  grpc::Status st = admin->ListVersions(a.positional[0], &resp);
  if (!st.ok()) return Fail("list versions of " + a.positional[0], st);
  for (const auto& v : resp.versions()) PrintJson(v);
  return 0;
}

int Delete(const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::DeleteVenueResponse resp;
  grpc::Status st = admin->DeleteVenue(a.positional[0], a.Has("--force"), &resp);
  if (!st.ok()) return Fail("delete venue " + a.positional[0], st);
  PrintJson(resp);
  return 0;
}

std::optional<int64_t> VersionFlag(const Args& a) {
  return a.Has("--version") ? ParseInt(a.Get("--version")) : std::optional<int64_t>(0);
}

int ListFloors(const Args& a) {
  auto version = VersionFlag(a);
  if (!version) return Usage("--version is a map version (0 = the draft)");
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ListFloorsResponse resp;
  grpc::Status st = admin->ListFloors(a.positional[0], *version, &resp);
  if (!st.ok()) return Fail("list floors of " + a.positional[0], st);
  for (const auto& f : resp.floors()) PrintFloor(f);
  return 0;
}

int ListLandmarks(const Args& a) {
  auto version = VersionFlag(a);
  if (!version) return Usage("--version is a map version (0 = the draft)");
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ListLandmarksResponse resp;
  grpc::Status st = admin->ListLandmarks(a.positional[0], a.Get("--floor"), *version, &resp);
  if (!st.ok()) return Fail("list landmarks of " + a.positional[0], st);
  for (const auto& l : resp.landmarks()) PrintJson(l);
  return 0;
}

int PutLandmark(const Args& a) {
  if (!a.Has("--venue")) return Usage("put-landmark needs --venue");
  auto parsed = xins::client::ReadLandmarkJson(a.positional[0]);
  if (!parsed.ok()) return BadInput(parsed.status());
  v1::Landmark landmark = *std::move(parsed);
  landmark.set_venue_id(a.Get("--venue"));
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::Landmark out;
  grpc::Status st = admin->PutLandmark(landmark, &out);
  if (!st.ok()) return Fail("put landmark " + landmark.id(), st);
  PrintJson(out);
  return 0;
}

int DeleteLandmark(const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  grpc::Status st = admin->DeleteLandmark(a.positional[0], a.positional[1]);
  if (!st.ok()) return Fail("delete landmark " + a.positional[1], st);
  PrintJson(v1::DeleteLandmarkResponse());
  return 0;
}

// ---- import-ilc: the steps above, for a whole ILC 2.0 site -------------------------------

// A trace to upload and the floor it was walked on.
struct TraceJob {
  std::string floor;
  fs::path trace;
};

// What import-ilc carries from one stage to the next.
struct IlcImport {
  std::string venue, dir;
  xins::client::SurveyOptions survey_options;
  std::map<std::string, std::string> allowed;  // trace id -> its file beside the split
  MapAdminClient* admin = nullptr;
  std::vector<fs::path> floors;
  std::vector<TraceJob> jobs;
  int64_t fingerprints = 0, stale = 0, skipped_traces = 0;
  int64_t version = 0;
};

// Reads and checks import-ilc's flags and DIR into im; the exit code, 0 when they are fine.
int CheckIlcArgs(const Args& a, IlcImport* im) {
  im->venue = a.Get("--venue");
  im->dir = a.positional[0];
  if (im->venue.empty()) return Usage("import-ilc needs --venue");
  if (a.Has("--interpolate")) {
    const std::string v = a.Get("--interpolate");
    if (v != "steps" && v != "time") return Usage("--interpolate is steps or time");
    im->survey_options.interpolate_along_steps = v == "steps";
  }
  if (!fs::is_directory(im->dir)) {
    std::fprintf(stderr, "xins-survey: %s is not a directory\n", im->dir.c_str());
    return 2;
  }
  if (a.Has("--role") && !a.Has("--split")) {
    std::fprintf(stderr, "xins-survey: --role %s needs --split FILE\n", a.Get("--role").c_str());
    return 2;
  }
  return 0;
}

// Reads the traces --split lists (of --role) into im->allowed; the exit code, 0 when read.
int ReadAllowedTraces(const Args& a, IlcImport* im) {
  // With --split, only the traces it lists (of --role, when given): one that lists none is an
  // error, not a licence to import every trace (the test role's walks into the survey).
  if (!a.Has("--split")) return 0;
  auto listed = xins::client::ReadSplitTraces(a.Get("--split"), a.Get("--role"));
  if (!listed.ok()) {
    std::fprintf(stderr, "xins-survey: %s\n", std::string(listed.status().message()).c_str());
    return 2;
  }
  im->allowed = *std::move(listed);
  return 0;
}

// Uploads each FLOOR of DIR with PutFloor and lists its traces as jobs; the exit code, 0 ok.
int UploadFloors(const Args& a, IlcImport* im) {
  std::vector<fs::path>& floors = im->floors;
  for (const auto& e : fs::directory_iterator(im->dir)) {
    if (e.is_directory() && fs::exists(e.path() / "geojson_map.json")) floors.push_back(e.path());
  }
  std::sort(floors.begin(), floors.end());
  if (floors.empty()) {
    std::fprintf(stderr, "xins-survey: no FLOOR/geojson_map.json under %s\n", im->dir.c_str());
    return 2;
  }
  for (size_t i = 0; i < floors.size(); ++i) {
    const std::string floor = floors[i].filename().string();
    Progress(absl::StrCat("floors ", Bar(i, floors.size()), " ", floor));
    auto f = xins::client::FloorFromIlcDir(floors[i].string(), im->venue, floor);
    if (!f.ok()) return BadInput(f.status());
    v1::Floor resp;
    grpc::Status st = im->admin->PutFloor(*f, &resp);
    if (!st.ok()) return Fail(absl::StrCat("upload floor ", floor), st);
    for (const char* sub : {"traces", "path_data_files"}) {
      const fs::path tdir = floors[i] / sub;
      if (!fs::is_directory(tdir)) continue;
      for (const auto& t : fs::directory_iterator(tdir)) {
        const std::string id = xins::client::TraceIdFromPath(t.path().string());
        if (a.Has("--split") && !im->allowed.count(id)) continue;
        im->jobs.push_back({floor, t.path()});
      }
    }
  }
  Progress(absl::StrCat("floors ", Bar(floors.size(), floors.size()), " ", floors.size(),
                        " uploaded"),
           true);
  std::sort(im->jobs.begin(), im->jobs.end(),
            [](const TraceJob& x, const TraceJob& y) { return x.trace < y.trace; });
  return 0;
}

// Streams each job's fingerprints, one UploadSurvey stream per trace; the exit code, 0 ok.
int UploadTraces(IlcImport* im) {
  const std::vector<TraceJob>& jobs = im->jobs;
  for (size_t i = 0; i < jobs.size(); ++i) {
    Progress(absl::StrCat("survey ", Bar(i, jobs.size()), " ", i, "/", jobs.size(), " traces, ",
                          im->fingerprints, " fingerprints"));
    auto trace = xins::client::ReadTrace(jobs[i].trace.string());
    if (!trace.ok()) {
      std::fprintf(stderr, "\nxins-survey: skipping %s: %s\n", jobs[i].trace.c_str(),
                   std::string(trace.status().message()).c_str());
      ++im->skipped_traces;
      continue;
    }
    xins::client::SurveyResult sr =
        xins::client::FingerprintsFromTrace(*trace, jobs[i].floor, im->survey_options);
    im->stale += sr.dropped_stale_entries;
    if (sr.fingerprints.empty()) continue;
    v1::SurveyHeader header;
    header.set_venue_id(im->venue);
    header.set_source(xins::client::TraceIdFromPath(jobs[i].trace.string()));
    header.set_device_model(trace->header.model);
    v1::UploadSurveyResponse resp;
    grpc::Status st = im->admin->UploadSurvey(header, sr.fingerprints, nullptr, &resp);
    if (!st.ok()) return Fail(absl::StrCat("upload survey of ", jobs[i].trace.string()), st);
    im->fingerprints += resp.fingerprints();
  }
  Progress(absl::StrCat("survey ", Bar(jobs.size(), jobs.size()), " ", jobs.size(), " traces, ",
                        im->fingerprints, " fingerprints"),
           true);
  return 0;
}

// Publishes the draft (builds the heat maps) unless --no-publish; the exit code, 0 ok.
int PublishImport(const Args& a, IlcImport* im) {
  if (a.Has("--no-publish")) return 0;
  Progress("publishing (building heat maps)...");
  v1::MapVersion resp;
  grpc::Status st =
      im->admin->Publish(im->venue, absl::StrCat("xins-survey import-ilc ", im->dir), &resp);
  if (!st.ok()) return Fail("publish", st);
  im->version = resp.version();
  Progress(absl::StrCat("published version ", im->version), true);
  return 0;
}

// import-ilc: creates the venue, uploads DIR's floors and traces, publishes, prints a summary.
int ImportIlc(const Args& a) {
  IlcImport im;
  if (const int rc = CheckIlcArgs(a, &im)) return rc;
  auto admin = Connect(a);
  if (!admin) return 2;
  im.admin = &*admin;
  if (const int rc = ReadAllowedTraces(a, &im)) return rc;

  {
    v1::Venue created;
    grpc::Status st = admin->CreateVenue(im.venue, a.Get("--name", im.venue), "", &created);
    if (!st.ok() && st.error_code() != grpc::ALREADY_EXISTS) return Fail("create venue", st);
  }

  if (const int rc = UploadFloors(a, &im)) return rc;
  if (const int rc = UploadTraces(&im)) return rc;
  if (const int rc = PublishImport(a, &im)) return rc;
  std::printf(
      "{\"venue\":\"%s\",\"floors\":%zu,\"traces\":%zu,\"skipped_traces\":%lld,"
      "\"fingerprints\":%lld,\"dropped_stale_entries\":%lld,\"version\":%lld}\n",
      im.venue.c_str(), im.floors.size(), im.jobs.size(),
      static_cast<long long>(im.skipped_traces), static_cast<long long>(im.fingerprints),
      static_cast<long long>(im.stale), static_cast<long long>(im.version));
  return 0;
}

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"import-ilc", 1, 1,
       {"--venue", "--name", "--split", "--role", "--no-publish", "--interpolate"}, ImportIlc},
      {"create-venue", 2, 3, {}, CreateVenue},
      {"upload-floor", 0, 1,
       {"--venue", "--name", "--geojson", "--width", "--height", "--ordinal"}, UploadFloor},
      {"upload-survey", 1, 1, {"--venue", "--source", "--device-model"}, UploadSurvey},
      {"publish", 1, 2, {}, Publish},
      {"list", 0, 0, {}, List},
      {"get", 1, 1, {}, Get},
      {"versions", 1, 1, {}, Versions},
      {"delete", 1, 1, {"--force"}, Delete},
      {"list-floors", 1, 1, {"--version"}, ListFloors},
      {"list-landmarks", 1, 1, {"--floor", "--version"}, ListLandmarks},
      {"put-landmark", 1, 1, {"--venue"}, PutLandmark},
      {"delete-landmark", 2, 2, {}, DeleteLandmark},
  };
  return commands;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  std::vector<std::string> words;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (kValueFlags.count(a)) {
      if (i + 1 >= argc) return Usage(a + " needs a value");
      std::string v = argv[++i];
      if (a == "--server") args.server = v;
      else if (a == "--token-file") args.token_file = v;
      else if (a == "--tls-ca") args.tls_ca = v;
      else args.flags[a] = v;
    } else if (kBoolFlags.count(a)) {
      args.flags[a] = "";
    } else if (a.rfind("--", 0) == 0) {
      return Usage("unknown flag " + a);
    } else {
      words.push_back(a);
    }
  }
  if (words.empty()) return Usage("");
  args.command = words[0];
  args.positional.assign(words.begin() + 1, words.end());
  for (const Command& c : Commands()) {
    if (args.command != c.name) continue;
    for (const auto& [flag, value] : args.flags) {
      if (!c.flags.count(flag)) return Usage(flag + " is not a flag of " + args.command);
    }
    if (args.positional.size() < c.min_args || args.positional.size() > c.max_args) {
      return Usage("wrong number of arguments for " + args.command);
    }
    return c.run(args);
  }
  return Usage("unknown command " + args.command);
}
