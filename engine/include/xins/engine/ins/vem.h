// The Vibration Energy Model (XINS "Vibration Energy Model", steps 1-4).
//
// Walkers swing their arm (or, holding the phone still, their body) along the
// walking direction; by the equipartition argument of the paper the swing
// energy is largest along that direction. With the horizontal absolute
// acceleration A = (a, b) (a east, b north; the paper's frame x east, y north):
//
//  1. A_high = HPF(A)                     (XINS VEM step 1; z dropped)
//  2. A_energy = A_high A_high^T = [a^2, ab; ab, b^2]      (VEM step 2)
//  3. A_lowenergy = LPF(A_energy)
//               = [LPF(a^2), LPF(ab); LPF(ab), LPF(b^2)]   (VEM step 3)
//  4. alpha maximises f(alpha) = LPF((a cos(alpha) + b sin(alpha))^2)
//     (VEM step 4). With p = LPF(a^2), r = LPF(b^2), q = LPF(ab),
//       f(alpha) = (p + r) / 2 + (p - r) / 2 cos(2 alpha) + q sin(2 alpha),
//     so the maximiser is the closed form
//       alpha = 1/2 atan2(2 q, p - r)      (mod 180 deg),
//     the angle of the major eigenvector of A_lowenergy, measured from east
//     towards north. (The paper's arctan + k 90 deg lists the four
//     stationary points; atan2 picks the two maxima directly.)
//
// Output. The two candidate walking directions, 180 degrees apart, as
// compass headings (clockwise from north): heading = 90 - alpha and
// 90 - alpha + 180, wrapped to [0, 360). VEM cannot tell forward from
// backward; fusion (particle filter) resolves it. The eigenvalues
//   lambda_{1,2} = (p + r) / 2 +- sqrt(((p - r) / 2)^2 + q^2)
// give the confidence measure linearity = (lambda1 - lambda2) /
// (lambda1 + lambda2) in [0, 1] (1: all swing along one line; 0: isotropic),
// and energy = p + r.
//
// Filters (per-sample, time-stamped, so jittery sample rates are fine):
//  - HPF: hpf_order cascaded first-order high-pass sections,
//      y_k = beta (y_{k-1} + x_k - x_{k-1}),  beta = RC / (RC + dt),
//      RC = 1 / (2 pi hpf_cutoff_hz).
//    Default 2 sections at 0.4 Hz: removes the DC left by tilt errors (g times
//    the tilt, e.g. 0.17 m/s^2 per degree) and slow drift, while passing arm
//    swing (stride frequency ~0.8-1 Hz, |H| ~0.8) and forward surges (step
//    frequency ~1.6-2.2 Hz, |H| ~0.96).
//  - LPF: lpf_order cascaded first-order low-pass sections,
//      y_k = y_{k-1} + (1 - exp(-dt / tau)) (x_k - y_{k-1}),
//    default 2 sections with tau = 0.6 s (about 1.2 s of memory: one or two
//    strides; a 90 degree turn settles in ~2-3 s). The energy products carry
//    ripple at twice the swing frequency, which a purely linear swing cancels
//    exactly in alpha (p, q, r all scale with the same sin^2).
//
// Non-finite input is ignored. Energy below min_energy gives valid = false
// (candidates 0 / 180, linearity 0), never NaN.
#ifndef XINS_ENGINE_INS_VEM_H_
#define XINS_ENGINE_INS_VEM_H_

#include <array>
#include <cstdint>
#include <string>

#include "Eigen/Core"

namespace xins::engine {

struct VemOptions {
  double hpf_cutoff_hz = 0.4;
  int hpf_order = 2;  // 1..4 cascaded sections.
  double lpf_time_constant_s = 0.6;
  int lpf_order = 2;         // 1..4 cascaded sections.
  double min_energy = 1e-4;  // (m/s^2)^2; below: no direction.
  double max_dt_s = 0.5;     // A longer step between samples resets.
  bool IsValid(std::string* why) const;
};

struct VemEstimate {
  bool valid = false;
  int64_t t_us = 0;
  double alpha_deg = 0.0;  // Paper's alpha: from east towards north, [0, 180).
  // Compass headings (deg clockwise from north, [0, 360)), exactly 180 apart;
  // heading_deg[0] is in [0, 180).
  std::array<double, 2> heading_deg = {0.0, 180.0};
  double energy = 0.0;     // p + r, (m/s^2)^2.
  double linearity = 0.0;  // (l1 - l2) / (l1 + l2), [0, 1].
  double lambda_major = 0.0;
  double lambda_minor = 0.0;
  // A_lowenergy entries: LPF(a^2), LPF(ab), LPF(b^2).
  double p = 0.0, q = 0.0, r = 0.0;
};

// Step 4 alone: the estimate for a given A_lowenergy (exposed for tests and
// for callers that filter differently).
VemEstimate VemFromEnergy(double p, double q, double r,
                          double min_energy = 1e-4);

class Vem {
 public:
  explicit Vem(const VemOptions& options = {});

  // One horizontal absolute acceleration sample: east, north (m/s^2).
  void Add(int64_t t_us, double east, double north);
  VemEstimate Estimate() const;
  // Samples since the last reset.
  int64_t num_samples() const { return num_samples_; }
  void Reset();

 private:
  static constexpr int kMaxOrder = 4;
  VemOptions options_;
  bool started_ = false;
  int64_t last_t_us_ = 0;
  int64_t num_samples_ = 0;
  // HPF state per section, per component (0 east, 1 north).
  std::array<std::array<double, 2>, kMaxOrder> hpf_x_prev_{};
  std::array<std::array<double, 2>, kMaxOrder> hpf_y_{};
  // LPF state per section for p, q, r.
  std::array<std::array<double, 3>, kMaxOrder> lpf_{};
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_VEM_H_
