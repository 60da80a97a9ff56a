#include "xins/engine/ins/vem.h"

#include <cmath>

#include "xins/engine/angles.h"
#include "xins/engine/ins/attitude.h"

namespace xins::engine {
namespace {

constexpr double kRadToDeg = 180.0 / kPi;


}  // namespace

bool VemOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (!(hpf_cutoff_hz > 0.0) || !std::isfinite(hpf_cutoff_hz)) {
    return fail("hpf_cutoff_hz must be finite and > 0");
  }
  if (hpf_order < 1 || hpf_order > 4) return fail("hpf_order must be 1..4");
  if (!(lpf_time_constant_s > 0.0) || !std::isfinite(lpf_time_constant_s)) {
    return fail("lpf_time_constant_s must be finite and > 0");
  }
  if (lpf_order < 1 || lpf_order > 4) return fail("lpf_order must be 1..4");
  if (!(min_energy >= 0.0)) return fail("min_energy must be >= 0");
  if (!(max_dt_s > 0.0)) return fail("max_dt_s must be > 0");
  return true;
}

VemEstimate VemFromEnergy(double p, double q, double r, double min_energy) {
  VemEstimate e;
  if (!std::isfinite(p) || !std::isfinite(q) || !std::isfinite(r)) return e;
  e.p = p;
  e.q = q;
  e.r = r;
  e.energy = p + r;
  const double half_diff = 0.5 * (p - r);
  const double radius = std::hypot(half_diff, q);
  e.lambda_major = 0.5 * (p + r) + radius;
  e.lambda_minor = 0.5 * (p + r) - radius;
  if (!(e.energy > min_energy) || !(e.energy > 0.0)) return e;
  e.valid = true;
  e.linearity = std::fmin(1.0, std::fmax(0.0, 2.0 * radius / e.energy));
  // XINS VEM step 4: alpha = 1/2 atan2(2 LPF(ab), LPF(a^2) - LPF(b^2)).
  double alpha = 0.5 * std::atan2(2.0 * q, p - r) * kRadToDeg;
  if (alpha < 0.0) alpha += 180.0;
  if (alpha >= 180.0) alpha -= 180.0;
  e.alpha_deg = alpha;
  // Direction (cos alpha, sin alpha) in (east, north) has compass heading
  // 90 - alpha.
  double h0 = WrapDeg360(90.0 - alpha);
  if (h0 >= 180.0) h0 -= 180.0;
  e.heading_deg = {h0, h0 + 180.0};
  return e;
}

Vem::Vem(const VemOptions& options) : options_(options) {}

void Vem::Reset() {
  started_ = false;
  num_samples_ = 0;
  hpf_x_prev_ = {};
  hpf_y_ = {};
  lpf_ = {};
}

void Vem::Add(int64_t t_us, double east, double north) {
  if (!std::isfinite(east) || !std::isfinite(north)) return;
  const double dt =
      started_ ? 1e-6 * static_cast<double>(t_us - last_t_us_) : 0.0;
  if (started_ && (dt < 0.0 || dt > options_.max_dt_s)) Reset();
  if (!started_) {
    // Start at rest: the HPF input history is the first sample, output 0.
    for (int s = 0; s < options_.hpf_order; ++s) {
      hpf_x_prev_[s] = {s == 0 ? east : 0.0, s == 0 ? north : 0.0};
      hpf_y_[s] = {0.0, 0.0};
    }
    lpf_ = {};
    started_ = true;
    last_t_us_ = t_us;
    num_samples_ = 1;
    return;
  }
  last_t_us_ = t_us;
  ++num_samples_;
  // Step 1: high-pass the horizontal components.
  const double rc = 1.0 / (2.0 * kPi * options_.hpf_cutoff_hz);
  const double beta = rc / (rc + dt);
  double x[2] = {east, north};
  for (int s = 0; s < options_.hpf_order; ++s) {
    for (int c = 0; c < 2; ++c) {
      const double y = beta * (hpf_y_[s][c] + x[c] - hpf_x_prev_[s][c]);
      hpf_x_prev_[s][c] = x[c];
      hpf_y_[s][c] = y;
      x[c] = y;
    }
  }
  // Step 2: the energy matrix entries a^2, ab, b^2.
  double v[3] = {x[0] * x[0], x[0] * x[1], x[1] * x[1]};
  // Step 3: low-pass them (linear, so entry by entry).
  const double k = 1.0 - std::exp(-dt / options_.lpf_time_constant_s);
  for (int s = 0; s < options_.lpf_order; ++s) {
    for (int c = 0; c < 3; ++c) {
      lpf_[s][c] += k * (v[c] - lpf_[s][c]);
      v[c] = lpf_[s][c];
    }
  }
}

VemEstimate Vem::Estimate() const {
  const auto& out = lpf_[options_.lpf_order - 1];
  VemEstimate e = VemFromEnergy(out[0], out[1], out[2], options_.min_energy);
  e.t_us = last_t_us_;
  if (!started_ || num_samples_ < 2) e.valid = false;
  return e;
}

}  // namespace xins::engine
