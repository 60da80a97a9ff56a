#include "xins/sim/motion.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "xins/engine/angles.h"

namespace xins::sim {
namespace {

using ::xins::engine::kPi;
constexpr double kDiffH = 1e-3;  // s, numerical differentiation step.


// C2 smooth step on [0, 1].
double Smoother(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * x * (x * (6 * x - 15) + 10);
}

Eigen::Matrix3d Rz(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}
Eigen::Matrix3d Ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d Rx(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
}

// Phone axes expressed in the body frame (columns: images of phone x, y, z).
Eigen::Matrix3d MountHand() {
  Eigen::Matrix3d m;
  m.col(0) = Eigen::Vector3d(0, -1, 0);  // x right.
  m.col(1) = Eigen::Vector3d(1, 0, 0);   // y forward.
  m.col(2) = Eigen::Vector3d(0, 0, 1);   // Screen up.
  return m;
}
Eigen::Matrix3d MountSwing() {
  Eigen::Matrix3d m;
  m.col(0) = Eigen::Vector3d(0, 0, -1);  // x down along the fingers.
  m.col(1) = Eigen::Vector3d(1, 0, 0);   // Top forward.
  m.col(2) = Eigen::Vector3d(0, -1, 0);  // Screen outwards (right hand).
  return m;
}
Eigen::Matrix3d MountPocket() {
  Eigen::Matrix3d m;
  m.col(0) = Eigen::Vector3d(0, 1, 0);  // x left.
  m.col(1) = Eigen::Vector3d(0, 0, 1);  // Top up.
  m.col(2) = Eigen::Vector3d(1, 0, 0);  // Screen forward.
  return m;
}

Eigen::Quaterniond Canonical(Eigen::Quaterniond q) {
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return q;
}

Eigen::Vector3d AngularVelocity(const Eigen::Quaterniond& q0,
                                const Eigen::Quaterniond& q1, double dt) {
  Eigen::Quaterniond dq = q0.conjugate() * q1;
  if (dq.w() < 0) dq.coeffs() = -dq.coeffs();
  const Eigen::AngleAxisd aa(dq);
  return aa.axis() * aa.angle() / dt;
}

struct Segment {
  Eigen::Vector2d a, b;
  int floor_a = 0, floor_b = 0;
  bool stairs = false;
  double s0 = 0, length = 0;
};

struct PathPoint {
  Eigen::Vector2d xy;
  double z = 0;
  int floor = 0;
  bool stairs = false;
};

class Path {
 public:
  void Add(const Eigen::Vector2d& b, int floor_b, bool stairs) {
    if (!have_start_) return;
    Segment s;
    s.a = last_;
    s.b = b;
    s.floor_a = last_floor_;
    s.floor_b = floor_b;
    s.stairs = stairs;
    s.s0 = total_;
    s.length = (b - last_).norm();
    if (s.length > 1e-9) {
      segs_.push_back(s);
      total_ += s.length;
    }
    last_ = b;
    last_floor_ = floor_b;
  }
  void Start(const Eigen::Vector2d& a, int floor) {
    last_ = a;
    last_floor_ = floor;
    have_start_ = true;
  }
  double total() const { return total_; }
  const std::vector<Segment>& segments() const { return segs_; }

  const Segment& SegmentAt(double s) const {
    auto it =
        std::upper_bound(segs_.begin(), segs_.end(), s,
                         [](double v, const Segment& g) { return v < g.s0; });
    if (it == segs_.begin()) return segs_.front();
    return *(it - 1);
  }

  PathPoint At(double s, double floor_height) const {
    s = std::clamp(s, 0.0, total_);
    const Segment& g = SegmentAt(s);
    const double u =
        g.length > 0 ? std::clamp((s - g.s0) / g.length, 0.0, 1.0) : 0.0;
    PathPoint p;
    p.xy = g.a + u * (g.b - g.a);
    const double za = g.floor_a * floor_height, zb = g.floor_b * floor_height;
    p.z = za + u * (zb - za);
    p.stairs = g.stairs;
    p.floor = g.stairs ? (u < 0.5 ? g.floor_a : g.floor_b) : g.floor_a;
    return p;
  }

  // Heading, C2-smooth: segment directions blended over +-delta of arc
  // about each vertex.
  double Heading(double s, double delta) const {
    double psi = std::atan2(segs_.front().b.y() - segs_.front().a.y(),
                            segs_.front().b.x() - segs_.front().a.x());
    for (size_t i = 1; i < segs_.size(); ++i) {
      const Eigen::Vector2d d0 = segs_[i - 1].b - segs_[i - 1].a;
      const Eigen::Vector2d d1 = segs_[i].b - segs_[i].a;
      const double turn =
          engine::WrapCentered(std::atan2(d1.y(), d1.x()) - std::atan2(d0.y(), d0.x()), 2 * kPi);
      const double half =
          std::min({delta, segs_[i - 1].length / 2, segs_[i].length / 2});
      psi += turn * Smoother((s - segs_[i].s0 + half) / (2 * half));
    }
    return psi;
  }

 private:
  std::vector<Segment> segs_;
  Eigen::Vector2d last_ = Eigen::Vector2d::Zero();
  int last_floor_ = 0;
  bool have_start_ = false;
  double total_ = 0.0;
};

struct Step {
  double t = 0;  // Heel strike, s since the walk's time origin.
  double period = 0;
  double s0 = 0, length = 0;
  bool stairs = false;
};

}  // namespace

const char* PlacementName(Placement p) {
  switch (p) {
    case Placement::kStaticHand:
      return "hand";
    case Placement::kSwingingHand:
      return "swing";
    case Placement::kPocket:
      return "pocket";
  }
  return "?";
}
const char* DirectionName(Direction d) {
  return d == Direction::kClockwise ? "cw" : "ccw";
}
bool ParsePlacement(const std::string& s, Placement* p) {
  if (s == "hand") {
    *p = Placement::kStaticHand;
  } else if (s == "swing") {
    *p = Placement::kSwingingHand;
  } else if (s == "pocket") {
    *p = Placement::kPocket;
  } else {
    return false;
  }
  return true;
}
bool ParseDirection(const std::string& s, Direction* d) {
  if (s == "cw") {
    *d = Direction::kClockwise;
  } else if (s == "ccw") {
    *d = Direction::kCounterClockwise;
  } else {
    return false;
  }
  return true;
}

bool WalkOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (laps < 0 || laps > 1000) return fail("laps must be in [0, 1000]");
  if (laps == 0 && !stairs)
    return fail("nothing to walk: laps = 0 without stairs");
  if (step_length_m != 0 && !(step_length_m >= 0.2 && step_length_m <= 1.5)) {
    return fail("step_length_m must be 0 (random) or in [0.2, 1.5]");
  }
  if (cadence_hz != 0 && !(cadence_hz >= 0.5 && cadence_hz <= 3.5)) {
    return fail("cadence_hz must be 0 (random) or in [0.5, 3.5]");
  }
  if (!(stand_before_s >= 0 && stand_after_s >= 0))
    return fail("stand times must be >= 0");
  if (!(sample_rate_hz >= 10 && sample_rate_hz <= 1000)) {
    return fail("sample_rate_hz must be in [10, 1000]");
  }
  if (!(waypoint_interval_s > 0))
    return fail("waypoint_interval_s must be > 0");
  if (!(gravity > 9 && gravity < 10.5))
    return fail("gravity must be in (9, 10.5)");
  return true;
}

bool StaticSetOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (num_sets < 1 || num_sets > 10000)
    return fail("num_sets must be in [1, 10000]");
  if (!(hold_min_s > 0 && hold_max_s >= hold_min_s)) {
    return fail("need 0 < hold_min_s <= hold_max_s");
  }
  if (!(move_min_s > 0 && move_max_s >= move_min_s)) {
    return fail("need 0 < move_min_s <= move_max_s");
  }
  if (!(sample_rate_hz >= 10 && sample_rate_hz <= 1000)) {
    return fail("sample_rate_hz must be in [10, 1000]");
  }
  if (!(gravity > 9 && gravity < 10.5))
    return fail("gravity must be in (9, 10.5)");
  return true;
}

std::vector<Eigen::Vector2d> LapCorners(const Venue& v, Direction d, int laps) {
  const std::vector<Eigen::Vector2d> cycle =
      d == Direction::kClockwise
          ? std::vector<Eigen::Vector2d>{v.centre_sw, v.centre_nw, v.centre_ne,
                                         v.centre_se}
          : std::vector<Eigen::Vector2d>{v.centre_sw, v.centre_se, v.centre_ne,
                                         v.centre_nw};
  std::vector<Eigen::Vector2d> out = {v.centre_sw};
  for (int l = 0; l < laps; ++l) {
    for (int i = 1; i <= 4; ++i) out.push_back(cycle[i % 4]);
  }
  return out;
}

namespace {

constexpr double kHeadingBlend = 0.6;  // m of arc a corner's heading is blended over.

// The walk's random streams: one generator, drawn from in the original fixed order.
struct WalkRandom {
  explicit WalkRandom(uint64_t seed) : rng(seed) {}
  double Range(double lo, double hi) { return lo + (hi - lo) * uni(rng); }
  double Gauss() { return gauss(rng); }

  std::mt19937_64 rng;
  std::uniform_real_distribution<double> uni{0.0, 1.0};
  std::normal_distribution<double> gauss{0.0, 1.0};
};

// Kinematic state at time t with the step index frozen at k (so that the
// numerical derivatives see smooth functions).
struct GaitState {
  double s, phi, psi, env;
  int k;  // -1 before the walk, steps.size() after it.
};

// Everything the sampler needs once the route and the steps are fixed.
struct WalkModel {
  const Path& path;
  const std::vector<Step>& steps;
  const WalkOptions& o;
  const WalkerParams& w;
  double t_walk0, t_walk1, t_end;
  int64_t t0_us;
  double floor_h;
  Eigen::Matrix3d mount;
  double hand_bob_phase;

  // Seconds since the walk's time origin to Unix microseconds.
  int64_t ToUs(double t) const {
    return t0_us + static_cast<int64_t>(std::llround(t * 1e6));
  }
  // The index of the step under way at t (-1 before, steps.size() after).
  int StepIndex(double t) const {
    if (steps.empty() || t < steps.front().t) return -1;
    if (t >= t_walk1) return static_cast<int>(steps.size());
    auto it = std::upper_bound(steps.begin(), steps.end(), t,
                               [](double v, const Step& s) { return v < s.t; });
    return static_cast<int>(it - steps.begin()) - 1;
  }
  // The kinematic state at t with the step index frozen at k.
  GaitState StateAt(double t, int k) const {
    GaitState st;
    st.k = k;
    if (k < 0) {
      st.s = 0;
      st.phi = 0;
    } else if (k >= static_cast<int>(steps.size())) {
      st.s = path.total();
      st.phi = static_cast<double>(steps.size());
    } else {
      const Step& sp = steps[k];
      const double u = (t - sp.t) / sp.period;
      st.s = sp.s0 + sp.length * u;
      st.phi = k + u;
    }
    st.psi = path.total() > 0 ? path.Heading(st.s, kHeadingBlend) : 0.0;
    // Gait envelope: C2 ramps over the first and last 0.6 s of walking.
    st.env = Smoother((t - t_walk0) / 0.6) * Smoother((t_walk1 - t) / 0.6);
    return st;
  }
  void PhonePose(const GaitState& st, Eigen::Vector3d* rel, Eigen::Quaterniond* q) const;
  Eigen::Vector3d BodyAcceleration(double t, const GaitState& st) const;
};

// Phone position relative to the body's centre of mass (ENU, without the
// body's own translation) and orientation.
void WalkModel::PhonePose(const GaitState& st, Eigen::Vector3d* rel,
                          Eigen::Quaterniond* q) const {
  const Eigen::Matrix3d rz = Rz(st.psi);
  Eigen::Vector3d rb = Eigen::Vector3d::Zero();
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  switch (o.placement) {
    case Placement::kStaticHand: {
      const double bob =
          0.03 * st.env * std::sin(2 * kPi * st.phi + hand_bob_phase);
      rb = Eigen::Vector3d(
          0.3, -0.1, 0.25 + 0.005 * st.env * std::sin(2 * kPi * st.phi));
      r = Rz(st.psi + w.yaw_offset_rad) * mount * Rx(w.hand_pitch_rad + bob);
      break;
    }
    case Placement::kSwingingHand: {
      const double theta =
          -w.arm_amplitude_rad * st.env * std::cos(kPi * st.phi);
      const Eigen::Matrix3d arm = Ry(-theta);
      rb = Eigen::Vector3d(0, -0.2, 0.4) +
           arm * Eigen::Vector3d(0, 0, -w.arm_length_m);
      r = rz * arm * mount;
      break;
    }
    case Placement::kPocket: {
      const double theta =
          w.thigh_amplitude_rad * st.env * std::cos(kPi * st.phi);
      const Eigen::Matrix3d thigh = Ry(-theta);
      rb = Eigen::Vector3d(0, -0.1, -0.1) +
           thigh * Eigen::Vector3d(0, 0, -0.2);
      r = rz * thigh * mount;
      break;
    }
  }
  *rel = rz * rb;
  *q = Canonical(Eigen::Quaterniond(r));
}

// Body acceleration (ENU) from the gait model at t in state st (zero outside the steps).
Eigen::Vector3d WalkModel::BodyAcceleration(double t, const GaitState& st) const {
  const int k = st.k;
  Eigen::Vector3d a_body = Eigen::Vector3d::Zero();
  if (k >= 0 && k < static_cast<int>(steps.size())) {
    const Step& sp = steps[k];
    const double tau = t - sp.t;
    const double u = tau / sp.period;
    // The swinging arm damps the body's vertical bounce at the hand.
    const double stairs_gain =
        (sp.stairs ? 1.3 : 1.0) *
        (o.placement == Placement::kSwingingHand ? 0.25 : 1.0);
    const double af = -w.forward_amplitude * st.env * std::sin(2 * kPi * u);
    double av =
        w.vertical_amplitude * stairs_gain * st.env * std::cos(2 * kPi * u);
    auto spike = [](double x, double c, double sigma) {
      const double z = (x - c) / sigma;
      return std::exp(-0.5 * z * z);
    };
    const double kRoot2Pi = std::sqrt(2 * kPi);
    double area = 0;
    if (o.placement == Placement::kSwingingHand) {
      const double a = 0.075 * w.impact_amplitude, sig = 0.05;
      av += a * spike(tau, 0.12, sig);
      area = a * sig * kRoot2Pi;
    } else {
      const double a = w.impact_amplitude *
                       (o.placement == Placement::kPocket ? 1.2 : 1.0);
      const double sig = 0.015;
      av += a * spike(tau, 0.05, sig) +
            0.8 * a * spike(tau, 0.05 + w.toe_heel_gap_s, sig);
      area = 1.8 * a * sig * kRoot2Pi;
    }
    av -= area / sp.period;
    const double al = w.lateral_amplitude * st.env * std::sin(kPi * st.phi);
    // Centripetal in turns: v * dpsi/dt to the left.
    const double v = sp.length / sp.period;
    const double dpsi = (path.Heading(st.s + v * kDiffH, kHeadingBlend) -
                         path.Heading(st.s - v * kDiffH, kHeadingBlend)) /
                        (2 * kDiffH);
    const Eigen::Vector3d fwd(std::cos(st.psi), std::sin(st.psi), 0);
    const Eigen::Vector3d left(-std::sin(st.psi), std::cos(st.psi), 0);
    a_body = af * fwd + (al + v * dpsi) * left + Eigen::Vector3d(0, 0, av);
  }
  return a_body;
}

// Draws the per-walker parameters into *w, every value always (so forcing one
// option does not shift the others' random streams).
void DrawWalkerParams(const WalkOptions& o, WalkRandom* rnd, WalkerParams* w) {
  const double drawn_length = rnd->Range(0.55, 0.75);
  const double drawn_cadence = rnd->Range(1.6, 2.1);
  w->step_length_m = o.step_length_m > 0 ? o.step_length_m : drawn_length;
  w->cadence_hz = o.cadence_hz > 0 ? o.cadence_hz : drawn_cadence;
  w->yaw_offset_rad = rnd->Range(-0.25, 0.25);
  w->hand_pitch_rad = rnd->Range(0.25, 0.6);
  w->arm_amplitude_rad = rnd->Range(0.42, 0.7);
  w->thigh_amplitude_rad = rnd->Range(0.3, 0.45);
  w->arm_length_m = rnd->Range(0.55, 0.7);
  w->forward_amplitude = rnd->Range(1.0, 1.6);
  w->vertical_amplitude = rnd->Range(2.4, 4.0);
  w->lateral_amplitude = rnd->Range(0.25, 0.45);
  w->impact_amplitude = rnd->Range(6.0, 10.0);
  w->toe_heel_gap_s = rnd->Range(0.07, 0.1);
  w->stairs_step_length_m = rnd->Range(0.28, 0.32);
}

// The route: the laps, then (with stairs) the annex, the flight and a lap upstairs; its
// vertices go to truth->path.
Path BuildRoute(const Venue& venue, const WalkOptions& o, WalkTruth* truth) {
  Path path;
  const int f0 = 0;
  std::vector<Eigen::Vector2d> corners = LapCorners(venue, o.direction, o.laps);
  path.Start(corners.front(), f0);
  truth->path.push_back({corners.front().x(), corners.front().y(), 0.0});
  for (size_t i = 1; i < corners.size(); ++i) {
    path.Add(corners[i], f0, false);
    truth->path.push_back({corners[i].x(), corners[i].y(), 0.0});
  }
  const bool stairs = o.stairs && venue.floors.size() >= 2;
  if (stairs) {
    // On to the NE corner (index 2 of either cycle), the annex, the flight.
    const std::vector<Eigen::Vector2d> lead = LapCorners(venue, o.direction, 1);
    for (int i = 1; i <= 2; ++i) {
      path.Add(lead[i], f0, false);
      truth->path.push_back({lead[i].x(), lead[i].y(), 0.0});
    }
    path.Add(venue.stairs_bottom, f0, false);
    truth->path.push_back(
        {venue.stairs_bottom.x(), venue.stairs_bottom.y(), 0.0});
    path.Add(venue.stairs_top, f0 + 1, true);
    truth->path.push_back({venue.stairs_top.x(), venue.stairs_top.y(), 1.0});
    const Eigen::Vector2d exit(venue.centre_ne.x(), venue.stairs_top.y());
    std::vector<Eigen::Vector2d> lap2 = {exit};
    if (o.direction == Direction::kClockwise) {
      lap2.insert(lap2.end(), {venue.centre_se, venue.centre_sw,
                               venue.centre_nw, venue.centre_ne, exit});
    } else {
      lap2.insert(lap2.end(), {venue.centre_ne, venue.centre_nw,
                               venue.centre_sw, venue.centre_se, exit});
    }
    for (const auto& p : lap2) {
      path.Add(p, f0 + 1, false);
      truth->path.push_back({p.x(), p.y(), 1.0});
    }
  }
  return path;
}

// Plans the steps along the whole path from t_walk0, drawing each step's length and period.
std::vector<Step> PlanSteps(const Path& path, const WalkerParams& w, double t_walk0,
                            WalkRandom* rnd) {
  std::vector<Step> steps;
  double s = 0, t = t_walk0;
  while (s < path.total() - 1e-9) {
    const bool on_stairs =
        path.SegmentAt(std::min(s + 0.05, path.total())).stairs;
    const double nominal =
        on_stairs ? w.stairs_step_length_m : w.step_length_m;
    double length =
        nominal * (1 + w.step_jitter * std::clamp(rnd->Gauss(), -3.0, 3.0));
    double period =
        (on_stairs ? 1.0 / (0.85 * w.cadence_hz) : 1.0 / w.cadence_hz) *
        (1 + w.step_jitter * std::clamp(rnd->Gauss(), -3.0, 3.0));
    const double remaining = path.total() - s;
    if (remaining - length < 0.3 * nominal) length = remaining;
    steps.push_back({t, period, s, length, on_stairs});
    s += length;
    t += period;
  }
  return steps;
}

// Records the walk's and the stairs' times and one StepEvent per step into *truth.
void RecordSteps(const WalkModel& wm, WalkTruth* truth) {
  truth->walk_start_us = wm.ToUs(wm.t_walk0);
  truth->walk_end_us = wm.ToUs(wm.t_walk1);
  for (const Step& st : wm.steps) {
    StepEvent e;
    e.t_us = wm.ToUs(st.t);
    e.length = st.length;
    const PathPoint p = wm.path.At(st.s0, wm.floor_h);
    e.xy = p.xy;
    e.floor = p.floor;
    e.on_stairs = st.stairs;
    truth->steps.push_back(e);
    if (st.stairs && truth->stairs_start_us == 0) truth->stairs_start_us = e.t_us;
    if (st.stairs) truth->stairs_end_us = wm.ToUs(st.t + st.period);
  }
}

// Samples the truth at the sample rate from time 0 to t_end into truth->samples.
void SampleWalk(const WalkModel& wm, WalkTruth* truth) {
  const std::vector<Step>& steps = wm.steps;
  const double dt = 1.0 / wm.o.sample_rate_hz;
  const int n = static_cast<int>(std::floor(wm.t_end / dt)) + 1;
  truth->samples.reserve(n);
  size_t next_step = 0;
  for (int i = 0; i < n; ++i) {
    const double t = i * dt;
    const int k = wm.StepIndex(t);
    const GaitState st = wm.StateAt(t, k);
    MotionSample m;
    m.t_us = wm.ToUs(t);
    const PathPoint pp = wm.path.At(st.s, wm.floor_h);
    m.position = Eigen::Vector3d(pp.xy.x(), pp.xy.y(), pp.z);
    m.floor = pp.floor;
    m.heading = engine::WrapCentered(st.psi, 2 * kPi);
    m.on_stairs =
        k >= 0 && k < static_cast<int>(steps.size()) && steps[k].stairs;
    m.walking = t >= wm.t_walk0 && t < wm.t_walk1;
    while (next_step < steps.size() && steps[next_step].t <= t) {
      // A strike in (t - dt, t].
      if (steps[next_step].t > t - dt) m.step = true;
      ++next_step;
    }

    const Eigen::Vector3d a_body = wm.BodyAcceleration(t, st);
    // Phone relative motion, by central differences with k frozen.
    Eigen::Vector3d rel_m, rel_0, rel_p;
    Eigen::Quaterniond q_m, q_0, q_p;
    wm.PhonePose(wm.StateAt(t - kDiffH, k), &rel_m, &q_m);
    wm.PhonePose(st, &rel_0, &q_0);
    wm.PhonePose(wm.StateAt(t + kDiffH, k), &rel_p, &q_p);
    const Eigen::Vector3d a_rel =
        (rel_p - 2 * rel_0 + rel_m) / (kDiffH * kDiffH);
    const Eigen::Vector3d a = a_body + a_rel;
    m.phone_to_enu = q_0;
    m.specific_force = q_0.conjugate() * (a + Eigen::Vector3d(0, 0, wm.o.gravity));
    m.angular_velocity = AngularVelocity(q_m, q_p, 2 * kDiffH);
    truth->samples.push_back(m);
  }
}

// Waypoints: the start, every corner passed, every waypoint_interval_s, the end.
void AddWaypoints(const WalkModel& wm, WalkTruth* truth) {
  auto time_at_s = [&](double s) {
    for (const Step& sp : wm.steps) {
      if (s <= sp.s0 + sp.length + 1e-9) {
        return sp.t + sp.period * std::clamp((s - sp.s0) / sp.length, 0.0, 1.0);
      }
    }
    return wm.t_walk1;
  };
  std::vector<std::pair<double, double>> marks;  // (t, s).
  marks.push_back({0.0, 0.0});
  for (const Segment& g : wm.path.segments())
    marks.push_back({time_at_s(g.s0), g.s0});
  marks.push_back({wm.t_walk1, wm.path.total()});
  for (double t = wm.t_walk0 + wm.o.waypoint_interval_s; t < wm.t_walk1;
       t += wm.o.waypoint_interval_s) {
    const int k = wm.StepIndex(t);
    marks.push_back({t, wm.StateAt(t, k).s});
  }
  marks.push_back({wm.t_end, wm.path.total()});
  std::sort(marks.begin(), marks.end());
  double last_t = -1;
  for (const auto& [t, s] : marks) {
    if (t - last_t < 0.5) continue;  // No near-duplicates.
    last_t = t;
    const PathPoint p = wm.path.At(s, wm.floor_h);
    truth->waypoints.push_back({wm.ToUs(t), p.xy, p.floor});
  }
}

}  // namespace

WalkTruth SimulateWalk(const Venue& venue, const WalkOptions& o) {
  WalkTruth truth;
  truth.options = o;
  WalkRandom rnd(o.seed);
  DrawWalkerParams(o, &rnd, &truth.params);
  const Path path = BuildRoute(venue, o, &truth);
  truth.path_length_m = path.total();
  const double t_walk0 = o.stand_before_s;
  const std::vector<Step> steps = PlanSteps(path, truth.params, t_walk0, &rnd);
  const double t_walk1 =
      steps.empty() ? t_walk0 : steps.back().t + steps.back().period;
  const Eigen::Matrix3d mount =
      o.placement == Placement::kStaticHand     ? MountHand()
      : o.placement == Placement::kSwingingHand ? MountSwing()
                                                : MountPocket();
  const double hand_bob_phase = rnd.Range(0, 2 * kPi);
  const WalkModel wm{path,
                     steps,
                     o,
                     truth.params,
                     t_walk0,
                     t_walk1,
                     t_walk1 + o.stand_after_s,
                     o.start_unix_ms * 1000,
                     venue.options.floor_height_m,
                     mount,
                     hand_bob_phase};
  RecordSteps(wm, &truth);
  SampleWalk(wm, &truth);
  AddWaypoints(wm, &truth);
  return truth;
}

StaticSetTruth SimulateStaticSets(const StaticSetOptions& o) {
  StaticSetTruth truth;
  truth.options = o;
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  auto range = [&](double lo, double hi) { return lo + (hi - lo) * uni(rng); };
  auto random_rotation = [&]() {
    // Shoemake's uniform random rotation.
    const double u1 = uni(rng), u2 = uni(rng), u3 = uni(rng);
    const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
    return Canonical(Eigen::Quaterniond(
        b * std::cos(2 * kPi * u3), a * std::sin(2 * kPi * u2),
        a * std::cos(2 * kPi * u2), b * std::sin(2 * kPi * u3)));
  };

  struct Phase {
    double t0, t1;
    bool rest;
    int index;  // Rest index, or the rest this move leaves.
    double lift = 0, wobble_phase = 0;
  };
  std::vector<Phase> phases;
  double t = 0;
  for (int i = 0; i < o.num_sets; ++i) {
    truth.orientations.push_back(random_rotation());
    const double hold = range(o.hold_min_s, o.hold_max_s);
    phases.push_back({t, t + hold, true, i});
    t += hold;
    if (i + 1 < o.num_sets) {
      const double move = range(o.move_min_s, o.move_max_s);
      Phase p{t, t + move, false, i};
      p.lift = range(0.1, 0.3);
      p.wobble_phase = range(0, 2 * kPi);
      phases.push_back(p);
      t += move;
    }
  }
  const double t_end = t;
  const int64_t t0_us = o.start_unix_ms * 1000;
  auto to_us = [&](double x) {
    return t0_us + static_cast<int64_t>(std::llround(x * 1e6));
  };
  for (const Phase& p : phases) {
    if (p.rest) truth.rests.push_back({to_us(p.t0), to_us(p.t1)});
  }

  auto pose = [&](const Phase& p, double x, Eigen::Vector3d* pos,
                  Eigen::Quaterniond* q) {
    *pos = Eigen::Vector3d(o.xy.x(), o.xy.y(), 0.75);
    if (p.rest) {
      *q = truth.orientations[p.index];
      return;
    }
    const double u = std::clamp((x - p.t0) / (p.t1 - p.t0), 0.0, 1.0);
    *q = Canonical(truth.orientations[p.index].slerp(
        Smoother(u), truth.orientations[p.index + 1]));
    const double bump = std::sin(kPi * u);
    *pos +=
        Eigen::Vector3d(0.05 * bump * std::sin(6 * kPi * u + p.wobble_phase), 0,
                        p.lift * bump * bump);
  };

  const double dt = 1.0 / o.sample_rate_hz;
  const int n = static_cast<int>(std::floor(t_end / dt + 1e-9));
  size_t pi = 0;
  truth.samples.reserve(n);
  for (int i = 0; i < n; ++i) {
    const double x = i * dt;
    while (pi + 1 < phases.size() && x >= phases[pi].t1) ++pi;
    const Phase& p = phases[pi];
    MotionSample m;
    m.t_us = to_us(x);
    Eigen::Vector3d pm, p0, pp;
    Eigen::Quaterniond qm, q0, qp;
    pose(p, x - kDiffH, &pm, &qm);
    pose(p, x, &p0, &q0);
    pose(p, x + kDiffH, &pp, &qp);
    const Eigen::Vector3d a =
        p.rest ? Eigen::Vector3d::Zero()
               : Eigen::Vector3d((pp - 2 * p0 + pm) / (kDiffH * kDiffH));
    m.position = p0;
    m.phone_to_enu = q0;
    m.specific_force = q0.conjugate() * (a + Eigen::Vector3d(0, 0, o.gravity));
    m.angular_velocity =
        p.rest ? Eigen::Vector3d::Zero() : AngularVelocity(qm, qp, 2 * kDiffH);
    m.is_static = p.rest;
    truth.samples.push_back(m);
  }
  return truth;
}

}  // namespace xins::sim
