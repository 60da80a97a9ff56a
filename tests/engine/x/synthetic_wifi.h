// Test helper for tests/engine/x: a seeded log-distance path-loss world.
//   mean(d) = p0_dbm - 10 n log10(max(d, 1 m))   (d in meters)
//   reported = round(mean + N(0, shadow_sigma) + device_offset)
// and an AP is heard only if mean + noise >= sensitivity_dbm (the device
// offset is a reporting bias; it does not change what is heard).
#ifndef XINS_TESTS_ENGINE_X_SYNTHETIC_WIFI_H_
#define XINS_TESTS_ENGINE_X_SYNTHETIC_WIFI_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"

#include "xins/engine/x/wifi_model.h"
#include "xins/engine/x/wifi_types.h"

namespace xins::engine::testing {

struct SyntheticAp {
  ApId id = 0;
  double x = 0.0, y = 0.0;
  double p0_dbm = -40.0;
  double n = 3.5;
  double attenuation_db = 0.0;  // Extra loss (e.g. through a floor).
};

struct SyntheticWorld {
  double width = 60.0, height = 40.0;
  std::vector<SyntheticAp> aps;
  double shadow_sigma_db = 4.0;
  double sensitivity_dbm = -90.0;

  double MeanRssi(const SyntheticAp& ap, double x, double y) const {
    const double d = std::max(1.0, std::hypot(x - ap.x, y - ap.y));
    return ap.p0_dbm - 10.0 * ap.n * std::log10(d) - ap.attenuation_db;
  }

  WifiScan Sample(double x, double y, double offset_db, std::mt19937* rng,
                  int64_t t_us = 0) const {
    std::normal_distribution<double> noise(0.0, shadow_sigma_db);
    WifiScan scan;
    scan.t_us = t_us;
    for (const SyntheticAp& ap : aps) {
      const double r = MeanRssi(ap, x, y) + noise(*rng);
      if (r < sensitivity_dbm) continue;
      WifiEntry e;
      e.id = ap.id;
      e.rssi_dbm = static_cast<float>(std::round(r + offset_db));
      e.frequency_mhz = 2412;
      e.age_ms = 0;
      scan.entries.push_back(e);
    }
    return scan;
  }

  // Fingerprints on a grid of `spacing` meters, positions jittered by
  // N(0, pos_sigma) (the recorded position is the true one plus that error).
  std::vector<Fingerprint> Survey(int floor_index, double spacing,
                                  double pos_sigma, std::mt19937* rng) const {
    std::normal_distribution<double> jitter(0.0, pos_sigma);
    std::vector<Fingerprint> out;
    for (double y = spacing / 2; y < height; y += spacing) {
      for (double x = spacing / 2; x < width; x += spacing) {
        Fingerprint fp;
        fp.floor_index = floor_index;
        fp.scan = Sample(x, y, 0.0, rng);
        fp.x_m = std::clamp(x + jitter(*rng), 0.0, width);
        fp.y_m = std::clamp(y + jitter(*rng), 0.0, height);
        fp.position_sigma_m = pos_sigma;
        out.push_back(fp);
      }
    }
    return out;
  }
};

// Eight APs spread over a 60 m x 40 m floor, ids base + 1 .. base + 8.
inline SyntheticWorld EightApWorld(ApId base = 0x0011223344000000ull) {
  SyntheticWorld w;
  const double pos[8][2] = {{5, 5},   {30, 6}, {55, 5},  {8, 22},
                            {52, 20}, {6, 36}, {30, 34}, {56, 36}};
  for (int k = 0; k < 8; ++k) {
    SyntheticAp ap;
    ap.id = base + k + 1;
    ap.x = pos[k][0];
    ap.y = pos[k][1];
    w.aps.push_back(ap);
  }
  return w;
}

// The heat maps of `world` on one 60 m x 40 m floor "F1", surveyed on a 2 m grid (0.5 m
// position noise) with `seed`; null (and a test failure) if the build fails.
inline std::shared_ptr<WifiModel> SurveyedOneFloorModel(const SyntheticWorld& world,
                                                        uint32_t seed) {
  std::mt19937 rng(seed);
  std::string why;
  auto model = std::make_shared<WifiModel>();
  if (!WifiModel::Build({{0, "F1", 60, 40}}, world.Survey(0, 2.0, 0.5, &rng), {}, model.get(),
                        &why)) {
    ADD_FAILURE() << why;
    return nullptr;
  }
  return model;
}

}  // namespace xins::engine::testing

#endif  // XINS_TESTS_ENGINE_X_SYNTHETIC_WIFI_H_
