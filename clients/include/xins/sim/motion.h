// The simulator's kinematic ground truth: a pedestrian walking the paper's
// rectangle routine with a phone in one of three placements, or a phone put
// down in random orientations (calibration recording). Pure and seeded: the
// same options give the same truth, bit for bit.
//
// Frames. ENU: x east, y north, z up, metres (the venue's local frame; z is
// height above floor 0). Body frame B: x forward (walking direction), y left,
// z up; heading psi is the angle of B's x axis from east, counter-clockwise
// (so psi = 0 walks east, pi/2 north). Phone frame: Android's (x right, y up
// the screen, z out of the screen). The truth orientation q rotates phone
// vectors into ENU, v_enu = q v_phone: exactly what Android's
// TYPE_ROTATION_VECTOR reports (SensorManager.getRotationMatrixFromVector
// gives R with v_world = R v_device, world = East-North-Up).
//
// Specific force. An accelerometer reads f = R^T (a - g_enu), with
// g_enu = (0, 0, -g): at rest the axis pointing up reads +g. The phone's
// acceleration a in ENU is the body's plus the phone's motion relative to
// the body (arm or thigh swing), the latter differentiated numerically
// (central differences, h = 1 ms) from the relative position. Angular
// velocity (phone frame) is likewise 2 log(q(t-h)^-1 q(t+h)) / (2h).
//
// Gait model, per step k (heel strikes at t_k, period T_k, phase
// u = (t - t_k) / T_k in [0, 1), stride phase Phi = k + u):
//  - forward (VEM's signal: XINS "Vibration Energy Model" -- the body swings
//    along the walking direction): a_f = -A_f sin(2 pi u) (braking after the
//    heel strike, push-off after mid-stance);
//  - vertical: a_v = A_v cos(2 pi u) plus impact spikes. XINS "Step
//    detection": "most people firstly settle the toe back on the ground and
//    then the heel, which will generate two spikes, but if the phone is held
//    in the hand of a swinging arm, the impact of the toe-heel back to the
//    ground is not evident." Static hand and pocket get two Gaussian spikes
//    (toe at u = 0, heel toe_heel_gap_s later); the swinging hand one wide,
//    weak spike, and a quarter of the vertical bounce (the arm damps it), so that
//    its magnitude shows one peak per step (the arm's centripetal
//    acceleration at the bottom of the swing), as in the paper's Fig. 5. The
//    spikes' mean over the step is removed, so the mean vertical acceleration
//    is zero;
//  - lateral sway at the stride frequency: a_l = A_l sin(pi Phi), plus the
//    centripetal v dpsi/dt in turns.
// Placements (phone relative to the body, in B):
//  - kStaticHand: screen up, in front of the chest, the top of the phone
//    along the walking direction plus yaw_offset, tilted up by hand_pitch
//    toward the face, small hand bob;
//  - kSwingingHand: the arm (shoulder 1.4 m high, arm_length) swings as a
//    pendulum theta = A_arm cos(pi Phi) in the sagittal plane; the phone, in
//    the hand with its screen facing outwards and its top pointing forward,
//    rotates with the arm;
//  - kPocket: front trouser pocket, phone upright (y up, screen forward),
//    0.2 m below the hip; the thigh swings theta = A_thigh cos(pi Phi + pi)
//    and the phone rotates with it.
// Amplitudes are matched to real walks: over the ILC 2.0 survey traces the
// smoothed magnitude's peak-to-peak per step (the step-length model's input,
// engine steps.h) has a median of 8.4 m/s^2, the simulated static hand 8.5,
// swinging hand 9.8, pocket 7.2 (xins-ins-eval on 4 laps-2 walks each).
// Walkers that shake half as hard as people do (4.2 m/s^2) make a
// step-length constant fitted to them 23% long on real walks.
// Position along the path advances linearly in time within each step (a
// step moves the body by its length), heading follows the path tangent
// smoothed over +-0.6 m of arc (a corner takes about two steps).
#ifndef XINS_SIM_MOTION_H_
#define XINS_SIM_MOTION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "xins/sim/venue.h"

namespace xins::sim {

enum class Placement { kStaticHand, kSwingingHand, kPocket };
enum class Direction { kClockwise, kCounterClockwise };

const char* PlacementName(Placement p);  // "hand", "swing", "pocket".
const char* DirectionName(Direction d);  // "cw", "ccw".
bool ParsePlacement(const std::string& s, Placement* p);
bool ParseDirection(const std::string& s, Direction* d);

// One instant of truth, at the sample rate.
struct MotionSample {
  int64_t t_us = 0;                                    // Unix microseconds.
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // ENU; z above floor 0.
  int floor = 0;       // Index into Venue::floors; switches mid-flight.
  double heading = 0;  // psi, rad (0 when not walking: the last heading).
  Eigen::Quaterniond phone_to_enu = Eigen::Quaterniond::Identity();  // w >= 0.
  Eigen::Vector3d specific_force =
      Eigen::Vector3d::Zero();  // Phone frame, m/s^2.
  Eigen::Vector3d angular_velocity =
      Eigen::Vector3d::Zero();  // Phone frame, rad/s.
  bool step = false;            // A heel strike happened in (t - dt, t].
  bool walking = false;         // Between the first and the last step.
  bool on_stairs = false;
  bool is_static = false;  // Phone at rest (static-set recordings).
};

struct StepEvent {
  int64_t t_us = 0;   // Heel strike.
  double length = 0;  // Horizontal distance this step covers, m.
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // Position at the strike.
  int floor = 0;
  bool on_stairs = false;
};

struct PathWaypoint {
  int64_t t_us = 0;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  int floor = 0;
};

// The per-walker parameters drawn from the seed (or forced by options).
struct WalkerParams {
  double step_length_m = 0.7;
  double cadence_hz = 1.8;      // Steps per second.
  double step_jitter = 0.03;    // Relative sd of step period and length.
  double yaw_offset_rad = 0.0;  // Static hand: phone yaw vs heading.
  double hand_pitch_rad = 0.4;
  double arm_amplitude_rad = 0.55;
  double thigh_amplitude_rad = 0.4;
  double arm_length_m = 0.6;
  double forward_amplitude = 1.2;   // A_f, m/s^2.
  double vertical_amplitude = 3.2;  // A_v, m/s^2.
  double lateral_amplitude = 0.35;  // A_l, m/s^2.
  double impact_amplitude = 8.0;    // Toe spike peak, m/s^2.
  double toe_heel_gap_s = 0.08;
  double stairs_step_length_m = 0.3;  // One tread per step.
};

struct WalkOptions {
  uint64_t seed = 1;
  Placement placement = Placement::kStaticHand;
  Direction direction = Direction::kClockwise;
  int laps = 2;
  // After the laps: cross to the annex, climb to the next floor, walk one
  // lap there (same direction) back to the stairs' exit.
  bool stairs = false;
  double step_length_m = 0.0;   // 0: drawn uniformly in [0.55, 0.75].
  double cadence_hz = 0.0;      // 0: drawn uniformly in [1.6, 2.1].
  double stand_before_s = 4.0;  // Standing still before the first step.
  double stand_after_s = 2.0;
  double sample_rate_hz = 50.0;
  int64_t start_unix_ms = 1577836800000;  // 2020-01-01T00:00:00Z.
  double waypoint_interval_s = 4.0;  // Waypoints at corners and at this rate.
  double gravity = 9.80665;
  bool IsValid(std::string* why) const;
};

struct WalkTruth {
  WalkOptions options;
  WalkerParams params;
  std::vector<MotionSample> samples;
  std::vector<StepEvent> steps;
  std::vector<PathWaypoint> waypoints;
  std::vector<Eigen::Vector3d> path;  // Vertices: (x, y, floor index).
  double path_length_m = 0.0;         // Horizontal.
  int64_t walk_start_us = 0, walk_end_us = 0;
  int64_t stairs_start_us = 0, stairs_end_us = 0;  // 0 without stairs.
};

// The walker: seeded params, the routine's path in `venue`, then the truth
// at options.sample_rate_hz. Requires options.IsValid.
WalkTruth SimulateWalk(const Venue& venue, const WalkOptions& options);

// The rectangle routine's corner sequence from the SW corner (the paper's
// start): clockwise SW NW NE SE SW, counterclockwise SW SE NE NW SW,
// repeated `laps` times.
std::vector<Eigen::Vector2d> LapCorners(const Venue& venue, Direction d,
                                        int laps);

// ---------------------------------------------------------------------------
// Calibration recording (XINS "Accelerometer Calibration": "there are myriad
// chances that a phone stays stationary"): the phone rests in num_sets random
// orientations (uniform on SO(3)) for hold_min_s..hold_max_s each, and is
// picked up, turned and put down in between (move_min_s..move_max_s: a
// smooth slerp of the orientation and a lift of up to 0.3 m, which the
// quasi-static detector must reject). num_sets = 1 with a long hold is a
// static recording for the Allan variance.
struct StaticSetOptions {
  uint64_t seed = 1;
  int num_sets = 12;
  double hold_min_s = 8.0, hold_max_s = 12.0;
  double move_min_s = 2.0, move_max_s = 4.0;
  double sample_rate_hz = 50.0;
  int64_t start_unix_ms = 1577836800000;
  double gravity = 9.80665;
  Eigen::Vector2d xy = Eigen::Vector2d(1.0, 1.0);  // Where the desk is.
  bool IsValid(std::string* why) const;
};

struct StaticSetTruth {
  StaticSetOptions options;
  std::vector<MotionSample> samples;
  // [start, end] of each rest, and its orientation.
  std::vector<std::pair<int64_t, int64_t>> rests;
  std::vector<Eigen::Quaterniond> orientations;
};

StaticSetTruth SimulateStaticSets(const StaticSetOptions& options);

}  // namespace xins::sim

#endif  // XINS_SIM_MOTION_H_
