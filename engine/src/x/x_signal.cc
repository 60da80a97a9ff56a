#include "xins/engine/x/x_signal.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "xins/engine/angles.h"

namespace xins::engine {

void XSignalLikelihood::LogLikelihoods(const std::vector<int>& floor,
                                       const std::vector<double>& x,
                                       const std::vector<double>& y,
                                       std::vector<double>* out) const {
  const size_t n = std::min({floor.size(), x.size(), y.size()});
  out->resize(n);
  for (size_t i = 0; i < n; ++i) (*out)[i] = LogLikelihood(floor[i], x[i], y[i]);
}
namespace {

constexpr double kEarthRadiusM = 6371008.8;  // IUGG mean radius.
constexpr double kDeg = kPi / 180.0;

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

double SafeSigma(double s, double floor_s) {
  if (!std::isfinite(s) || s < floor_s) s = floor_s;
  return std::max(s, 1e-3);
}

}  // namespace

bool Georeference::IsValid(std::string* why) const {
  if (!std::isfinite(origin_lat_deg) || std::abs(origin_lat_deg) > 85.0) {
    return Fail(why, "origin latitude must be in [-85, 85] degrees");
  }
  if (!std::isfinite(origin_lon_deg) || std::abs(origin_lon_deg) > 180.0) {
    return Fail(why, "origin longitude must be in [-180, 180] degrees");
  }
  if (!std::isfinite(origin_x_m) || !std::isfinite(origin_y_m) ||
      !std::isfinite(rotation_rad)) {
    return Fail(why, "origin offset and rotation must be finite");
  }
  return true;
}

void Georeference::ToLocal(double lat_deg, double lon_deg, double* x,
                           double* y) const {
  double dlon = lon_deg - origin_lon_deg;
  if (dlon > 180.0) dlon -= 360.0;
  if (dlon < -180.0) dlon += 360.0;
  const double e =
      kEarthRadiusM * dlon * kDeg * std::cos(origin_lat_deg * kDeg);
  const double n = kEarthRadiusM * (lat_deg - origin_lat_deg) * kDeg;
  const double c = std::cos(rotation_rad), s = std::sin(rotation_rad);
  *x = origin_x_m + c * e + s * n;
  *y = origin_y_m - s * e + c * n;
}

GpsFixLikelihood::GpsFixLikelihood(const Georeference& geo, const GpsFix& fix,
                                   double min_sigma_m) {
  geo.ToLocal(fix.lat_deg, fix.lon_deg, &x_, &y_);
  if (!std::isfinite(x_) || !std::isfinite(y_)) x_ = y_ = 0.0;
  sigma_ =
      SafeSigma(fix.accuracy_m, std::isfinite(min_sigma_m) ? min_sigma_m : 3.0);
}

double GpsFixLikelihood::LogLikelihood(int floor, double x, double y) const {
  const double dx = x - x_, dy = y - y_;
  double d2 = dx * dx + dy * dy;
  if (!std::isfinite(d2)) d2 = 1e12;
  return -d2 / (2.0 * sigma_ * sigma_) - std::log(2.0 * kPi * sigma_ * sigma_);
}

PeerFixLikelihood::PeerFixLikelihood(const PeerFix& fix, double own_sigma_m,
                                     double p_other_floor)
    : fix_(fix) {
  const double sp = SafeSigma(fix.sigma_m, 0.0);
  const double sd = SafeSigma(fix.distance_sigma_m, 0.0);
  const double so = std::isfinite(own_sigma_m) ? own_sigma_m : 0.0;
  sigma_ = std::max(1e-3, std::sqrt(sp * sp + sd * sd + so * so));
  if (!std::isfinite(fix_.distance_m) || fix_.distance_m < 0.0) {
    fix_.distance_m = 0.0;
  }
  if (!(p_other_floor > 0.0 && p_other_floor <= 1.0)) p_other_floor = 0.01;
  log_other_floor_ = std::log(p_other_floor);
}

double PeerFixLikelihood::LogLikelihood(int floor, double x, double y) const {
  double r = std::hypot(x - fix_.x_m, y - fix_.y_m) - fix_.distance_m;
  if (!std::isfinite(r)) r = 1e6;
  double lp = -r * r / (2.0 * sigma_ * sigma_) -
              std::log(std::sqrt(2.0 * kPi) * sigma_);
  if (floor != fix_.floor) lp += log_other_floor_;
  return lp;
}

bool CoverageFlattening::IsValid(std::string* why) const {
  if (!(half_coverage >= 0.0) || !std::isfinite(half_coverage) || !(margin >= 0.0) ||
      !std::isfinite(margin)) {
    if (why) *why = "coverage flattening: half_coverage and margin must be finite and >= 0";
    return false;
  }
  return true;
}

WifiScanLikelihood::WifiScanLikelihood(const WifiLikelihood* likelihood,
                                       const WifiScan& scan, double offset_db,
                                       const CoverageFlattening& flattening)
    : likelihood_(likelihood),
      flattening_(flattening.IsValid(nullptr) ? flattening : CoverageFlattening()),
      scan_(scan),
      offset_db_(offset_db),
      prepared_(likelihood_->model().num_floors()),
      is_prepared_(prepared_.size(), 0) {}

const PreparedScan& WifiScanLikelihood::Prepared(int floor) const {
  if (!is_prepared_[floor]) {
    likelihood_->Prepare(scan_, floor, offset_db_, &prepared_[floor]);
    is_prepared_[floor] = 1;
  }
  return prepared_[floor];
}

double WifiScanLikelihood::LogLikelihood(int floor, double x, double y) const {
  if (floor < 0 || floor >= static_cast<int>(prepared_.size())) return 0.0;
  return likelihood_->LogProbabilityAt(Prepared(floor), x, y);
}

void WifiScanLikelihood::LogLikelihoods(const std::vector<int>& floor,
                                        const std::vector<double>& x,
                                        const std::vector<double>& y,
                                        std::vector<double>* out) const {
  RawLogLikelihoods(floor, x, y, out);
  if (!(flattening_.half_coverage > 0.0) || out->empty()) return;
  double best = -std::numeric_limits<double>::infinity();
  for (double v : *out) best = std::max(best, v);
  if (!std::isfinite(best)) return;
  const double floor_value = best - flattening_.margin;
  const int floors = static_cast<int>(prepared_.size());
  const WifiModel& model = likelihood_->model();
  for (size_t i = 0; i < out->size(); ++i) {
    if (floor[i] < 0 || floor[i] >= floors) continue;
    const double w = model.CoverageAt(floor[i], x[i], y[i]);
    const double c = w / (w + flattening_.half_coverage);
    (*out)[i] = c * (*out)[i] + (1.0 - c) * floor_value;
  }
}

void WifiScanLikelihood::RawLogLikelihoods(const std::vector<int>& floor,
                                           const std::vector<double>& x,
                                           const std::vector<double>& y,
                                           std::vector<double>* out) const {
  const size_t n = std::min({floor.size(), x.size(), y.size()});
  const int floors = static_cast<int>(prepared_.size());
  if (n > 0 && n == x.size() && n == y.size() && floor[0] >= 0 && floor[0] < floors &&
      std::all_of(floor.begin(), floor.begin() + n, [&](int f) { return f == floor[0]; })) {
    likelihood_->LogProbabilities(Prepared(floor[0]), x, y, out);  // one floor: no gather
    return;
  }
  out->assign(n, 0.0);  // Unknown floors: 0, as LogLikelihood.
  std::vector<size_t> index;
  std::vector<double> fx, fy, ll;
  for (int f = 0; f < floors; ++f) {
    index.clear();
    fx.clear();
    fy.clear();
    for (size_t i = 0; i < n; ++i) {
      if (floor[i] != f) continue;
      index.push_back(i);
      fx.push_back(x[i]);
      fy.push_back(y[i]);
    }
    if (index.empty()) continue;
    likelihood_->LogProbabilities(Prepared(f), fx, fy, &ll);
    for (size_t k = 0; k < index.size(); ++k) (*out)[index[k]] = ll[k];
  }
}

}  // namespace xins::engine
