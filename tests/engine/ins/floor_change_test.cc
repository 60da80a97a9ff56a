// Tests for engine/src/ins/floor_change.cc: barometric floor changes with
// start / end times, drift rejection, and the vertical-energy heuristic, on
// synthetic signals. Seeded std::mt19937 only.
#include "xins/engine/ins/floor_change.h"

#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kP0 = 1008.0;  // hPa at the ground floor.

// Pressure for a height h (m) above the p0 level (inverse of the formula).
double HeightToPressure(double h) {
  return kP0 * std::pow(1.0 - h / 44330.8, 1.0 / 0.190263);
}

struct Profile {
  // Height (m) as a function of time (s).
  std::vector<std::pair<double, double>> knots;  // (t, h), linear between.
  double At(double t) const {
    if (t <= knots.front().first) return knots.front().second;
    for (size_t i = 1; i < knots.size(); ++i) {
      if (t <= knots[i].first) {
        const double a =
            (t - knots[i - 1].first) / (knots[i].first - knots[i - 1].first);
        return knots[i - 1].second +
               a * (knots[i].second - knots[i - 1].second);
      }
    }
    return knots.back().second;
  }
};

std::vector<FloorChangeEvent> RunBarometer(const Profile& p, double duration_s,
                                           double rate_hz, double noise_hpa,
                                           double drift_hpa_per_h,
                                           uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise_hpa);
  FloorChangeDetector det;
  std::vector<FloorChangeEvent> events;
  FloorChangeEvent e;
  for (int i = 0; i < static_cast<int>(duration_s * rate_hz); ++i) {
    const double t = i / rate_hz;
    const double hpa =
        HeightToPressure(p.At(t)) + drift_hpa_per_h * t / 3600.0 + n(rng);
    if (det.AddPressure(static_cast<int64_t>(std::llround(t * 1e6)), hpa, &e)) {
      events.push_back(e);
    }
  }
  return events;
}

double Us2S(int64_t us) { return 1e-6 * static_cast<double>(us); }

TEST(FloorChangeTest, PressureFormulaRoundTrip) {
  for (double h : {-10.0, 0.0, 4.5, 30.0}) {
    EXPECT_NEAR(PressureToRelativeHeight(HeightToPressure(h), kP0), h, 1e-6);
  }
  // About 8.4 m per hPa here.
  EXPECT_NEAR(PressureToRelativeHeight(kP0 - 1.0, kP0), 8.4, 0.2);
  EXPECT_EQ(PressureToRelativeHeight(-1.0, kP0), 0.0);
}

TEST(FloorChangeTest, StairClimbUpGivesOneEventWithTimes) {
  // Level 60 s, +4.5 m over 15 s (t = 60..75), level 60 s.
  for (uint32_t seed : {1u, 2u, 3u, 4u}) {
    Profile p{{{0, 0}, {60, 0}, {75, 4.5}, {135, 4.5}}};
    const auto events = RunBarometer(p, 135, 10.0, 0.02, 0.0, seed);
    ASSERT_EQ(events.size(), 1u) << "seed " << seed;
    const FloorChangeEvent& e = events[0];
    EXPECT_EQ(e.direction, +1);
    EXPECT_EQ(e.floors, 1);
    EXPECT_EQ(e.source, FloorChangeSource::kBarometer);
    EXPECT_NEAR(e.height_change_m, 4.5, 0.5);
    EXPECT_NEAR(Us2S(e.start_us), 60.0, 2.0);
    EXPECT_NEAR(Us2S(e.end_us), 75.0, 2.0);
    EXPECT_GT(e.confidence, 0.5);
    if (seed == 1) {
      std::cout << "[ figures ] stairs up 4.5 m / 15 s: start error "
                << Us2S(e.start_us) - 60.0 << " s, end error "
                << Us2S(e.end_us) - 75.0 << " s, dh " << e.height_change_m
                << " m\n";
    }
  }
}

TEST(FloorChangeTest, StairsDownAndTwoFloors) {
  Profile down{{{0, 0}, {40, 0}, {55, -4.5}, {120, -4.5}}};
  auto events = RunBarometer(down, 120, 10.0, 0.02, 0.0, 5);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].direction, -1);
  EXPECT_EQ(events[0].floors, 1);
  EXPECT_NEAR(Us2S(events[0].start_us), 40.0, 2.0);
  EXPECT_NEAR(Us2S(events[0].end_us), 55.0, 2.0);
  // Two floors by lift: +9 m in 10 s.
  Profile lift{{{0, 0}, {30, 0}, {40, 9.0}, {90, 9.0}}};
  events = RunBarometer(lift, 90, 10.0, 0.02, 0.0, 6);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].direction, +1);
  EXPECT_EQ(events[0].floors, 2);
  EXPECT_NEAR(Us2S(events[0].start_us), 30.0, 2.0);
  EXPECT_NEAR(Us2S(events[0].end_us), 40.0, 2.0);
  // Up then down again later: two events.
  Profile both{{{0, 0}, {30, 0}, {45, 4.5}, {100, 4.5}, {115, 0}, {170, 0}}};
  events = RunBarometer(both, 170, 10.0, 0.02, 0.0, 7);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].direction, +1);
  EXPECT_EQ(events[1].direction, -1);
}

TEST(FloorChangeTest, NoiseAndDriftAloneGiveNoEvent) {
  // 30 minutes of level, noisy barometer with weather drift of 2 hPa/h
  // (about 17 m/h!) and a slow random walk.
  Profile level{{{0, 0}, {1800, 0}}};
  for (uint32_t seed : {11u, 12u}) {
    EXPECT_TRUE(RunBarometer(level, 1800, 10.0, 0.03, 2.0, seed).empty());
  }
  // A half-floor ramp (1.5 m) and back: not a floor change.
  Profile ramp{{{0, 0}, {20, 0}, {30, 1.5}, {60, 1.5}, {70, 0}, {100, 0}}};
  EXPECT_TRUE(RunBarometer(ramp, 100, 10.0, 0.02, 0.0, 13).empty());
}

TEST(FloorChangeTest, GapsAndGarbageDoNotCrash) {
  FloorChangeDetector det;
  FloorChangeEvent e;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(det.AddPressure(0, nan, &e));
  EXPECT_FALSE(det.AddPressure(100000, -5.0, &e));
  EXPECT_FALSE(det.AddPressure(200000, 1000.0, &e));
  EXPECT_FALSE(det.AddPressure(100000, 1000.0, &e));   // Backwards.
  EXPECT_FALSE(det.AddPressure(60000000, 999.0, &e));  // 60 s gap: restart.
  EXPECT_TRUE(std::isfinite(det.height_m()));
  EXPECT_TRUE(std::isfinite(det.vertical_rate_mps()));
  EXPECT_FALSE(det.AddLinearAcceleration(0, Eigen::Vector3d(nan, 0, 0), &e));
}

// World linear acceleration of a walker: level walking, then `stairs`
// seconds of stair climbing (more vertical, less horizontal energy).
std::vector<FloorChangeEvent> RunEnergy(double level_s, double stairs_s,
                                        double after_s, bool with_baro,
                                        uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  FloorChangeDetector det;
  std::vector<FloorChangeEvent> events;
  FloorChangeEvent e;
  const double total = level_s + stairs_s + after_s;
  for (int i = 0; i < static_cast<int>(total * 50); ++i) {
    const double t = i * 0.02;
    const bool stairs = t >= level_s && t < level_s + stairs_s;
    const double f = 1.8;
    const double v = (stairs ? 3.0 : 1.5) * std::cos(2 * kPi * f * t);
    const double h = (stairs ? 0.6 : 1.5) * std::sin(kPi * f * t);
    const Eigen::Vector3d a(h * 0.6 + 0.1 * n(rng), h * 0.8 + 0.1 * n(rng),
                            v + 0.2 * n(rng));
    const int64_t t_us = static_cast<int64_t>(std::llround(t * 1e6));
    if (det.AddLinearAcceleration(t_us, a, &e)) events.push_back(e);
    if (with_baro && i % 5 == 0) {
      det.AddPressure(t_us, kP0 + 0.02 * n(rng), &e);
    }
  }
  return events;
}

TEST(FloorChangeTest, VerticalEnergyDetectsStairsWithoutBarometer) {
  const auto events = RunEnergy(40.0, 15.0, 30.0, false, 21);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].source, FloorChangeSource::kVerticalEnergy);
  EXPECT_EQ(events[0].direction, 0);
  EXPECT_NEAR(Us2S(events[0].start_us), 40.0, 3.0);
  EXPECT_NEAR(Us2S(events[0].end_us), 55.0, 3.0);
  std::cout << "[ figures ] vertical-energy stairs 40..55 s: detected "
            << Us2S(events[0].start_us) << ".." << Us2S(events[0].end_us)
            << " s\n";
  // Level walking only: nothing.
  EXPECT_TRUE(RunEnergy(120.0, 0.0, 0.0, false, 22).empty());
  // A barometer that saw no change overrules the energy heuristic.
  EXPECT_TRUE(RunEnergy(40.0, 15.0, 30.0, true, 23).empty());
}

TEST(FloorChangeTest, OptionsValidation) {
  FloorChangeOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.floor_height_m = 0.0;
  EXPECT_FALSE(o.IsValid(&why));
  o = FloorChangeOptions();
  o.start_threshold_m = 0.1;  // Below the departure band.
  EXPECT_FALSE(o.IsValid(&why));
}

}  // namespace
}  // namespace xins::engine
