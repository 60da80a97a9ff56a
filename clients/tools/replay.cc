// xins-replay: replays recorded ILC 2.0 traces through a live xinsd, one Track session per
// trace, and scores the estimates against the traces' waypoints (docs/design.md "Contracts").
// A TRACE may also be a session recording of xinsd --record-dir (*.xrec.gz,
// xins/client/recording.h): it is replayed with its own start message (venue, device, mode,
// seed), and --venue, when given, overrides its venue. Sessions run through
// xins/client/track_client.h, so a broken stream is resumed and its unanswered batches resent
// ("reconnects" in the summary).
//
//   xins-replay --server HOST:PORT --venue ID [--concurrency N] [--speed max|realtime|FACTOR]
//               [--batch-ms 200] [--out FILE.jsonl] [--mode full|pdr_wifi|wifi_only|pdr_only]
//               [--seed N] [--duration S] [--ramp S] [--obey-scan-hints]
//               [--min-particles N] [--max-particles N] [--destination TO [--accessible]]
//               [--plot DIR [--admin-token-file FILE]] TRACE...
//
// --min-particles = --max-particles = N runs the filter with a fixed particle count (the KLD
// ablation); 0 leaves the server's bounds.
//
// --duration S makes a load test of S seconds: the N workers start sessions, looping over the
// traces, and every session stops sending (and half-closes) when S seconds have passed, so
// traces are cut there (their later waypoints count as missed in the metric). --ramp S starts
// the N workers evenly over the first S seconds (worker k at k S / N) instead of all at once,
// as users arrive at a venue; every batch, the ramp's too, counts in the summary. Without it,
// each trace is replayed once, whole.
//
// Never sends TYPE_WAYPOINT lines or the header's floor. --out writes one JSON object per
// estimate: {"trace":ID,"t":unix_ms,"floor":"F2","x":m,"y":m,"heading":deg,...}. Progress goes
// to stderr; the metric (when the traces have waypoints) and a JSON summary to stdout, the
// summary last: {"sessions":..,"failed":..,"batches":..,"estimates":..,"reconnects":..,
// "latency_ms":{"p50":..,"p90":..,"p99":..,"max":..,"samples":..},...,"wall_s":..} ("resume_ms"
// {"p50","p99","max"} too when a session resumed: each resume's time). Latency is
// from sending a batch to the first estimate that answers it (TrackEstimate.batch_seq).
// --latency-log writes each of those samples as a JSON line, {"trace":ID,"batch_seq":N,
// "sent_unix_ms":..,"latency_ms":..}, to see when the slow batches were sent.
//
// --plot DIR writes, per trace and per floor its estimates (or its waypoints) touched,
// DIR/<trace>-<FLOOR>.svg (xins/client/svg_plot.h): the floor plan of the map version the
// session pinned, the estimate track (broken where the estimates were on another floor), an
// uncertainty circle every kCircleEveryMs of trace time, and the trace's waypoints (the truth)
// on the floor it was recorded on. The floor plans come from MapAdmin.GetFloor, which needs
// the admin token (--admin-token-file); without it, or when a floor cannot be fetched, the plot
// is drawn without its plan and a warning says why. A trace replayed again (--duration)
// overwrites its plots.
//
// --destination TO guides every session (TrackStart.destination): TO is a place id,
// category:NAME (the nearest of it), point:FLOOR,X,Y, or last-waypoint (each trace's last
// waypoint). --out lines then carry each estimate's "guidance" (route_seq, rerouted,
// distance_left, next_instruction, next, distance_to_next, off_route, off_route_m, arrived), and
// the summary a "guidance" object: estimates guided, routes given, reroutes, instructions fired,
// out_of_order (an instruction that came back on the same route: never, when guidance works),
// off-route estimates, no_route warnings, and sessions that arrived.
//
// --obey-scan-hints drops the WiFi scans the server did not ask for: a scan is sent only when
// at least next_wifi_scan_delay_ms (from the latest estimate) has passed since the last scan
// sent. Faster than real time, each batch then waits (up to 2 s) for its estimate before the
// next one goes (before the first estimate, only a batch with a scan waits), so the hint in
// force is the latest one, as on a phone. Energy: XINS "Discussion on the energy consumption" quotes Zhuang et al.'s measured
// X-signal invocation, a 4-5 s locking period at about 400 mW followed by a 10-12 s sensing
// period at about 600 mW, and says WiFi follows the same pattern; we charge each scan the
// midpoints, 4.5 s * 0.4 W + 11 s * 0.6 W = 8.4 J (kJoulesPerScan).
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "xins/client/channel.h"
#include "xins/client/cli.h"
#include "xins/client/ilc_trace.h"
#include "xins/client/floor_geojson.h"
#include "xins/client/metric.h"
#include "xins/client/recording.h"
#include "xins/client/svg_plot.h"
#include "xins/client/trace_batches.h"
#include "xins/client/track_client.h"
#include "xins/sim/json_text.h"
#include "xins/v1/admin.grpc.pb.h"
#include "xins/v1/locator.grpc.pb.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace v1 = xins::v1;
namespace xc = xins::client;
namespace sim = xins::sim;

constexpr double kJoulesPerScan = 4.5 * 0.4 + 11.0 * 0.6;
// --plot: at most one uncertainty circle per this much trace time (ms).
constexpr int64_t kCircleEveryMs = 10000;

struct Flags {
  std::string server = "127.0.0.1:50051";
  std::string tls_ca;  // --tls-ca; empty: plain gRPC
  std::string venue;
  int concurrency = 1;
  double speed = 0;  // 0 = max
  int batch_ms = 200;
  std::string out;
  std::string smoothed_out;  // --smoothed-out
  double smoothing_lag_s = 0;
  std::string latency_log;  // --latency-log
  v1::TrackMode mode = v1::TRACK_MODE_FULL;
  uint64_t seed = 1;
  double duration_s = 0;
  double ramp_s = 0;  // --ramp: workers start evenly over this many seconds
  bool obey_scan_hints = false;
  bool start_at_first_waypoint = false;
  int min_particles = 0, max_particles = 0;  // 0 = server defaults; min = max = fixed count
  std::string plot_dir;
  std::string admin_token_file;
  std::string device_id;  // --device-id; empty: replay-<trace id>
  std::string destination;  // --destination; empty: not guided
  bool accessible = false;
  std::vector<std::string> traces;
};

// One estimate as --plot needs it.
struct PlotSample {
  int64_t t_ms = 0;
  std::string floor;
  double x = 0, y = 0, uncertainty_m = 0;
};

// A guided session's guidance (--destination), counted from its live estimates.
struct GuidanceCount {
  int64_t guided = 0;       // estimates with guidance
  int64_t routes = 0;       // routes given (the first and each reroute)
  int64_t reroutes = 0;
  int64_t fired = 0;        // instructions fired: the next instruction moved on
  int64_t out_of_order = 0; // ... moved back on the same route (never, if it works)
  int64_t off_route = 0;    // estimates off the route
  int64_t no_route = 0;     // REASON_NO_ROUTE warnings
  bool arrived = false;
  // The current route's number and next instruction (its count when all fired).
  uint32_t route_seq = 0;
  int next = 0;
  int instructions = 0;

  void Add(const v1::Guidance& g) {
    ++guided;
    if (g.has_route()) {
      ++routes;
      reroutes += g.rerouted();
      route_seq = g.route_seq();
      next = 0;
      instructions = g.route().instructions_size();
    }
    if (g.route_seq() != route_seq) return;  // an answer from before the route it knows
    const int n = g.next_instruction() < 0 ? instructions : g.next_instruction();
    if (n < next) ++out_of_order;
    if (n > next) fired += n - next, next = n;
    off_route += g.off_route();
    arrived |= g.arrived();
  }
  void Append(const GuidanceCount& o) {
    guided += o.guided, routes += o.routes, reroutes += o.reroutes, fired += o.fired;
    out_of_order += o.out_of_order, off_route += o.off_route, no_route += o.no_route;
    arrived |= o.arrived;
  }
};

struct SessionResult {
  std::string trace_id;
  bool ok = false;
  std::string error;
  int64_t batches = 0;
  int64_t scans_total = 0, scans_sent = 0;
  std::vector<double> latencies_ms;
  xc::WaypointScores scores;
  bool has_waypoints = false;
  int64_t estimates = 0;
  int reconnects = 0;                // resumes after a broken stream (xins/client/track_client.h)
  std::vector<double> resume_ms;     // each resume's time
  std::vector<std::string> plots;  // files written by --plot
  // --destination: what the guidance said.
  GuidanceCount guidance;
};

// One estimate as a line of --out / --smoothed-out (the contract in docs/design.md "Contracts"),
// with a guided session's guidance when it has some.
std::string EstimateLine(const std::string& trace_id, const v1::Estimate& e, uint64_t batch_seq,
                         const v1::Guidance* g = nullptr) {
  std::string line = absl::StrFormat(
      "{\"trace\":%s,\"t\":%d,\"floor\":%s,\"x\":%.3f,\"y\":%.3f,\"heading\":%.1f,"
      "\"uncertainty\":%.2f,\"particles\":%d,\"next_scan_ms\":%d,\"batch_seq\":%d",
      sim::JsonString(trace_id), e.t_us() / 1000, sim::JsonString(e.floor()), e.x_m(), e.y_m(),
      e.heading_deg(), e.uncertainty_m(), e.particles(), e.next_wifi_scan_delay_ms(), batch_seq);
  if (g != nullptr) {
    absl::StrAppendFormat(
        &line,
        ",\"guidance\":{\"route_seq\":%d,\"rerouted\":%s,\"distance_left\":%.2f,"
        "\"next_instruction\":%d,\"next\":%s,\"distance_to_next\":%.2f,\"off_route\":%s,"
        "\"off_route_m\":%.2f,\"arrived\":%s}",
        g->route_seq(), g->rerouted() ? "true" : "false", g->distance_left_m(),
        g->next_instruction(), sim::JsonString(g->next().text()), g->distance_to_next_m(),
        g->off_route() ? "true" : "false", g->off_route_m(), g->arrived() ? "true" : "false");
  }
  return line + "}";
}

// A JSON-lines file the flags asked for (--out, --latency-log), or nothing when the path is
// empty: callers skip formatting their lines then (every estimate of a load test would pay).
class Output {
 public:
  explicit Output(std::string path) : path_(std::move(path)) {
    if (!path_.empty()) file_.open(path_, std::ios::trunc);
  }
  const std::string& path() const { return path_; }
  bool wanted() const { return !path_.empty(); }
  // False when the file was asked for and cannot be written.
  bool ok() const { return !wanted() || !file_.fail(); }
  void Write(const std::string& line) {
    std::lock_guard<std::mutex> lock(mu_);
    file_ << line << '\n';
  }

 private:
  const std::string path_;
  std::mutex mu_;
  std::ofstream file_;
};

// --plot: fetches floor plans (once per map version and floor, shared by all sessions) and
// writes the SVGs.
class Plotter {
 public:
  Plotter(std::string dir, std::string venue, std::string token,
          std::shared_ptr<grpc::Channel> channel)
      : dir_(std::move(dir)),
        venue_(std::move(venue)),
        token_(std::move(token)),
        admin_(v1::MapAdmin::NewStub(channel)) {}

  // Writes the trace's plots; returns the files written. Failures are warnings on stderr.
  std::vector<std::string> Write(const std::string& trace_id, int64_t map_version,
                                 const std::vector<PlotSample>& estimates,
                                 const std::vector<xc::TraceWaypoint>& waypoints,
                                 const std::string& truth_floor) {
    std::vector<std::string> floors;  // in order of first appearance
    auto touch = [&](const std::string& f) {
      if (std::find(floors.begin(), floors.end(), f) == floors.end()) floors.push_back(f);
    };
    for (const PlotSample& e : estimates) touch(e.floor);
    if (!waypoints.empty()) touch(truth_floor);
    std::vector<std::string> written;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (const std::string& floor : floors) {
      xc::SvgPlot::Options o;
      o.title = absl::StrCat(trace_id, " (venue ", venue_, " v", map_version, ")");
      xc::SvgPlot plot(o);
      const std::optional<xc::PlotFloor> plan = Floor(map_version, floor);
      if (plan) {
        plot.AddFloor(*plan);
      } else {
        xc::PlotFloor named;  // no geometry, but the title names the floor
        named.name = floor;
        plot.AddFloor(named);
      }
      xc::PlotPolyline track;
      std::vector<xc::PlotMarker> circles;
      std::optional<int64_t> last_circle_ms;
      int on_floor = 0;
      for (const PlotSample& e : estimates) {
        if (e.floor != floor) {
          if (!track.empty() && std::isfinite(track.back().x())) track.emplace_back(nan, nan);
          continue;
        }
        ++on_floor;
        track.emplace_back(e.x, e.y);
        if (e.uncertainty_m > 0 && (!last_circle_ms || e.t_ms - *last_circle_ms >= kCircleEveryMs)) {
          circles.push_back({xins::engine::Vec2(e.x, e.y), e.uncertainty_m});
          last_circle_ms = e.t_ms;
        }
      }
      if (!circles.empty()) {
        plot.AddPoints(absl::StrCat("uncertainty (every ", kCircleEveryMs / 1000, " s)"),
                       "#457b9d", circles);
      }
      if (on_floor > 0) {
        plot.AddPath(absl::StrCat("estimates (", on_floor, ")"), "#e63946", track);
      }
      if (!waypoints.empty() && floor == truth_floor) {
        xc::PlotPolyline line;
        std::vector<xc::PlotMarker> dots;
        for (const auto& w : waypoints) {
          line.emplace_back(w.x, w.y);
          dots.push_back({xins::engine::Vec2(w.x, w.y), 0.0});
        }
        const std::string name = absl::StrCat("waypoints (", waypoints.size(), ", truth)");
        plot.AddPath(name, "#1d1d1d", line, xc::PathStyle{1.0, true, 0.8});
        plot.AddPoints(name, "#1d1d1d", dots);
      }
      const std::string path =
          (std::filesystem::path(dir_) / absl::StrCat(SafeName(trace_id), "-", SafeName(floor),
                                                      ".svg"))
              .string();
      if (absl::Status st = plot.Write(path); !st.ok()) {
        std::fprintf(stderr, "\nxins-replay: --plot: %s\n", std::string(st.message()).c_str());
        continue;
      }
      written.push_back(path);
    }
    return written;
  }

 private:
  // File-name safe: [A-Za-z0-9._-] kept, anything else '_'.
  static std::string SafeName(const std::string& s) {
    std::string out = s.empty() ? "unknown" : s;
    for (char& c : out) {
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '-' && c != '_') {
        c = '_';
      }
    }
    if (out[0] == '.') out[0] = '_';
    return out;
  }

  std::optional<xc::PlotFloor> Floor(int64_t version, const std::string& floor) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto key = std::make_pair(version, floor);
    if (auto it = cache_.find(key); it != cache_.end()) return it->second;
    std::optional<xc::PlotFloor>& slot = cache_[key];
    if (token_.empty()) {
      if (!warned_no_token_) {
        std::fprintf(stderr,
                     "\nxins-replay: --plot without --admin-token-file: plots are drawn without "
                     "floor plans (MapAdmin.GetFloor needs the admin token)\n");
        warned_no_token_ = true;
      }
      return slot;
    }
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer " + token_);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::GetFloorRequest req;
    req.set_venue_id(venue_);
    req.set_floor(floor);
    req.set_version(version);
    v1::Floor f;
    const grpc::Status st = admin_->GetFloor(&ctx, req, &f);
    if (!st.ok()) {
      std::fprintf(stderr,
                   "\nxins-replay: --plot: no floor plan for %s v%lld floor %s: %s: %s\n",
                   venue_.c_str(), static_cast<long long>(version), floor.c_str(),
                   absl::StatusCodeToString(static_cast<absl::StatusCode>(st.error_code())).c_str(),
                   st.error_message().c_str());
      return slot;
    }
    auto plan = xc::PlotFloorFromGeoJson(f.geojson(), f.extent().width_m(),
                                         f.extent().height_m(), floor);
    if (!plan.ok()) {
      std::fprintf(stderr, "\nxins-replay: --plot: floor %s: %s\n", floor.c_str(),
                   std::string(plan.status().message()).c_str());
      return slot;
    }
    slot = std::move(*plan);
    return slot;
  }

  const std::string dir_, venue_, token_;
  std::unique_ptr<v1::MapAdmin::Stub> admin_;
  std::mutex mu_;
  std::map<std::pair<int64_t, std::string>, std::optional<xc::PlotFloor>> cache_;
  bool warned_no_token_ = false;
};

// What one session replays: an ILC trace turned into batches (with its waypoints, when it has
// them), or an xinsd recording as it was received.
struct Source {
  std::string id;
  v1::TrackStart start;
  // Each request holds one batch, built once and shared by every pass that sends it.
  std::vector<std::shared_ptr<const v1::TrackRequest>> requests;
  std::vector<xc::TraceWaypoint> waypoints;
  std::string truth_floor;
};

// One shared request per batch (the batches are moved in, not copied).
std::vector<std::shared_ptr<const v1::TrackRequest>> Requests(std::vector<v1::SensorBatch> batches) {
  std::vector<std::shared_ptr<const v1::TrackRequest>> out;
  out.reserve(batches.size());
  for (v1::SensorBatch& b : batches) {
    auto r = std::make_shared<v1::TrackRequest>();
    r->mutable_batch()->Swap(&b);
    out.push_back(std::move(r));
  }
  return out;
}

// --destination's endpoint for a trace: "category:NAME", "point:FLOOR,X,Y", "last-waypoint"
// (the trace's last waypoint on its floor), or a place id.
absl::StatusOr<v1::RouteEndpoint> DestinationOf(const std::string& d, const Source& src) {
  v1::RouteEndpoint to;
  if (d.rfind("category:", 0) == 0) {
    to.set_category(d.substr(9));
  } else if (d.rfind("point:", 0) == 0) {
    const std::vector<std::string> parts = absl::StrSplit(d.substr(6), ',');
    double x = 0, y = 0;
    if (parts.size() != 3 || parts[0].empty() || !absl::SimpleAtod(parts[1], &x) ||
        !absl::SimpleAtod(parts[2], &y)) {
      return absl::InvalidArgumentError("--destination point:FLOOR,X,Y, e.g. point:F1,10.5,20");
    }
    to.mutable_point()->set_floor(parts[0]);
    to.mutable_point()->set_x_m(x);
    to.mutable_point()->set_y_m(y);
  } else if (d == "last-waypoint") {
    if (src.waypoints.empty() || src.truth_floor.empty()) {
      return absl::InvalidArgumentError(
          "--destination last-waypoint needs a trace with waypoints and a floor");
    }
    to.mutable_point()->set_floor(src.truth_floor);
    to.mutable_point()->set_x_m(src.waypoints.back().x);
    to.mutable_point()->set_y_m(src.waypoints.back().y);
  } else {
    to.set_place(d);
  }
  return to;
}

// --destination on src's start.
absl::Status Guide(const Flags& flags, const std::string& path, Source* src) {
  if (flags.destination.empty()) return absl::OkStatus();
  auto to = DestinationOf(flags.destination, *src);
  if (!to.ok()) return absl::Status(to.status().code(), absl::StrCat(path, ": ", to.status().message()));
  *src->start.mutable_destination() = *to;
  src->start.set_accessible(flags.accessible);
  return absl::OkStatus();
}

absl::StatusOr<Source> LoadSource(const Flags& flags, const std::string& path) {
  Source src;
  if (xc::IsRecordingPath(path)) {
    auto rec = xc::ReadRecording(path);
    if (!rec.ok()) return rec.status();
    src.id = std::filesystem::path(path).filename().string();
    src.id.resize(src.id.size() - std::string(".xrec.gz").size());
    src.start = std::move(rec->start);
    if (!flags.venue.empty()) src.start.set_venue_id(flags.venue);
    src.requests = Requests(std::move(rec->batches));
    if (absl::Status st = Guide(flags, path, &src); !st.ok()) return st;
    return src;
  }
  src.id = xc::TraceIdFromPath(path);
  auto trace = xc::ReadTrace(path);
  if (!trace.ok()) return trace.status();
  src.truth_floor = xc::TruthFloor(path, *trace);
  xc::BatchOptions bo;
  bo.batch_ms = flags.batch_ms;
  src.requests = Requests(xc::BatchesFromTrace(*trace, bo));
  src.waypoints = std::move(trace->waypoints);
  src.start.set_venue_id(flags.venue);
  src.start.set_device_id(flags.device_id.empty() ? "replay-" + src.id : flags.device_id);
  src.start.set_device_model(trace->header.model.empty() ? "unknown" : trace->header.model);
  src.start.mutable_options()->set_mode(flags.mode);
  src.start.mutable_options()->set_seed(flags.seed);
  src.start.mutable_options()->set_min_particles(flags.min_particles);
  src.start.mutable_options()->set_max_particles(flags.max_particles);
  src.start.mutable_options()->set_smoothing_lag_s(flags.smoothing_lag_s);
  if (absl::Status st = Guide(flags, path, &src); !st.ok()) return st;
  if (flags.start_at_first_waypoint) {
    if (src.waypoints.empty() || src.truth_floor.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": --start-at-first-waypoint needs a trace with waypoints and a floor"));
    }
    v1::Estimate* init = src.start.mutable_options()->mutable_initial_position();
    init->set_floor(src.truth_floor);
    init->set_x_m(src.waypoints.front().x);
    init->set_y_m(src.waypoints.front().y);
    init->set_uncertainty_m(1.0);
  }
  return src;
}

// The sources of the traces a run replays. With --duration each trace is replayed again and
// again (a session per pass), and parsing a gzipped trace into batches for every pass made the
// client cost as much CPU as the server it loads (at 500 sessions, 71% of a core against
// xinsd's 89%), so each path is loaded once then (errors too) and shared read-only by its
// sessions. Without --duration each path plays once and nothing is kept.
class SourceCache {
 public:
  explicit SourceCache(bool keep) : keep_(keep) {}

  absl::StatusOr<std::shared_ptr<const Source>> Get(const Flags& flags, const std::string& path) {
    if (!keep_) return Load(flags, path);
    std::shared_ptr<Slot> slot;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto& s = slots_[path];
      if (!s) s = std::make_shared<Slot>();
      slot = s;
    }
    std::call_once(slot->once, [&] { slot->source = Load(flags, path); });
    return slot->source;
  }

 private:
  struct Slot {
    std::once_flag once;
    absl::StatusOr<std::shared_ptr<const Source>> source;
  };
  static absl::StatusOr<std::shared_ptr<const Source>> Load(const Flags& flags,
                                                            const std::string& path) {
    auto loaded = LoadSource(flags, path);
    if (!loaded.ok()) return loaded.status();
    return std::make_shared<const Source>(*std::move(loaded));
  }

  const bool keep_;
  std::mutex mu_;
  std::map<std::string, std::shared_ptr<Slot>> slots_;
};

std::string StatusText(const grpc::Status& st) {
  return absl::StrCat(absl::StatusCodeToString(static_cast<absl::StatusCode>(st.error_code())),
                      ": ", st.error_message());
}

// What every session of a run shares: the flags, the sources, the channel and the outputs.
struct ReplayContext {
  const Flags& flags;
  SourceCache* sources;
  std::shared_ptr<grpc::Channel> channel;
  Output* out;
  Output* smoothed_out;
  Output* latency_log;
  Plotter* plotter;  // null without --plot
  std::atomic<int64_t>* batches_counter;
  // With --duration, each session stops sending there (and half-closes).
  std::optional<Clock::time_point> deadline;
};

// One session's state, shared by its callbacks (on gRPC's threads) and its sending loop.
struct SessionState {
  SessionState(const ReplayContext& c, SessionResult* result) : ctx(c), r(result) {}

  const ReplayContext& ctx;
  SessionResult* const r;
  std::mutex mu;  // guards sent_at, estimates, plot_samples, answered_seq, r->latencies_ms
  std::map<uint64_t, Clock::time_point> sent_at;
  std::vector<xc::TimedEstimate> estimates;
  std::vector<PlotSample> plot_samples;
  std::atomic<int> hint_ms{0};
  // The newest batch an estimate answered (-1: none yet), for --obey-scan-hints.
  int64_t answered_seq = -1;
  std::condition_variable answered;
};

// Handles one live estimate: the scan hint, the batch's latency, the score's and the plot's
// samples, and the --latency-log and --out lines.
void OnEstimate(SessionState* s, const v1::TrackEstimate& te_proto) {
  SessionResult& r = *s->r;
  const v1::Estimate& e = te_proto.estimate();
  if (te_proto.revised()) return;  // a fixed-lag revision: the live track is scored
  s->hint_ms = e.next_wifi_scan_delay_ms();
  {
    std::lock_guard<std::mutex> lock(s->mu);
    s->answered_seq = std::max<int64_t>(s->answered_seq, te_proto.batch_seq());
  }
  s->answered.notify_all();
  const auto now = Clock::now();
  xc::TimedEstimate te{e.t_us() / 1000, e.x_m(), e.y_m(), e.floor()};
  std::optional<double> latency_ms;  // when this estimate is the batch's first answer
  {
    std::lock_guard<std::mutex> lock(s->mu);
    auto it = s->sent_at.find(te_proto.batch_seq());
    if (it != s->sent_at.end()) {
      latency_ms = std::chrono::duration<double, std::milli>(now - it->second).count();
      r.latencies_ms.push_back(*latency_ms);
      s->sent_at.erase(it);
    }
    s->estimates.push_back(te);
    if (s->ctx.plotter) {
      s->plot_samples.push_back({te.t_ms, e.floor(), e.x_m(), e.y_m(), e.uncertainty_m()});
    }
  }
  if (latency_ms && s->ctx.latency_log->wanted()) {
    const double unix_ms = std::chrono::duration<double, std::milli>(
                               std::chrono::system_clock::now().time_since_epoch())
                               .count();
    s->ctx.latency_log->Write(absl::StrFormat(
        "{\"trace\":%s,\"batch_seq\":%d,\"sent_unix_ms\":%.1f,\"latency_ms\":%.3f}",
        sim::JsonString(r.trace_id), te_proto.batch_seq(), unix_ms - *latency_ms, *latency_ms));
  }
  if (te_proto.has_guidance()) {
    std::lock_guard<std::mutex> lock(s->mu);
    r.guidance.Add(te_proto.guidance());
  }
  if (s->ctx.out->wanted()) {
    s->ctx.out->Write(EstimateLine(r.trace_id, e, te_proto.batch_seq(),
                                   te_proto.has_guidance() ? &te_proto.guidance() : nullptr));
  }
}

// The session's callbacks: smoothed trajectories to --smoothed-out, estimates to OnEstimate,
// a guided session's no-route warnings counted.
xc::TrackClient::Callbacks SessionCallbacks(SessionState* s) {
  xc::TrackClient::Callbacks callbacks;
  callbacks.on_smoothed = [s](const v1::TrackSmoothed& smoothed) {
    if (!s->ctx.smoothed_out->wanted()) return;
    for (const v1::Estimate& e : smoothed.estimates()) {
      s->ctx.smoothed_out->Write(EstimateLine(s->r->trace_id, e, 0));
    }
  };
  callbacks.on_estimate = [s](const v1::TrackEstimate& te_proto) { OnEstimate(s, te_proto); };
  callbacks.on_warning = [s](const v1::TrackWarning& w) {
    if (w.reason() != v1::TrackWarning::REASON_NO_ROUTE) return;
    std::fprintf(stderr, "xins-replay: %s: %s\n", s->r->trace_id.c_str(), w.message().c_str());
    std::lock_guard<std::mutex> lock(s->mu);
    ++s->r->guidance.no_route;
  };
  return callbacks;
}

// Sends src's batches (without the scans the hints did not ask for, with --obey-scan-hints;
// paced by --speed) until the deadline or a failed Send, whose status goes to *st.
void SendBatches(const Source& src, xc::TrackClient* client, SessionState* s,
                 grpc::Status* st) {
  const Flags& flags = s->ctx.flags;
  SessionResult& r = *s->r;
  const Clock::time_point wall0 = Clock::now();
  const int64_t trace0 = src.requests.empty() ? 0 : xc::BatchEndMs(src.requests.front()->batch());
  int64_t last_scan_sent_ms = -1;
  for (std::shared_ptr<const v1::TrackRequest> request : src.requests) {
    if (s->ctx.deadline && Clock::now() >= *s->ctx.deadline) break;
    r.scans_total += request->batch().wifi_size();
    if (flags.obey_scan_hints && request->batch().wifi_size() > 0) {
      // This session's own copy, without the scans the hints did not ask for.
      auto thinned = std::make_shared<v1::TrackRequest>(*request);
      auto* scans = thinned->mutable_batch()->mutable_wifi();
      for (int i = 0; i < scans->size();) {
        const int64_t t = scans->Get(i).t_us() / 1000;
        if (last_scan_sent_ms < 0 || t - last_scan_sent_ms >= s->hint_ms.load()) {
          last_scan_sent_ms = t;
          ++i;
        } else {
          scans->DeleteSubrange(i, 1);
        }
      }
      request = std::move(thinned);
    }
    const v1::SensorBatch& b = request->batch();
    r.scans_sent += b.wifi_size();
    if (flags.speed > 0) {
      const double offset_ms = (xc::BatchEndMs(b) - trace0) / flags.speed;
      std::this_thread::sleep_until(wall0 + std::chrono::microseconds(
                                                static_cast<int64_t>(offset_ms * 1000)));
    }
    {
      std::lock_guard<std::mutex> lock(s->mu);
      s->sent_at[b.seq()] = Clock::now();
    }
    *st = client->Send(request);
    if (!st->ok()) break;
    if (flags.obey_scan_hints) {
      // A phone decides on its next scan with the answer to its last batch in hand; faster
      // than real time the answers would lag and the hints go unheeded. So wait (up to 2 s)
      // for this batch's estimate once the session answers at all (every batch gets one
      // then), and for a batch with a scan before that (the scan may start the filter).
      std::unique_lock<std::mutex> lock(s->mu);
      if (s->answered_seq >= 0 || b.wifi_size() > 0) {
        s->answered.wait_for(lock, std::chrono::seconds(2),
                             [&] { return s->answered_seq >= static_cast<int64_t>(b.seq()); });
      }
    }
    ++r.batches;
    ++*s->ctx.batches_counter;
  }
}

// `copy`: how many sessions of this trace started before; each copy is another phone (device
// id "replay-<trace>-<copy>" from the second on), as xinsd limits sessions per device.
SessionResult ReplayOne(const ReplayContext& ctx, const std::string& path, size_t copy) {
  SessionResult r;
  auto loaded = ctx.sources->Get(ctx.flags, path);
  if (!loaded.ok()) {
    r.trace_id = xc::TraceIdFromPath(path);
    r.error = std::string(loaded.status().message());
    return r;
  }
  const Source& src = **loaded;
  r.trace_id = src.id;
  v1::TrackStart start = src.start;
  if (copy > 0) start.set_device_id(absl::StrCat(start.device_id(), "-", copy));

  SessionState s(ctx, &r);
  grpc::Status st;
  auto client = xc::TrackClient::Start(ctx.channel, start, SessionCallbacks(&s), &st);
  if (!client) {
    r.error = absl::StrCat("cannot start a Track session: ", StatusText(st));
    return r;
  }
  const int64_t map_version = client->started().map_version();

  SendBatches(src, client.get(), &s, &st);
  if (st.ok()) st = client->Finish();
  if (!st.ok()) r.error = StatusText(st);
  r.ok = st.ok();
  r.reconnects = client->reconnects();
  r.resume_ms = client->resume_ms();
  client.reset();  // joins the reader: the callbacks are done
  std::vector<xc::TimedEstimate>& estimates = s.estimates;
  r.estimates = static_cast<int64_t>(estimates.size());
  std::stable_sort(estimates.begin(), estimates.end(),
                   [](const auto& a, const auto& b) { return a.t_ms < b.t_ms; });
  r.has_waypoints = !src.waypoints.empty();
  r.scores = xc::ScoreTrace(estimates, src.waypoints, src.truth_floor);
  if (ctx.plotter) {
    std::stable_sort(s.plot_samples.begin(), s.plot_samples.end(),
                     [](const auto& a, const auto& b) { return a.t_ms < b.t_ms; });
    r.plots = ctx.plotter->Write(r.trace_id, map_version, s.plot_samples, src.waypoints,
                                 src.truth_floor);
  }
  return r;
}



// A text of 1 to `max` characters.
CLI::Validator NonEmpty(size_t max = std::string::npos) {
  return CLI::Validator(
      [max](std::string& text) -> std::string {
        if (text.empty()) return "must not be empty";
        if (text.size() > max) {
          return absl::StrCat("must be at most ", max, " characters, not ", text.size());
        }
        return "";
      },
      "");
}

// --speed: max (0 here: as fast as answered), realtime (1) or a factor > 0.
CLI::Validator Speed() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        if (text == "max") {
          text = "0";
        } else if (text == "realtime") {
          text = "1";
        } else if (double v = 0; !CLI::detail::lexical_cast(text, v) || !(v > 0)) {
          return "must be max, realtime or a factor > 0, not '" + text + "'";
        }
        return "";
      },
      "");
}

// --mode: the TrackMode's name, rewritten as its number (which is not accepted itself).
CLI::Validator Mode() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        static const std::map<std::string, v1::TrackMode> kModes = {
            {"full", v1::TRACK_MODE_FULL},
            {"pdr_wifi", v1::TRACK_MODE_PDR_WIFI},
            {"wifi_only", v1::TRACK_MODE_WIFI_ONLY},
            {"pdr_only", v1::TRACK_MODE_PDR_ONLY}};
        const auto it = kModes.find(text);
        if (it == kModes.end()) {
          return "must be full, pdr_wifi, wifi_only or pdr_only, not '" + text + "'";
        }
        text = absl::StrCat(static_cast<int>(it->second));
        return "";
      },
      "");
}

// The flags and positionals of the command line (docs/tools.md "xins-replay"), into *f.
void AddFlags(CLI::App& app, Flags* f) {
  // The last of a repeated flag wins: scripts/eval.sh passes its own (--mode full ...) before
  // the caller's.
  app.add_option("--server", f->server, "xinsd's gRPC address (default 127.0.0.1:50051)")
      ->type_name("HOST:PORT");
  app.add_option("--tls-ca", f->tls_ca,
                 "TLS, trusting this PEM certificate (xinsd's --tls-cert; default plain gRPC)")
      ->type_name("FILE");
  app.add_option("--venue", f->venue,
                 "Venue; optional when every TRACE is an .xrec.gz recording (overrides theirs)")
      ->type_name("ID");
  app.add_option("--concurrency", f->concurrency, "Sessions at a time (workers; default 1)")
      ->type_name("N")
      ->transform(xins::client::WholeNumber())
      ->check(xc::AtLeast(1));
  app.add_option("--speed", f->speed,
                 "Pace: max (no waiting; default), realtime, or FACTOR x real time")
      ->option_text("max|realtime|FACTOR")
      ->transform(Speed());
  app.add_option("--batch-ms", f->batch_ms, "Trace time per batch, ms (default 200)")
      ->type_name("MS")
      ->transform(xins::client::WholeNumber())
      ->check(xc::AtLeast(1));
  app.add_option("--out", f->out,
                 "Live estimates, a JSON line each (trace, t, floor, x, y, heading, "
                 "uncertainty: 68% radius, m, ...)")
      ->type_name("FILE.jsonl");
  app.add_option("--smoothed-out", f->smoothed_out,
                 "Each session's final smoothed trajectory (TrackSmoothed), as --out")
      ->type_name("FILE.jsonl");
  app.add_option("--smoothing-lag", f->smoothing_lag_s,
                 "TrackOptions.smoothing_lag_s, s (default 0: the server's; < 0: none)")
      ->type_name("S")
      ->check(xins::client::Finite(-std::numeric_limits<double>::infinity(), 60));
  app.add_option("--latency-log", f->latency_log,
                 "A JSON line per answered batch: trace, batch_seq, sent_unix_ms, latency_ms")
      ->type_name("FILE.jsonl");
  app.add_option("--mode", f->mode, "Fusion mode of every session (default full)")
      ->option_text("full|pdr_wifi|wifi_only|pdr_only")
      ->transform(Mode());
  app.add_option("--seed", f->seed, "Filter seed of every session (default 1)")
      ->type_name("N")
      ->transform(xins::client::WholeNumber(false));
  app.add_option("--duration", f->duration_s,
                 "Load test: loop over the traces, stop at S seconds (default 0: each once)")
      ->type_name("S")
      ->check(xc::AtLeast(0));
  app.add_option("--ramp", f->ramp_s,
                 "Start the workers evenly over the first S seconds (default 0: at once)")
      ->type_name("S")
      ->check(xins::client::Finite(0, 3600));
  app.add_flag("--start-at-first-waypoint", f->start_at_first_waypoint,
               "Start each session at its trace's first waypoint and floor, 1 m (for pdr_only)");
  app.add_flag("--obey-scan-hints", f->obey_scan_hints,
               "Send a scan only once the latest next_wifi_scan_delay_ms has passed");
  app.add_option("--min-particles", f->min_particles,
                 "Fewest particles (default 0: the server's; = --max-particles: fixed)")
      ->type_name("N")
      ->transform(xins::client::WholeNumber())
      ->check(xc::AtLeast(0));
  app.add_option("--max-particles", f->max_particles, "Most particles (default 0: the server's)")
      ->type_name("N")
      ->transform(xins::client::WholeNumber())
      ->check(xc::AtLeast(0));
  app.add_option("--plot", f->plot_dir,
                 "An SVG per trace and floor touched, DIR/<trace>-<FLOOR>.svg: plan, track, truth")
      ->type_name("DIR")
      ->check(NonEmpty());
  app.add_option("--admin-token-file", f->admin_token_file,
                 "Admin token for --plot's floor plans (default: plots without plans)")
      ->type_name("FILE");
  app.add_option("--device-id", f->device_id,
                 "Every session as this one phone (default: replay-<trace> each)")
      ->type_name("ID")
      ->check(NonEmpty(128));
  app.add_option("--destination", f->destination,
                 "Guide every session there: a place id, category:NAME, point:FLOOR,X,Y or "
                 "last-waypoint (each trace's own); the guidance goes into --out and the summary")
      ->type_name("TO")
      ->check(NonEmpty(256));
  app.add_flag("--accessible", f->accessible, "With --destination: routes by elevator only");
  app.add_option("TRACE", f->traces,
                 "ILC 2.0 trace (.txt[.gz]) or xinsd recording (.xrec.gz); a session each")
      ->required();
}

// Parses the command line into *f. Returns nullopt to go on, else the exit code (0 after the
// help, 2 after a usage error; both printed).
std::optional<int> ParseFlags(int argc, char** argv, Flags* f) {
  xins::client::ToolApp app{
      "Replays recorded traces through a live xinsd, a Track session each; scores the estimates "
      "against the traces' waypoints.",
      "xins-replay"};
  app.footer(
      "Progress goes to stderr; the metric (when the traces have waypoints) and a JSON summary "
      "to stdout, the summary last.\nExit codes: 0 ok; 1 a session failed (e.g. an unreadable "
      "TRACE); 2 usage, or an output, --plot DIR, --tls-ca or --admin-token-file that cannot be "
      "used (nothing sent).");
  AddFlags(app, f);
  if (auto code = xc::ParseCommandLine(app, argc, argv)) return code;
  const bool all_recordings =
      std::all_of(f->traces.begin(), f->traces.end(),
                  [](const std::string& t) { return xc::IsRecordingPath(t); });
  if (f->venue.empty() && !all_recordings) {
    return xc::UsageError(
        app, "--venue is required (it is optional only when every TRACE is an .xrec.gz recording)");
  }
  if (!f->admin_token_file.empty() && f->plot_dir.empty()) {
    return xc::UsageError(app, "--admin-token-file is only used with --plot");
  }
  return std::nullopt;
}

// The latency histogram on stderr: counts per bucket (upper bounds in ms) with a bar.
void PrintLatencyHistogram(const std::vector<double>& ms) {
  if (ms.empty()) return;
  static constexpr double kBounds[] = {1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000};
  constexpr size_t kN = sizeof(kBounds) / sizeof(kBounds[0]);
  std::vector<int64_t> counts(kN + 1, 0);
  for (double v : ms) {
    size_t b = 0;
    while (b < kN && v > kBounds[b]) ++b;
    ++counts[b];
  }
  const int64_t most = *std::max_element(counts.begin(), counts.end());
  std::fprintf(stderr, "latency (batch sent -> its first estimate), %zu batches:\n", ms.size());
  for (size_t b = 0; b <= kN; ++b) {
    if (counts[b] == 0) continue;
    const std::string label =
        b < kN ? absl::StrFormat("<= %g ms", kBounds[b]) : absl::StrFormat("> %g ms", kBounds[kN - 1]);
    std::fprintf(stderr, "  %12s %8lld %5.1f%% %s\n", label.c_str(),
                 static_cast<long long>(counts[b]), 100.0 * counts[b] / ms.size(),
                 std::string(static_cast<size_t>(40 * counts[b] / most), '#').c_str());
  }
}

// --plot: makes DIR and reads the admin token; null (after printing why) when either fails.
std::unique_ptr<Plotter> MakePlotter(const Flags& flags,
                                     const std::shared_ptr<grpc::Channel>& channel) {
  std::error_code ec;
  std::filesystem::create_directories(flags.plot_dir, ec);
  if (!std::filesystem::is_directory(flags.plot_dir)) {
    std::fprintf(stderr, "xins-replay: --plot %s: not a directory and cannot be created%s%s\n",
                 flags.plot_dir.c_str(), ec ? ": " : "", ec ? ec.message().c_str() : "");
    return nullptr;
  }
  std::string token;
  if (!flags.admin_token_file.empty()) {
    std::ifstream in(flags.admin_token_file);
    std::stringstream ss;
    if (in) ss << in.rdbuf();
    token = ss.str();
    while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) {
      token.pop_back();
    }
    if (!in || token.empty()) {
      std::fprintf(stderr, "xins-replay: cannot read a token from --admin-token-file '%s'\n",
                   flags.admin_token_file.c_str());
      return nullptr;
    }
  }
  return std::make_unique<Plotter>(flags.plot_dir, flags.venue, token, channel);
}

// What the workers, the progress line and the summary share during a run.
struct RunState {
  std::mutex mu;  // guards results
  std::vector<SessionResult> results;
  std::atomic<size_t> next{0};
  std::atomic<int64_t> batches{0};
  std::atomic<int> done{0}, failed{0};
  Clock::time_point t0;
};

// Worker w: waits for its start in the --ramp, then replays traces (looping with --duration)
// until they or the time run out.
void RunWorker(const ReplayContext& ctx, int w, RunState* run) {
  const Flags& flags = ctx.flags;
  if (flags.ramp_s > 0) {
    Clock::time_point start =
        run->t0 + std::chrono::microseconds(static_cast<int64_t>(flags.ramp_s * 1e6 * w /
                                                                 flags.concurrency));
    if (ctx.deadline) start = std::min(start, *ctx.deadline);
    std::this_thread::sleep_until(start);
  }
  while (true) {
    const size_t i = run->next++;
    if (ctx.deadline ? Clock::now() >= *ctx.deadline : i >= flags.traces.size()) break;
    SessionResult r = ReplayOne(ctx, flags.traces[i % flags.traces.size()],
                                i / flags.traces.size());
    ++run->done;
    if (!r.ok) {
      ++run->failed;
      std::fprintf(stderr, "\nxins-replay: %s failed: %s\n", r.trace_id.c_str(),
                   r.error.c_str());
    }
    std::lock_guard<std::mutex> lock(run->mu);
    run->results.push_back(std::move(r));
  }
}

// Progress on stderr until `finished`: a live line on a terminal, a line every 10 s otherwise.
void PrintProgress(const Flags& flags, const RunState& run, bool tty,
                   const std::atomic<bool>& finished) {
  auto last_line = Clock::now();
  while (!finished) {
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    const size_t total = flags.traces.size();
    const std::string line = absl::StrFormat(
        "replay: %d/%d sessions done, %d failed, %d batches, %.0f s", run.done.load(),
        flags.duration_s > 0 ? std::max<int>(run.done.load(), total) : total, run.failed.load(),
        run.batches.load(), std::chrono::duration<double>(Clock::now() - run.t0).count());
    if (tty) {
      std::fprintf(stderr, "\r%s", line.c_str());
    } else if (Clock::now() - last_line > std::chrono::seconds(10)) {
      std::fprintf(stderr, "%s\n", line.c_str());
      last_line = Clock::now();
    }
  }
  if (tty) std::fprintf(stderr, "\n");
}

// Runs the --concurrency workers and the progress line until every worker is done.
void RunSessions(const ReplayContext& ctx, RunState* run) {
  std::vector<std::thread> workers;
  for (int w = 0; w < ctx.flags.concurrency; ++w) {
    workers.emplace_back([&ctx, run, w] { RunWorker(ctx, w, run); });
  }
  const bool tty = isatty(2);
  std::atomic<bool> finished{false};
  std::thread progress([&] { PrintProgress(ctx.flags, *run, tty, finished); });
  for (auto& w : workers) w.join();
  finished = true;
  progress.join();
}

// Prints the latency histogram, the metric (when any trace has waypoints) and the JSON
// summary; the process's exit code.
int PrintSummary(const RunState& run, bool plotting) {
  xc::WaypointScores scores;
  std::vector<double> latencies, resumes;
  int64_t scans_total = 0, scans_sent = 0, estimates = 0;
  int reconnects = 0;
  bool any_waypoints = false;
  int plots = 0;
  GuidanceCount guidance;
  int arrived = 0;
  for (const auto& r : run.results) {
    plots += static_cast<int>(r.plots.size());
    guidance.Append(r.guidance);
    arrived += r.guidance.arrived;
    scores.Append(r.scores);
    latencies.insert(latencies.end(), r.latencies_ms.begin(), r.latencies_ms.end());
    scans_total += r.scans_total;
    scans_sent += r.scans_sent;
    estimates += r.estimates;
    reconnects += r.reconnects;
    resumes.insert(resumes.end(), r.resume_ms.begin(), r.resume_ms.end());
    any_waypoints |= r.has_waypoints;
  }
  PrintLatencyHistogram(latencies);
  std::string metric_json;
  if (any_waypoints) {
    const xc::MetricSummary m = xc::Summarize(scores);
    std::printf("waypoints=%d mean_error_m=%.2f median_m=%.2f p75_m=%.2f floor_accuracy=%.3f "
                "metric=%.2f\n",
                m.waypoints, m.mean_error_m, m.median_error_m, m.p75_error_m, m.floor_accuracy,
                m.metric);
    metric_json = absl::StrFormat(
        ",\"waypoints\":%d,\"mean_error_m\":%.3f,\"median_error_m\":%.3f,\"p75_error_m\":%.3f,"
        "\"floor_accuracy\":%.4f,\"metric\":%.3f",
        m.waypoints, m.mean_error_m, m.median_error_m, m.p75_error_m, m.floor_accuracy, m.metric);
  }
  std::string summary = absl::StrFormat(
      "{\"sessions\":%d,\"failed\":%d,\"batches\":%d,\"estimates\":%d,\"reconnects\":%d,"
      "\"latency_ms\":{\"p50\":%.2f,\"p90\":%.2f,\"p99\":%.2f,\"max\":%.2f,\"samples\":%d},"
      "\"scans_total\":%d,\"scans_sent\":%d,\"scan_energy_j\":%.1f%s",
      run.results.size(), run.failed.load(), run.batches.load(), estimates, reconnects,
      xc::Percentile(latencies, 0.5), xc::Percentile(latencies, 0.9), xc::Percentile(latencies, 0.99),
      xc::Percentile(latencies, 1.0), latencies.size(), scans_total, scans_sent,
      scans_sent * kJoulesPerScan, metric_json);
  if (!resumes.empty()) {
    absl::StrAppendFormat(&summary, ",\"resume_ms\":{\"p50\":%.1f,\"p99\":%.1f,\"max\":%.1f}",
                          xc::Percentile(resumes, 0.5), xc::Percentile(resumes, 0.99),
                          xc::Percentile(resumes, 1.0));
  }
  if (plotting) absl::StrAppendFormat(&summary, ",\"plots\":%d", plots);
  if (guidance.guided > 0 || guidance.no_route > 0) {
    absl::StrAppendFormat(
        &summary,
        ",\"guidance\":{\"estimates\":%d,\"routes\":%d,\"reroutes\":%d,\"fired\":%d,"
        "\"out_of_order\":%d,\"off_route\":%d,\"no_route\":%d,\"arrived\":%d}",
        guidance.guided, guidance.routes, guidance.reroutes, guidance.fired,
        guidance.out_of_order, guidance.off_route, guidance.no_route, arrived);
  }
  absl::StrAppendFormat(&summary, ",\"wall_s\":%.2f}\n",
                        std::chrono::duration<double>(Clock::now() - run.t0).count());
  std::fputs(summary.c_str(), stdout);
  return run.failed.load() == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  if (auto code = ParseFlags(argc, argv, &flags)) return *code;
  Output out(flags.out), smoothed_out(flags.smoothed_out), latency_log(flags.latency_log);
  for (const Output* o : {&out, &smoothed_out, &latency_log}) {
    if (!o->ok()) {
      std::fprintf(stderr, "xins-replay: cannot write %s\n", o->path().c_str());
      return 2;
    }
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(16 << 20);
  auto credentials = xc::ChannelCredentialsFor(flags.tls_ca);
  if (!credentials.ok()) {
    std::fprintf(stderr, "xins-replay: %s\n", std::string(credentials.status().message()).c_str());
    return 2;
  }
  auto channel = grpc::CreateCustomChannel(flags.server, *credentials, args);
  SourceCache sources(/*keep=*/flags.duration_s > 0);
  std::unique_ptr<Plotter> plotter;
  if (!flags.plot_dir.empty()) {
    plotter = MakePlotter(flags, channel);
    if (!plotter) return 2;
  }

  RunState run;
  run.t0 = Clock::now();
  // --duration S: sessions start (looping over the traces) and stream until S seconds have
  // passed, then stop; without it, each trace is replayed once, whole.
  std::optional<Clock::time_point> deadline;
  if (flags.duration_s > 0) {
    deadline = run.t0 + std::chrono::microseconds(static_cast<int64_t>(flags.duration_s * 1e6));
  }
  const ReplayContext ctx{flags,         &sources,      channel,  &out,
                          &smoothed_out, &latency_log,  plotter.get(),
                          &run.batches,  deadline};
  RunSessions(ctx, &run);
  return PrintSummary(run, plotter != nullptr);
}
