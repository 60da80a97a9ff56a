// Tests for engine/include/xins/engine/fusion/fast_trig.h against libm.
#include "xins/engine/fusion/fast_trig.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <random>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(FastTrigTest, RoundToEvenRoundsHalfwayToEven) {
  EXPECT_EQ(RoundToEven(0.5), 0.0);
  EXPECT_EQ(RoundToEven(1.5), 2.0);
  EXPECT_EQ(RoundToEven(2.5), 2.0);
  EXPECT_EQ(RoundToEven(-2.5), -2.0);
  EXPECT_EQ(RoundToEven(-0.49), 0.0);
  EXPECT_EQ(RoundToEven(1e9 + 0.7), 1e9 + 1);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1e6, 1e6);
  for (int i = 0; i < 100000; ++i) {
    const double v = u(rng);
    EXPECT_EQ(RoundToEven(v), std::nearbyint(v)) << v;
  }
}

// The largest error(t) over 200000 uniform t in each [-range, range].
template <typename Error>
double WorstOver(uint64_t seed, std::initializer_list<double> ranges, Error error) {
  std::mt19937_64 rng(seed);
  double worst = 0;
  for (double range : ranges) {
    std::uniform_real_distribution<double> u(-range, range);
    for (int i = 0; i < 200000; ++i) worst = std::max(worst, error(u(rng)));
  }
  return worst;
}

TEST(FastTrigTest, SinCosMatchesLibmOverTheFiltersRange) {
  const double worst = WorstOver(2, {1.0, 10.0, 100.0, 1e5}, [](double t) {
    double s, c;
    SinCos(t, &s, &c);
    return std::max(std::abs(s - std::sin(t)), std::abs(c - std::cos(t)));
  });
  EXPECT_LT(worst, 1e-13);
  // Quadrant boundaries and exact values.
  for (int k = -8; k <= 8; ++k) {
    for (double d : {-1e-12, 0.0, 1e-12}) {
      const double t = k * kPi / 2 + d;
      double s, c;
      SinCos(t, &s, &c);
      EXPECT_NEAR(s, std::sin(t), 1e-15) << t;
      EXPECT_NEAR(c, std::cos(t), 1e-15) << t;
    }
  }
  double s, c;
  SinCos(0.0, &s, &c);
  EXPECT_EQ(s, 0.0);
  EXPECT_EQ(c, 1.0);
}

TEST(FastTrigTest, WrapPiLandsInMinusPiToPi) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1e5, 1e5);
  for (int i = 0; i < 100000; ++i) {
    const double a = u(rng);
    const double w = WrapPi(a);
    ASSERT_LE(std::abs(w), kPi + 1e-12) << a;
    // Same angle: sin and cos agree.
    EXPECT_NEAR(std::sin(w), std::sin(a), 1e-10);
    EXPECT_NEAR(std::cos(w), std::cos(a), 1e-10);
  }
  EXPECT_EQ(WrapPi(0.25), 0.25);
  EXPECT_NEAR(WrapPi(3 * kPi / 2), -kPi / 2, 1e-15);
  EXPECT_NEAR(WrapPi(-3 * kPi / 2), kPi / 2, 1e-15);
}

TEST(FastTrigTest, ExpMatchesLibm) {
  const double worst = WorstOver(3, {1.0, 5.0, 50.0, 700.0},
                                 [](double z) { return std::abs(Exp(z) / std::exp(z) - 1); });
  EXPECT_LT(worst, 1e-15);
  EXPECT_EQ(Exp(0.0), 1.0);
  EXPECT_GT(Exp(-700.0), 0.0);
  EXPECT_TRUE(std::isnan(Exp(NAN)));
  EXPECT_NEAR(Exp(-700.0) / std::exp(-700.0), 1.0, 1e-15);
  for (int k = -20; k <= 20; ++k) {
    EXPECT_NEAR(Exp(k * std::log(2.0)), std::ldexp(1.0, k), std::ldexp(1.0, k) * 1e-15) << k;
  }
}

}  // namespace
}  // namespace xins::engine
