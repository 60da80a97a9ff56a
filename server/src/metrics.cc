#include "xins/server/metrics.h"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <grpcpp/grpcpp.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace xins::server {
namespace {

std::string EscapeLabelValue(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\') out += "\\\\";
    else if (c == '"') out += "\\\"";
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out;
}

std::string FormatValue(double v) {
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  if (std::isnan(v)) return "NaN";
  if (v == std::floor(v) && std::fabs(v) < 1e15) return absl::StrFormat("%.0f", v);
  // Shortest of %.15g / %.17g that reads back as the same double.
  std::string s = absl::StrFormat("%.15g", v);
  return std::strtod(s.c_str(), nullptr) == v ? s : absl::StrFormat("%.17g", v);
}

// Adds one label to an already-rendered label set "{a="b"}".
std::string WithLabel(const std::string& rendered, const std::string& key,
                      const std::string& value) {
  std::string label = absl::StrCat(key, "=\"", value, "\"");
  if (rendered.empty()) return absl::StrCat("{", label, "}");
  return absl::StrCat(rendered.substr(0, rendered.size() - 1), ",", label, "}");
}

const char* TypeName(MetricsRegistry::Type type) {
  switch (type) {
    case MetricsRegistry::Type::kCounter: return "counter";
    case MetricsRegistry::Type::kGauge: return "gauge";
    case MetricsRegistry::Type::kHistogram: return "histogram";
  }
  return "untyped";
}

}  // namespace

std::string MetricsRegistry::RenderLabels(const Labels& labels) {
  if (labels.empty()) return "";
  std::string out = "{";
  for (size_t i = 0; i < labels.size(); ++i) {
    if (i) out += ",";
    absl::StrAppend(&out, labels[i].first, "=\"", EscapeLabelValue(labels[i].second), "\"");
  }
  return out + "}";
}

void MetricsRegistry::Declare(const std::string& name, Type type, const std::string& help,
                              std::vector<double> buckets) {
  std::lock_guard<std::mutex> lock(mu_);
  Family& f = families_[name];
  f.type = type;
  f.help = help;
  f.buckets = std::move(buckets);
}

void MetricsRegistry::Add(const std::string& name, const Labels& labels, double delta) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = families_.find(name);
  if (it == families_.end()) return;  // undeclared: a programming error, never fatal
  it->second.values[RenderLabels(labels)] += delta;
}

void MetricsRegistry::Set(const std::string& name, const Labels& labels, double value) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = families_.find(name);
  if (it == families_.end()) return;
  it->second.values[RenderLabels(labels)] = value;
}

void MetricsRegistry::Observe(const std::string& name, const Labels& labels, double value) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = families_.find(name);
  if (it == families_.end() || it->second.type != Type::kHistogram) return;
  Family& f = it->second;
  HistogramSample& h = f.histograms[RenderLabels(labels)];
  if (h.counts.empty()) h.counts.assign(f.buckets.size() + 1, 0);
  size_t i = 0;
  while (i < f.buckets.size() && value > f.buckets[i]) ++i;
  h.counts[i] += 1;
  h.sum += value;
  h.count += 1;
}

double MetricsRegistry::Value(const std::string& name, const Labels& labels) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = families_.find(name);
  if (it == families_.end()) return 0;
  auto v = it->second.values.find(RenderLabels(labels));
  return v == it->second.values.end() ? 0 : v->second;
}

std::string MetricsRegistry::Render() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::string out;
  for (const auto& [name, f] : families_) {
    absl::StrAppend(&out, "# HELP ", name, " ", f.help, "\n# TYPE ", name, " ", TypeName(f.type),
                    "\n");
    if (f.type != Type::kHistogram) {
      // A family with no samples yet and no labels shows 0, so dashboards see it.
      if (f.values.empty() && f.type != Type::kCounter) absl::StrAppend(&out, name, " 0\n");
      for (const auto& [labels, v] : f.values) {
        absl::StrAppend(&out, name, labels, " ", FormatValue(v), "\n");
      }
      continue;
    }
    for (const auto& [labels, h] : f.histograms) {
      double cumulative = 0;
      for (size_t i = 0; i < h.counts.size(); ++i) {
        cumulative += h.counts[i];
        const std::string le =
            i < f.buckets.size() ? FormatValue(f.buckets[i]) : std::string("+Inf");
        absl::StrAppend(&out, name, "_bucket", WithLabel(labels, "le", le), " ",
                        FormatValue(cumulative), "\n");
      }
      absl::StrAppend(&out, name, "_sum", labels, " ", FormatValue(h.sum), "\n");
      absl::StrAppend(&out, name, "_count", labels, " ", FormatValue(h.count), "\n");
    }
  }
  return out;
}

void DeclareServerMetrics(MetricsRegistry* r, const std::string& version) {
  using T = MetricsRegistry::Type;
  r->Declare(metric::kBuildInfo, T::kGauge, "Build information; the value is always 1.");
  r->Set(metric::kBuildInfo, {{"version", version}, {"grpc", grpc::Version()}}, 1);
  r->Declare(metric::kStartTime, T::kGauge, "Start time of the process, seconds since the epoch.");
  r->Set(metric::kStartTime, {},
         std::chrono::duration_cast<std::chrono::seconds>(
             std::chrono::system_clock::now().time_since_epoch())
             .count());
  r->Declare(metric::kSessions, T::kGauge, "Open tracking sessions (Locator.Track streams and HTTP sessions).");
  r->Declare(metric::kDetachedSessions, T::kGauge,
             "Track sessions whose stream broke, waiting to be resumed (included in xins_sessions).");
  r->Declare(metric::kResumes, T::kCounter, "Track sessions resumed on a new stream.");
  r->Declare(metric::kRedisUp, T::kGauge,
             "1 while the last Redis command succeeded (xinsd --redis), 0 after a failure.");
  r->Declare(metric::kCheckpoints, T::kCounter,
             "Session checkpoints written to Redis, by result (ok, error: Redis unavailable).");
  r->Declare(metric::kCheckpointBytes, T::kHistogram, "Size of a stored session checkpoint.",
             {1024, 4096, 16384, 65536, 262144, 1048576});
  r->Declare(metric::kCheckpointSeconds, T::kHistogram,
             "Time to take a session's checkpoint (engine state and encoding), seconds.",
             {1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2});
  r->Declare(metric::kRestores, T::kCounter,
             "Resumes of sessions this replica did not hold, from their Redis checkpoint, by "
             "result (ok, not_found, unavailable, refused: a bad seal or token, error).");
  r->Declare(metric::kRestoreSeconds, T::kHistogram,
             "Time to restore a session from its checkpoint (read, engine rebuilt), seconds.",
             {0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1, 3});
  r->Declare(metric::kMapPulls, T::kCounter,
             "Map versions a replica copied from its --map-source, by result (ok, error), and "
             "venues it removed (removed).");
  r->Declare(metric::kMapSourceUp, T::kGauge,
             "1 while a replica's last look at its --map-source succeeded, 0 after a failure.");
  r->Declare(metric::kDeviceStateWriteFailures, T::kCounter,
             "Device state (calibration, walker, rssi_offset) a session could not store.");
  r->Declare(metric::kDroppedSamples, T::kCounter,
             "Samples and scan entries dropped or changed, by stream and TrackWarning reason.");
  r->Declare(metric::kParticles, T::kHistogram,
             "Particle count of a session's filter after each batch that gave an estimate.",
             {50, 100, 200, 500, 1000, 2000, 5000, 10000});
  r->Declare(metric::kBatches, T::kCounter, "Sensor batches processed by session engines.");
  r->Declare(metric::kBatchSeconds, T::kHistogram,
             "Time a session engine spent on one batch, seconds.",
             {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1});
  r->Declare(metric::kRpcs, T::kCounter, "Finished gRPC calls by method and status code.");
  r->Declare(metric::kLimitRefusals, T::kCounter,
             "Calls refused by a limit (peer_limits.h, session_registry.h), by limit.");
  r->Declare(metric::kAuthFailures, T::kCounter,
             "Admin calls refused for a missing or wrong bearer token, by method.");
  r->Declare(metric::kHttpRequests, T::kCounter, "HTTP requests by route and status code.");
}

}  // namespace xins::server
