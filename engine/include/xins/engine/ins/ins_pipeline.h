// The INS pipeline (XINS "Tracking mobile devices users with INS"): raw phone
// samples in, steps with direction candidates, floor changes and warnings
// out. This is what fusion (the particle filter, eqs. (4)-(6)) and offline
// evaluation call.
//
// Per accelerometer sample:
//   a_c = S (a_raw - b)                         calibration, XINS eq. (1)
//   attitude (gyro-propagated, gravity / field corrected) -> R, R a_c - g
//   VEM steps 1-4 on the east / north components  -> 2 candidate headings
//   floor change (vertical energy) on the ENU linear acceleration
//   smooth-spike step detection on the vertical specific force
//   (R a_c)_up = g + (R a_c - g)_up once the attitude is valid, |a_c| before
//   (options.step_signal)                          -> steps
// Gyroscope samples (minus options.gyro_bias) propagate the attitude;
// magnetometer samples (minus options.mag_hard_iron) correct its yaw;
// pressure samples drive the barometric floor-change detector; rotation
// vector samples are only compared with the attitude (never fused).
//
// Input contract: feed the streams merged in time order (the server sorts
// each batch). Per stream a sample whose time is before the stream's previous
// sample is dropped (OUT_OF_ORDER); equal times are accepted. Non-finite
// values are dropped (NOT_FINITE), implausible ones too (OUT_OF_RANGE:
// |a| > max_accel_mps2, |w| > max_gyro_rad_s, |m| > max_field_ut, pressure
// outside [min_hpa, max_hpa], rotation vector far from unit). A stream gap
// longer than max_gap_s is reported (GAP); for the accelerometer it also
// flushes the pending step and restarts the step detector and VEM. No
// gyroscope (or magnetometer) after missing_sensor_after_s of accelerometer
// data is reported once (MISSING_SENSOR): without a gyroscope the attitude
// runs on accelerometer + magnetometer (AttitudeOutput::degraded); without a
// magnetometer yaw is relative (InsStep::yaw_absolute false). Every output
// number is finite.
//
// Output accumulates inside the pipeline until TakeOutput, which swaps it
// out (reusing the caller's vectors' capacity), so the per-sample path does
// not allocate in steady state.
//
// Single-threaded, deterministic; no I/O, clocks or randomness.
#ifndef XINS_ENGINE_INS_INS_PIPELINE_H_
#define XINS_ENGINE_INS_INS_PIPELINE_H_

#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "xins/engine/ins/attitude.h"
#include "xins/engine/ins/calibration.h"
#include "xins/engine/ins/floor_change.h"
#include "xins/engine/ins/sensor_data.h"
#include "xins/engine/ins/steps.h"
#include "xins/engine/ins/vem.h"
#include "xins/engine/ins/warnings.h"
#include "xins/engine/state_io.h"

namespace xins::engine {

// What the smooth-spike detector (steps.h) runs on.
//  - kMagnitude: |a_c|, the paper's signal ("Only the magnitudes of the
//    accelerations ... are shown"); needs no attitude.
//  - kVertical (default): the vertical component of the specific force in the
//    absolute frame, (R a_c)_up, while the attitude is valid (|a_c| until
//    then). Its mean is g as well, so the detector's thresholds and the
//    step-length model apply unchanged. With the phone held flat both are the
//    same; with a swinging arm they are not: the hand's tangential
//    acceleration along the walk (stride frequency, half the step frequency)
//    enters |a_c| through its cross term with the body's forward surge, so
//    |a_c| alternates a tall peak with a split low one and every other step
//    is lost, while the vertical component carries one peak per step (the
//    arm's centripetal acceleration at the bottom of each swing, and the
//    body's bounce). Measured on the simulator's swinging-hand walks: 56-65
//    of 118 steps on |a_c|, all of them on the vertical.
enum class StepSignal { kMagnitude = 0, kVertical = 1 };

struct InsPipelineOptions {
  AccelCalibration accel_calibration;                   // Eq. (1), per device.
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();  // rad/s.
  Eigen::Vector3d mag_hard_iron = Eigen::Vector3d::Zero();  // micro-tesla.
  AttitudeOptions attitude;
  VemOptions vem;
  StepOptions steps;
  FloorChangeOptions floor_change;
  StepSignal step_signal = StepSignal::kVertical;
  double max_gap_s = 1.0;
  double missing_sensor_after_s = 2.0;
  double max_accel_mps2 = 160.0;  // 16 g.
  double max_gyro_rad_s = 35.0;   // 2000 deg/s.
  double max_field_ut = 2000.0;
  double min_hpa = 300.0;
  double max_hpa = 1200.0;
  // Record one AttitudeComparison per rotation vector sample in the output.
  bool record_rotation_vector_comparisons = true;
  bool IsValid(std::string* why) const;
};

// One detected step, what fusion propagates with (XINS eqs. (4)-(6)).
struct InsStep {
  int64_t t_us = 0;
  int64_t index = 0;
  double length_m = 0.0;
  double cadence_hz = 0.0;  // 0 at a bout start.
  double confidence = 0.0;  // Step detection confidence, [0, 1].
  // VEM at the time the step was confirmed: two compass headings (deg
  // clockwise from north), exactly 180 apart; valid false when there was no
  // swing energy (then the headings are 0 / 180 and meaningless).
  bool vem_valid = false;
  std::array<double, 2> vem_heading_deg = {0.0, 180.0};
  double vem_linearity = 0.0;  // VemEstimate::linearity, [0, 1].
  double vem_energy = 0.0;     // (m/s^2)^2.
  // The attitude's pointing heading (attitude.h), circular mean over the samples from the
  // step's spike (t_us) to its confirmation: the stretch the step is walked in (it covers
  // [t_us, t_us + 1 / cadence], fusion/session.h "Time alignment"), as far as it is known when
  // the step is reported. A mean over all the samples since the previous step's confirmation
  // would be centred about 0.16 s before the step's stretch, so the filter would turn that
  // much late at every corner and fall ~0.2 m behind (docs/tuning.md).
  bool attitude_yaw_valid = false;
  double attitude_yaw_deg = 0.0;
  bool yaw_absolute = false;       // False: relative to the start (no mag).
  bool attitude_degraded = false;  // No gyroscope.
  // The VEM candidate nearer to the attitude yaw (0 or 1), -1 when either is
  // invalid: a hint for a phone held in front; fusion decides.
  int preferred_candidate = -1;
  StepEvent detail;  // The step detector's full event.
};

// Our attitude against the OS rotation vector at one rotation vector sample.
struct AttitudeComparison {
  int64_t t_us = 0;
  OrientationDifference difference;
  bool yaw_absolute = false;
};

struct InsOutput {
  std::vector<InsStep> steps;
  std::vector<FloorChangeEvent> floor_changes;
  std::vector<Warning> warnings;
  std::vector<AttitudeComparison> rotation_vector_comparisons;
  void Clear() {
    steps.clear();
    floor_changes.clear();
    warnings.clear();
    rotation_vector_comparisons.clear();
  }
};

struct InsStats {
  std::array<long long, kNumSensorStreams> accepted{};
  std::array<long long, kNumSensorStreams> dropped{};
  long long steps = 0;
  long long floor_changes = 0;
  // Rotation vector comparison, over all samples compared.
  long long rotation_vector_compared = 0;
  double rotation_vector_mean_angle_deg = 0.0;
  double rotation_vector_max_angle_deg = 0.0;
  double rotation_vector_mean_abs_yaw_deg = 0.0;
  double rotation_vector_mean_tilt_deg = 0.0;
};

class InsPipeline {
 public:
  // Null and *why set when the options are invalid.
  static std::unique_ptr<InsPipeline> Create(const InsPipelineOptions& options,
                                             std::string* why);
  // Precondition: options.IsValid() (else the defaults are used and
  // options_error() says why).
  explicit InsPipeline(const InsPipelineOptions& options = {});

  void AddAccelerometer(const AccelerometerSample& sample);
  void AddGyroscope(const GyroscopeSample& sample);
  void AddMagnetometer(const MagnetometerSample& sample);
  void AddRotationVector(const RotationVectorSample& sample);
  void AddPressure(const PressureSample& sample);
  // End of stream: confirms the pending step, if any.
  void Finish();

  // Moves everything produced since the last call into *out (cleared
  // first).
  void TakeOutput(InsOutput* out);

  // Replaces the eq. (1) calibration for the samples from now on (a session's
  // online refinement, calibration.h OnlineCalibrator). Ignored unless valid.
  void SetAccelCalibration(const AccelCalibration& calibration) {
    if (calibration.IsValid(nullptr)) options_.accel_calibration = calibration;
  }

  // Per-walker step-length scale (StepLengthOptions::walker_scale), e.g.
  // refined by fusion from WiFi / map-constrained distances.
  void SetWalkerScale(double scale) { steps_.set_walker_scale(scale); }
  double walker_scale() const { return steps_.walker_scale(); }

  // The pipeline's resumable state (state_io.h), what decides its later steps' lengths and
  // directions: the eq. (1) calibration in use, the step detector's walker scale (and step
  // index), the attitude (AttitudeEstimator::SaveState), and the input contract's bookkeeping:
  // each stream's last sample time (so that a sample older than the save is still dropped as
  // OUT_OF_ORDER, and a resume after a pause is a GAP) and the warnings already given. The rest
  // restarts empty on LoadState and re-warms within a second or two of samples: the step
  // detector's window and pending spike (the first step after a resume starts a bout), VEM
  // (invalid until it has samples again), the floor-change detectors (a floor change under
  // way at the save is not completed), the yaw samples of the step in progress, the attitude's
  // own sample times (nothing integrates across the resume) and the stats. Load into a
  // pipeline built with the same options; false (the reader says why) leaves it unchanged.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);

  const AttitudeOutput& attitude() const { return attitude_out_; }
  VemEstimate vem() const { return vem_.Estimate(); }
  double barometric_height_m() const { return floor_.height_m(); }
  const InsStats& stats() const { return stats_; }
  const InsPipelineOptions& options() const { return options_; }
  const std::string& options_error() const { return options_error_; }

 private:
  // Common checks; false (and a warning) when the sample is dropped.
  bool Admit(SensorStream stream, int64_t t_us, bool finite, bool in_range);
  void Warn(WarningReason reason, SensorStream stream, const char* message) {
    warnings_.Add(reason, stream, 1, message);
  }
  void CheckMissingSensors(int64_t t_us);
  void EmitStep(const StepEvent& step);

  InsPipelineOptions options_;
  std::string options_error_;
  AttitudeEstimator attitude_;
  Vem vem_;
  StepDetector steps_;
  FloorChangeDetector floor_;
  AttitudeOutput attitude_out_;
  WarningAccumulator warnings_;
  InsOutput pending_;
  InsStats stats_;

  std::array<bool, kNumSensorStreams> have_stream_{};
  std::array<int64_t, kNumSensorStreams> last_us_{};
  std::array<bool, kNumSensorStreams> outage_warned_{};
  bool have_first_accel_ = false;
  int64_t first_accel_us_ = 0;
  bool warned_no_gyro_ = false;
  bool warned_no_mag_ = false;
  // The pointing heading's samples since the last step (unit east, north; at most
  // kYawKeepUs old), for the next step's walking yaw.
  struct YawSample {
    int64_t t_us;
    double east, north;
  };
  std::deque<YawSample> yaw_samples_;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_INS_PIPELINE_H_
