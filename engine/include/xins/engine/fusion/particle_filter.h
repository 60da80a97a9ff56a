// The XINS particle filter (XINS "Fusion Using Particle Filters", eqs. (4)-(6),
// Algorithm 3, KLD-sampling).
//
// State of particle i: (x_i, y_i, floor_i, offset_i, scale_i).
//   - (x, y): meters in the floor frame (x east, y north); floor_i indexes the
//     venue's floors.
//   - offset_i: walking direction minus the attitude yaw (rad). The paper's
//     theta_t = theta_{t-1} + delta theta' (eq. 4) integrates heading changes;
//     we take the changes from the attitude yaw, so theta_t = yaw_t + offset_i
//     with offset_i a slow random walk. Carrying the offset per particle
//     (instead of theta) lets the filter learn how the phone is held relative
//     to the walking direction (0 for a phone held flat in front, anything for
//     a pocket) and carries VEM's 180-degree ambiguity: particles whose offset
//     points the wrong way walk into walls or away from the WiFi evidence and
//     die (the paper's Fig. 8).
//   - scale_i: the walker's step-length scale, refined by the filter because
//     the INS step-length model is only right up to a per-walker factor.
//   - The paper's landmark_i (the landmark the particle is in) is not stored:
//     GetLandmark (map/landmarks.h) derives it from the particle's position.
//
// Propagation per detected step (eqs. 4-6, with the compass convention of
// this codebase: heading h clockwise from north, so x += l sin h,
// y += l cos h; the paper's cos/sin are for an angle from the x axis):
//   offset_i += N(0, sigma_offset)        (eq. 4: the heading random walk)
//   l_i = l * scale_i * (1 + N(0, sigma_length_frac))
//   theta_i = yaw + offset_i + N(0, sigma_heading)
//   B = A + l_i (sin theta_i, cos theta_i)   (eqs. 5, 6)
// Correction (Algorithm 3): w_i *= p_wall * p_vem, where
//   p_wall = GetCrossPossibility(A, B) of the particle's floor plan (0 for a
//            solid wall: the particle dies; 0.5 through a table), and
//   p_vem  = exp(kappa (cos 2 (theta_i - alpha) - 1)), a von Mises factor on
//            the VEM walking axis alpha (mod 180 deg), when VEM is confident:
//            VEM is the second heading source, and it is axial, so it cannot
//            choose between theta and theta + 180 (the map and WiFi do).
// X signals (WiFi scans, iBeacons, GPS and peer fixes) multiply the weights by
// their likelihood at B (the paper's p_wifi = GetWiFiTransitPossibility).
//
// Resampling: KLD-sampling (Fox, "Adapting the sample size in particle filters
// through KLD-sampling", IJRR 2003): draw particles from the weighted set until
// n >= (k - 1) / (2 eps) * (1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z)^3,
// k = the number of histogram bins (bin_size_m x bin_size_m x bin_heading x
// floor) with support, clamped to [min_particles, max_particles]. A converged
// posterior needs few particles; a spread one (start-up, ambiguity) many.
// The draws are systematic (Kitagawa 1996; "Speed" below), made in chunks of
// (bound - count) until the count meets the bound of the bins seen so far.
//
// Lifecycle: Initialize from position hypotheses (WiFi), spread over the
// walkable area. Recovery re-seeds from the hypotheses the caller passes to
// Observe: the whole cloud when no particle can explain the observation, a
// fraction of it when the best particle trails the best hypothesis by more
// than recovery_margin. Those start at exp(-recovery_penalty) of the mean
// weight, exp(-recovery_penalty - recovery_floor_penalty) on another floor
// than the cloud's, so they take over on evidence, not on one scan. A step
// that every particle walks into a wall is undone (the pre-step particles
// stay).
//
// Speed. A step makes four passes over the
// structure of arrays: the 4 n normals (ziggurat, random.h, from four
// interleaved generators whose first attempts vectorise); the propagation,
// branch-free, with a polynomial SinCos and a rounding WrapPi (fast_trig.h)
// and the VEM weight from the same (sin, cos) and a polynomial Exp, compiled
// to vectorise (src/fusion/step_kernel.h); the walls, on one floor one call on
// its plan for the cloud (FloorPlan::CrossPossibilities: the clearance grid's
// test and the step's block for every step, four at a time with AVX2, then the
// wall lists of the steps not cleared); then the weights. A WiFi
// correction's weight update is vectorised the same way. Resampling is
// systematic (one uniform per chunk of draws, the chunk's evenly spaced
// points walked along the cumulative weights in one pass; lower variance than
// independent draws, and branch-light), KLD's bound met chunk by chunk, each
// chunk the bound less the count so far, with KLD's occupied bins in a stamped
// open-addressing set. The buffers that live within one call are per thread, so a filter's
// memory is its particles' (44 bytes each), trimmed after the cloud shrinks.
//
// Deterministic given the seed: one FilterRng (random.h), no global state.
#ifndef XINS_ENGINE_FUSION_PARTICLE_FILTER_H_
#define XINS_ENGINE_FUSION_PARTICLE_FILTER_H_

#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "xins/engine/fusion/random.h"
#include "xins/engine/map/floor_plan.h"
#include "xins/engine/state_io.h"
#include "xins/engine/x/x_signal.h"

namespace xins::engine {

// A Gaussian blob where the user may be (e.g. a WiFi fix), for initialisation
// and recovery.
struct PositionHypothesis {
  int floor = 0;
  Vec2 position = Vec2::Zero();
  double sigma_m = 5.0;  // 1-sigma radius of the blob; > 0.
  double weight = 1.0;   // relative; > 0.
  // The blob is a fix of a signal with a walk-correlated error (WiFi: a point where
  // position + bias lies, see ParticleFilterOptions::wifi_bias_sigma_m), not of the position.
  bool biased = false;
};

struct StepInput {
  int64_t t_us = 0;
  double length_m = 0.7;  // from the INS step-length model.
  double yaw_rad = 0.0;   // attitude yaw, clockwise from north.
  // VEM walking axis (rad, clockwise from north, mod pi) and its confidence
  // in [0, 1]; confidence 0 disables the VEM factor.
  double vem_axis_rad = 0.0;
  double vem_confidence = 0.0;
};

struct ParticleFilterOptions {
  // KLD-sampling's bounds on the particle count, and how many Initialize draws.
  int min_particles = 200;
  int max_particles = 5000;
  int initial_particles = 3000;
  // Fixed particle count instead of KLD-sampling (for ablations).
  bool fixed_count = false;
  // KLD-sampling: error bound eps and the upper (1 - delta) normal quantile z.
  double kld_epsilon = 0.05;
  double kld_z = 2.326;             // delta = 0.01
  double bin_size_m = 1.0;          // KLD histogram bin edge, meters
  double bin_heading_rad = 0.5236;  // 30 degrees
  // Resample when the effective sample size falls below this fraction.
  double resample_ess_fraction = 0.5;

  // Propagation noise.
  double sigma_length_frac = 0.10;    // per step, fraction of the step length
  double sigma_heading_rad = 0.10;    // per step
  double sigma_offset_rad = 0.02;     // per step, random walk of offset_i
  double sigma_scale = 0.005;         // per step, random walk of scale_i
  double initial_scale_sigma = 0.12;  // spread of scale_i at start
  // Bounds scale_i is clamped to after its random walk.
  double min_scale = 0.6;
  double max_scale = 1.5;
  // The phone-to-walking offset at start: a fraction `offset_prior_weight` of
  // the particles start at initial_offset_rad +- initial_offset_sigma_rad (a
  // phone held in front points where its user walks: offset 0), the rest
  // uniformly on the circle (any other placement). `offset_known` makes it 1.
  bool offset_known = false;
  double offset_prior_weight = 0.7;
  double initial_offset_rad = 0.0;
  double initial_offset_sigma_rad = 0.5;
  // VEM factor concentration (see file comment); 0 disables VEM.
  double vem_kappa = 2.0;
  // Observe re-seeds from the recovery hypotheses when the best particle's
  // log-likelihood trails the best hypothesis' by more than this (tempered nats).
  double recovery_margin = 3.0;
  // A re-seeded particle starts with exp(-recovery_penalty) times the mean
  // weight (the prior odds of "the walker is elsewhere"), so one scan that the
  // WiFi peak fits a little better than the cloud does not move the estimate
  // there: it has to fit better by this much more, or keep fitting better over
  // the next scans while the cloud's own particles fall behind (Thrun et al.'s
  // Mixture-MCL weighs such samples by the prior density at them for the same
  // reason). 0 weighs them like the cloud. Nats, >= 0; default 3 (docs/tuning.md).
  double recovery_penalty = 3.0;
  // A re-seed onto another floor than the cloud's most probable one starts
  // this much further down: the floor changes without a detected floor change
  // only when the cloud was on the wrong floor, and scans of one floor often
  // fit the floor above or below nearly as well (an atrium). Nats, >= 0; default 6
  // (docs/tuning.md).
  double recovery_floor_penalty = 6.0;
  // The estimate is the weighted mean of the particles on the most probable floor, unless
  // that floor has a plan and the mean lies where nobody can walk (in a wall, an obstacle or
  // outside the floor: the mean of a cloud split around a corner or an obstacle, such as a
  // cloud from the first scans in a corridor's corner, whose mean lies in the block the
  // corridor goes round). Then it is the local mode the mean-shift finds from that mean
  // (flat kernel of radius max(kModeMinRadiusM, kModeRadiusPerSpread * spread), at most
  // kModeIterations steps). Default on (docs/tuning.md).
  bool mode_if_mean_unwalkable = true;
  static constexpr double kModeMinRadiusM = 0.5;
  static constexpr double kModeRadiusPerSpread = 0.5;
  static constexpr int kModeIterations = 10;
  static constexpr double kModeToleranceM = 0.01;
  // WiFi's walk-correlated error. Along one walk the WiFi fixes err in much the same direction
  // (the heat maps' error is smooth in space, and one body and one phone shade the same APs),
  // so the scans are not independent evidence of the position: multiplying them as if they
  // were collapses the cloud onto the survey's error. Each particle therefore carries a bias
  // b_i (m, floor frame), and an X signal that declares a walk-correlated error
  // (XSignalLikelihood::CorrelatedAlongWalk, WiFi and iBeacons) is evaluated at x_i + b_i.
  // b_i is a Gauss-Markov process: stationary N(0, wifi_bias_sigma_m^2) per axis, correlation
  // exp(-dt / wifi_bias_time_s) (DiffuseBias). Steps and walls, which see the position alone,
  // tell the position from the bias. A biased hypothesis (WiFi fix c, sigma s) seeds x ~
  // N(c, s^2 + sigma_b^2), b | x ~ N((c - x) sigma_b^2 / (s^2 + sigma_b^2), s^2 sigma_b^2 /
  // (s^2 + sigma_b^2)); a position hypothesis draws b from its prior. 0 turns the bias off.
  double wifi_bias_sigma_m = 0.0;
  double wifi_bias_time_s = 30.0;  // > 0
  // Map constraints (walls) on or off (the pdr_wifi ablation turns them off).
  bool use_walls = true;
  // Weight floor for a particle that crosses a solid wall, instead of 0; 0
  // kills it (the paper). A tiny value keeps the filter alive on bad maps.
  double wall_crossing_floor = 0.0;

  bool IsValid(std::string* why) const;
};

// The filter's output at one time.
struct FilterEstimate {
  bool valid = false;
  int floor = 0;
  double floor_probability = 0.0;
  Vec2 position = Vec2::Zero();
  double heading_rad = 0.0;  // walking direction, clockwise from north
  // The RMS distance (m) of the particles on the chosen floor from the estimate: the square
  // root of the trace of their position covariance, and of the mode's offset from the mean
  // when the estimate is the mode (ParticleFilterOptions::mode_if_mean_unwalkable).
  double uncertainty_m = 0.0;
  int particles = 0;
  double mean_scale = 1.0;
};

// The cloud's weighted position mean and covariance (m, m^2), over all its particles.
struct CloudMoments {
  Vec2 mean = Vec2::Zero();
  Mat2 cov = Mat2::Zero();
};

// What the last Step did to the cloud's moments, for the smoother (smoother.h): the cloud after
// propagation and before the walls' weights (pred), and the covariance of the particles'
// positions before and after propagation (cross), both with the weights before the step.
struct StepMoments {
  bool valid = false;
  CloudMoments pred;
  Mat2 cross = Mat2::Zero();
};

class ParticleFilter {
 public:
  // `floors` must outlive the filter (the venue snapshot owns them).
  ParticleFilter(const std::vector<const FloorPlan*>& floors,
                 const ParticleFilterOptions& options, uint64_t seed);

  bool initialized() const { return !x_.empty(); }
  int size() const { return static_cast<int>(x_.size()); }
  const ParticleFilterOptions& options() const { return options_; }

  // Draws options.initial_particles particles from the hypotheses (mixture of
  // Gaussians, rejected until walkable; projected onto the walkable area
  // where sampling fails). Returns false if no hypothesis is usable.
  bool Initialize(const std::vector<PositionHypothesis>& hypotheses);

  // Propagation and correction for one detected step (Algorithm 3). If every
  // particle dies, the step is undone (particles keep their positions) and
  // `collapsed()` turns true until the next successful update.
  void Step(const StepInput& step);

  // Multiplies weights by exp(tempering * LogLikelihood) of an X signal (WiFi
  // scan, iBeacons, GPS or peer fix; x/x_signal.h). If the weights
  // collapse (the observation is far from every particle: all of them) or the
  // best particle trails the best hypothesis by more than recovery_margin (a
  // fraction `recovery_fraction`), and `recovery` is not empty, particles are
  // re-seeded from the hypotheses before weighting, at the penalised weights
  // of the file comment.
  // Returns whether particles were re-seeded.
  bool Observe(const XSignalLikelihood& observation, double tempering,
               const std::vector<PositionHypothesis>& recovery = {},
               double recovery_fraction = 0.3);

  // The turn constraint (fusion/turn_constraint.h): each particle for which
  // axes(floor, x, y, heading) returns corridor bearings (compass rad) has its
  // walking direction (heading: the last step's yaw + offset_i) moved onto the
  // nearest of them when that is within max_snap_rad, by changing offset_i (so
  // later steps keep it). Weights and positions are untouched. Returns how
  // many moved.
  using AxesAt =
      std::function<const std::vector<double>*(int floor, double x, double y, double heading)>;
  int SnapHeadings(const AxesAt& axes, double max_snap_rad);

  // Advances every particle's WiFi bias by dt_s seconds of its Gauss-Markov process
  // (wifi_bias_sigma_m above): b <- rho b + sqrt(1 - rho^2) sigma_b N(0, 1), rho =
  // exp(-dt_s / wifi_bias_time_s). No-op with the bias off or dt_s <= 0.
  void DiffuseBias(double dt_s);

  // Moves every particle `delta` floors (a detected floor change). Particles
  // whose new floor does not exist stay; positions are projected onto the new
  // floor's walkable area.
  void ChangeFloor(const std::vector<int>& floor_ordinals, int delta);

  // Weighted mean on the most probable floor, with its spread. Computed once
  // per change of the particles and then cached, so calls are cheap; the cache
  // makes concurrent calls on one filter unsafe (a session uses its filter on
  // one thread at a time).
  FilterEstimate Estimate() const;

  // The cloud's moments now (all floors), and those of the last Step (valid = false after a
  // Step that collapsed or did not run).
  CloudMoments Moments() const;
  const StepMoments& last_step_moments() const { return step_moments_; }

  // Effective sample size 1 / sum(w^2) of the normalised weights.
  double EffectiveSampleSize() const;

  bool collapsed() const { return collapsed_; }

  // The filter's state (state_io.h): every particle (x, y, offset, scale, weight, WiFi bias when
  // on, floor), the last step's yaw, collapsed(), and the random generator, so that a filter
  // loaded from it continues exactly like the saved one given the same later calls. Doubles are
  // stored as doubles: 44 bytes a particle, 60 with the bias. LoadState needs a filter built on
  // the same floors with the same options; it refuses (false, the reader says why, this filter
  // unchanged) a state that is truncated, has a particle on a floor this filter lacks, more
  // particles than max_particles, a non-finite value (or weights summing to 0), or the WiFi
  // bias on where this filter's options have it off (or the reverse). last_step_moments() is
  // invalid after a load.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);

  // Read-only views (tests, plots).
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& y() const { return y_; }
  const std::vector<double>& weights() const { return w_; }
  // Walking direction minus the last step's yaw, per particle (rad).
  const std::vector<double>& offsets() const { return offset_; }
  double last_yaw() const { return last_yaw_; }
  const std::vector<int>& floors() const { return floor_; }
  // Per-particle WiFi bias (m; all 0 with the bias off).
  const std::vector<double>& bias_x() const { return bx_; }
  const std::vector<double>& bias_y() const { return by_; }

 private:
  void Normalize();
  FilterEstimate ComputeEstimate() const;
  // The mean-shift local mode of the particles on `floor` from `from` (flat kernel).
  Vec2 LocalMode(int floor, Vec2 from, double radius_m) const;
  // The floor index holding the most weight, and that weight (if asked).
  int MostProbableFloor(double* probability) const;
  void MaybeResample();
  void MaybeResample(double ess);  // with the effective sample size already known
  void Resample();
  int KldTarget(int bins) const;
  // A hypothesis's fallback point: its centre projected onto the walkable area, computed for
  // the first draw that needs it and kept for the others of the same call (deterministic; a
  // blob mostly off the walkable area needs it for most of its thousands of draws, and the
  // projection gathers and sorts the walls around it).
  struct Projection {
    int8_t state = 0;  // 0 not computed, 1 found, -1 none
    Vec2 point = Vec2::Zero();
  };
  // projected: one per hypothesis of h, reused across the draws of one call.
  // Draws a particle's floor, position and bias from the mixture (biased blobs widened by the
  // bias prior, the bias then drawn given the position; see wifi_bias_sigma_m).
  bool SampleFromHypotheses(const std::vector<PositionHypothesis>& h,
                            double total_weight, std::vector<Projection>* projected,
                            int* floor, Vec2* p, Vec2* bias);
  bool UsesBias() const { return options_.wifi_bias_sigma_m > 0; }
  double Gaussian() { return rng_.Normal(); }
  double Uniform() { return rng_.Uniform(); }

  std::vector<const FloorPlan*> floors_;
  ParticleFilterOptions options_;
  FilterRng rng_;

  // Structure of arrays; w_ normalised to sum 1 after every update. The
  // working buffers of one call are per thread (particle_filter.cc, Scratch).
  std::vector<double> x_, y_, offset_, scale_, w_;
  std::vector<double> bx_, by_;  // WiFi bias; empty with the bias off
  std::vector<int> floor_;
  double last_yaw_ = 0.0;
  bool collapsed_ = false;
  StepMoments step_moments_;
  mutable bool estimate_cached_ = false;
  mutable FilterEstimate estimate_;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_FUSION_PARTICLE_FILTER_H_
