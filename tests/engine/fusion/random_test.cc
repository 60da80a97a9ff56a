// Tests for engine/src/fusion/random.cc: the filter's generator and its
// ziggurat normals, against the distribution they must have.
#include "xins/engine/fusion/random.h"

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

TEST(FilterRngTest, NormalsHaveTheMomentsAndTailsOfN01) {
  FilterRng rng(42);
  const int n = 2000000;
  double m1 = 0, m2 = 0, m4 = 0;
  int beyond1 = 0, beyond3 = 0, beyond_r = 0;
  for (int k = 0; k < n; ++k) {
    const double z = rng.Normal();
    ASSERT_TRUE(std::isfinite(z));
    m1 += z;
    m2 += z * z;
    m4 += z * z * z * z;
    beyond1 += std::fabs(z) > 1.0;
    beyond3 += std::fabs(z) > 3.0;
    beyond_r += std::fabs(z) > FilterRng::kR;
  }
  m1 /= n;
  m2 /= n;
  m4 /= n;
  EXPECT_NEAR(m1, 0.0, 0.003);  // standard error 0.0007
  EXPECT_NEAR(m2, 1.0, 0.005);  // 0.001
  EXPECT_NEAR(m4, 3.0, 0.03);   // 0.007
  EXPECT_NEAR(beyond1 / static_cast<double>(n), 0.317311, 0.0015);
  EXPECT_NEAR(beyond3 / static_cast<double>(n), 0.0026998, 0.00015);
  EXPECT_NEAR(beyond_r / static_cast<double>(n), 0.000576, 0.00006);  // the tail path
}

TEST(FilterRngTest, FillNormalDrawsWhatNormalDraws) {
  FilterRng a(9), b(9);
  std::vector<double> bulk(100000);
  a.FillNormal(bulk.data(), bulk.size());
  int tails = 0;
  for (double v : bulk) {
    ASSERT_EQ(v, b.Normal());
    tails += std::fabs(v) > FilterRng::kR;
  }
  EXPECT_GT(tails, 0);  // the slow path ran too
  EXPECT_EQ(a(), b());  // and both consumed the same bits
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
