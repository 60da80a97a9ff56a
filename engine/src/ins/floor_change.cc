#include "xins/engine/ins/floor_change.h"

#include <algorithm>
#include <cmath>

#include "xins/engine/angles.h"

namespace xins::engine {
namespace {


double Gain(double dt_s, double tau_s) {
  if (!(dt_s > 0.0)) return 0.0;
  return 1.0 - std::exp(-dt_s / tau_s);
}

bool Fail(std::string* why, const char* m) {
  if (why != nullptr) *why = m;
  return false;
}

bool Positive(double v) { return v > 0.0 && std::isfinite(v); }

}  // namespace

bool FloorChangeOptions::IsValid(std::string* why) const {
  if (!Positive(floor_height_m)) return Fail(why, "floor_height_m must be > 0");
  if (!Positive(min_floor_fraction)) {
    return Fail(why, "min_floor_fraction must be > 0");
  }
  for (double v :
       {height_time_constant_s, rate_time_constant_s, drift_time_constant_s,
        departure_band_m, start_threshold_m, settle_rate_mps, settle_time_s,
        max_change_duration_s, max_pressure_gap_s, history_period_s,
        pressure_preempt_s, energy_hpf_cutoff_hz, energy_time_constant_s,
        energy_baseline_time_constant_s, min_vertical_energy,
        energy_ratio_factor, min_energy_duration_s}) {
    if (!Positive(v))
      return Fail(why, "all durations and thresholds must be > 0");
  }
  if (!(min_baseline_time_s >= 0.0)) {
    return Fail(why, "min_baseline_time_s must be >= 0");
  }
  if (!(start_threshold_m > departure_band_m)) {
    return Fail(why, "start_threshold_m must exceed departure_band_m");
  }
  return true;
}

double PressureToRelativeHeight(double hpa, double reference_hpa) {
  if (!(hpa > 0.0) || !(reference_hpa > 0.0)) return 0.0;
  return 44330.8 * (1.0 - std::pow(hpa / reference_hpa, 0.190263));
}

FloorChangeDetector::FloorChangeDetector(const FloorChangeOptions& options)
    : options_(options) {
  const double n = std::ceil(options_.max_change_duration_s /
                             std::max(1e-3, options_.history_period_s));
  history_.resize(static_cast<size_t>(std::clamp(n, 16.0, 1e6)) + 16);
}

void FloorChangeDetector::Reset() {
  const FloorChangeOptions options = options_;
  *this = FloorChangeDetector(options);
}

void FloorChangeDetector::RestartBarometer(int64_t t_us, double hpa) {
  if (!have_pressure_) p0_ = hpa;
  const double h = PressureToRelativeHeight(hpa, p0_);
  have_pressure_ = true;
  h_f_ = h;
  h_ref_ = h;
  rate_ = 0.0;
  changing_ = false;
  settling_ = false;
  last_near_us_ = t_us;
  history_head_ = 0;
  history_size_ = 0;
  history_[0] = {t_us, h};
  history_head_ = 1;
  history_size_ = 1;
  last_history_us_ = t_us;
  last_p_us_ = t_us;
}

bool FloorChangeDetector::AddPressure(int64_t t_us, double hpa,
                                      FloorChangeEvent* event) {
  if (!std::isfinite(hpa) || !(hpa > 0.0)) return false;
  if (!have_pressure_) {
    RestartBarometer(t_us, hpa);
    return false;
  }
  const double dt = 1e-6 * static_cast<double>(t_us - last_p_us_);
  if (dt < 0.0 || dt > options_.max_pressure_gap_s) {
    RestartBarometer(t_us, hpa);
    return false;
  }
  last_p_us_ = t_us;
  if (dt == 0.0) return false;
  const double h = PressureToRelativeHeight(hpa, p0_);
  const double h_prev = h_f_;
  h_f_ += Gain(dt, options_.height_time_constant_s) * (h - h_f_);
  rate_ +=
      Gain(dt, options_.rate_time_constant_s) * ((h_f_ - h_prev) / dt - rate_);
  if (1e-6 * static_cast<double>(t_us - last_history_us_) >=
      options_.history_period_s) {
    const int cap = static_cast<int>(history_.size());
    history_[history_head_] = {t_us, h_f_};
    history_head_ = (history_head_ + 1) % cap;
    history_size_ = std::min(history_size_ + 1, cap);
    last_history_us_ = t_us;
  }

  if (!changing_) {
    if (std::abs(h_f_ - h_ref_) <= options_.departure_band_m) {
      last_near_us_ = t_us;
    }
    h_ref_ += Gain(dt, options_.drift_time_constant_s) * (h_f_ - h_ref_);
    if (std::abs(h_f_ - h_ref_) > options_.start_threshold_m) {
      changing_ = true;
      settling_ = false;
      h_start_ = h_ref_;
      change_began_us_ = last_near_us_;
    }
    return false;
  }
  if (std::abs(rate_) < options_.settle_rate_mps) {
    if (!settling_) {
      settling_ = true;
      settle_since_us_ = t_us;
    } else if (1e-6 * static_cast<double>(t_us - settle_since_us_) >=
               options_.settle_time_s) {
      return FinishChange(t_us, event);
    }
  } else {
    settling_ = false;
  }
  if (1e-6 * static_cast<double>(t_us - change_began_us_) >
      options_.max_change_duration_s) {
    // Never settled: absorb as drift.
    changing_ = false;
    h_ref_ = h_f_;
    last_near_us_ = t_us;
  }
  return false;
}

bool FloorChangeDetector::FinishChange(int64_t t_us, FloorChangeEvent* event) {
  changing_ = false;
  settling_ = false;
  const double h_final = h_f_;
  const double delta = h_final - h_start_;
  h_ref_ = h_final;
  last_near_us_ = t_us;
  if (std::abs(delta) < options_.min_floor_fraction * options_.floor_height_m) {
    return false;
  }
  const double band = options_.departure_band_m;
  // First history entry after the change began that is within the band of
  // the final height.
  const int cap = static_cast<int>(history_.size());
  int64_t t_reach = t_us;
  for (int i = 0; i < history_size_; ++i) {
    const HistoryEntry& e =
        history_[(history_head_ - history_size_ + i + 2 * cap) % cap];
    if (e.t_us < change_began_us_) continue;
    if (std::abs(e.h - h_final) <= band) {
      t_reach = e.t_us;
      break;
    }
  }
  const double t_leave_s = 1e-6 * static_cast<double>(change_began_us_);
  const double t_reach_s =
      std::max(t_leave_s, 1e-6 * static_cast<double>(t_reach));
  double mean_rate = 0.0;
  if (t_reach_s > t_leave_s) {
    mean_rate = std::max(std::abs(delta) - 2.0 * band, 0.1 * std::abs(delta)) /
                (t_reach_s - t_leave_s);
  }
  const double band_time =
      mean_rate > 0.0 ? std::min(band / mean_rate, 5.0) : 0.0;
  const double tau = options_.height_time_constant_s;
  double start_s = t_leave_s - tau - band_time;
  double end_s = t_reach_s - tau + band_time;
  if (end_s < start_s) end_s = start_s;
  FloorChangeEvent e;
  e.start_us = static_cast<int64_t>(std::llround(start_s * 1e6));
  e.end_us = static_cast<int64_t>(std::llround(end_s * 1e6));
  e.direction = delta > 0.0 ? 1 : -1;
  e.height_change_m = delta;
  const double floors = std::abs(delta) / options_.floor_height_m;
  e.floors = std::max(1, static_cast<int>(std::lround(floors)));
  // Full confidence for a whole number of floors, less for fractions.
  const double frac = std::abs(floors - std::round(floors));
  e.confidence = std::clamp(1.0 - frac, 0.3, 1.0) * std::min(1.0, floors + 0.4);
  e.confidence = std::clamp(e.confidence, 0.0, 1.0);
  e.source = FloorChangeSource::kBarometer;
  *event = e;
  return true;
}

bool FloorChangeDetector::AddLinearAcceleration(int64_t t_us,
                                                const Eigen::Vector3d& enu,
                                                FloorChangeEvent* event) {
  if (!options_.vertical_energy || !enu.allFinite()) return false;
  if (!have_accel_) {
    have_accel_ = true;
    last_a_us_ = t_us;
    hpf_x_prev_ = enu;
    hpf_y_.setZero();
    return false;
  }
  const double dt = 1e-6 * static_cast<double>(t_us - last_a_us_);
  last_a_us_ = t_us;
  if (dt <= 0.0) return false;
  if (dt > 1.0) {
    // A gap: restart the filters, keep the baseline.
    hpf_x_prev_ = enu;
    hpf_y_.setZero();
    e_v_ = e_h_ = 0.0;
    energy_active_ = false;
    return false;
  }
  const double rc = 1.0 / (2.0 * kPi * options_.energy_hpf_cutoff_hz);
  const double beta = rc / (rc + dt);
  hpf_y_ = beta * (hpf_y_ + enu - hpf_x_prev_);
  hpf_x_prev_ = enu;
  const double k = Gain(dt, options_.energy_time_constant_s);
  e_v_ += k * (hpf_y_.z() * hpf_y_.z() - e_v_);
  e_h_ += k * (hpf_y_.head<2>().squaredNorm() - e_h_);
  const double ratio = e_v_ / (e_h_ + 0.05);
  const bool walking = e_v_ >= options_.min_vertical_energy;
  const bool baseline_ready = walking_time_s_ >= options_.min_baseline_time_s;
  const bool above = walking && baseline_ready &&
                     ratio > options_.energy_ratio_factor * ratio_baseline_;
  if (walking && !energy_active_ && !above) {
    if (walking_time_s_ == 0.0) ratio_baseline_ = ratio;
    walking_time_s_ += dt;
    ratio_baseline_ += Gain(dt, options_.energy_baseline_time_constant_s) *
                       (ratio - ratio_baseline_);
  }
  const bool baro_recent =
      have_pressure_ && 1e-6 * static_cast<double>(t_us - last_p_us_) <
                            options_.pressure_preempt_s;
  if (above) {
    if (!energy_active_) {
      energy_active_ = true;
      energy_start_us_ = t_us;
    }
    energy_last_above_us_ = t_us;
    return false;
  }
  if (energy_active_ &&
      1e-6 * static_cast<double>(t_us - energy_last_above_us_) >=
          options_.settle_time_s) {
    energy_active_ = false;
    const double duration =
        1e-6 * static_cast<double>(energy_last_above_us_ - energy_start_us_);
    if (duration < options_.min_energy_duration_s || baro_recent) return false;
    FloorChangeEvent e;
    // The energy LPF delays the onset by about its time constant.
    e.start_us = energy_start_us_ -
                 static_cast<int64_t>(options_.energy_time_constant_s * 1e6);
    e.end_us = std::max(
        e.start_us,
        energy_last_above_us_ -
            static_cast<int64_t>(options_.energy_time_constant_s * 1e6));
    e.direction = 0;
    e.floors = 0;
    e.confidence =
        0.5 * std::min(1.0, duration / (2.0 * options_.min_energy_duration_s));
    e.source = FloorChangeSource::kVerticalEnergy;
    *event = e;
    return true;
  }
  return false;
}

}  // namespace xins::engine
