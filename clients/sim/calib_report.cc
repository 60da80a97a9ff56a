#include "xins/sim/calib_report.h"

#include <algorithm>
#include <cmath>

#include "xins/sim/json_text.h"

namespace xins::sim {
namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

// Window from Allan on `samples` if its points reach max_window_s.
bool AllanWindow(const std::vector<engine::Vector3Sample>& samples,
                 const AccelReportOptions& o, double* window,
                 std::string* why) {
  const engine::AllanResult allan =
      engine::ComputeAllanVariance(samples, o.allan);
  if (!allan.ok) {
    *why = allan.why;
    return false;
  }
  if (allan.points.empty() ||
      allan.points.back().tau_s < o.window.max_window_s * 0.999) {
    *why = "Allan points reach only " +
           Num(allan.points.empty() ? 0.0 : allan.points.back().tau_s) +
           " s, need " + Num(o.window.max_window_s) + " s";
    return false;
  }
  const engine::AveragingWindowResult w =
      engine::ChooseAveragingWindow(allan, o.window);
  if (!w.ok) {
    *why = w.why;
    return false;
  }
  *window = w.window_s;
  return true;
}

}  // namespace

bool AccelReportOptions::IsValid(std::string* why) const {
  if (!(window_s >= 0) || !(default_window_s > 0)) {
    if (why) *why = "window_s must be >= 0 and default_window_s > 0";
    return false;
  }
  return allan.IsValid(why) && window.IsValid(why) && calibration.IsValid(why);
}

AccelReport RunAccelCalibration(
    const std::vector<engine::Vector3Sample>& samples,
    const std::vector<engine::Vector3Sample>& allan_samples,
    const AccelReportOptions& o) {
  AccelReport r;
  if (!o.IsValid(&r.error)) {
    r.hint = "fix the options";
    return r;
  }
  r.num_samples = static_cast<int>(samples.size());
  if (!samples.empty()) {
    r.duration_s =
        1e-6 * static_cast<double>(samples.back().t_us - samples.front().t_us);
  }
  // 1. The averaging window.
  std::string why;
  if (o.window_s > 0) {
    r.window_s = o.window_s;
    r.window_source = "option";
  } else if (!allan_samples.empty()) {
    if (!AllanWindow(allan_samples, o, &r.window_s, &why)) {
      r.error = "Allan variance of the static recording failed: " + why;
      r.hint = "record the phone lying still for 3+ minutes (160 in the paper)";
      return r;
    }
    r.window_source = "allan-recording";
  } else {
    engine::QuasiStaticOptions long_rest = o.quasi_static;
    long_rest.min_duration_s = o.min_allan_segment_s;
    const engine::QuasiStaticResult rest =
        engine::DetectQuasiStaticSets(samples, long_rest);
    const engine::CalibrationSet* longest = nullptr;
    for (const auto& s : rest.sets) {
      if (longest == nullptr || s.DurationS() > longest->DurationS())
        longest = &s;
    }
    bool got = false;
    if (longest != nullptr) {
      std::vector<engine::Vector3Sample> seg;
      for (const auto& s : samples) {
        if (s.t_us >= longest->start_us && s.t_us <= longest->end_us)
          seg.push_back(s);
      }
      got = AllanWindow(seg, o, &r.window_s, &why);
      if (got) r.window_source = "allan-trace";
    } else {
      why = "no static segment of " + Num(o.min_allan_segment_s) +
            " s for the Allan variance";
    }
    if (!got) {
      r.window_s = o.default_window_s;
      r.window_source = "default";
      r.window_note = why;
    }
  }
  // 2. Calibration sets.
  engine::QuasiStaticOptions qs = o.quasi_static;
  qs.min_duration_s = r.window_s;
  if (!qs.IsValid(&why)) {
    r.error = "quasi-static options: " + why;
    r.hint = "fix the options";
    return r;
  }
  const engine::QuasiStaticResult det =
      engine::DetectQuasiStaticSets(samples, qs);
  if (!det.ok) {
    r.error = "quasi-static detection failed: " + det.why;
    r.hint = "check that the trace has accelerometer samples";
    return r;
  }
  r.sets = det.sets;
  r.static_windows = static_cast<int>(det.sets.size());
  // 3. Calibrate.
  r.calibration = engine::Calibrate(det.sets, o.calibration);
  r.uncalibrated = engine::EvaluateMagnitudes(
      det.sets, engine::AccelCalibration::Identity(), o.calibration.gravity);
  if (!r.calibration.ok) {
    r.error = r.calibration.why;
    if (r.static_windows < o.calibration.min_sets) {
      r.hint = "found " + std::to_string(r.static_windows) +
               " static windows of " + Num(r.window_s) +
               " s or more; put the phone down (still) in " +
               std::to_string(o.calibration.min_sets) +
               "+ different orientations for " + Num(r.window_s + 1.0) +
               " s each (12 in the paper)";
    } else {
      r.hint =
          "the static windows do not constrain all six parameters (or include "
          "motion): "
          "put the phone down in more varied orientations (screen up, down, on "
          "each edge)";
    }
    return r;
  }
  r.calibrated = engine::EvaluateMagnitudes(det.sets, r.calibration.calibration,
                                            o.calibration.gravity);
  r.ok = true;
  return r;
}

std::string AccelReportJson(const AccelReport& r) {
  const engine::AccelCalibration& c =
      r.ok ? r.calibration.calibration : engine::AccelCalibration::Identity();
  std::string out =
      "{\"bias\": " + JsonArray(c.bias) + ", \"scale\": " + JsonArray(c.scale) +
      ", \"static_windows\": " + std::to_string(r.static_windows) +
      ", \"window_s\": " + JsonNumber(r.window_s) +
      ", \"window_source\": " + JsonString(r.window_source);
  if (!r.window_note.empty())
    out += ", \"window_note\": " + JsonString(r.window_note);
  out +=
      ", \"ok\": " + std::string(r.ok ? "true" : "false") +
      ", \"num_samples\": " + std::to_string(r.num_samples) +
      ", \"duration_s\": " + JsonNumber(r.duration_s) +
      ", \"sets_used\": " + std::to_string(r.calibration.num_sets) +
      ", \"initial_cost\": " + JsonNumber(r.calibration.initial_cost) +
      ", \"cost\": " + JsonNumber(r.calibration.cost) +
      ", \"rms_residual\": " + JsonNumber(r.calibration.rms_residual) +
      ", \"reciprocal_condition\": " +
      JsonNumber(r.calibration.reciprocal_condition) +
      ", \"converged\": " + (r.calibration.converged ? "true" : "false") +
      ", \"rounds\": " + std::to_string(r.calibration.rounds) +
      ", \"magnitude_mean_uncalibrated\": " + JsonNumber(r.uncalibrated.mean) +
      ", \"magnitude_variance_uncalibrated\": " +
      JsonNumber(r.uncalibrated.variance);
  if (r.ok) {
    out += ", \"magnitude_mean_calibrated\": " + JsonNumber(r.calibrated.mean) +
           ", \"magnitude_variance_calibrated\": " +
           JsonNumber(r.calibrated.variance);
  }
  if (!r.ok) {
    out += ", \"error\": " + JsonString(r.error) +
           ", \"hint\": " + JsonString(r.hint);
  }
  out += "}";
  return out;
}

AllanReport RunAllan(const std::vector<engine::Vector3Sample>& samples,
                     const engine::AllanOptions& allan,
                     const engine::AveragingWindowOptions& window) {
  AllanReport r;
  r.allan = engine::ComputeAllanVariance(samples, allan);
  r.window = engine::ChooseAveragingWindow(r.allan, window);
  return r;
}

std::string AllanReportJsonl(const AllanReport& r) {
  if (!r.allan.ok) return "{\"error\": " + JsonString(r.allan.why) + "}\n";
  std::string out;
  for (const engine::AllanPoint& p : r.allan.points) {
    out += "{\"tau_s\": " + JsonNumber(p.tau_s) +
           ", \"m\": " + std::to_string(p.cluster_size) +
           ", \"n\": " + std::to_string(p.num_differences) +
           ", \"adev\": " + JsonArray(p.Deviation()) + "}\n";
  }
  out += "{\"sample_period_s\": " + JsonNumber(r.allan.sample_period_s) +
         ", \"num_samples\": " + std::to_string(r.allan.num_samples) +
         ", \"num_dropped\": " + std::to_string(r.allan.num_dropped);
  if (r.window.ok) {
    out += ", \"chosen_window_s\": " + JsonNumber(r.window.window_s) +
           ", \"axis_window_s\": " + JsonArray(r.window.axis_window_s) +
           ", \"axis_min_adev\": " + JsonArray(r.window.axis_min_deviation);
  } else {
    out += ", \"error\": " + JsonString(r.window.why);
  }
  out += "}\n";
  return out;
}

}  // namespace xins::sim
