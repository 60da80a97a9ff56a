#include "xins/engine/ins/steps.h"

#include <algorithm>
#include <cmath>

namespace xins::engine {
namespace {

bool Fail(std::string* why, const char* m) {
  if (why != nullptr) *why = m;
  return false;
}

}  // namespace

bool StepLengthOptions::IsValid(std::string* why) const {
  if (!(weinberg_k > 0.0) || !std::isfinite(weinberg_k)) {
    return Fail(why, "weinberg_k must be finite and > 0");
  }
  if (!std::isfinite(weinberg_intercept_m) || !std::isfinite(weinberg_cadence_m_s) ||
      !(reference_cadence_hz > 0.0) || !std::isfinite(reference_cadence_hz)) {
    return Fail(why, "Weinberg intercept and cadence term must be finite, the reference cadence > 0");
  }
  if (!std::isfinite(cadence_intercept_m) ||
      !std::isfinite(cadence_slope_m_s)) {
    return Fail(why, "cadence model coefficients must be finite");
  }
  if (!(default_cadence_hz > 0.0)) {
    return Fail(why, "default_cadence_hz must be > 0");
  }
  if (!(walker_scale > 0.0) || !std::isfinite(walker_scale)) {
    return Fail(why, "walker_scale must be finite and > 0");
  }
  if (!(min_length_m >= 0.0) || !(max_length_m > min_length_m) ||
      !std::isfinite(max_length_m)) {
    return Fail(why, "need 0 <= min_length_m < max_length_m");
  }
  return true;
}

double StepLength(const StepLengthOptions& o, double peak_to_peak_mps2,
                  double cadence_hz) {
  double length = 0.0;
  if (o.model == StepLengthModel::kCadence) {
    const double f = (cadence_hz > 0.0 && std::isfinite(cadence_hz))
                         ? cadence_hz
                         : o.default_cadence_hz;
    length = o.walker_scale * (o.cadence_intercept_m + o.cadence_slope_m_s * f);
  } else {
    const double p2p =
        (peak_to_peak_mps2 > 0.0 && std::isfinite(peak_to_peak_mps2))
            ? peak_to_peak_mps2
            : 0.0;
    const double f = (cadence_hz > 0.0 && std::isfinite(cadence_hz))
                         ? std::clamp(cadence_hz, 1.0, 3.0)
                         : o.reference_cadence_hz;
    length = o.walker_scale *
             (o.weinberg_intercept_m + o.weinberg_k * std::sqrt(std::sqrt(p2p)) +
              o.weinberg_cadence_m_s * (f - o.reference_cadence_hz));
  }
  if (!std::isfinite(length)) length = o.min_length_m;
  return std::clamp(length, o.min_length_m, o.max_length_m);
}

bool StepOptions::IsValid(std::string* why) const {
  if (moving_average_n < 1 || moving_average_n > 64) {
    return Fail(why, "moving_average_n must be 1..64");
  }
  if (!(min_peak_height_mps2 >= 0.0) || !(min_prominence_mps2 >= 0.0)) {
    return Fail(why, "peak height and prominence must be >= 0");
  }
  if (!(min_step_interval_s > 0.0) ||
      !(max_step_interval_s > min_step_interval_s)) {
    return Fail(why, "need 0 < min_step_interval_s < max_step_interval_s");
  }
  if (!(baseline_time_constant_s > 0.0)) {
    return Fail(why, "baseline_time_constant_s must be > 0");
  }
  if (!(gravity > 0.0) || !std::isfinite(gravity)) {
    return Fail(why, "gravity must be finite and > 0");
  }
  if (!(max_gap_s > 0.0)) return Fail(why, "max_gap_s must be > 0");
  return length.IsValid(why);
}

StepDetector::StepDetector(const StepOptions& options)
    : options_(options),
      ring_values_(std::max(1, options.moving_average_n), 0.0),
      ring_times_(std::max(1, options.moving_average_n), 0) {}

void StepDetector::set_walker_scale(double scale) {
  if (scale > 0.0 && std::isfinite(scale)) options_.length.walker_scale = scale;
}

void StepDetector::Restart() {
  ring_pos_ = 0;
  ring_count_ = 0;
  ring_sum_ = 0.0;
  have_last_input_ = false;
  num_smoothed_ = 0;
  baseline_init_ = false;
  have_valley_ = false;
  have_extremes_ = false;
  have_pending_ = false;
}

void StepDetector::SaveState(StateWriter& w) const {
  w.F64(options_.length.walker_scale);
  w.I64(next_index_);
  w.F64(mean_interval_s_);
}

bool StepDetector::LoadState(StateReader& r) {
  double scale, mean_interval;
  int64_t next_index;
  if (!r.F64(&scale) || !r.I64(&next_index) || !r.F64(&mean_interval)) return false;
  if (!(scale > 0.0) || !std::isfinite(scale)) return r.Fail("the walker scale is not > 0");
  if (!(mean_interval >= 0.0) || !std::isfinite(mean_interval) || next_index < 0) {
    return r.Fail("the step detector's index or mean interval is invalid");
  }
  Restart();
  have_last_step_ = false;
  options_.length.walker_scale = scale;
  next_index_ = next_index;
  mean_interval_s_ = mean_interval;
  return true;
}

bool StepDetector::Emit(StepEvent* step) {
  if (!have_pending_) return false;
  have_pending_ = false;
  StepEvent e;
  e.t_us = pending_.t_us;
  e.index = next_index_++;
  e.peak_mps2 = pending_.value;
  e.prominence_mps2 = pending_.prominence;
  e.peak_to_peak_mps2 = have_extremes_ ? step_max_ - step_min_ : 0.0;
  double regularity = 0.0;
  if (have_last_step_) {
    const double dt = 1e-6 * static_cast<double>(e.t_us - last_step_us_);
    if (dt > 0.0 && dt <= options_.max_step_interval_s) {
      e.interval_s = dt;
      e.cadence_hz = 1.0 / dt;
      if (mean_interval_s_ > 0.0) {
        const double z = (dt - mean_interval_s_) / (0.2 * mean_interval_s_);
        regularity = std::exp(-0.5 * z * z);
        mean_interval_s_ += 0.3 * (dt - mean_interval_s_);
      } else {
        mean_interval_s_ = dt;
        regularity = 0.5;
      }
    }
  }
  e.bout_start = e.interval_s == 0.0;
  e.length_m = StepLength(options_.length, e.peak_to_peak_mps2, e.cadence_hz);
  const double prom_score =
      options_.min_prominence_mps2 > 0.0
          ? std::min(1.0,
                     e.prominence_mps2 / (2.0 * options_.min_prominence_mps2))
          : 1.0;
  e.confidence = prom_score * (0.5 + 0.5 * regularity);
  have_last_step_ = true;
  last_step_us_ = e.t_us;
  have_extremes_ = false;
  *step = e;
  return true;
}

bool StepDetector::Flush(StepEvent* step) { return Emit(step); }

bool StepDetector::Add(int64_t t_us, double magnitude, StepEvent* step) {
  if (!std::isfinite(magnitude)) return false;
  bool emitted = false;
  if (have_last_input_) {
    const double dt = 1e-6 * static_cast<double>(t_us - last_input_us_);
    if (dt < 0.0 || dt > options_.max_gap_s) {
      emitted = Emit(step);
      Restart();
    }
  }
  have_last_input_ = true;
  last_input_us_ = t_us;

  const int n = static_cast<int>(ring_values_.size());
  if (ring_count_ == n) ring_sum_ -= ring_values_[ring_pos_];
  ring_values_[ring_pos_] = magnitude;
  ring_times_[ring_pos_] = t_us;
  ring_sum_ += magnitude;
  ring_pos_ = (ring_pos_ + 1) % n;
  if (ring_count_ < n) ++ring_count_;
  if (ring_pos_ == 0) {
    // Re-sum exactly once per lap so rounding never accumulates.
    ring_sum_ = 0.0;
    for (double v : ring_values_) ring_sum_ += v;
  }
  if (ring_count_ < n) return emitted;

  const double s = ring_sum_ / n;
  const int center = (ring_pos_ - 1 - (n - 1) / 2 + 2 * n) % n;
  const int64_t tc = ring_times_[center];

  // Baseline (slow low-pass of s).
  if (!baseline_init_) {
    baseline_ = s;
    baseline_init_ = true;
  } else {
    const double dt = 1e-6 * static_cast<double>(tc - last_smoothed_us_);
    if (dt > 0.0) {
      baseline_ += (1.0 - std::exp(-dt / options_.baseline_time_constant_s)) *
                   (s - baseline_);
    }
  }
  last_smoothed_us_ = tc;

  // Confirm the pending spike once the refractory time has passed.
  if (!emitted && have_pending_ &&
      1e-6 * static_cast<double>(tc - pending_.t_us) >=
          options_.min_step_interval_s) {
    emitted = Emit(step);
  }

  // Spike at the previous smoothed sample?
  if (num_smoothed_ >= 2 && s_prev1_ > s_prev2_ && s_prev1_ >= s) {
    const double value = s_prev1_;
    const double prominence = have_valley_ ? value - valley_ : 0.0;
    const bool tall = value >= baseline_ + options_.min_peak_height_mps2 &&
                      prominence >= options_.min_prominence_mps2;
    const bool after_last_step =
        !have_last_step_ ||
        1e-6 * static_cast<double>(t_prev1_ - last_step_us_) >=
            options_.min_step_interval_s;
    if (tall && after_last_step) {
      if (have_pending_) {
        // Within the refractory time of the pending spike: keep the larger.
        if (value > pending_.value) {
          pending_.t_us = t_prev1_;
          pending_.value = value;
          pending_.prominence = std::max(pending_.prominence, prominence);
          have_valley_ = false;
        }
      } else {
        pending_.t_us = t_prev1_;
        pending_.value = value;
        pending_.prominence = prominence;
        have_pending_ = true;
        have_valley_ = false;
      }
    }
  }
  if (!have_valley_ || s < valley_) {
    valley_ = s;
    have_valley_ = true;
  }
  if (!have_extremes_) {
    step_max_ = step_min_ = s;
    have_extremes_ = true;
  } else {
    step_max_ = std::max(step_max_, s);
    step_min_ = std::min(step_min_, s);
  }
  s_prev2_ = s_prev1_;
  s_prev1_ = s;
  t_prev1_ = tc;
  if (num_smoothed_ < 2) ++num_smoothed_;
  return emitted;
}

}  // namespace xins::engine
