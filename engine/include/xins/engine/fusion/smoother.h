// Trajectory smoothing: the estimate of a moment improved with what came after it.
//
// The particle filter (particle_filter.h) gives p(x_k | z_1..k), the position at event k given
// the evidence up to it. Evidence that comes later (a wall met, a turn matched, a scan) also
// says where the walker was before. The smoother runs the Rauch-Tung-Striebel backward pass on
// the filter's Gaussian summary (Rauch, Tung and Striebel, AIAA J. 1965; Saerkkae, "Bayesian
// Filtering and Smoothing", 2013, sec. 8.2), one record per filter event k:
//   filtered     m_k, P_k            the cloud's weighted mean and covariance after event k;
//   predicted    m_k^-, P_k^-        the cloud before event k's correction (for a step, after
//                                    propagation, eqs. (4)-(6), with the weights before the
//                                    walls; for a WiFi or other X observation, the previous
//                                    filtered values, since the position does not move);
//   cross        C_k = Cov(x_{k-1}, x_k^-)   the same particles before and after propagation.
// Backward, from the last record n (m_n^s = m_n, P_n^s = P_n):
//   G_k = C_{k+1} (P_{k+1}^-)^-1
//   m_k^s = m_k + G_k (m_{k+1}^s - m_{k+1}^-)
//   P_k^s = P_k + G_k (P_{k+1}^s - P_{k+1}^-) G_k^T.
// The moments come from the particles themselves, so the gain carries the filter's actual
// motion noise; the walls act through the filtered moments (the forward pass applied them).
// A record that starts a new segment (the filter was initialised or re-seeded, changed floor,
// or every particle hit a wall) has no predecessor: the backward pass stops there, so no
// smoothing crosses a jump of the filter.
//
// Two uses (SessionEngine): a fixed lag (the estimate lag_s ago, smoothed with everything
// since: revised estimates streamed beside the live ones), and the whole trajectory at the end
// of a session. The history keeps at most max_records records (the oldest dropped); a record
// is about 150 bytes.
#ifndef XINS_ENGINE_FUSION_SMOOTHER_H_
#define XINS_ENGINE_FUSION_SMOOTHER_H_

#include <cstdint>
#include <deque>
#include <vector>

#include "xins/engine/map/geometry.h"

namespace xins::engine {

// The filter's Gaussian summary at one event (see the file comment).
struct SmootherRecord {
  int64_t t_us = 0;
  int floor = 0;
  Vec2 mean = Vec2::Zero();
  Mat2 cov = Mat2::Zero();
  Vec2 pred_mean = Vec2::Zero();
  Mat2 pred_cov = Mat2::Zero();
  Mat2 cross = Mat2::Zero();
  // False: no predecessor (a new segment); pred_* and cross are then unused.
  bool chained = false;
};

struct SmoothedPoint {
  int64_t t_us = 0;
  int floor = 0;
  Vec2 position = Vec2::Zero();
  Mat2 cov = Mat2::Zero();
};

class TrajectorySmoother {
 public:
  explicit TrajectorySmoother(size_t max_records = 20000) : max_records_(max_records) {}

  // Appends a record. Times must not decrease (an earlier one is taken at the last time).
  void Add(SmootherRecord record);
  bool empty() const { return records_.empty(); }
  size_t size() const { return records_.size(); }
  const SmootherRecord& back() const { return records_.back(); }
  const SmootherRecord& at(size_t i) const { return records_[i]; }

  // The smoothed points of the records from index `first` to the last (the backward pass from
  // the last record down to `first`, across segment starts only within each segment).
  std::vector<SmoothedPoint> SmoothFrom(size_t first) const;
  // The whole kept history, smoothed.
  std::vector<SmoothedPoint> SmoothAll() const { return SmoothFrom(0); }
  // Index of the first record at or after t_us (size() if none).
  size_t IndexAtOrAfter(int64_t t_us) const;
  // Absolute index of record i, counting the dropped ones (stable across Add).
  uint64_t AbsoluteIndex(size_t i) const { return dropped_ + i; }
  uint64_t dropped() const { return dropped_; }

 private:
  size_t max_records_;
  uint64_t dropped_ = 0;
  std::deque<SmootherRecord> records_;
};

// The radius (m) of the 68% disc of a 2-D Gaussian with covariance `cov`, for reporting as an
// estimate's uncertainty: for an isotropic sigma it is 1.515 sigma (the chi-square 2-dof 68%
// quantile, sqrt(-2 ln 0.32)); an elongated one is taken at its mean variance.
double Radius68(const Mat2& cov);

}  // namespace xins::engine

#endif  // XINS_ENGINE_FUSION_SMOOTHER_H_
