#include "xins/engine/fusion/smoother.h"

#include <algorithm>
#include <cmath>

#include "Eigen/LU"

namespace xins::engine {

void TrajectorySmoother::Add(SmootherRecord record) {
  if (!records_.empty()) record.t_us = std::max(record.t_us, records_.back().t_us);
  records_.push_back(record);
  while (records_.size() > max_records_) {
    records_.pop_front();
    ++dropped_;
    records_.front().chained = false;  // its predecessor is gone
  }
}

size_t TrajectorySmoother::IndexAtOrAfter(int64_t t_us) const {
  auto it = std::lower_bound(records_.begin(), records_.end(), t_us,
                             [](const SmootherRecord& r, int64_t t) { return r.t_us < t; });
  return static_cast<size_t>(it - records_.begin());
}

std::vector<SmoothedPoint> TrajectorySmoother::SmoothFrom(size_t first) const {
  std::vector<SmoothedPoint> out;
  if (first >= records_.size()) return out;
  out.resize(records_.size() - first);
  const size_t last = records_.size() - 1;
  Vec2 m = records_[last].mean;
  Mat2 p = records_[last].cov;
  for (size_t k = last + 1; k-- > first;) {
    const SmootherRecord& r = records_[k];
    if (k < last) {
      const SmootherRecord& next = records_[k + 1];
      if (next.chained && next.floor == r.floor) {
        // G = C (P^-)^-1, with P^- regularised: a cloud collapsed onto a few particles has a
        // near-singular covariance.
        const Mat2 pred = next.pred_cov + 1e-6 * Mat2::Identity();
        const Mat2 g = next.cross * pred.inverse();
        m = r.mean + g * (m - next.pred_mean);
        p = r.cov + g * (p - next.pred_cov) * g.transpose();
        p = 0.5 * (p + p.transpose());
        // (A covariance can come out slightly indefinite in floating point; keep it PSD.)
        if (!(p.trace() >= 0) || !m.allFinite()) {
          m = r.mean;
          p = r.cov;
        }
      } else {
        m = r.mean;  // a segment starts after k: k is the last of its own
        p = r.cov;
      }
    }
    out[k - first] = {r.t_us, r.floor, m, p};
  }
  return out;
}

double Radius68(const Mat2& cov) {
  const double var = std::max(0.0, 0.5 * cov.trace());
  return 1.5096 * std::sqrt(var);  // sqrt(-2 ln(1 - 0.68))
}

}  // namespace xins::engine
