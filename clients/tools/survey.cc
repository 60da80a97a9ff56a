// xins-survey: the MapAdmin command line (survey uploads and venue administration).
//
//   xins-survey [--server HOST:PORT] [--token-file FILE] [--tls-ca FILE] COMMAND ...
//
// Every command is one step (one MapAdmin call, or one UploadSurvey stream) made by
// xins::client::MapAdminClient (clients/include/xins/client/map_admin.h); import-ilc is those
// same steps in a row. `xins-survey --help` lists the commands (declared at the end of this
// file).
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
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "xins/client/channel.h"
#include "xins/client/cli.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/map_admin.h"
#include "xins/client/survey.h"

namespace {

namespace fs = std::filesystem;
namespace v1 = xins::v1;
using xins::client::MapAdminClient;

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

// The command line, parsed (declared by the Declare* functions below). Only one command runs,
// so the commands share the fields of the positionals and flags they have in common.
struct Args {
  // The global flags.
  std::string server = "127.0.0.1:50051";
  std::string token_file = "var/admin-token";
  std::string tls_ca;  // empty: plain gRPC

  // Positionals.
  std::string id;                        // ID: a venue
  std::string name;                      // create-venue's NAME
  std::string text;                      // create-venue's DESCRIPTION, publish's NOTE
  std::string landmark_id;               // delete-landmark's LANDMARK_ID
  std::string key_id;                    // revoke-key's KEY_ID
  std::string path;                      // DIR, FILE.jsonl or FILE.json
  std::optional<std::string> floor_dir;  // upload-floor's FLOOR_DIR

  // The commands' flags.
  std::string venue;                        // --venue
  std::optional<std::string> name_flag;     // --name
  std::optional<std::string> split, role;   // import-ilc --split, --role
  bool no_publish = false;                  // import-ilc --no-publish
  std::string interpolate = "steps";        // import-ilc --interpolate
  std::optional<std::string> geojson;       // upload-floor --geojson
  std::optional<double> width_m, height_m;  // upload-floor --width, --height
  std::optional<int32_t> ordinal;           // upload-floor --ordinal
  std::optional<std::string> source;        // upload-survey --source
  std::string device_model;                 // upload-survey --device-model
  bool force = false;                       // delete --force
  std::string floor;                        // list-landmarks --floor
  int64_t version = 0;                      // list-floors, list-landmarks --version
  v1::ApiKeyQuota quota;                    // create-key's quota flags
};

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
// Each takes its subcommand (to report a usage error found after parsing) and the Args.

int CreateVenue(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::Venue venue;
  grpc::Status st = admin->CreateVenue(a.id, a.name, a.text, &venue);
  if (!st.ok()) return Fail("create venue " + a.id, st);
  PrintJson(venue);
  return 0;
}

// upload-floor's floor, from FLOOR_DIR or the flags; nullopt after printing why not (*rc: 2).
std::optional<v1::Floor> FloorToUpload(const CLI::App& cmd, const Args& a, int* rc) {
  *rc = 2;
  v1::Floor floor;
  if (a.floor_dir) {
    if (a.geojson || a.width_m || a.height_m) {
      xins::client::UsageError(cmd, "FLOOR_DIR or --geojson/--width/--height, not both");
      return std::nullopt;
    }
    auto f = xins::client::FloorFromIlcDir(*a.floor_dir, a.venue, a.name_flag.value_or(""));
    if (!f.ok()) {
      BadInput(f.status());
      return std::nullopt;
    }
    floor = *std::move(f);
  } else {
    if (!a.name_flag || !a.geojson) {
      xins::client::UsageError(cmd, "needs FLOOR_DIR, or --name and --geojson");
      return std::nullopt;
    }
    if (a.width_m.has_value() != a.height_m.has_value()) {
      xins::client::UsageError(cmd, "--width and --height go together");
      return std::nullopt;
    }
    floor.set_venue_id(a.venue);
    floor.set_name(*a.name_flag);
    std::ifstream in(*a.geojson, std::ios::binary);
    if (!in) {
      BadInput(absl::InvalidArgumentError("cannot read " + *a.geojson));
      return std::nullopt;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    floor.set_geojson(ss.str());
    if (a.width_m) {
      floor.mutable_extent()->set_width_m(*a.width_m);
      floor.mutable_extent()->set_height_m(*a.height_m);
    }
  }
  if (a.ordinal) floor.mutable_ordinal()->set_value(*a.ordinal);
  return floor;
}

int UploadFloor(const CLI::App& cmd, const Args& a) {
  int rc = 0;
  std::optional<v1::Floor> floor = FloorToUpload(cmd, a, &rc);
  if (!floor) return rc;
  auto admin = Connect(a);
  if (!admin) return 2;
  Progress(absl::StrCat("uploading floor ", floor->name(), " (", floor->geojson().size(),
                        " bytes of GeoJSON)..."));
  v1::Floor out;
  grpc::Status st = admin->PutFloor(*floor, &out);
  if (!st.ok()) return Fail("upload floor " + floor->name(), st);
  Progress(absl::StrCat("floor ", out.name(), ": ", out.wall_segments(), " wall segments, ",
                        static_cast<int64_t>(out.walkable_area_m2()), " m2 walkable"),
           true);
  PrintFloor(out);
  return 0;
}

int UploadSurvey(const CLI::App&, const Args& a) {
  const std::string& file = a.path;
  auto fps = xins::client::ReadFingerprintsJsonl(file);
  if (!fps.ok()) return BadInput(fps.status());
  if (fps->empty()) return BadInput(absl::InvalidArgumentError("no fingerprints in " + file));
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::SurveyHeader header;
  header.set_venue_id(a.venue);
  header.set_source(a.source.value_or(fs::path(file).filename().string()));
  header.set_device_model(a.device_model);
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

int Publish(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  Progress("publishing (building heat maps)...");
  v1::MapVersion version;
  grpc::Status st = admin->Publish(a.id, a.text, &version);
  if (!st.ok()) return Fail("publish " + a.id, st);
  Progress(absl::StrCat("published version ", version.version()), true);
  PrintJson(version);
  return 0;
}

int List(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  std::vector<v1::Venue> venues;
  grpc::Status st = admin->ListVenues(&venues);
  if (!st.ok()) return Fail("list venues", st);
  for (const auto& v : venues) PrintJson(v);
  return 0;
}

int Get(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::Venue venue;
  grpc::Status st = admin->GetVenue(a.id, &venue);
  if (!st.ok()) return Fail("get venue " + a.id, st);
  PrintJson(venue);
  return 0;
}

int Versions(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ListVersionsResponse resp;
  grpc::Status st = admin->ListVersions(a.id, &resp);
  if (!st.ok()) return Fail("list versions of " + a.id, st);
  for (const auto& v : resp.versions()) PrintJson(v);
  return 0;
}

int Delete(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::DeleteVenueResponse resp;
  grpc::Status st = admin->DeleteVenue(a.id, a.force, &resp);
  if (!st.ok()) return Fail("delete venue " + a.id, st);
  PrintJson(resp);
  return 0;
}

int ListFloors(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ListFloorsResponse resp;
  grpc::Status st = admin->ListFloors(a.id, a.version, &resp);
  if (!st.ok()) return Fail("list floors of " + a.id, st);
  for (const auto& f : resp.floors()) PrintFloor(f);
  return 0;
}

int ListLandmarks(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ListLandmarksResponse resp;
  grpc::Status st = admin->ListLandmarks(a.id, a.floor, a.version, &resp);
  if (!st.ok()) return Fail("list landmarks of " + a.id, st);
  for (const auto& l : resp.landmarks()) PrintJson(l);
  return 0;
}

int PutLandmark(const CLI::App&, const Args& a) {
  auto parsed = xins::client::ReadLandmarkJson(a.path);
  if (!parsed.ok()) return BadInput(parsed.status());
  v1::Landmark landmark = *std::move(parsed);
  landmark.set_venue_id(a.venue);
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::Landmark out;
  grpc::Status st = admin->PutLandmark(landmark, &out);
  if (!st.ok()) return Fail("put landmark " + landmark.id(), st);
  PrintJson(out);
  return 0;
}

int DeleteLandmark(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  grpc::Status st = admin->DeleteLandmark(a.id, a.landmark_id);
  if (!st.ok()) return Fail("delete landmark " + a.landmark_id, st);
  PrintJson(v1::DeleteLandmarkResponse());
  return 0;
}
int CreateKey(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::CreateApiKeyRequest req;
  req.set_venue_id(a.id);
  req.set_name(a.name);
  *req.mutable_quota() = a.quota;
  v1::CreateApiKeyResponse resp;
  grpc::Status st = admin->CreateApiKey(req, &resp);
  if (!st.ok()) return Fail("create an app key of " + a.id, st);
  PrintJson(resp);
  std::fputs("xins-survey: the secret above is shown only now: hand it to the app\n", stderr);
  return 0;
}

int ListKeys(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ListApiKeysResponse resp;
  grpc::Status st = admin->ListApiKeys(a.id, &resp);
  if (!st.ok()) return Fail("list the app keys of " + a.id, st);
  for (const auto& k : resp.keys()) PrintJson(k);
  return 0;
}

int RevokeKey(const CLI::App&, const Args& a) {
  auto admin = Connect(a);
  if (!admin) return 2;
  v1::ApiKey out;
  grpc::Status st = admin->RevokeApiKey(a.id, a.key_id, &out);
  if (!st.ok()) return Fail("revoke app key " + a.key_id, st);
  PrintJson(out);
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

// Checks import-ilc's flags and DIR into im; the exit code, 0 when they are fine.
int CheckIlcArgs(const CLI::App& cmd, const Args& a, IlcImport* im) {
  im->venue = a.venue;
  im->dir = a.path;
  if (im->venue.empty()) return xins::client::UsageError(cmd, "--venue: must not be empty");
  im->survey_options.interpolate_along_steps = a.interpolate == "steps";
  if (a.role && !a.split) {
    return xins::client::UsageError(cmd, "--role " + *a.role + " needs --split FILE");
  }
  if (!fs::is_directory(im->dir)) {
    std::fprintf(stderr, "xins-survey: %s is not a directory\n", im->dir.c_str());
    return 2;
  }
  return 0;
}

// Reads the traces --split lists (of --role) into im->allowed; the exit code, 0 when read.
int ReadAllowedTraces(const Args& a, IlcImport* im) {
  // With --split, only the traces it lists (of --role, when given): one that lists none is an
  // error, not a licence to import every trace (the test role's walks into the survey).
  if (!a.split) return 0;
  auto listed = xins::client::ReadSplitTraces(*a.split, a.role.value_or(""));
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
        if (a.split && !im->allowed.count(id)) continue;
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
  if (a.no_publish) return 0;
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
int ImportIlc(const CLI::App& cmd, const Args& a) {
  IlcImport im;
  if (const int rc = CheckIlcArgs(cmd, a, &im)) return rc;
  auto admin = Connect(a);
  if (!admin) return 2;
  im.admin = &*admin;
  if (const int rc = ReadAllowedTraces(a, &im)) return rc;

  {
    v1::Venue created;
    grpc::Status st = admin->CreateVenue(im.venue, a.name_flag.value_or(im.venue), "", &created);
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

// ---- the commands' declarations: their text is `xins-survey --help` ------------------------

// A subcommand and the step it runs.
struct Command {
  CLI::App* app;
  int (*run)(const CLI::App&, const Args&);
};

void DeclareGlobalFlags(CLI::App& app, Args* a) {
  app.add_option("--server", a->server, "xinsd's gRPC address")
      ->type_name("HOST:PORT")
      ->capture_default_str();
  app.add_option("--token-file", a->token_file, "The admin token (xinsd's --admin-token-file)")
      ->type_name("FILE")
      ->capture_default_str();
  app.add_option("--tls-ca", a->tls_ca,
                 "Talk TLS to an xinsd started with --tls-cert, trusting this PEM certificate "
                 "(default: plain gRPC)")
      ->type_name("FILE");
}

// --venue, required, of a command that sends to that venue.
void AddVenueFlag(CLI::App* cmd, Args* a) {
  cmd->add_option("--venue", a->venue, "The venue's id")->type_name("ID")->required();
}

// import-ilc and the steps it is made of: upload-floor, upload-survey, publish.
void DeclareSurveyCommands(CLI::App& app, Args* a, std::vector<Command>* commands) {
  CLI::App* ilc = app.add_subcommand(
      "import-ilc", "Import an ILC 2.0 site (venue, floors, traces' fingerprints), publish it");
  AddVenueFlag(ilc, a);
  ilc->add_option("--name", a->name_flag, "The venue's name if it is created (default: its id)")
      ->type_name("NAME");
  ilc->add_option("--split", a->split, "Only the traces this split.tsv lists")->type_name("FILE");
  ilc->add_option("--role", a->role, "Only the --split traces of this role (e.g. survey)")
      ->type_name("ROLE");
  ilc->add_flag("--no-publish", a->no_publish, "Leave the upload in the draft");
  ilc->add_option("--interpolate", a->interpolate,
                  "Fingerprint positions between waypoints: along the steps, or linear in time")
      ->check(CLI::IsMember({"steps", "time"}))
      ->capture_default_str();
  ilc->add_option("DIR", a->path, "The site: FLOOR/geojson_map.json, floor_info.json, traces/")
      ->required();
  commands->push_back({ilc, ImportIlc});

  CLI::App* floor = app.add_subcommand(
      "upload-floor", "Upload a floor (PutFloor) from FLOOR_DIR or from --name and --geojson");
  AddVenueFlag(floor, a);
  floor->add_option("--name", a->name_flag, "The floor's name (default: FLOOR_DIR's name)");
  floor->add_option("--geojson", a->geojson, "The floor plan, GeoJSON")->type_name("FILE");
  floor->add_option("--width", a->width_m, "The floor's width, m (with --height)");
  floor->add_option("--height", a->height_m, "The floor's height, m (with --width)");
  floor->add_option("--ordinal", a->ordinal, "The floor's level (B1 = -1, F1 = 0, ...)");
  floor->add_option("FLOOR_DIR", a->floor_dir,
                    "A floor laid out as in ILC 2.0: geojson_map.json and floor_info.json");
  commands->push_back({floor, UploadFloor});

  CLI::App* survey = app.add_subcommand(
      "upload-survey", "Stream a file of fingerprints into the draft (UploadSurvey)");
  AddVenueFlag(survey, a);
  survey->add_option("--source", a->source, "The survey's source (default: the file's name)");
  survey->add_option("--device-model", a->device_model, "The phone that recorded it");
  survey->add_option("FILE.jsonl", a->path, "One xins.v1.Fingerprint a line (protobuf JSON)")
      ->required();
  commands->push_back({survey, UploadSurvey});

  CLI::App* publish = app.add_subcommand(
      "publish", "Publish the draft as a new map version (builds the heat maps)");
  publish->add_option("ID", a->id, "The venue's id")->required();
  publish->add_option("NOTE", a->text, "The version's note");
  commands->push_back({publish, Publish});
}

// The venues.
void DeclareVenueCommands(CLI::App& app, Args* a, std::vector<Command>* commands) {
  CLI::App* create = app.add_subcommand("create-venue", "Create a venue");
  create->add_option("ID", a->id, "The venue's id")->required();
  create->add_option("NAME", a->name, "Its name")->required();
  create->add_option("DESCRIPTION", a->text, "Its description");
  commands->push_back({create, CreateVenue});

  commands->push_back({app.add_subcommand("list", "List the venues"), List});

  CLI::App* get = app.add_subcommand("get", "Print a venue");
  get->add_option("ID", a->id, "The venue's id")->required();
  commands->push_back({get, Get});

  CLI::App* versions = app.add_subcommand("versions", "List a venue's map versions");
  versions->add_option("ID", a->id, "The venue's id")->required();
  commands->push_back({versions, Versions});

  CLI::App* del = app.add_subcommand("delete", "Delete a venue");
  del->add_flag("--force", a->force, "End the sessions on it (else it fails while there are any)");
  del->add_option("ID", a->id, "The venue's id")->required();
  commands->push_back({del, Delete});

  CLI::App* floors = app.add_subcommand("list-floors", "List a venue's floors");
  floors->add_option("--version", a->version, "The map version (0 = the draft)")
      ->capture_default_str();
  floors->add_option("ID", a->id, "The venue's id")->required();
  commands->push_back({floors, ListFloors});
}

void DeclareLandmarkCommands(CLI::App& app, Args* a, std::vector<Command>* commands) {
  CLI::App* list = app.add_subcommand("list-landmarks", "List a venue's landmarks");
  list->add_option("--floor", a->floor, "Only this floor's (default: all floors)");
  list->add_option("--version", a->version, "The map version (0 = the draft)")
      ->capture_default_str();
  list->add_option("ID", a->id, "The venue's id")->required();
  commands->push_back({list, ListLandmarks});

  CLI::App* put = app.add_subcommand("put-landmark", "Add or replace a landmark");
  AddVenueFlag(put, a);
  put->add_option("FILE.json", a->path, "One xins.v1.Landmark (protobuf JSON)")->required();
  commands->push_back({put, PutLandmark});

  CLI::App* del = app.add_subcommand("delete-landmark", "Delete a landmark");
  del->add_option("ID", a->id, "The venue's id")->required();
  del->add_option("LANDMARK_ID", a->landmark_id, "The landmark's id")->required();
  commands->push_back({del, DeleteLandmark});
}

// The venues' app keys (admin.proto CreateApiKey, ListApiKeys, RevokeApiKey).
void DeclareKeyCommands(CLI::App& app, Args* a, std::vector<Command>* commands) {
  CLI::App* create = app.add_subcommand("create-key", "Issue an app key (its secret is shown once)");
  create->add_option("ID", a->id, "The venue's id")->required();
  create->add_option("NAME", a->name, "What the key is for (an app's name)")->required();
  auto quota = [&](const char* flag, const char* what, auto set) {
    create->add_option_function<double>(flag, set, what)->check(xins::client::AtLeast(0));
  };
  quota("--max-sessions", "Live sessions of the key (default: xinsd's per-caller limit)",
        [a](double v) { a->quota.set_max_sessions(static_cast<int64_t>(v)); });
  quota("--session-starts-per-min", "New sessions a minute (default: xinsd's)",
        [a](double v) { a->quota.set_session_starts_per_min(v); });
  quota("--requests-per-s", "Locate calls a second (default: xinsd's)",
        [a](double v) { a->quota.set_requests_per_s(v); });
  quota("--bytes-per-s", "Request bytes a second (default: xinsd's)",
        [a](double v) { a->quota.set_bytes_per_s(v); });
  commands->push_back({create, CreateKey});

  CLI::App* list = app.add_subcommand("list-keys", "List a venue's app keys (no secrets)");
  list->add_option("ID", a->id, "The venue's id")->required();
  commands->push_back({list, ListKeys});

  CLI::App* revoke = app.add_subcommand("revoke-key", "Revoke an app key, at once");
  revoke->add_option("ID", a->id, "The venue's id")->required();
  revoke->add_option("KEY_ID", a->key_id, "The key's id (not its secret)")->required();
  commands->push_back({revoke, RevokeKey});
}

}  // namespace

int main(int argc, char** argv) {
  xins::client::ToolApp app{"xins-survey: survey uploads and venue administration (xinsd's MapAdmin).",
               "xins-survey"};
  // The subcommands take these from the app when they are added: the footer; the fallthrough
  // (the global flags after the command too); a flag given twice takes the last value.
  const std::string footer =
      "Prints JSON lines (protobuf's JSON mapping of the replies) on stdout, progress on "
      "stderr.\nExit 0 ok, 1 the call failed, 2 usage or a bad local file (then nothing was "
      "sent).";
  app.footer(footer);
  app.fallthrough();
  // At most one command; none is reported below, so that an unknown one is named.
  app.require_subcommand(0, 1);
  Args args;
  DeclareGlobalFlags(app, &args);
  std::vector<Command> commands;
  DeclareSurveyCommands(app, &args, &commands);
  DeclareVenueCommands(app, &args, &commands);
  DeclareLandmarkCommands(app, &args, &commands);
  DeclareKeyCommands(app, &args, &commands);
  app.footer(footer + "\nRun 'xins-survey COMMAND --help' for a command's flags and positionals.");
  if (auto code = xins::client::ParseCommandLine(app, argc, argv)) return *code;
  for (const Command& c : commands) {
    if (c.app->parsed()) return c.run(*c.app, args);
  }
  return xins::client::UsageError(app, "A subcommand is required");
}
