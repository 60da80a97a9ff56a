// Floor-change detection (XINS "Fusion Using Particle Filters": "For a
// floor-change detection, we use VEM to track a user's movement between
// floors. If VEM detects consistent vertical energy, we can assume that the
// user is moving on a staircase, escalator or elevator. Once the user has
// reached the desired floor (vertical energy has subsided for an empirically
// chosen time T), we consider the floor change complete.").
//
// Two sources; the barometer, when present, is authoritative.
//
// 1. Barometer (FloorChangeSource::kBarometer). Pressure p (hPa) becomes a
//    height relative to the first sample p_0 (international barometric
//    formula, ~8.3 m per hPa near sea level):
//      h = 44330.8 (1 - (p / p_0)^0.190263)  m.
//    h_f = LPF(h) (first order, height_time_constant_s) removes sensor noise;
//    its derivative, low-passed again (rate_time_constant_s), is the vertical
//    rate v. A level reference h_ref follows h_f slowly
//    (drift_time_constant_s) while level, absorbing weather and sensor drift
//    (~1 hPa in hours, i.e. <0.003 m/s), which is far slower than stairs
//    (~0.2-0.5 m/s) or lifts (~1-3 m/s).
//      level -> changing: |h_f - h_ref| > start_threshold_m. The change began
//        when h_f last was within departure_band_m of h_ref.
//      changing -> level: |v| < settle_rate_mps for settle_time_s (the
//        paper's T). The change dh = h_f - h_ref(start) is a floor change if
//        |dh| >= min_floor_fraction * floor_height_m: direction sign(dh),
//        floors = max(1, round(|dh| / floor_height_m)).
//    Start / end times: the band crossings of h_f (leaving h_ref + band,
//    reaching h_final - band), corrected for the filter lag (a first-order
//    LPF delays a ramp by its time constant) and for the band at the mean
//    rate: start = t_leave - tau - band / rate, end = t_reach - tau +
//    band / rate.
//    A pressure gap longer than max_pressure_gap_s restarts the reference.
// 2. Vertical energy (FloorChangeSource::kVerticalEnergy), used only when no
//    pressure sample came in the last pressure_preempt_s. From the world-frame
//    linear acceleration (ENU, attitude.h), high-passed (first order,
//    energy_hpf_cutoff_hz):
//      E_v = LPF(a_u^2), E_h = LPF(a_e^2 + a_n^2)   (energy_time_constant_s)
//    and the ratio rho = E_v / (E_h + 0.05). While walking (E_v >=
//    min_vertical_energy) a slow baseline of rho is learnt (level walking).
//    "Consistent vertical energy": rho > energy_ratio_factor * baseline for
//    at least min_energy_duration_s; it ends when that has stopped for
//    settle_time_s. Energy alone cannot tell up from down: direction 0 and
//    floors 0 (fusion resolves them with the map's stairs and landmarks), and
//    a lower confidence. This source is a heuristic, validated only on
//    synthetic signals so far.
//
// Pure, deterministic; allocates only its history ring at construction.
#ifndef XINS_ENGINE_INS_FLOOR_CHANGE_H_
#define XINS_ENGINE_INS_FLOOR_CHANGE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"

namespace xins::engine {

enum class FloorChangeSource { kBarometer = 0, kVerticalEnergy = 1 };

struct FloorChangeEvent {
  int64_t start_us = 0;
  int64_t end_us = 0;
  int direction = 0;  // +1 up, -1 down, 0 unknown (vertical energy only).
  int floors = 0;     // Floors changed (barometer); 0 unknown.
  double height_change_m = 0.0;  // Barometer only.
  double confidence = 0.0;       // [0, 1].
  FloorChangeSource source = FloorChangeSource::kBarometer;
};

struct FloorChangeOptions {
  double floor_height_m = 4.5;
  double min_floor_fraction = 0.6;
  // Barometer.
  double height_time_constant_s = 1.0;
  double rate_time_constant_s = 1.0;
  double drift_time_constant_s = 60.0;
  double departure_band_m = 0.35;
  double start_threshold_m = 1.0;
  double settle_rate_mps = 0.08;
  double settle_time_s = 3.0;  // The paper's T.
  double max_change_duration_s = 300.0;
  double max_pressure_gap_s = 5.0;
  double history_period_s = 0.2;
  // Vertical energy.
  bool vertical_energy = true;
  double pressure_preempt_s = 10.0;
  double energy_hpf_cutoff_hz = 0.3;
  double energy_time_constant_s = 2.0;
  double energy_baseline_time_constant_s = 30.0;
  double min_baseline_time_s = 10.0;
  double min_vertical_energy = 0.3;  // (m/s^2)^2.
  double energy_ratio_factor = 1.8;
  double min_energy_duration_s = 5.0;
  bool IsValid(std::string* why) const;
};

// Barometric height (m) of p relative to p_0 (both hPa).
double PressureToRelativeHeight(double hpa, double reference_hpa);

class FloorChangeDetector {
 public:
  explicit FloorChangeDetector(const FloorChangeOptions& options = {});

  // Returns true and fills *event when a floor change completes.
  bool AddPressure(int64_t t_us, double hpa, FloorChangeEvent* event);
  // Gravity-free acceleration in ENU (z up), m/s^2, per accelerometer sample.
  bool AddLinearAcceleration(int64_t t_us, const Eigen::Vector3d& enu,
                             FloorChangeEvent* event);

  // Filtered relative height (m) and rate (m/s); 0 before any pressure.
  double height_m() const { return h_f_; }
  double vertical_rate_mps() const { return rate_; }
  void Reset();

 private:
  struct HistoryEntry {
    int64_t t_us = 0;
    double h = 0.0;
  };
  void RestartBarometer(int64_t t_us, double hpa);
  bool FinishChange(int64_t t_us, FloorChangeEvent* event);

  FloorChangeOptions options_;
  // Barometer.
  bool have_pressure_ = false;
  double p0_ = 0.0;
  int64_t last_p_us_ = 0;
  double h_f_ = 0.0, rate_ = 0.0, h_ref_ = 0.0;
  bool changing_ = false;
  bool settling_ = false;
  int64_t settle_since_us_ = 0;
  int64_t last_near_us_ = 0;
  int64_t change_began_us_ = 0;
  double h_start_ = 0.0;
  std::vector<HistoryEntry> history_;
  int history_head_ = 0;  // Next write position.
  int history_size_ = 0;
  int64_t last_history_us_ = 0;
  // Vertical energy.
  bool have_accel_ = false;
  int64_t last_a_us_ = 0;
  Eigen::Vector3d hpf_x_prev_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d hpf_y_ = Eigen::Vector3d::Zero();
  double e_v_ = 0.0, e_h_ = 0.0;
  double ratio_baseline_ = 0.0;
  double walking_time_s_ = 0.0;
  bool energy_active_ = false;
  int64_t energy_start_us_ = 0;
  int64_t energy_last_above_us_ = 0;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_FLOOR_CHANGE_H_
