#include "xins/engine/map/guidance.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

// An L-shaped route on floor 0: 30 m east, then 20 m north, then 10 m west.
Route LRoute() {
  Route r;
  RouteLeg leg;
  leg.floor = 0;
  leg.points = {Vec2(0, 0), Vec2(30, 0), Vec2(30, 20), Vec2(20, 20)};
  leg.length_m = 60;
  r.legs.push_back(leg);
  r.length_m = r.cost_m = 60;
  return r;
}

std::vector<RouteInstruction> Instructions() {
  Floor f;
  f.name = "F1";
  return DescribeRoute(LRoute(), Venue("v", 1, {f}));
}

// A point along the polyline, `d` meters from its start.
Vec2 Along(const Route& r, double d) {
  const auto& p = r.legs[0].points;
  for (size_t k = 1; k < p.size(); ++k) {
    const double len = (p[k] - p[k - 1]).norm();
    if (d <= len) return p[k - 1] + (p[k] - p[k - 1]) * (d / len);
    d -= len;
  }
  return p.back();
}

constexpr int64_t kStepUs = 200000;  // an estimate every 200 ms
constexpr double kSpeed = 1.4;       // m/s

TEST(GuidanceTest, AWalkAlongTheRouteFiresEveryInstructionInOrderNearItsPointAndArrives) {
  const auto in = Instructions();
  ASSERT_EQ(in.size(), 4u);  // depart, left, left, arrive
  RouteGuide guide(LRoute(), in);
  // The estimate's error: 1 m (each axis) and slowly changing, as a filter's is (AR(1), 0.9
  // from one estimate to the next).
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, std::sqrt(1.0 - 0.81));
  Vec2 error = Vec2::Zero();
  int last_next = 0;
  double last_left = 1e9;
  bool arrived = false;
  for (int64_t t = 0; !arrived && t < 120 * 1000000LL; t += kStepUs) {
    const double d = kSpeed * t / 1e6;
    error = 0.9 * error + Vec2(noise(rng), noise(rng));
    const Vec2 p = Along(LRoute(), d) + error;
    const GuideState s = guide.Update(t, 0, p, 2.0);
    EXPECT_FALSE(s.off_route) << "at " << d << " m";
    EXPECT_FALSE(s.reroute);
    const int next = s.next_instruction < 0 ? static_cast<int>(in.size()) : s.next_instruction;
    EXPECT_GE(next, last_next) << "at " << d << " m";  // in order, never back
    if (next > last_next) {
      // Each instruction that fired is at most fire_ahead_m (+ noise) ahead of the walker.
      for (int k = last_next; k < next; ++k) EXPECT_LT(in[k].at_m - d, 3.0 + 3.0) << k;
    }
    last_next = next;
    EXPECT_LE(s.distance_left_m, last_left + 1e-9);  // small steps back are held
    last_left = s.distance_left_m;
    if (s.next_instruction >= 0) {
      // Within the noise (1 m each way, 3 sigma).
      EXPECT_NEAR(s.distance_to_next_m, std::max(0.0, in[s.next_instruction].at_m - d), 4.5);
    }
    arrived = s.arrived;
  }
  EXPECT_TRUE(arrived);
  EXPECT_EQ(last_next, static_cast<int>(in.size()));
}

TEST(GuidanceTest, TurningAwayFromTheRouteAsksForARerouteWithinThreeSecondsOfLeavingIt) {
  RouteGuide guide(LRoute(), Instructions());
  // East along the first leg for 10 m, then straight south, away from the route.
  int64_t left_at = -1, reroute_at = -1;
  for (int64_t t = 0; t < 60 * 1000000LL && reroute_at < 0; t += kStepUs) {
    const double walked = kSpeed * t / 1e6;
    const Vec2 p = walked <= 10 ? Vec2(walked, 0) : Vec2(10, -(walked - 10));
    const GuideState s = guide.Update(t, 0, p, 1.5);
    if (left_at < 0 && s.off_route_m > 5.0) left_at = t;
    if (s.reroute) reroute_at = t;
    if (walked < 14) {
      EXPECT_FALSE(s.off_route) << walked;
    }
  }
  ASSERT_GE(left_at, 0);
  ASSERT_GE(reroute_at, 0);
  EXPECT_LE(reroute_at - left_at, 3 * 1000000LL);
  EXPECT_GE(reroute_at - left_at, 500000);  // off_route_s: not at the first stray fix
}

TEST(GuidanceTest, AVagueEstimateAFewMetersOffIsNotOffRoute) {
  RouteGuide guide(LRoute(), Instructions());
  for (int64_t t = 0; t < 5 * 1000000LL; t += kStepUs) {
    const GuideState s = guide.Update(t, 0, Vec2(10, 7), 8.0);  // 7 m off, 68% radius 8 m
    EXPECT_FALSE(s.off_route);
    EXPECT_FALSE(s.reroute);
    EXPECT_NEAR(s.off_route_m, 7.0, 1e-9);
  }
  // The same place, sure of it: off route, then a reroute after off_route_s.
  const GuideState a = guide.Update(6000000, 0, Vec2(10, 7), 1.0);
  EXPECT_TRUE(a.off_route);
  EXPECT_FALSE(a.reroute);
  EXPECT_TRUE(guide.Update(6500000, 0, Vec2(10, 7), 1.0).reroute);
}

TEST(GuidanceTest, AnotherFloorIsOffRouteAndABriefStrayIsForgiven) {
  RouteGuide guide(LRoute(), Instructions());
  GuideState s = guide.Update(0, 1, Vec2(5, 0), 1.0);
  EXPECT_TRUE(std::isinf(s.off_route_m));
  EXPECT_TRUE(s.off_route);
  // Back on the route before off_route_s: no reroute, and the clock starts again.
  s = guide.Update(400000, 0, Vec2(6, 0), 1.0);
  EXPECT_FALSE(s.off_route);
  s = guide.Update(1000000, 1, Vec2(7, 0), 1.0);
  EXPECT_FALSE(s.reroute);
  EXPECT_FALSE(guide.Update(1400000, 1, Vec2(7, 0), 1.0).reroute);
  EXPECT_TRUE(guide.Update(1500000, 1, Vec2(7, 0), 1.0).reroute);
}

TEST(GuidanceTest, ProgressDoesNotJumpBackAcrossTheRouteToANearbyLaterPart) {
  // A U-shaped route whose two arms are 6 m apart: the walker on the way back is near the way
  // out too, and stays where it is along the route.
  Route r;
  RouteLeg leg;
  leg.floor = 0;
  leg.points = {Vec2(0, 0), Vec2(20, 0), Vec2(20, 6), Vec2(0, 6)};
  r.legs.push_back(leg);
  RouteGuide guide(r, {});
  double along = 0.0;
  for (double d = 0; d <= 46; d += 0.5) {
    const Vec2 at = d <= 20 ? Vec2(d, 0) : d <= 26 ? Vec2(20, d - 20) : Vec2(46 - d, 6);
    const GuideState s = guide.Update(static_cast<int64_t>(d * 1e6), 0, at, 1.0);
    EXPECT_NEAR(s.along_m, d, 1e-6);
    along = s.along_m;
  }
  EXPECT_NEAR(along, 46.0, 1e-6);
}

Route Polyline(std::vector<Vec2> points) {
  Route r;
  RouteLeg leg;
  leg.floor = 0;
  leg.points = std::move(points);
  r.legs.push_back(leg);
  return r;
}

TEST(GuidanceTest, ProgressDoesNotJumpAheadToALaterPartThatPassesNearby) {
  // A hairpin: out along y = 0, back along y = 4. At the start, an estimate a little nearer
  // the way back is still at the start of the route, not 38 m along it.
  RouteGuide guide(Polyline({Vec2(0, 0), Vec2(20, 0), Vec2(20, 4), Vec2(0, 4)}), {});
  GuideState s = guide.Update(0, 0, Vec2(1, 2.1), 1.0);
  EXPECT_LT(s.along_m, 5.0);
  EXPECT_FALSE(s.arrived);
  // Ten seconds of walking later it may be anywhere within 5 m + 3 m/s of that.
  s = guide.Update(10000000, 0, Vec2(19, 0.5), 1.0);
  EXPECT_NEAR(s.along_m, 19.0, 1e-6);
}

TEST(GuidanceTest, AGoalBesideTheStartThroughAWallIsNotArrivedAtOnce) {
  // The route goes round a wall between x = 0 and x = 2: the goal is 2 m from the start, 42 m
  // along the route.
  RouteGuide guide(Polyline({Vec2(0, 0), Vec2(0, 20), Vec2(2, 20), Vec2(2, 0)}), {});
  GuideState s = guide.Update(0, 0, Vec2(0, 0), 1.0);
  EXPECT_FALSE(s.arrived);
  EXPECT_NEAR(s.distance_left_m, 42.0, 1e-6);
  for (int64_t t = 1; t <= 40; ++t) s = guide.Update(t * 1000000, 0, Along(Polyline(
      {Vec2(0, 0), Vec2(0, 20), Vec2(2, 20), Vec2(2, 0)}), 1.05 * t), 1.0);
  EXPECT_TRUE(s.arrived);
}

TEST(GuidanceTest, ExtremeTimesDoNotOverflow) {
  RouteGuide guide(LRoute(), Instructions());
  const int64_t lo = std::numeric_limits<int64_t>::min() + 1, hi = std::numeric_limits<int64_t>::max();
  guide.Update(lo, 0, Vec2(0, 0), 1.0);
  const GuideState s = guide.Update(hi, 0, Vec2(0, 30), 1.0);  // far off, at once sure
  EXPECT_TRUE(s.off_route);
  EXPECT_TRUE(guide.Update(hi, 1, Vec2(0, 30), 1.0).off_route);
}

TEST(GuidanceTest, RejectsBadOptions) {
  GuidanceOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.off_route_m = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("off_route_m"), std::string::npos);
  o = GuidanceOptions();
  o.sure_factor = NAN;
  EXPECT_FALSE(o.IsValid(&why));
}

}  // namespace
}  // namespace xins::engine
