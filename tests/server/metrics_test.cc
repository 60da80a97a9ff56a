#include "xins/server/metrics.h"

#include <gtest/gtest.h>

namespace xins::server {
namespace {

using T = MetricsRegistry::Type;

TEST(MetricsRegistryTest, RendersCountersAndGaugesInPrometheusText) {
  MetricsRegistry r;
  r.Declare("x_total", T::kCounter, "Things.");
  r.Declare("y", T::kGauge, "Level.");
  r.Add("x_total", {{"method", "A"}, {"code", "OK"}});
  r.Add("x_total", {{"method", "A"}, {"code", "OK"}}, 2);
  r.Add("x_total", {{"method", "B\"q"}, {"code", "OK"}});
  r.Set("y", {}, 7);
  const std::string text = r.Render();
  EXPECT_NE(text.find("# HELP x_total Things.\n# TYPE x_total counter\n"), std::string::npos);
  EXPECT_NE(text.find("x_total{method=\"A\",code=\"OK\"} 3\n"), std::string::npos) << text;
  EXPECT_NE(text.find("x_total{method=\"B\\\"q\",code=\"OK\"} 1\n"), std::string::npos) << text;
  EXPECT_NE(text.find("# TYPE y gauge\ny 7\n"), std::string::npos) << text;
  EXPECT_EQ(r.Value("x_total", {{"method", "A"}, {"code", "OK"}}), 3);
}

TEST(MetricsRegistryTest, HistogramBucketsAreCumulative) {
  MetricsRegistry r;
  r.Declare("lat_seconds", T::kHistogram, "Latency.", {0.01, 0.1});
  r.Observe("lat_seconds", {{"m", "x"}}, 0.005);
  r.Observe("lat_seconds", {{"m", "x"}}, 0.05);
  r.Observe("lat_seconds", {{"m", "x"}}, 5);
  const std::string text = r.Render();
  EXPECT_NE(text.find("lat_seconds_bucket{m=\"x\",le=\"0.01\"} 1\n"), std::string::npos) << text;
  EXPECT_NE(text.find("lat_seconds_bucket{m=\"x\",le=\"0.1\"} 2\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("lat_seconds_bucket{m=\"x\",le=\"+Inf\"} 3\n"), std::string::npos) << text;
  EXPECT_NE(text.find("lat_seconds_count{m=\"x\"} 3\n"), std::string::npos) << text;
}

TEST(MetricsRegistryTest, UndeclaredNamesAreIgnored) {
  MetricsRegistry r;
  r.Add("nope", {}, 1);
  EXPECT_EQ(r.Render(), "");
}

}  // namespace
}  // namespace xins::server
