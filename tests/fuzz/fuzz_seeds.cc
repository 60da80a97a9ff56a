// xins-fuzz-seeds OUTDIR: writes the fuzz targets' seed corpora from the recorded data
// (XINS_SHARED_DIR/data/ilc20, site2's survey traces and floor plans) into
// OUTDIR/<target>/, one file per seed:
//   trace_reader    the head and the tail of real trace files (as text)
//   geojson_import  real floor plans (geojson_map.json)
//   session         a TrackStart and the first (or later) batches of a real walk, as
//                   length-delimited TrackRequests
//   admin_upload    UploadSurvey streams (header, chunks) of a walk's real fingerprints
//   http            HTTP requests a client sends xinsd, with real bodies (GeoJSON, survey
//                   JSON lines, batches, scans) and the fuzz store's admin token
#include <google/protobuf/util/delimited_message_util.h>
#include <google/protobuf/util/json_util.h>
#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_venue.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/survey.h"
#include "xins/client/trace_batches.h"

namespace {

namespace fs = std::filesystem;

std::string IlcDir() { return std::string(XINS_SHARED_DIR) + "/data/ilc20"; }

std::string Gunzip(const std::string& path) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) return "";
  std::string out;
  char buf[1 << 16];
  int n;
  while ((n = gzread(f, buf, sizeof buf)) > 0) out.append(buf, n);
  gzclose(f);
  return out;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class Corpus {
 public:
  Corpus(const fs::path& root, const std::string& target) : dir_(root / target) {
    fs::create_directories(dir_);
  }
  void Add(const std::string& bytes) {
    std::ofstream(dir_ / ("seed-" + std::to_string(++n_)), std::ios::binary) << bytes;
  }
  int size() const { return n_; }

 private:
  fs::path dir_;
  int n_ = 0;
};

template <typename Message>
void AppendDelimited(const Message& m, std::string* out) {
  std::ostringstream s;
  google::protobuf::util::SerializeDelimitedToOstream(m, &s);
  *out += s.str();
}

std::string Json(const google::protobuf::Message& m) {
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(m, &out);
  return out;
}

std::string HttpRequestText(const std::string& method, const std::string& target,
                            const std::string& body, bool admin) {
  std::string r = method + " " + target + " HTTP/1.1\r\nHost: localhost\r\n";
  if (admin) r += std::string("Authorization: Bearer ") + xins::fuzz::kAdminToken + "\r\n";
  if (!body.empty() || method == "POST" || method == "PUT") {
    r += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
         "\r\n";
  }
  return r + "\r\n" + body;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: xins-fuzz-seeds OUTDIR\n");
    return 2;
  }
  const fs::path out = argv[1];
  const std::vector<std::string> traces = xins::fuzz::SurveyTracePaths(4);
  if (traces.empty()) {
    std::fprintf(stderr, "xins-fuzz-seeds: no site2/F1 survey traces under %s\n", IlcDir().c_str());
    return 1;
  }

  Corpus trace_seeds(out, "trace_reader");
  for (const std::string& path : traces) {
    const std::string text = Gunzip(path);
    trace_seeds.Add(text.substr(0, 24 << 10));
    if (text.size() > (8 << 10)) trace_seeds.Add(text.substr(text.size() - (8 << 10)));
  }

  Corpus geojson_seeds(out, "geojson_import");
  for (const char* floor : {"F1", "F2", "B1"}) {
    geojson_seeds.Add(ReadFile(IlcDir() + "/site2/" + floor + "/geojson_map.json"));
  }

  Corpus session_seeds(out, "session"), upload_seeds(out, "admin_upload"), http_seeds(out, "http");
  http_seeds.Add(HttpRequestText("GET", "/healthz", "", false));
  http_seeds.Add(HttpRequestText("GET", "/v1/venues?page_size=2", "", true));
  http_seeds.Add(HttpRequestText("GET", "/v1/venues/site2", "", true));
  http_seeds.Add(HttpRequestText("GET", "/v1/venues/site2/floors/F1.geojson?version=1", "", true));
  http_seeds.Add(HttpRequestText("PUT", "/v1/venues/site2/floors/F2.geojson?width_m=236&height_m=219&ordinal=1",
                                 ReadFile(IlcDir() + "/site2/F2/geojson_map.json"), true));
  http_seeds.Add(HttpRequestText("POST", "/v1/venues", R"({"id":"v2","name":"Another"})", true));
  http_seeds.Add(HttpRequestText("POST", "/v1/venues/site2/publish", R"({"note":"fuzz"})", true));
  http_seeds.Add(HttpRequestText("POST", "/v1/sessions", R"({"venueId":"site2","deviceId":"d1"})", false));
  http_seeds.Add(HttpRequestText("GET", "/v1/sessions?venue_id=site2", "", true));

  xins::client::BatchOptions batch_options;
  batch_options.batch_ms = 1000;
  for (size_t t = 0; t < 2 && t < traces.size(); ++t) {
    auto trace = xins::client::ReadTrace(traces[t]);
    if (!trace.ok()) {
      std::fprintf(stderr, "xins-fuzz-seeds: %s\n", trace.status().ToString().c_str());
      return 1;
    }
    const std::vector<xins::v1::SensorBatch> batches =
        xins::client::BatchesFromTrace(*trace, batch_options);
    xins::v1::TrackRequest start;
    start.mutable_start()->set_venue_id(xins::fuzz::kVenueId);
    start.mutable_start()->set_device_id("seed-device-" + std::to_string(t));
    start.mutable_start()->set_device_model(trace->header.model);
    for (size_t from : {size_t{0}, batches.size() / 2}) {
      std::string stream;
      AppendDelimited(start, &stream);
      for (size_t b = from; b < from + 12 && b < batches.size(); ++b) {
        xins::v1::TrackRequest batch;
        *batch.mutable_batch() = batches[b];
        AppendDelimited(batch, &stream);
      }
      session_seeds.Add(stream);
    }
    for (const auto& b : batches) {
      if (b.wifi_size() == 0) continue;
      xins::v1::LocateRequest locate;
      locate.set_venue_id(xins::fuzz::kVenueId);
      *locate.mutable_wifi() = b.wifi(0);
      http_seeds.Add(HttpRequestText("POST", "/v1/locate", Json(locate), false));
      http_seeds.Add(HttpRequestText("POST", "/v1/sessions/unknown/batches", Json(b), false));
      break;
    }

    const auto survey = xins::client::FingerprintsFromTrace(*trace, xins::fuzz::kFloor, {});
    xins::v1::UploadSurveyRequest header;
    header.mutable_header()->set_venue_id(xins::fuzz::kVenueId);
    header.mutable_header()->set_source(xins::client::TraceIdFromPath(traces[t]));
    header.mutable_header()->set_device_model(trace->header.model);
    // Small uploads (two chunks of four fingerprints from three places on the walk, each with
    // its 12 strongest access points): every input is published, and a publish builds heat
    // maps for every access point heard.
    const size_t n = survey.fingerprints.size();
    for (size_t from : {size_t{0}, n / 3, 2 * n / 3}) {
      std::string stream;
      AppendDelimited(header, &stream);
      for (size_t c = 0; c < 2; ++c) {
        xins::v1::UploadSurveyRequest chunk;
        for (size_t j = from + 4 * c; j < from + 4 * c + 4 && j < n; ++j) {
          xins::v1::Fingerprint* fp = chunk.mutable_chunk()->add_fingerprints();
          *fp = survey.fingerprints[j];
          auto* aps = fp->mutable_wifi()->mutable_aps();
          std::sort(aps->begin(), aps->end(),
                    [](const auto& a, const auto& b) { return a.rssi_dbm() > b.rssi_dbm(); });
          while (aps->size() > 12) aps->RemoveLast();
        }
        AppendDelimited(chunk, &stream);
      }
      upload_seeds.Add(stream);
    }
    std::string jsonl;
    for (size_t j = 0; j < 8 && j < n; ++j) jsonl += Json(survey.fingerprints[j]) + "\n";
    http_seeds.Add(HttpRequestText("POST", "/v1/venues/site2/survey?source=seed", jsonl, true));
  }
  std::printf("xins-fuzz-seeds: %d trace_reader, %d geojson_import, %d session, %d admin_upload, "
              "%d http seeds in %s\n",
              trace_seeds.size(), geojson_seeds.size(), session_seeds.size(), upload_seeds.size(),
              http_seeds.size(), out.c_str());
  return 0;
}
