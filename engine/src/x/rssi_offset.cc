#include "xins/engine/x/rssi_offset.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace xins::engine {
namespace {

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

}  // namespace

bool RssiOffsetOptions::IsValid(std::string* why) const {
  if (!std::isfinite(prior_offset_db)) return Fail(why, "bad prior offset");
  if (!(prior_weight > 0.0) || !std::isfinite(prior_weight) ||
      !(max_weight >= prior_weight) || !std::isfinite(max_weight)) {
    return Fail(why, "need 0 < prior_weight <= max_weight, finite");
  }
  if (!(max_abs_offset_db > 0.0) || !std::isfinite(max_abs_offset_db)) {
    return Fail(why, "max_abs_offset_db must be positive");
  }
  if (!(min_p_heard >= 0.0 && min_p_heard <= 1.0) ||
      !std::isfinite(min_mean_dbm)) {
    return Fail(why, "bad AP selection thresholds");
  }
  if (min_aps < 1) return Fail(why, "min_aps must be >= 1");
  if (max_age_ms < 0) return Fail(why, "max_age_ms must be >= 0");
  return true;
}

RssiOffsetEstimator::RssiOffsetEstimator(const RssiOffsetOptions& options)
    : options_(options) {
  if (!options_.IsValid(nullptr)) options_ = RssiOffsetOptions();
  offset_db_ = options_.prior_offset_db;
  weight_ = options_.prior_weight;
}

void RssiOffsetEstimator::Reset(double offset_db, double weight) {
  const double lim = options_.max_abs_offset_db;
  offset_db_ = std::isfinite(offset_db) ? std::clamp(offset_db, -lim, lim)
                                        : options_.prior_offset_db;
  weight_ = std::isfinite(weight)
                ? std::clamp(weight, options_.prior_weight, options_.max_weight)
                : options_.prior_weight;
}

void RssiOffsetEstimator::SaveState(StateWriter& w) const {
  w.F64(offset_db_);
  w.F64(weight_);
}

bool RssiOffsetEstimator::LoadState(StateReader& r) {
  double offset, weight;
  if (!r.F64(&offset) || !r.F64(&weight)) return false;
  if (!std::isfinite(offset) || std::fabs(offset) > options_.max_abs_offset_db ||
      !(weight >= options_.prior_weight && weight <= options_.max_weight)) {
    return r.Fail("the RSSI offset or its weight is out of range");
  }
  offset_db_ = offset;
  weight_ = weight;
  return true;
}

bool RssiOffsetEstimator::Update(const WifiModel& model, int floor, double x,
                                 double y, const WifiScan& scan) {
  if (floor < 0 || floor >= model.num_floors()) return false;
  if (!std::isfinite(x) || !std::isfinite(y)) return false;
  std::vector<double> residuals;
  residuals.reserve(scan.entries.size());
  WifiModel::Cell cell;
  for (const WifiEntry& e : scan.entries) {
    if (!std::isfinite(e.rssi_dbm) || e.age_ms > options_.max_age_ms) continue;
    const int ap = model.FindAp(floor, e.id);
    if (ap < 0) continue;
    if (!model.Lookup(floor, ap, x, y, false, &cell)) continue;
    if (cell.p_heard < options_.min_p_heard ||
        cell.mean_dbm < options_.min_mean_dbm) {
      continue;
    }
    residuals.push_back(e.rssi_dbm - cell.mean_dbm);
  }
  if (static_cast<int>(residuals.size()) < options_.min_aps) return false;
  const size_t mid = residuals.size() / 2;
  std::nth_element(residuals.begin(), residuals.begin() + mid, residuals.end());
  double median = residuals[mid];
  if (residuals.size() % 2 == 0) {
    const double lower =
        *std::max_element(residuals.begin(), residuals.begin() + mid);
    median = 0.5 * (median + lower);
  }
  const double lim = options_.max_abs_offset_db;
  median = std::clamp(median, -lim, lim);
  weight_ = std::min(weight_ + 1.0, options_.max_weight);
  offset_db_ += (median - offset_db_) / weight_;
  return true;
}

double EstimateOffsetByGridSearch(const WifiLikelihood& likelihood,
                                  const WifiScan& scan, int floor,
                                  const std::vector<Eigen::Vector2d>& positions,
                                  double min_db, double max_db,
                                  double step_db) {
  if (!(step_db > 0.0) || !(max_db >= min_db) || positions.empty() ||
      !std::isfinite(min_db) || !std::isfinite(max_db)) {
    return 0.0;
  }
  const int n =
      std::min(10000, static_cast<int>((max_db - min_db) / step_db) + 1);
  double best_offset = 0.0;
  double best = -std::numeric_limits<double>::infinity();
  PreparedScan prepared;
  for (int k = 0; k < n; ++k) {
    const double d = min_db + k * step_db;
    likelihood.Prepare(scan, floor, d, &prepared);
    double ll = -std::numeric_limits<double>::infinity();
    for (const Eigen::Vector2d& p : positions) {
      ll = std::max(ll, likelihood.RawLogProbabilityAt(prepared, p.x(), p.y()));
    }
    if (ll > best) {
      best = ll;
      best_offset = d;
    }
  }
  return best_offset;
}

}  // namespace xins::engine
