// X signals behind one interface (XINS "X Signals and Landmark Detection":
// "X signals can be GPS and WiFi"; here also GPS fixes and peer fixes, as
// likelihoods behind the same interface as WiFi).
//
// An XSignalLikelihood answers log p(z | floor, x, y) for one observation z,
// up to a constant; the particle filter adds it to a particle's log-weight.
//
// GPS. A venue georeference maps WGS-84 (lat, lon) to the floor frame:
// local east/north by an equirectangular projection about the origin
// (error < 1 cm over a few hundred meters),
//   e = R (lon - lon0) cos(lat0),  n = R (lat - lat0),  R = 6371008.8 m,
// then the floor frame is rotated by rotation_rad (counter-clockwise from
// east to the floor's x axis) and shifted by (origin_x_m, origin_y_m), the
// floor-frame position of (lat0, lon0):
//   x = origin_x + cos(t) e + sin(t) n,  y = origin_y - sin(t) e + cos(t) n.
// The fix's reported accuracy a (Android: 68 % radius) is taken as an
// isotropic 1-sigma, floored at min_sigma_m:
//   log p = -|P - z|^2 / (2 s^2) - log(2 pi s^2),  s = max(a, min_sigma_m).
// GPS carries no floor: the same value on every floor.
//
// Peer fix. Another device at (floor_p, x_p, y_p) with sigma s_p reports
// being at distance d (sigma s_d) from us (e.g. a BLE range; d = 0 for
// "same place"). With s^2 = s_p^2 + s_d^2 + own_sigma^2:
//   log p = -(|P - P_p| - d)^2 / (2 s^2) - log(sqrt(2 pi) s)
//           + (floor == floor_p ? 0 : log p_other_floor).
#ifndef XINS_ENGINE_X_X_SIGNAL_H_
#define XINS_ENGINE_X_X_SIGNAL_H_

#include <vector>

#include "xins/engine/x/wifi_likelihood.h"

namespace xins::engine {

class XSignalLikelihood {
 public:
  virtual ~XSignalLikelihood() = default;
  // Log-likelihood at a position (floor index, floor-frame meters). Finite.
  virtual double LogLikelihood(int floor, double x, double y) const = 0;
  // LogLikelihood at many positions (a particle cloud): (*out)[i] is
  // bit-for-bit LogLikelihood(floor[i], x[i], y[i]). The default loops; the
  // WiFi scan walks one AP's heat map over all the positions of a floor
  // before the next AP's, which keeps that AP's tiles in cache (particle
  // by particle, every heard AP would be a cache miss).
  virtual void LogLikelihoods(const std::vector<int>& floor, const std::vector<double>& x,
                              const std::vector<double>& y, std::vector<double>* out) const;
  // Whether the signal's error is correlated along a walk (WiFi and iBeacon fixes from survey
  // heat maps), so that the filter evaluates it at position + bias
  // (ParticleFilterOptions::wifi_bias_sigma_m). GPS and peer fixes: false.
  virtual bool CorrelatedAlongWalk() const { return false; }
};

struct Georeference {
  double origin_lat_deg = 0.0;
  double origin_lon_deg = 0.0;
  double origin_x_m = 0.0;
  double origin_y_m = 0.0;
  double rotation_rad = 0.0;
  bool IsValid(std::string* why) const;
  // WGS-84 to floor frame (see the file comment).
  void ToLocal(double lat_deg, double lon_deg, double* x, double* y) const;
};

struct GpsFix {
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double accuracy_m = 0.0;
};

class GpsFixLikelihood : public XSignalLikelihood {
 public:
  GpsFixLikelihood(const Georeference& geo, const GpsFix& fix,
                   double min_sigma_m = 3.0);
  double LogLikelihood(int floor, double x, double y) const override;
  double x() const { return x_; }
  double y() const { return y_; }
  double sigma() const { return sigma_; }

 private:
  double x_ = 0.0, y_ = 0.0, sigma_ = 1.0;
};

struct PeerFix {
  int floor = 0;  // Index in the venue.
  double x_m = 0.0;
  double y_m = 0.0;
  double sigma_m = 1.0;     // The peer's own uncertainty.
  double distance_m = 0.0;  // Reported range to the peer.
  double distance_sigma_m = 1.0;
};

class PeerFixLikelihood : public XSignalLikelihood {
 public:
  PeerFixLikelihood(const PeerFix& fix, double own_sigma_m = 0.0,
                    double p_other_floor = 0.01);
  double LogLikelihood(int floor, double x, double y) const override;

 private:
  PeerFix fix_;
  double sigma_ = 1.0;
  double log_other_floor_ = 0.0;
};

// Coverage flattening of a cloud's WiFi values (WifiScanLikelihood::LogLikelihoods).
// Where the survey is thin, the heat map holds its prior (wifi_model.h: an AP weak
// and rarely heard), said with confidence: wrong near an AP whose fingerprints lie
// 10 m away, and a pull onto the surveyed paths for every particle that is not on
// one. So, for a cloud with values l_i and best value l* = max_j l_j,
//   l'_i = c_i l_i + (1 - c_i) (l* - margin),   c_i = W_i / (W_i + half_coverage),
// W_i the survey's kernel weight at the particle (WifiModel::CoverageAt, about the
// number of scans within the bandwidth): an unsurveyed particle is "plausible, margin
// below the best", neither killed nor favoured by the scan, and steps and walls decide
// there; a well surveyed one keeps its value. half_coverage 0 turns it off. A single
// point (LogLikelihood) has no cloud and gets its raw value.
// half_coverage >= 0, margin >= 0; the session's default (SessionOptions::wifi_flattening) is
// half_coverage 2, margin 3 (docs/tuning.md).
struct CoverageFlattening {
  double half_coverage = 0.0;  // Kernel-weight units; 0: off.
  double margin = 3.0;         // Tempered nats below the cloud's best.
  bool IsValid(std::string* why) const;
};

// A WiFi scan as an X signal: the tempered log GetWiFiProbabilityAt, with
// the scan prepared against a floor on its first use there (the heard-AP terms
// are the same set on every floor, so values compare across floors; a cloud is
// mostly on one floor of many). The lazy preparation makes an object usable
// from one thread at a time, as a filter uses it.
class WifiScanLikelihood : public XSignalLikelihood {
 public:
  // `likelihood` must outlive this object. Precondition: flattening.IsValid().
  WifiScanLikelihood(const WifiLikelihood* likelihood, const WifiScan& scan,
                     double offset_db, const CoverageFlattening& flattening = {});
  double LogLikelihood(int floor, double x, double y) const override;
  void LogLikelihoods(const std::vector<int>& floor, const std::vector<double>& x,
                      const std::vector<double>& y, std::vector<double>* out) const override;
  bool CorrelatedAlongWalk() const override { return true; }

 private:
  void RawLogLikelihoods(const std::vector<int>& floor, const std::vector<double>& x,
                         const std::vector<double>& y, std::vector<double>* out) const;

  const PreparedScan& Prepared(int floor) const;  // 0 <= floor < num_floors

  const WifiLikelihood* likelihood_;
  CoverageFlattening flattening_;
  WifiScan scan_;
  double offset_db_ = 0.0;
  mutable std::vector<PreparedScan> prepared_;  // Per floor, once is_prepared_.
  mutable std::vector<char> is_prepared_;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_X_X_SIGNAL_H_
