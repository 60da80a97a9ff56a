// Tests for engine/src/fusion/random.cc: the filter's generator and its
// ziggurat normals, against the distribution they must have.
#include "xins/engine/fusion/random.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

TEST(FilterRngTest, ZigguratLayersHaveEqualArea) {
  const double* x = FilterRng::LayerEdges();
  const double* f = FilterRng::LayerHeights();
  EXPECT_EQ(x[1], FilterRng::kR);
  EXPECT_EQ(x[FilterRng::kLayers], 0.0);
  for (int i = 1; i < FilterRng::kLayers; ++i) {
    EXPECT_GT(x[i], x[i + 1]);
    EXPECT_NEAR(x[i] * (f[i + 1] - f[i]), FilterRng::kV, 1e-9) << "layer " << i;
  }
  // The base layer: rectangle [0, R] x [0, f(R)] plus the tail beyond R.
  const double tail = std::sqrt(M_PI / 2) * std::erfc(FilterRng::kR / std::sqrt(2.0));
  EXPECT_NEAR(FilterRng::kR * f[1] + tail, FilterRng::kV, 1e-9);
}

// Moments and tail frequencies of n draws against N(0, 1).
void ExpectStandardNormal(const std::vector<double>& z) {
  const double n = static_cast<double>(z.size());
  double m1 = 0, m2 = 0, m4 = 0;
  int beyond1 = 0, beyond3 = 0, beyond_r = 0;
  for (double v : z) {
    ASSERT_TRUE(std::isfinite(v));
    m1 += v;
    m2 += v * v;
    m4 += v * v * v * v;
    beyond1 += std::fabs(v) > 1.0;
    beyond3 += std::fabs(v) > 3.0;
    beyond_r += std::fabs(v) > FilterRng::kR;
  }
  m1 /= n;
  m2 /= n;
  m4 /= n;
  EXPECT_NEAR(m1, 0.0, 0.003);  // standard error 0.0007 at 2e6 draws
  EXPECT_NEAR(m2, 1.0, 0.005);  // 0.001
  EXPECT_NEAR(m4, 3.0, 0.03);   // 0.007
  EXPECT_NEAR(beyond1 / n, 0.317311, 0.0015);
  EXPECT_NEAR(beyond3 / n, 0.0026998, 0.00015);
  EXPECT_NEAR(beyond_r / n, 0.000576, 0.00006);  // the tail path
}

TEST(FilterRngTest, NormalsHaveTheMomentsAndTailsOfN01) {
  FilterRng rng(42);
  std::vector<double> z(2000000);
  for (double& v : z) v = rng.Normal();
  ExpectStandardNormal(z);
}

TEST(FilterRngTest, BulkNormalsHaveTheMomentsAndTailsOfN01) {
  FilterRng rng(42);
  std::vector<double> z(2000000);
  // In calls of the filter's sizes, some not a multiple of the 4 generators or of a chunk.
  const size_t sizes[] = {8000, 4001, 257, 3, 1024};
  for (size_t k = 0, c = 0; k < z.size(); ++c) {
    const size_t m = std::min(sizes[c % 5], z.size() - k);
    rng.FillNormal(z.data() + k, m);
    k += m;
  }
  ExpectStandardNormal(z);
  // Neighbouring draws (different generators) are uncorrelated.
  double lag1 = 0, lag4 = 0;
  for (size_t k = 4; k < z.size(); ++k) {
    lag1 += z[k] * z[k - 1];
    lag4 += z[k] * z[k - 4];
  }
  EXPECT_NEAR(lag1 / z.size(), 0.0, 0.003);
  EXPECT_NEAR(lag4 / z.size(), 0.0, 0.003);
}

TEST(FilterRngTest, BulkNormalsRepeatWithTheSeed) {
  FilterRng a(9), b(9), c(10);
  std::vector<double> x(10007), y(10007), z(10007);
  a.FillNormal(x.data(), x.size());
  b.FillNormal(y.data(), y.size());
  c.FillNormal(z.data(), z.size());
  EXPECT_EQ(x, y);
  EXPECT_NE(x, z);
  EXPECT_EQ(a(), b());  // the misses took the same bits from the main stream
}

TEST(FilterRngTest, UniformsCoverTheUnitIntervalAndSeedsRepeat) {
  FilterRng a(7), b(7), c(8);
  std::vector<int> bins(10, 0);
  bool differs = false;
  for (int k = 0; k < 100000; ++k) {
    const double u = a.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    ++bins[static_cast<int>(u * 10)];
    EXPECT_EQ(u, b.Uniform());
    differs |= c() != a();
    b();
  }
  EXPECT_TRUE(differs);
  for (int count : bins) EXPECT_NEAR(count, 10000, 500);
}

}  // namespace
}  // namespace xins::engine
