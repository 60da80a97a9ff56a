#include "xins/engine/fusion/landmark_preference.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace xins::engine {

void LandmarkPreference::LogLikelihoods(const std::vector<int>& floor,
                                        const std::vector<double>& x,
                                        const std::vector<double>& y,
                                        std::vector<double>* out) const {
  inner_->LogLikelihoods(floor, x, y, out);
  const size_t n = out->size();
  if (n == 0 || floor.size() < n || x.size() < n || y.size() < n) return;
  double best = -std::numeric_limits<double>::infinity();
  for (double v : *out) best = std::max(best, v);
  if (!std::isfinite(best)) return;
  const int floors = static_cast<int>(venue_->floors().size());
  for (int f = 0; f < floors; ++f) {
    const LandmarkIndex& landmarks = venue_->floors()[f].landmarks;
    if (landmarks.empty()) continue;
    std::vector<WifiLocationCandidate> candidates;
    for (size_t i = 0; i < n; ++i) {
      if (floor[i] != f) continue;
      const double possibility = std::exp((*out)[i] - best);
      if (possibility >= options_.wifi_threshold) {
        candidates.push_back({Vec2(x[i], y[i]), possibility});
      }
    }
    if (candidates.empty()) continue;  // No WiFi support on this floor.
    const LandmarkSupport support = ComputeLandmarkSupport(candidates, landmarks, options_);
    for (size_t i = 0; i < n; ++i) {
      if (floor[i] != f) continue;
      if (GetLandmark(Vec2(x[i], y[i]), support, InsHint(), landmarks, options_) >= 0) {
        (*out)[i] = best;
      }
    }
  }
}

}  // namespace xins::engine
