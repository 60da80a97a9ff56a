// Tests for engine/src/fusion/smoother.cc: the Rauch-Tung-Striebel pass on a linear Gaussian
// walk with known truth (a Kalman filter gives the exact moments the particle filter
// approximates), segment starts, and the 68% radius.
#include "xins/engine/fusion/smoother.h"

#include <cmath>
#include <random>
#include <vector>

#include "Eigen/LU"
#include "gtest/gtest.h"

namespace xins::engine {
namespace {

struct Walk {
  std::vector<Vec2> truth;
  std::vector<SmootherRecord> records;
};

// A walker stepping east 0.7 m with 0.3 m of noise per axis and step, seen through fixes of
// 3 m every step: the Kalman filter's moments as records (step = predict, then the fix).
Walk KalmanWalk(uint64_t seed, int steps) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0, 1);
  const double q = 0.3 * 0.3, r = 3.0 * 3.0;
  Walk w;
  Vec2 x(0, 0), m(0, 0);
  Mat2 p = Mat2::Identity();
  for (int k = 0; k < steps; ++k) {
    const Vec2 d(0.7, 0.0);
    x += d + 0.3 * Vec2(n01(rng), n01(rng));
    SmootherRecord rec;
    rec.t_us = (k + 1) * 500000;
    rec.chained = k > 0;
    rec.pred_mean = m + d;
    rec.pred_cov = p + q * Mat2::Identity();
    rec.cross = p;
    const Vec2 z = x + 3.0 * Vec2(n01(rng), n01(rng));
    const Mat2 gain = rec.pred_cov * (rec.pred_cov + r * Mat2::Identity()).inverse();
    m = rec.pred_mean + gain * (z - rec.pred_mean);
    p = (Mat2::Identity() - gain) * rec.pred_cov;
    rec.mean = m;
    rec.cov = p;
    w.truth.push_back(x);
    w.records.push_back(rec);
  }
  return w;
}

TEST(TrajectorySmootherTest, SmoothedWalkErrsLessThanTheFilterAndEndsAtIt) {
  double filtered = 0, smoothed = 0;
  int n = 0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const Walk w = KalmanWalk(seed, 200);
    TrajectorySmoother s;
    for (const SmootherRecord& r : w.records) s.Add(r);
    const std::vector<SmoothedPoint> pts = s.SmoothAll();
    ASSERT_EQ(pts.size(), w.records.size());
    EXPECT_EQ((pts.back().position - w.records.back().mean).norm(), 0.0);
    for (size_t k = 0; k < pts.size(); ++k) {
      filtered += (w.records[k].mean - w.truth[k]).squaredNorm();
      smoothed += (pts[k].position - w.truth[k]).squaredNorm();
      // The smoothed variance is never above the filtered one.
      EXPECT_LE(pts[k].cov.trace(), w.records[k].cov.trace() + 1e-9);
      ++n;
    }
  }
  const double f = std::sqrt(filtered / n), sm = std::sqrt(smoothed / n);
  std::printf("[ figures ] RMS filtered %.3f m, smoothed %.3f m\n", f, sm);
  EXPECT_LT(sm, 0.8 * f);
}

TEST(TrajectorySmootherTest, NoSmoothingCrossesASegmentStart) {
  Walk w = KalmanWalk(3, 40);
  w.records[20].chained = false;  // e.g. the filter was re-seeded at record 20
  TrajectorySmoother s;
  for (const SmootherRecord& r : w.records) s.Add(r);
  const std::vector<SmoothedPoint> pts = s.SmoothAll();
  // Record 19 is the last of its segment: it keeps its filtered value.
  EXPECT_EQ((pts[19].position - w.records[19].mean).norm(), 0.0);
  EXPECT_GT((pts[18].position - w.records[18].mean).norm(), 0.0);
  // A window from record 30 smooths from the newest record back to 30 only.
  const std::vector<SmoothedPoint> tail = s.SmoothFrom(30);
  ASSERT_EQ(tail.size(), 10u);
  EXPECT_EQ((tail[0].position - pts[30].position).norm(), 0.0);
  EXPECT_EQ(s.IndexAtOrAfter(w.records[30].t_us), 30u);
}

TEST(TrajectorySmootherTest, KeepsAtMostItsRecordsAndRadius68IsTheDiscsQuantile) {
  const Walk w = KalmanWalk(4, 50);
  TrajectorySmoother s(16);
  for (const SmootherRecord& r : w.records) s.Add(r);
  EXPECT_EQ(s.size(), 16u);
  EXPECT_EQ(s.dropped(), 34u);
  EXPECT_EQ(s.AbsoluteIndex(0), 34u);
  EXPECT_FALSE(s.at(0).chained);  // its predecessor is gone
  EXPECT_EQ(s.SmoothAll().size(), 16u);
  // 68% of a 2-D Gaussian of sigma 2 per axis lies within 1.5096 * 2 m.
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n01(0, 1);
  const double r68 = Radius68(4.0 * Mat2::Identity());
  EXPECT_NEAR(r68, 3.019, 0.001);
  int inside = 0;
  for (int i = 0; i < 100000; ++i) inside += std::hypot(2 * n01(rng), 2 * n01(rng)) <= r68;
  EXPECT_NEAR(inside / 100000.0, 0.68, 0.005);
}

}  // namespace
}  // namespace xins::engine
