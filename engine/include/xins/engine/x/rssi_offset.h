// Device RSSI offset (device differences). Phones differ by
// several dB in reported RSSI for the same field; model it as a constant
// additive offset d: observed = survey + d. Every likelihood takes d
// (WifiLikelihood::Prepare's offset_db).
//
// Online estimate. At the current position estimate (floor, x, y), each
// heard AP that is well modelled there (in support, p_heard >=
// min_p_heard, mean >= min_mean_dbm: far from the noise floor, where
// truncation biases the mean) gives a residual r_a - mu_a(P). The scan's
// statistic is the median residual (robust to a few APs whose mean is off at
// a wrong P); scans with fewer than min_aps residuals are skipped. The
// statistic is clamped to +-max_abs_offset_db and folded into a running mean
// with a prior:
//   n <- min(n + 1, max_weight),  d <- d + (median - d) / n
// starting from (prior_offset_db, prior_weight). max_weight bounds the
// memory (an exponential forgetting over ~max_weight scans). The state
// (offset_db, weight) can be stored per device model and restored with
// Reset to start the next session of that model from it.
//
// EstimateOffsetByGridSearch: the offset on a grid maximising the best
// likelihood over the candidate positions (slow; for initialisation).
#ifndef XINS_ENGINE_X_RSSI_OFFSET_H_
#define XINS_ENGINE_X_RSSI_OFFSET_H_

#include <string>
#include <vector>

#include "Eigen/Core"
#include "xins/engine/state_io.h"
#include "xins/engine/x/wifi_likelihood.h"
#include "xins/engine/x/wifi_model.h"
#include "xins/engine/x/wifi_types.h"

namespace xins::engine {

struct RssiOffsetOptions {
  double prior_offset_db = 0.0;
  double prior_weight = 1.0;  // Pseudo-scans behind the prior.
  double max_weight = 30.0;
  double max_abs_offset_db = 25.0;
  double min_p_heard = 0.5;
  double min_mean_dbm = -85.0;
  int min_aps = 3;
  int max_age_ms = 2000;  // Only fresh entries.

  bool IsValid(std::string* why) const;
};

class RssiOffsetEstimator {
 public:
  explicit RssiOffsetEstimator(const RssiOffsetOptions& options = {});

  // Restores a stored state (e.g. the device model's).
  void Reset(double offset_db, double weight);

  // Folds in one scan at the estimate (floor, x, y). Returns false (state
  // unchanged) if the scan has fewer than min_aps usable residuals.
  bool Update(const WifiModel& model, int floor, double x, double y,
              const WifiScan& scan);

  double offset_db() const { return offset_db_; }
  double weight() const { return weight_; }

  // (offset_db, weight) exactly (state_io.h); LoadState refuses non-finite values or a weight
  // outside [prior_weight, max_weight], and then leaves the estimator as it was.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);

 private:
  RssiOffsetOptions options_;
  double offset_db_;
  double weight_;
};

// Offset in [min_db, max_db] (step step_db) maximising
// max_{P in positions} log L(P; offset) on `floor`.
double EstimateOffsetByGridSearch(const WifiLikelihood& likelihood,
                                  const WifiScan& scan, int floor,
                                  const std::vector<Eigen::Vector2d>& positions,
                                  double min_db, double max_db, double step_db);

}  // namespace xins::engine

#endif  // XINS_ENGINE_X_RSSI_OFFSET_H_
