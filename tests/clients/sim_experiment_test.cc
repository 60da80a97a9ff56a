// The paper's rectangle experiment in simulation (client/sim_experiment.h) on
// the two hardest of the six runs, with bounds that fail if the swinging-hand
// step count or the filter regress (before the vertical step signal,
// swing-ccw was 3.4 m RMS; the six-run table is in docs/results.md).
#include "xins/client/sim_experiment.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <vector>

#include "gtest/gtest.h"
#include "xins/mapstore/snapshot.h"
#include "xins/sim/venue.h"

namespace xins::client {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The simulator's GeoJSON through the map store's importer: the block is a wall, the stairs
// annex a walkable stairs landmark joining the floors, and the corridor's corners aisle
// junctions with their two corridors.
TEST(SimExperimentTest, TheVenueImportsWithItsLandmarks) {
  auto venue = BuildSimExperimentVenue({});
  ASSERT_TRUE(venue.ok()) << venue.status();
  const sim::Venue& sv = venue->sim;
  ASSERT_EQ(venue->engine->floors().size(), sv.floors.size());
  for (const engine::Floor& floor : venue->engine->floors()) {
    SCOPED_TRACE(floor.name);
    EXPECT_TRUE(floor.plan.IsWalkable(sv.stairs_bottom));
    EXPECT_TRUE(floor.plan.IsWalkable(sv.stairs_top));
    EXPECT_FALSE(floor.plan.IsWalkable((sv.block_min + sv.block_max) / 2));
    const int stairs = floor.landmarks.FindAt(sv.stairs_bottom);
    ASSERT_GE(stairs, 0);
    EXPECT_EQ(floor.landmarks.landmarks()[stairs].kind, engine::LandmarkKind::kStairs);
    EXPECT_EQ(floor.landmarks.landmarks()[stairs].connects_floors.size(), 1u);
    // The north-east corner opens into the annex too (one wide branch south and south-east).
    for (const Eigen::Vector2d& corner : {sv.centre_sw, sv.centre_se, sv.centre_nw}) {
      const int i = floor.landmarks.FindAt(corner);
      ASSERT_GE(i, 0);
      const engine::Landmark& l = floor.landmarks.landmarks()[i];
      EXPECT_EQ(l.kind, engine::LandmarkKind::kAisleJunction);
      // The two corridors, along the walls.
      ASSERT_EQ(l.axes_rad.size(), 2u) << l.id;
      for (double a : l.axes_rad) {
        EXPECT_NEAR(std::remainder(a, kPi / 2), 0.0, 0.01) << l.id << " " << a;
      }
    }
  }
}

// An aisle junction declared through the admin API (a landmark record, not a GeoJSON feature)
// gets its corridors too: here a square on the west corridor, which runs north-south.
TEST(SimExperimentTest, AJunctionDeclaredThroughTheAdminApiGetsItsCorridors) {
  const sim::Venue sv = sim::MakeRectangleVenue();
  mapstore::MapContent version;
  version.venue_id = sv.options.site_id;
  version.version = 1;
  mapstore::FloorRecord floor;
  floor.venue_id = version.venue_id;
  floor.name = sv.floors[0].name;
  floor.geojson = sim::FloorGeoJson(sv, 0);
  floor.width_m = sv.width_m;
  floor.height_m = sv.height_m;
  version.floors.push_back(floor);
  const Eigen::Vector2d centre((sv.centre_sw + sv.centre_nw) / 2);
  std::string ring;
  for (const Eigen::Vector2d& d : {Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, -1),
                                   Eigen::Vector2d(1, 1), Eigen::Vector2d(-1, 1),
                                   Eigen::Vector2d(-1, -1)}) {
    const Eigen::Vector2d ll = sv.ToLonLat(centre + d);
    ring += std::string(ring.empty() ? "" : ",") + "[" + std::to_string(ll.x()) + "," +
            std::to_string(ll.y()) + "]";
  }
  mapstore::LandmarkRecord junction;
  junction.venue_id = version.venue_id;
  junction.id = "west-corridor";
  junction.floor = floor.name;
  junction.kind = static_cast<int>(engine::LandmarkKind::kAisleJunction);
  junction.geojson = "{\"type\":\"Polygon\",\"coordinates\":[[" + ring + "]]}";
  version.landmarks.push_back(junction);
  auto venue = mapstore::BuildVenue(version, mapstore::SnapshotOptions());
  ASSERT_TRUE(venue.ok()) << venue.status();
  const engine::LandmarkIndex& index = (*venue)->floors()[0].landmarks;
  const int i = index.FindById("west-corridor");
  ASSERT_GE(i, 0);
  const std::vector<double>& axes = index.landmarks()[i].axes_rad;
  ASSERT_EQ(axes.size(), 2u);
  EXPECT_NEAR(axes[0], 0.0, 0.01);  // north
  EXPECT_NEAR(axes[1], kPi, 0.01);  // south
}

// Over three filter seeds, the median must meet the bounds: one seed can diverge (clang's
// floating point sends pocket-ccw with filter seed 7 to 4.0 m RMS, the cloud holding the wrong
// side of the block until a recovery; gcc's gives 0.92 m), which a single seed would make a
// test of the compiler rather than of the filter. The RMS bound, 1.25 m, is above what the
// seeds give (gcc, filter seeds 1-9: pocket-ccw 0.87-1.03 m but 2.38 m for seed 3, swing-ccw
// 0.68-0.76 m; from the true start 0.59-0.73 and 0.52-0.58 m) and far below a regression such as swing-ccw before the
// vertical step signal (3.4 m). The walker's steps come out 9-14% short of the truth (the
// step-length constant is fitted on real walks, the walker's length is drawn on its own), which
// the filter's per-particle scale has to learn.
TEST(SimExperimentTest, SwingAndPocketCounterclockwiseAgainstTruth) {
  auto venue = BuildSimExperimentVenue({});
  ASSERT_TRUE(venue.ok()) << venue.status();
  ASSERT_GT(venue->fingerprints, 100);
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  for (sim::Placement p : {sim::Placement::kSwingingHand, sim::Placement::kPocket}) {
    const char* name = sim::PlacementName(p);
    std::vector<double> rms, max, ins, learnt;
    for (uint64_t filter_seed : {7, 8, 9}) {
      SimRunOptions o;
      o.seed = 7;
      o.filter_seed = filter_seed;
      o.placement = p;
      o.direction = sim::Direction::kCounterClockwise;
      const SimRunResult r = RunSimExperiment(*venue, o);
      EXPECT_NEAR(r.ins.detected_steps, r.ins.truth_steps, 2) << name;
      ASSERT_GT(r.full.estimates_scored, 150) << name;
      EXPECT_LT(r.full_known_start.rms_m, 0.85) << name << " filter seed " << filter_seed;
      // The walker's earlier session (the other direction, from WiFi) learnt its step-length
      // scale: the truth over the INS's lengths (1.10 swinging, 1.18 pocket, where the model's
      // is 1; learnt over filter seeds 7-9 by gcc's build 1.08-1.17, by clang's 1.09-1.18 but
      // 1.10 for pocket with seed 7), and from it the same walk tracks better from the start
      // (0.44 - 0.55 m against 0.50 - 0.71).
      const double true_scale = r.ins.truth_mean_step_m / r.ins.mean_step_length_m;
      learnt.push_back(r.earlier.walker_scale / true_scale);
      EXPECT_NEAR(learnt.back(), 1.0, 0.1) << name << " filter seed " << filter_seed;
      EXPECT_GT(r.earlier.walker_scale_steps, 100) << name;
      EXPECT_LT(r.returning_known_start.rms_m, 0.6) << name << " filter seed " << filter_seed;
      rms.push_back(r.full.rms_m);
      max.push_back(r.full.max_m);
      ins.push_back(r.ins_only.rms_m);
      std::cout << "[ figures ] " << name << "-ccw seed 7, filter seed " << filter_seed
                << ": RMS full " << r.full.rms_m << " m (max " << r.full.max_m
                << "), full from the start " << r.full_known_start.rms_m << " m, INS-only "
                << r.ins_only.rms_m << " m, returning walker from the start "
                << r.returning_known_start.rms_m << " m (scale " << r.earlier.walker_scale
                << " learnt, " << true_scale << " true), steps " << r.ins.detected_steps << "/"
                << r.ins.truth_steps << "\n";
    }
    EXPECT_LT(median(rms), 1.25) << name;
    EXPECT_LT(median(max), 3.5) << name;
    EXPECT_NEAR(median(learnt), 1.0, 0.04) << name;
    // The filter beats INS alone by far (the paper's Fig. 8).
    EXPECT_LT(2 * median(rms), median(ins)) << name;
  }
}

}  // namespace
}  // namespace xins::client
