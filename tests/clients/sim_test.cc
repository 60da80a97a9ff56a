// Tests of the simulator (xins_sim): venue geometry, the walker, the sensors,
// and the ILC export.
#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "xins/client/ilc_trace.h"
#include "xins/engine/ins/calibration.h"
#include "xins/sim/ilc_export.h"
#include "xins/sim/motion.h"
#include "xins/sim/sensors.h"
#include "xins/sim/venue.h"

namespace xins::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

double WrapPi(double a) { return std::remainder(a, 2 * kPi); }

WalkOptions Walk(uint64_t seed, Placement p, Direction d, int laps = 1,
                 bool stairs = false) {
  WalkOptions o;
  o.seed = seed;
  o.placement = p;
  o.direction = d;
  o.laps = laps;
  o.stairs = stairs;
  return o;
}

std::string TraceText(const Venue& venue, const WalkOptions& o,
                      uint64_t device_seed) {
  const WalkTruth truth = SimulateWalk(venue, o);
  SensorOptions s;
  s.seed = o.seed;
  const DeviceErrors d = RandomDevice(device_seed);
  return client::FormatTrace(ToIlcTrace(
             SimulateSensors(&venue, truth.samples, truth.waypoints, d, s))) +
         WalkTruthJsonl(venue, truth, d, s);
}

TEST(SimVenueTest, RectangleHasThePapersDimensionsAndAWalkableCorridor) {
  const Venue v = MakeRectangleVenue();
  EXPECT_NEAR(v.block_max.x() - v.block_min.x(), 5.35, 1e-9);
  EXPECT_NEAR(v.block_max.y() - v.block_min.y(), 13.35, 1e-9);
  ASSERT_EQ(v.floors.size(), 2u);
  for (int f = 0; f < 2; ++f) {
    // The block's interior is not walkable, the centreline is, all round.
    EXPECT_FALSE(v.IsWalkable(f, (v.block_min + v.block_max) / 2));
    const std::vector<Eigen::Vector2d> c = {v.centre_sw, v.centre_nw,
                                            v.centre_ne, v.centre_se};
    for (int i = 0; i < 4; ++i) {
      for (double u = 0; u <= 1.0; u += 0.01) {
        const Eigen::Vector2d p = c[i] + u * (c[(i + 1) % 4] - c[i]);
        ASSERT_TRUE(v.IsWalkable(f, p)) << f << " " << p.transpose();
      }
    }
    // The corridor is corridor_width wide: from the block's west wall to
    // the outline's west wall.
    const double y = (v.block_min.y() + v.block_max.y()) / 2;
    int walkable = 0;
    for (double x = 0.005; x < v.block_min.x(); x += 0.01)
      walkable += v.IsWalkable(f, {x, y});
    EXPECT_NEAR(walkable * 0.01, v.options.corridor_width_m, 0.02);
    EXPECT_TRUE(v.OnStairs(f, v.stairs_bottom));
    EXPECT_TRUE(v.OnStairs(f, v.stairs_top));
    EXPECT_FALSE(v.OnStairs(f, v.centre_sw));
  }
  // Outside the outline (east of the corridor, south of the annex).
  EXPECT_FALSE(v.IsWalkable(0, {v.width_m - 0.5, 1.0}));
}

TEST(SimVenueTest, GeoJsonMapsTheOutlineBoundingBoxOntoTheExtent) {
  const Venue v = MakeRectangleVenue();
  for (int f = 0; f < 2; ++f) {
    const nlohmann::json g = nlohmann::json::parse(FloorGeoJson(v, f));
    ASSERT_EQ(g["type"], "FeatureCollection");
    ASSERT_EQ(g["features"].size(), 7u);  // outline, block, stairs, four corners
    EXPECT_EQ(g["features"][0]["properties"]["type"], "floor");
    EXPECT_EQ(g["features"][1]["properties"]["type"], "obstacle");
    EXPECT_EQ(g["features"][2]["properties"]["type"], "stairs");
    // ILC convention: the outline's lon/lat bounding box is [0,W] x [0,H].
    double lon0 = 1e9, lon1 = -1e9, lat0 = 1e9, lat1 = -1e9;
    for (const auto& p : g["features"][0]["geometry"]["coordinates"][0]) {
      lon0 = std::min(lon0, p[0].get<double>());
      lon1 = std::max(lon1, p[0].get<double>());
      lat0 = std::min(lat0, p[1].get<double>());
      lat1 = std::max(lat1, p[1].get<double>());
    }
    const nlohmann::json info = nlohmann::json::parse(FloorInfoJson(v));
    const double w = info["map_info"]["width"], h = info["map_info"]["height"];
    auto to_xy = [&](double lon, double lat) {
      return Eigen::Vector2d((lon - lon0) / (lon1 - lon0) * w,
                             (lat - lat0) / (lat1 - lat0) * h);
    };
    // The block read back from the GeoJSON is the 5.35 x 13.35 rectangle.
    double bx0 = 1e9, bx1 = -1e9, by0 = 1e9, by1 = -1e9;
    for (const auto& p : g["features"][1]["geometry"]["coordinates"][0]) {
      const Eigen::Vector2d q = to_xy(p[0], p[1]);
      bx0 = std::min(bx0, q.x());
      bx1 = std::max(bx1, q.x());
      by0 = std::min(by0, q.y());
      by1 = std::max(by1, q.y());
    }
    EXPECT_NEAR(bx1 - bx0, 5.35, 0.005);
    EXPECT_NEAR(by1 - by0, 13.35, 0.005);
    EXPECT_NEAR(bx0, v.block_min.x(), 0.005);
    EXPECT_NEAR(by0, v.block_min.y(), 0.005);
    const nlohmann::json aps = nlohmann::json::parse(FloorApsJson(v, f));
    EXPECT_EQ(aps["aps"].size(), static_cast<size_t>(v.options.aps_per_floor));
  }
}

TEST(SimVenueTest, RssiFallsWithDistanceWallsAndFloors) {
  const Venue v = MakeRectangleVenue();
  RssiModel m;
  m.shadowing_sigma_db = 0;
  // The AP in the SW corridor corner; receivers along the south corridor.
  const AccessPoint* ap = nullptr;
  for (const AccessPoint& a : v.aps) {
    if (a.floor == 0 && (a.xy - v.centre_sw).norm() < 1e-9) ap = &a;
  }
  ASSERT_NE(ap, nullptr);
  double last = 1e9;
  for (double x = v.centre_sw.x() + 0.5; x <= v.centre_se.x(); x += 0.5) {
    const Eigen::Vector2d p(x, v.centre_sw.y());
    ASSERT_EQ(v.CountWallsCrossed(0, ap->xy, p), 0);
    const double r = MeanRssi(v, *ap, 0, p, m);
    EXPECT_LT(r, last);
    last = r;
  }
  // Across the block (SW to NE corner: two walls) the walls cost exactly
  // 2 W against the same geometry without wall loss; in the open corridor
  // nothing.
  const Eigen::Vector2d open(v.centre_sw.x(), v.centre_sw.y() + 8.0);
  const Eigen::Vector2d behind = v.centre_ne;
  ASSERT_EQ(v.CountWallsCrossed(0, ap->xy, open), 0);
  ASSERT_EQ(v.CountWallsCrossed(0, ap->xy, behind), 2);
  RssiModel no_walls = m;
  no_walls.wall_attenuation_db = 0;
  EXPECT_NEAR(
      MeanRssi(v, *ap, 0, behind, no_walls) - MeanRssi(v, *ap, 0, behind, m),
      2 * m.wall_attenuation_db, 1e-9);
  EXPECT_EQ(MeanRssi(v, *ap, 0, open, no_walls), MeanRssi(v, *ap, 0, open, m));
  // The floor above hears it weaker, by more than the slab alone.
  EXPECT_LT(MeanRssi(v, *ap, 1, open, m),
            MeanRssi(v, *ap, 0, open, m) - m.floor_attenuation_db);
  // Below the sensitivity: not heard.
  RssiModel deaf = m;
  deaf.sensitivity_dbm = MeanRssi(v, *ap, 0, open, m) + 1;
  std::mt19937_64 rng(1);
  int rssi = 0;
  EXPECT_FALSE(SampleRssi(v, *ap, 0, open, deaf, &rng, &rssi));
  EXPECT_TRUE(SampleRssi(v, *ap, 0, open, m, &rng, &rssi));
  EXPECT_EQ(rssi, static_cast<int>(std::lround(MeanRssi(v, *ap, 0, open, m))));
}

TEST(SimWalkTest, SameSeedSameOutputDifferentSeedDifferentOutput) {
  const Venue v = MakeRectangleVenue();
  const WalkOptions a =
      Walk(7, Placement::kSwingingHand, Direction::kClockwise, 1, true);
  const std::string x = TraceText(v, a, 7);
  EXPECT_EQ(x, TraceText(v, a, 7));
  WalkOptions b = a;
  b.seed = 8;
  EXPECT_NE(x, TraceText(v, b, 7));
  EXPECT_NE(x, TraceText(v, a, 9));  // Another device.
}

TEST(SimWalkTest, TruthPathStaysInTheCorridorAndGoesTheRightWayRound) {
  const Venue v = MakeRectangleVenue();
  for (Placement p :
       {Placement::kStaticHand, Placement::kSwingingHand, Placement::kPocket}) {
    for (Direction d : {Direction::kClockwise, Direction::kCounterClockwise}) {
      SCOPED_TRACE(std::string(PlacementName(p)) + " " + DirectionName(d));
      const WalkTruth t = SimulateWalk(v, Walk(11, p, d, 2, true));
      ASSERT_FALSE(t.samples.empty());
      double area = 0;  // Shoelace over floor-0 samples: < 0 clockwise.
      int floor1 = 0;
      for (size_t i = 0; i < t.samples.size(); ++i) {
        const MotionSample& s = t.samples[i];
        const Eigen::Vector2d xy = s.position.head<2>();
        ASSERT_FALSE(v.InsideBlock(xy)) << i;
        ASSERT_TRUE(v.IsWalkable(s.floor, xy)) << i << " " << xy.transpose();
        if (s.on_stairs) {
          ASSERT_TRUE(v.OnStairs(0, xy));
        }
        floor1 += s.floor == 1;
        if (i > 0 && s.floor == 0 && t.samples[i - 1].floor == 0) {
          const Eigen::Vector3d& a = t.samples[i - 1].position;
          area += a.x() * s.position.y() - s.position.x() * a.y();
        }
      }
      EXPECT_GT(floor1, 0);  // Climbed.
      EXPECT_EQ(t.samples.front().floor, 0);
      EXPECT_EQ(t.samples.back().floor, 1);
      if (d == Direction::kClockwise) {
        EXPECT_LT(area, 0);
      } else {
        EXPECT_GT(area, 0);
      }
      // Starts at the SW corner (the paper's start), first leg north (cw) or
      // east (ccw).
      EXPECT_LT((t.samples.front().position.head<2>() - v.centre_sw).norm(),
                1e-9);
      const auto first_walking =
          std::find_if(t.samples.begin(), t.samples.end(),
                       [](const MotionSample& s) { return s.walking; });
      const double expect = d == Direction::kClockwise ? kPi / 2 : 0.0;
      EXPECT_NEAR(WrapPi(first_walking->heading - expect), 0.0, 1e-6);
      // Barometer-relevant height: floor 1 is floor_height up.
      EXPECT_NEAR(t.samples.back().position.z(), v.options.floor_height_m,
                  1e-9);
    }
  }
}

TEST(SimWalkTest, StepsMatchTheConfiguredLengthAndCadence) {
  const Venue v = MakeRectangleVenue();
  std::vector<double> lengths_seen;
  for (uint64_t seed : {1, 2, 3, 4}) {
    SCOPED_TRACE(seed);
    const WalkTruth t = SimulateWalk(
        v, Walk(seed, Placement::kPocket, Direction::kClockwise, 3));
    const WalkerParams& w = t.params;
    EXPECT_GE(w.step_length_m, 0.55);
    EXPECT_LE(w.step_length_m, 0.75);
    EXPECT_GE(w.cadence_hz, 1.6);
    EXPECT_LE(w.cadence_hz, 2.1);
    lengths_seen.push_back(w.step_length_m);
    // Path: 3 laps of the centreline rectangle.
    const double c = v.options.corridor_width_m;
    const double lap =
        2 * (v.options.block_width_m + c + v.options.block_length_m + c);
    EXPECT_NEAR(t.path_length_m, 3 * lap, 1e-9);
    double sum = 0;
    std::vector<double> lengths, periods;
    for (size_t i = 0; i < t.steps.size(); ++i) {
      sum += t.steps[i].length;
      if (i + 1 < t.steps.size()) {
        lengths.push_back(t.steps[i].length);
        periods.push_back(1e-6 * (t.steps[i + 1].t_us - t.steps[i].t_us));
      }
    }
    EXPECT_NEAR(sum, t.path_length_m, 1e-6);
    EXPECT_NEAR(static_cast<double>(t.steps.size()),
                t.path_length_m / w.step_length_m, 3.0);
    EXPECT_NEAR(Median(lengths), w.step_length_m, 0.02 * w.step_length_m);
    EXPECT_NEAR(Median(periods), 1.0 / w.cadence_hz, 0.02 / w.cadence_hz);
    // Step flags in the samples: one per step.
    int flags = 0;
    for (const MotionSample& s : t.samples) flags += s.step;
    EXPECT_EQ(flags, static_cast<int>(t.steps.size()));
  }
  // Walkers differ.
  std::sort(lengths_seen.begin(), lengths_seen.end());
  EXPECT_GT(lengths_seen.back() - lengths_seen.front(), 0.01);
  // Forced values are honoured.
  WalkOptions o = Walk(5, Placement::kStaticHand, Direction::kCounterClockwise);
  o.step_length_m = 0.65;
  o.cadence_hz = 2.0;
  const WalkTruth t = SimulateWalk(v, o);
  EXPECT_EQ(t.params.step_length_m, 0.65);
  EXPECT_EQ(t.params.cadence_hz, 2.0);
  std::string why;
  o.step_length_m = 3.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, ::testing::HasSubstr("step_length_m"));
}

TEST(SimWalkTest, StairsStepsAreShortAndChangeTheFloor) {
  const Venue v = MakeRectangleVenue();
  const WalkTruth t = SimulateWalk(
      v,
      Walk(3, Placement::kStaticHand, Direction::kCounterClockwise, 1, true));
  ASSERT_GT(t.stairs_start_us, 0);
  ASSERT_GT(t.stairs_end_us, t.stairs_start_us);
  int stairs_steps = 0;
  double horizontal = 0;
  for (const StepEvent& s : t.steps) {
    if (!s.on_stairs) continue;
    ++stairs_steps;
    horizontal += s.length;
    EXPECT_NEAR(s.length, t.params.stairs_step_length_m,
                0.15 * t.params.stairs_step_length_m);
  }
  EXPECT_NEAR(horizontal, (v.stairs_bottom - v.stairs_top).norm(), 0.5);
  EXPECT_GT(stairs_steps, 10);
}

// The phone's specific force at rest is gravity: after the true calibration
// the raw readings have |a| = g; before it they do not.
TEST(SimSensorsTest, AccelerometerAtRestIsGravityAfterTheTrueCalibration) {
  const Venue v = MakeRectangleVenue();
  for (Placement p :
       {Placement::kStaticHand, Placement::kSwingingHand, Placement::kPocket}) {
    SCOPED_TRACE(PlacementName(p));
    const WalkTruth t = SimulateWalk(v, Walk(21, p, Direction::kClockwise));
    DeviceErrors d = RandomDevice(21, 0.3, 0.03);
    d.accel.bias =
        Eigen::Vector3d(0.25, -0.2, 0.3);  // Visible in every placement.
    d.accel.scale = Eigen::Vector3d(1.03, 0.97, 1.02);
    SensorOptions s;
    const SimRecording r = SimulateSensors(&v, t.samples, t.waypoints, d, s);
    double cal = 0, raw = 0;
    int n = 0;
    for (size_t i = 0; i < t.samples.size(); ++i) {
      if (t.samples[i].t_us >= t.walk_start_us) break;
      cal += d.accel.Apply(r.accel_raw[i].v).norm();
      raw += r.accel_raw[i].v.norm();
      ++n;
    }
    ASSERT_GT(n, 100);
    EXPECT_NEAR(cal / n, 9.80665, 0.01);
    EXPECT_GT(std::abs(raw / n - 9.80665), 0.05);
    // While walking the magnitude varies (steps), mean still about g.
    std::vector<double> mags;
    for (size_t i = 0; i < t.samples.size(); ++i) {
      if (t.samples[i].walking)
        mags.push_back(d.accel.Apply(r.accel_raw[i].v).norm());
    }
    const double mean =
        std::accumulate(mags.begin(), mags.end(), 0.0) / mags.size();
    double var = 0;
    for (double m : mags) var += (m - mean) * (m - mean);
    var /= mags.size();
    EXPECT_GT(std::sqrt(var), 0.5);
    // The swinging arm adds its centripetal acceleration (always towards
    // the shoulder), so its mean is above g (13.1 m/s^2 for this walker).
    EXPECT_NEAR(mean, 9.80665, p == Placement::kSwingingHand ? 4.0 : 1.0);
  }
}

// XINS "Step detection": toe and heel give "two close spikes" per step,
// except in a swinging hand. Counted on the noise-free magnitude: local
// maxima above g + 1 m/s^2 within 0.2 s after each heel strike.
TEST(SimSensorsTest, HandAndPocketShowToeHeelDoubleSpikesSwingDoesNot) {
  const Venue v = MakeRectangleVenue();
  std::map<Placement, double> spikes;
  for (Placement p :
       {Placement::kStaticHand, Placement::kSwingingHand, Placement::kPocket}) {
    const WalkTruth t = SimulateWalk(v, Walk(4, p, Direction::kClockwise, 2));
    std::vector<double> per_step;
    size_t i = 1;
    for (const StepEvent& st : t.steps) {
      int n = 0;
      for (; i + 1 < t.samples.size() && t.samples[i].t_us <= st.t_us + 200000;
           ++i) {
        if (t.samples[i].t_us < st.t_us) continue;
        const double a = t.samples[i - 1].specific_force.norm();
        const double b = t.samples[i].specific_force.norm();
        const double c = t.samples[i + 1].specific_force.norm();
        if (b > a && b >= c && b > 9.80665 + 1.0) ++n;
      }
      per_step.push_back(n);
    }
    spikes[p] = Median(per_step);
  }
  EXPECT_EQ(spikes[Placement::kStaticHand], 2);
  EXPECT_EQ(spikes[Placement::kPocket], 2);
  EXPECT_LE(spikes[Placement::kSwingingHand], 1);
}

// VEM's premise (XINS "Vibration Energy Model"): the horizontal acceleration
// energy is largest along the walking direction.
TEST(SimSensorsTest, HorizontalEnergyIsAlongTheWalkingDirection) {
  const Venue v = MakeRectangleVenue();
  for (Placement p :
       {Placement::kStaticHand, Placement::kSwingingHand, Placement::kPocket}) {
    SCOPED_TRACE(PlacementName(p));
    const WalkTruth t =
        SimulateWalk(v, Walk(6, p, Direction::kCounterClockwise, 2));
    double aa = 0, ab = 0, bb = 0;
    std::vector<double> errors;
    // Over each straight leg (heading constant), the principal axis of the
    // true horizontal acceleration (ENU) against the heading.
    for (size_t i = 0; i < t.samples.size(); ++i) {
      const MotionSample& s = t.samples[i];
      const Eigen::Vector3d a =
          s.phone_to_enu * s.specific_force - Eigen::Vector3d(0, 0, 9.80665);
      const bool straight =
          i >= 50 && s.walking &&
          std::abs(WrapPi(t.samples[i - 50].heading - s.heading)) < 1e-6;
      if (straight) {
        aa += a.x() * a.x();
        ab += a.x() * a.y();
        bb += a.y() * a.y();
      } else if (aa + bb > 0) {
        const double alpha = 0.5 * std::atan2(2 * ab, aa - bb);
        errors.push_back(
            std::abs(std::remainder(alpha - t.samples[i - 1].heading, kPi)));
        aa = ab = bb = 0;
      }
    }
    ASSERT_GE(errors.size(), 6u);
    EXPECT_LT(Median(errors), 10 * kPi / 180);
  }
}

TEST(SimSensorsTest, RotationVectorGyroMagnetometerAndBarometerAgreeWithTruth) {
  const Venue v = MakeRectangleVenue();
  const WalkTruth t = SimulateWalk(
      v, Walk(9, Placement::kSwingingHand, Direction::kClockwise, 1, true));
  const DeviceErrors d = RandomDevice(9);
  SensorOptions s;
  const SimRecording r = SimulateSensors(&v, t.samples, t.waypoints, d, s);
  ASSERT_EQ(r.rotation_vector.size(), t.samples.size());
  // Through the ILC writer and reader: x y z with w derived.
  absl::StatusOr<client::Trace> back = [&] {
    client::TraceReader reader;
    reader.Feed(client::FormatTrace(ToIlcTrace(r)));
    return reader.Finish();
  }();
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->rotation_vector.size(), t.samples.size());
  const double duration =
      1e-6 * (t.samples.back().t_us - t.samples.front().t_us);
  const double bound = 5 * s.rotation_vector_noise_rad +
                       3 * s.rotation_vector_yaw_drift_rad_per_s * duration;
  double worst = 0;
  for (size_t i = 0; i < t.samples.size(); ++i) {
    const client::TraceRotationVector& rv = back->rotation_vector[i];
    const Eigen::Quaterniond q(rv.w, rv.x, rv.y, rv.z);
    worst = std::max(worst, q.angularDistance(t.samples[i].phone_to_enu));
  }
  EXPECT_LT(worst, bound);
  EXPECT_GT(worst, 0.0);
  // Gyroscope: integrating (raw - bias) over 1 s follows the truth rotation.
  const int n = 50;
  for (size_t i0 = 200; i0 + n < t.samples.size(); i0 += 500) {
    Eigen::Quaterniond q = t.samples[i0].phone_to_enu;
    for (size_t i = i0; i < i0 + n; ++i) {
      const Eigen::Vector3d w = 0.5 * ((r.gyro_raw[i].v - d.gyro_bias) +
                                       (r.gyro_raw[i + 1].v - d.gyro_bias));
      const double dt = 1e-6 * (t.samples[i + 1].t_us - t.samples[i].t_us);
      if (w.norm() > 0)
        q = q * Eigen::Quaterniond(
                    Eigen::AngleAxisd(w.norm() * dt, w.normalized()));
    }
    EXPECT_LT(q.angularDistance(t.samples[i0 + n].phone_to_enu), 0.05) << i0;
  }
  // Magnetometer (hard iron removed, rotated into ENU) is Earth's field
  // plus a disturbance of at most mag_disturbance_ut per axis (and noise).
  const Eigen::Vector3d earth = EarthField(s);
  for (size_t i = 0; i < t.samples.size(); i += 25) {
    const Eigen::Vector3d enu =
        t.samples[i].phone_to_enu * (r.mag_raw[i].v - d.mag_hard_iron);
    EXPECT_LT((enu - earth).norm(),
              std::sqrt(3.0) * s.mag_disturbance_ut + 5 * d.mag_noise_sd)
        << i;
  }
  EXPECT_NEAR(earth.norm(), s.mag_total_ut, 1e-9);
  EXPECT_NEAR(std::asin(-earth.z() / earth.norm()) * 180 / kPi,
              s.mag_inclination_deg, 1e-9);
  // Barometer: the climb lowers the pressure by gradient * floor height.
  ASSERT_FALSE(r.pressure.empty());
  auto mean_pressure = [&](int64_t t0, int64_t t1) {
    double sum = 0;
    int k = 0;
    for (const SimPressure& p : r.pressure) {
      if (p.t_us >= t0 && p.t_us <= t1) {
        sum += p.hpa;
        ++k;
      }
    }
    return sum / k;
  };
  const double before =
      mean_pressure(t.stairs_start_us - 5000000, t.stairs_start_us);
  const double after =
      mean_pressure(t.stairs_end_us, t.stairs_end_us + 5000000);
  EXPECT_NEAR(before - after,
              s.pressure_gradient_hpa_per_m * v.options.floor_height_m, 0.05);
}

TEST(SimSensorsTest, WifiScansComeEveryTwoToFourSecondsAndWeakenWithDistance) {
  const Venue v = MakeRectangleVenue();
  const WalkTruth t = SimulateWalk(
      v, Walk(12, Placement::kStaticHand, Direction::kClockwise, 3));
  SensorOptions s;
  const SimRecording r =
      SimulateSensors(&v, t.samples, t.waypoints, RandomDevice(12), s);
  ASSERT_GT(r.wifi.size(), 10u);
  std::map<std::string, const AccessPoint*> by_bssid;
  for (const AccessPoint& a : v.aps) by_bssid[a.bssid] = &a;
  std::vector<double> d, rssi;
  for (size_t i = 0; i < r.wifi.size(); ++i) {
    if (i > 0) {
      const double gap = 1e-6 * (r.wifi[i].t_us - r.wifi[i - 1].t_us);
      EXPECT_GE(gap, s.wifi_min_interval_s - 0.001);
      EXPECT_LE(gap, s.wifi_max_interval_s + 0.001);
    }
    for (const SimWifiEntry& e : r.wifi[i].entries) {
      EXPECT_LE(e.last_seen_us, r.wifi[i].t_us);
      EXPECT_GE(e.rssi_dbm, s.rssi.sensitivity_dbm);
      ASSERT_TRUE(by_bssid.count(e.bssid));
      const AccessPoint& ap = *by_bssid[e.bssid];
      // Position when it was seen.
      const auto it = std::lower_bound(
          t.samples.begin(), t.samples.end(), e.last_seen_us,
          [](const MotionSample& m, int64_t x) { return m.t_us < x; });
      if (ap.floor != 0) continue;
      d.push_back(
          std::log10(std::max(1.0, (it->position.head<2>() - ap.xy).norm())));
      rssi.push_back(e.rssi_dbm);
    }
  }
  // Negative correlation between log distance and RSSI.
  const double md = std::accumulate(d.begin(), d.end(), 0.0) / d.size();
  const double mr =
      std::accumulate(rssi.begin(), rssi.end(), 0.0) / rssi.size();
  double cov = 0, vd = 0, vr = 0;
  for (size_t i = 0; i < d.size(); ++i) {
    cov += (d[i] - md) * (rssi[i] - mr);
    vd += (d[i] - md) * (d[i] - md);
    vr += (rssi[i] - mr) * (rssi[i] - mr);
  }
  EXPECT_LT(cov / std::sqrt(vd * vr), -0.5);
}

TEST(SimSensorsTest, IlcExportRoundTripsThroughTheWriter) {
  const Venue v = MakeRectangleVenue();
  const WalkTruth t = SimulateWalk(
      v, Walk(2, Placement::kPocket, Direction::kCounterClockwise, 1));
  const SimRecording r = SimulateSensors(&v, t.samples, t.waypoints,
                                         RandomDevice(2), SensorOptions());
  const client::Trace trace = ToIlcTrace(r);
  client::TraceReader reader;
  reader.Feed(client::FormatTrace(trace));
  absl::StatusOr<client::Trace> back = reader.Finish();
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->accelerometer_uncalibrated.size(), r.accel_raw.size());
  EXPECT_EQ(back->wifi.size(), r.wifi.size());
  EXPECT_EQ(back->waypoints.size(), t.waypoints.size());
  EXPECT_EQ(back->pressure.size(), r.pressure.size());
  EXPECT_EQ(back->header.floor_name, "F1");
  EXPECT_EQ(back->header.site_id, v.options.site_id);
  EXPECT_EQ(back->skipped_lines, 0);
  for (size_t i = 0; i < r.accel_raw.size(); i += 97) {
    EXPECT_EQ(back->accelerometer_uncalibrated[i].v, r.accel_raw[i].v);
    EXPECT_EQ(back->accelerometer_uncalibrated[i].t_us(), r.accel_raw[i].t_us);
  }
  // Waypoints lie on the truth path: the first at the SW start.
  EXPECT_NEAR(back->waypoints.front().x, v.centre_sw.x(), 1e-9);
  EXPECT_NEAR(back->waypoints.front().y, v.centre_sw.y(), 1e-9);
  for (const client::TraceWaypoint& w : back->waypoints) {
    EXPECT_TRUE(v.IsWalkable(0, {w.x, w.y}));
  }
}

// Truth file: a header, one line per sample, one per step.
TEST(SimSensorsTest, TruthJsonlHasHeaderSamplesAndSteps) {
  const Venue v = MakeRectangleVenue();
  const WalkTruth t = SimulateWalk(
      v, Walk(13, Placement::kSwingingHand, Direction::kClockwise, 1));
  const DeviceErrors d = RandomDevice(13);
  const std::string text = WalkTruthJsonl(v, t, d, SensorOptions());
  std::vector<nlohmann::json> lines;
  size_t start = 0;
  while (start < text.size()) {
    const size_t nl = text.find('\n', start);
    lines.push_back(nlohmann::json::parse(text.substr(start, nl - start)));
    start = nl + 1;
  }
  ASSERT_EQ(lines.size(), 1 + t.samples.size() + t.steps.size());
  const nlohmann::json& h = lines[0];
  EXPECT_EQ(h["kind"], "header");
  EXPECT_EQ(h["placement"], "swing");
  EXPECT_EQ(h["direction"], "cw");
  EXPECT_EQ(h["num_steps"].get<size_t>(), t.steps.size());
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(h["accel_bias"][i].get<double>(), d.accel.bias[i]);
    EXPECT_EQ(h["accel_scale"][i].get<double>(), d.accel.scale[i]);
  }
  EXPECT_EQ(lines[1]["floor"], "F1");
  EXPECT_EQ(lines.back()["kind"], "step");
}

}  // namespace
}  // namespace xins::sim
