// Prometheus metrics, text exposition format 0.0.4
// (https://prometheus.io/docs/instrumenting/exposition_formats/).
//
// A small registry of counters, gauges and histograms with labels; thread-safe. Families are
// declared once (name, help, type); samples are addressed by their label values.
#ifndef XINS_SERVER_METRICS_H_
#define XINS_SERVER_METRICS_H_

#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace xins::server {

using Labels = std::vector<std::pair<std::string, std::string>>;

class MetricsRegistry {
 public:
  enum class Type { kCounter, kGauge, kHistogram };

  // Declares a family. Histograms take their bucket upper bounds (ascending; +Inf is implied).
  void Declare(const std::string& name, Type type, const std::string& help,
               std::vector<double> buckets = {});

  void Add(const std::string& name, const Labels& labels, double delta = 1.0);
  void Set(const std::string& name, const Labels& labels, double value);
  void Observe(const std::string& name, const Labels& labels, double value);

  // Current value of a counter or gauge sample (0 if absent). For tests and the JSON API.
  double Value(const std::string& name, const Labels& labels) const;

  // The whole registry in the Prometheus text format.
  std::string Render() const;

 private:
  struct HistogramSample {
    std::vector<double> counts;  // per bucket, non-cumulative; last is +Inf
    double sum = 0;
    double count = 0;
  };
  struct Family {
    Type type;
    std::string help;
    std::vector<double> buckets;
    std::map<std::string, double> values;  // rendered label set -> value
    std::map<std::string, HistogramSample> histograms;
  };
  static std::string RenderLabels(const Labels& labels);

  mutable std::mutex mu_;
  std::map<std::string, Family> families_;
};

// The metric names xinsd exports, in one place.
namespace metric {
inline constexpr char kBuildInfo[] = "xins_build_info";
inline constexpr char kSessions[] = "xins_sessions";
inline constexpr char kBatches[] = "xins_batches_total";
inline constexpr char kBatchSeconds[] = "xins_batch_processing_seconds";
inline constexpr char kDetachedSessions[] = "xins_sessions_detached";
inline constexpr char kResumes[] = "xins_session_resumes_total";
inline constexpr char kRedisUp[] = "xins_redis_up";
inline constexpr char kCheckpoints[] = "xins_checkpoints_total";
inline constexpr char kCheckpointBytes[] = "xins_checkpoint_bytes";
inline constexpr char kCheckpointSeconds[] = "xins_checkpoint_seconds";
inline constexpr char kRestores[] = "xins_session_restores_total";
inline constexpr char kRestoreSeconds[] = "xins_session_restore_seconds";
inline constexpr char kMapPulls[] = "xins_map_pulls_total";
inline constexpr char kMapSourceUp[] = "xins_map_source_up";
inline constexpr char kDroppedSamples[] = "xins_dropped_samples_total";
inline constexpr char kParticles[] = "xins_filter_particles";
inline constexpr char kRpcs[] = "xins_rpcs_total";
inline constexpr char kAuthFailures[] = "xins_auth_failures_total";
inline constexpr char kHttpRequests[] = "xins_http_requests_total";
inline constexpr char kStartTime[] = "xins_process_start_time_seconds";
inline constexpr char kDeviceStateWriteFailures[] = "xins_device_state_write_failures_total";
inline constexpr char kLimitRefusals[] = "xins_limit_refusals_total";
}  // namespace metric

// Declares xinsd's families and sets build info.
void DeclareServerMetrics(MetricsRegistry* registry, const std::string& version);

}  // namespace xins::server

#endif  // XINS_SERVER_METRICS_H_
