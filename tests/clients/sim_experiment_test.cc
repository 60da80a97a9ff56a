// The paper's rectangle experiment in simulation (client/sim_experiment.h) on
// the two hardest of the six runs, with bounds that fail if the swinging-hand
// step count or the filter regress (before the vertical step signal,
// swing-ccw was 3.4 m RMS; the six-run table is in the README).
#include "xins/client/sim_experiment.h"

#include <iostream>

#include "gtest/gtest.h"

namespace xins::client {
namespace {

TEST(SimExperimentTest, SwingAndPocketCounterclockwiseAgainstTruth) {
  auto venue = BuildSimExperimentVenue({});
  ASSERT_TRUE(venue.ok()) << venue.status();
  ASSERT_GT(venue->fingerprints, 100);
  for (sim::Placement p : {sim::Placement::kSwingingHand, sim::Placement::kPocket}) {
    SimRunOptions o;
    o.seed = 7;
    o.placement = p;
    o.direction = sim::Direction::kCounterClockwise;
    const SimRunResult r = RunSimExperiment(*venue, o);
    const char* name = sim::PlacementName(p);
    EXPECT_NEAR(r.ins.detected_steps, r.ins.truth_steps, 2) << name;
    ASSERT_GT(r.full.estimates_scored, 150) << name;
    EXPECT_LT(r.full.rms_m, 1.0) << name;
    EXPECT_LT(r.full_known_start.rms_m, 0.75) << name;
    EXPECT_LT(r.full.max_m, 3.5) << name;
    // The filter beats INS alone by far (the paper's Fig. 8).
    EXPECT_LT(2 * r.full.rms_m, r.ins_only.rms_m) << name;
    std::cout << "[ figures ] " << name << "-ccw seed 7: RMS full " << r.full.rms_m
              << " m, full from the start " << r.full_known_start.rms_m << " m, INS-only "
              << r.ins_only.rms_m << " m, steps " << r.ins.detected_steps << "/"
              << r.ins.truth_steps << "\n";
  }
}

}  // namespace
}  // namespace xins::client
