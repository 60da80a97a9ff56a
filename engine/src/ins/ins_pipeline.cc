#include "xins/engine/ins/ins_pipeline.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "xins/engine/angles.h"

namespace xins::engine {
namespace {

constexpr double kDegToRad = kPi / 180.0;
// How long the pointing heading's samples are kept for a step's yaw. A step is reported
// StepOptions::min_step_interval_s (0.3 s) plus half the smoothing window after its spike, so
// its stretch is well inside this; it also bounds the buffer while no step comes.
constexpr int64_t kYawKeepUs = 2000000;

int Index(SensorStream s) { return static_cast<int>(s); }

InsPipelineOptions ValidOrDefault(const InsPipelineOptions& options) {
  return options.IsValid(nullptr) ? options : InsPipelineOptions();
}

}  // namespace

bool InsPipelineOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why != nullptr) *why = m;
    return false;
  };
  std::string sub;
  if (!accel_calibration.IsValid(&sub)) {
    if (why != nullptr) *why = "accel_calibration: " + sub;
    return false;
  }
  if (!gyro_bias.allFinite() || !mag_hard_iron.allFinite()) {
    return fail("gyro_bias and mag_hard_iron must be finite");
  }
  if (!attitude.IsValid(&sub)) {
    if (why != nullptr) *why = "attitude: " + sub;
    return false;
  }
  if (!vem.IsValid(&sub)) {
    if (why != nullptr) *why = "vem: " + sub;
    return false;
  }
  if (!steps.IsValid(&sub)) {
    if (why != nullptr) *why = "steps: " + sub;
    return false;
  }
  if (!floor_change.IsValid(&sub)) {
    if (why != nullptr) *why = "floor_change: " + sub;
    return false;
  }
  if (!(max_gap_s > 0.0) || !(missing_sensor_after_s > 0.0)) {
    return fail("max_gap_s and missing_sensor_after_s must be > 0");
  }
  if (!(max_accel_mps2 > 0.0) || !(max_gyro_rad_s > 0.0) ||
      !(max_field_ut > 0.0) || !(min_hpa >= 0.0) || !(max_hpa > min_hpa)) {
    return fail("sensor ranges must be positive (min_hpa < max_hpa)");
  }
  return true;
}

std::unique_ptr<InsPipeline> InsPipeline::Create(
    const InsPipelineOptions& options, std::string* why) {
  if (!options.IsValid(why)) return nullptr;
  return std::make_unique<InsPipeline>(options);
}

InsPipeline::InsPipeline(const InsPipelineOptions& options)
    : options_(ValidOrDefault(options)),
      attitude_(options_.attitude),
      vem_(options_.vem),
      steps_(options_.steps),
      floor_(options_.floor_change) {
  if (!options.IsValid(&options_error_)) {
    options_error_ = "invalid options, defaults used: " + options_error_;
  }
  pending_.steps.reserve(64);
  pending_.floor_changes.reserve(4);
  pending_.warnings.reserve(16);
  pending_.rotation_vector_comparisons.reserve(64);
}

void InsPipeline::SaveState(StateWriter& w) const {
  const AccelCalibration& c = options_.accel_calibration;
  for (int i = 0; i < 3; ++i) w.F64(c.bias[i]);
  for (int i = 0; i < 3; ++i) w.F64(c.scale[i]);
  w.Bool(warned_no_gyro_);
  w.Bool(warned_no_mag_);
  w.Bool(have_first_accel_);
  w.I64(first_accel_us_);
  w.U32(kNumSensorStreams);
  for (int i = 0; i < kNumSensorStreams; ++i) {
    w.Bool(have_stream_[i]);
    w.I64(last_us_[i]);
    w.Bool(outage_warned_[i]);
  }
  steps_.SaveState(w);
  attitude_.SaveState(w);
}

bool InsPipeline::LoadState(StateReader& r) {
  AccelCalibration c;
  for (int i = 0; i < 3; ++i) {
    if (!r.F64(&c.bias[i])) return false;
  }
  for (int i = 0; i < 3; ++i) {
    if (!r.F64(&c.scale[i])) return false;
  }
  InsPipeline fresh(options_);
  uint32_t streams;
  if (!r.Bool(&fresh.warned_no_gyro_) || !r.Bool(&fresh.warned_no_mag_) ||
      !r.Bool(&fresh.have_first_accel_) || !r.I64(&fresh.first_accel_us_) || !r.U32(&streams)) {
    return false;
  }
  if (streams != kNumSensorStreams) {
    return r.Fail("a state of " + std::to_string(streams) + " sensor streams, this INS has " +
                  std::to_string(kNumSensorStreams));
  }
  for (int i = 0; i < kNumSensorStreams; ++i) {
    bool have, warned;
    if (!r.Bool(&have) || !r.I64(&fresh.last_us_[i]) || !r.Bool(&warned)) return false;
    fresh.have_stream_[i] = have;
    fresh.outage_warned_[i] = warned;
  }
  std::string why;
  if (!c.IsValid(&why)) return r.Fail("the accelerometer calibration is invalid: " + why);
  StepDetector steps(options_.steps);
  AttitudeEstimator attitude(options_.attitude);
  if (!steps.LoadState(r) || !attitude.LoadState(r)) return false;
  fresh.options_.accel_calibration = c;
  fresh.options_error_ = options_error_;
  fresh.steps_ = steps;
  fresh.attitude_ = attitude;
  *this = std::move(fresh);
  return true;
}

bool InsPipeline::Admit(SensorStream stream, int64_t t_us, bool finite,
                        bool in_range) {
  const int i = Index(stream);
  if (!finite) {
    Warn(WarningReason::kNotFinite, stream,
         "NaN or infinite value: sample dropped");
    ++stats_.dropped[i];
    return false;
  }
  if (!in_range) {
    Warn(WarningReason::kOutOfRange, stream,
         "value outside the sensor's physical range: sample dropped");
    ++stats_.dropped[i];
    return false;
  }
  if (have_stream_[i] && t_us < last_us_[i]) {
    Warn(WarningReason::kOutOfOrder, stream,
         "timestamp earlier than the previous sample: sample dropped");
    ++stats_.dropped[i];
    return false;
  }
  if (have_stream_[i] &&
      1e-6 * static_cast<double>(t_us - last_us_[i]) > options_.max_gap_s &&
      !outage_warned_[i]) {
    Warn(WarningReason::kGap, stream,
         "gap of more than max_gap_s in the stream: filters restarted");
  }
  outage_warned_[i] = false;
  have_stream_[i] = true;
  last_us_[i] = t_us;
  ++stats_.accepted[i];
  return true;
}

void InsPipeline::CheckMissingSensors(int64_t t_us) {
  const double since_start = 1e-6 * static_cast<double>(t_us - first_accel_us_);
  if (since_start < options_.missing_sensor_after_s) return;
  const int g = Index(SensorStream::kGyroscope);
  const int m = Index(SensorStream::kMagnetometer);
  if (!have_stream_[g] && !warned_no_gyro_) {
    warned_no_gyro_ = true;
    Warn(WarningReason::kMissingSensor, SensorStream::kGyroscope,
         "no gyroscope: attitude from accelerometer and magnetometer only "
         "(degraded)");
  }
  if (!have_stream_[m] && !warned_no_mag_) {
    warned_no_mag_ = true;
    Warn(WarningReason::kMissingSensor, SensorStream::kMagnetometer,
         "no magnetometer: heading is relative to the initial pointing "
         "direction");
  }
  for (int s : {g, m}) {
    if (have_stream_[s] && !outage_warned_[s] &&
        1e-6 * static_cast<double>(t_us - last_us_[s]) > options_.max_gap_s) {
      outage_warned_[s] = true;
      Warn(WarningReason::kGap, static_cast<SensorStream>(s),
           s == g ? "gyroscope silent for more than max_gap_s: attitude "
                    "degraded"
                  : "magnetometer silent for more than max_gap_s: yaw from "
                    "the gyroscope only");
    }
  }
}

void InsPipeline::AddAccelerometer(const AccelerometerSample& sample) {
  const int i = Index(SensorStream::kAccelerometer);
  const bool finite = sample.v.allFinite();
  const bool in_range = !finite || sample.v.norm() <= options_.max_accel_mps2;
  const bool had = have_stream_[i];
  const int64_t prev = last_us_[i];
  if (!Admit(SensorStream::kAccelerometer, sample.t_us, finite, in_range)) {
    return;
  }
  if (!have_first_accel_) {
    have_first_accel_ = true;
    first_accel_us_ = sample.t_us;
  }
  if (had &&
      1e-6 * static_cast<double>(sample.t_us - prev) > options_.max_gap_s) {
    StepEvent step;
    if (steps_.Flush(&step)) EmitStep(step);
    steps_.Restart();
    vem_.Reset();
  }
  CheckMissingSensors(sample.t_us);

  const Eigen::Vector3d a = options_.accel_calibration.Apply(sample.v);
  attitude_.AddAccelerometer(sample.t_us, a, &attitude_out_);
  if (attitude_out_.valid) {
    const Eigen::Vector3d& lin = attitude_out_.linear_acceleration_enu;
    vem_.Add(sample.t_us, lin.x(), lin.y());
    FloorChangeEvent fc;
    if (floor_.AddLinearAcceleration(sample.t_us, lin, &fc)) {
      pending_.floor_changes.push_back(fc);
      ++stats_.floor_changes;
    }
    if (attitude_out_.heading_valid) {
      yaw_samples_.push_back({sample.t_us, std::sin(attitude_out_.heading_deg * kDegToRad),
                              std::cos(attitude_out_.heading_deg * kDegToRad)});
      while (sample.t_us - yaw_samples_.front().t_us > kYawKeepUs) yaw_samples_.pop_front();
    }
  }
  double step_signal = a.norm();
  if (options_.step_signal == StepSignal::kVertical && attitude_out_.valid) {
    step_signal = options_.attitude.gravity + attitude_out_.linear_acceleration_enu.z();
  }
  StepEvent step;
  if (steps_.Add(sample.t_us, step_signal, &step)) EmitStep(step);
}

void InsPipeline::EmitStep(const StepEvent& step) {
  InsStep s;
  s.t_us = step.t_us;
  s.index = step.index;
  s.length_m = step.length_m;
  s.cadence_hz = step.cadence_hz;
  s.confidence = step.confidence;
  s.detail = step;
  const VemEstimate v = vem_.Estimate();
  s.vem_valid = v.valid;
  s.vem_heading_deg = v.heading_deg;
  s.vem_linearity = v.linearity;
  s.vem_energy = v.energy;
  s.yaw_absolute = attitude_out_.valid && attitude_out_.yaw_absolute;
  s.attitude_degraded = attitude_out_.degraded;
  double east = 0.0, north = 0.0;
  for (const YawSample& y : yaw_samples_) {
    if (y.t_us < step.t_us) continue;  // the previous step's stretch
    east += y.east;
    north += y.north;
  }
  yaw_samples_.clear();
  if (std::hypot(east, north) > 1e-9) {
    s.attitude_yaw_valid = true;
    s.attitude_yaw_deg = HeadingDegFromEastNorth(east, north);
  } else if (attitude_out_.valid && attitude_out_.heading_valid) {
    s.attitude_yaw_valid = true;
    s.attitude_yaw_deg = attitude_out_.heading_deg;
  }
  if (s.vem_valid && s.attitude_yaw_valid) {
    const double d0 =
        std::abs(WrapDeg180(s.vem_heading_deg[0] - s.attitude_yaw_deg));
    const double d1 =
        std::abs(WrapDeg180(s.vem_heading_deg[1] - s.attitude_yaw_deg));
    s.preferred_candidate = d0 <= d1 ? 0 : 1;
  }
  pending_.steps.push_back(s);
  ++stats_.steps;
}

void InsPipeline::AddGyroscope(const GyroscopeSample& sample) {
  const bool finite = sample.v.allFinite();
  const bool in_range = !finite || sample.v.norm() <= options_.max_gyro_rad_s;
  if (!Admit(SensorStream::kGyroscope, sample.t_us, finite, in_range)) return;
  attitude_.AddGyroscope(sample.t_us, sample.v - options_.gyro_bias);
}

void InsPipeline::AddMagnetometer(const MagnetometerSample& sample) {
  const bool finite = sample.v.allFinite();
  const bool in_range = !finite || sample.v.norm() <= options_.max_field_ut;
  if (!Admit(SensorStream::kMagnetometer, sample.t_us, finite, in_range)) {
    return;
  }
  attitude_.AddMagnetometer(sample.t_us, sample.v - options_.mag_hard_iron);
}

void InsPipeline::AddRotationVector(const RotationVectorSample& sample) {
  const bool finite = std::isfinite(sample.x) && std::isfinite(sample.y) &&
                      std::isfinite(sample.z) && std::isfinite(sample.w);
  Eigen::Quaterniond q;
  const bool in_range = !finite || RotationVectorToQuaternion(sample, &q);
  if (!Admit(SensorStream::kRotationVector, sample.t_us, finite, in_range)) {
    return;
  }
  if (!attitude_.initialized()) return;
  AttitudeComparison c;
  c.t_us = sample.t_us;
  c.difference = CompareOrientations(attitude_.orientation(), q);
  c.yaw_absolute = attitude_.yaw_absolute();
  const double n = static_cast<double>(++stats_.rotation_vector_compared);
  stats_.rotation_vector_mean_angle_deg +=
      (c.difference.angle_deg - stats_.rotation_vector_mean_angle_deg) / n;
  stats_.rotation_vector_mean_tilt_deg +=
      (c.difference.tilt_deg - stats_.rotation_vector_mean_tilt_deg) / n;
  stats_.rotation_vector_mean_abs_yaw_deg +=
      (std::abs(c.difference.yaw_deg) -
       stats_.rotation_vector_mean_abs_yaw_deg) /
      n;
  stats_.rotation_vector_max_angle_deg =
      std::max(stats_.rotation_vector_max_angle_deg, c.difference.angle_deg);
  if (options_.record_rotation_vector_comparisons) {
    pending_.rotation_vector_comparisons.push_back(c);
  }
}

void InsPipeline::AddPressure(const PressureSample& sample) {
  const bool finite = std::isfinite(sample.hpa);
  const bool in_range = !finite || (sample.hpa >= options_.min_hpa &&
                                    sample.hpa <= options_.max_hpa);
  if (!Admit(SensorStream::kPressure, sample.t_us, finite, in_range)) return;
  FloorChangeEvent fc;
  if (floor_.AddPressure(sample.t_us, sample.hpa, &fc)) {
    pending_.floor_changes.push_back(fc);
    ++stats_.floor_changes;
  }
}

void InsPipeline::Finish() {
  StepEvent step;
  if (steps_.Flush(&step)) EmitStep(step);
}

void InsPipeline::TakeOutput(InsOutput* out) {
  out->Clear();
  warnings_.Drain(&pending_.warnings);
  std::swap(out->steps, pending_.steps);
  std::swap(out->floor_changes, pending_.floor_changes);
  std::swap(out->warnings, pending_.warnings);
  std::swap(out->rotation_vector_comparisons,
            pending_.rotation_vector_comparisons);
}

}  // namespace xins::engine
