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
  auto landmarks_of = [&](int f) -> const LandmarkIndex* {
    if (f < 0 || f >= floors || venue_->floors()[f].landmarks.empty()) return nullptr;
    return &venue_->floors()[f].landmarks;
  };
  // One pass: S per floor, in particle order.
  std::vector<std::vector<WifiLocationCandidate>> candidates(floors);
  for (size_t i = 0; i < n; ++i) {
    if (landmarks_of(floor[i]) == nullptr) continue;
    const double possibility = std::exp((*out)[i] - best);
    if (possibility >= options_.wifi_threshold) {
      candidates[floor[i]].push_back({Vec2(x[i], y[i]), possibility});
    }
  }
  // The floors where S supports some landmark (a floor without candidates has no WiFi
  // support at all, and so no preference).
  std::vector<LandmarkSupport> support(floors);
  std::vector<char> any(floors, 0);
  for (int f = 0; f < floors; ++f) {
    if (candidates[f].empty()) continue;
    support[f] = ComputeLandmarkSupport(candidates[f], *landmarks_of(f), options_);
    any[f] = std::any_of(support[f].supported.begin(), support[f].supported.end(),
                         [](uint8_t s) { return s != 0; });
  }
  // Second pass: only particles on such a floor are looked up.
  for (size_t i = 0; i < n; ++i) {
    const int f = floor[i];
    if (f < 0 || f >= floors || !any[f]) continue;
    if (GetLandmark(Vec2(x[i], y[i]), support[f], InsHint(), *landmarks_of(f), options_) >= 0) {
      (*out)[i] = best;
    }
  }
}

}  // namespace xins::engine
