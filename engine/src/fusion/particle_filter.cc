#include "xins/engine/fusion/particle_filter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <unordered_set>

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

double WrapAngle(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

}  // namespace

bool ParticleFilterOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (min_particles < 1) return fail("min_particles must be >= 1");
  if (max_particles < min_particles) return fail("max_particles must be >= min_particles");
  if (max_particles > 1000000) return fail("max_particles must be <= 1000000");
  if (initial_particles < min_particles || initial_particles > max_particles) {
    return fail("initial_particles must be within [min_particles, max_particles]");
  }
  if (!(kld_epsilon > 0 && kld_epsilon < 1)) return fail("kld_epsilon must be in (0, 1)");
  if (!(kld_z > 0)) return fail("kld_z must be > 0");
  if (!(bin_size_m > 0) || !(bin_heading_rad > 0)) return fail("bin sizes must be > 0");
  if (!(resample_ess_fraction >= 0 && resample_ess_fraction <= 1)) {
    return fail("resample_ess_fraction must be in [0, 1]");
  }
  for (double s : {sigma_length_frac, sigma_heading_rad, sigma_offset_rad, sigma_scale,
                   initial_scale_sigma, initial_offset_sigma_rad, vem_kappa}) {
    if (!(s >= 0) || !std::isfinite(s)) return fail("noise parameters must be finite and >= 0");
  }
  if (!(min_scale > 0 && max_scale >= min_scale)) return fail("need 0 < min_scale <= max_scale");
  if (!(recovery_margin >= 0)) return fail("recovery_margin must be >= 0");
  if (!(offset_prior_weight >= 0 && offset_prior_weight <= 1)) {
    return fail("offset_prior_weight must be in [0, 1]");
  }
  if (!(wall_crossing_floor >= 0 && wall_crossing_floor <= 1)) {
    return fail("wall_crossing_floor must be in [0, 1]");
  }
  return true;
}

ParticleFilter::ParticleFilter(const std::vector<const FloorPlan*>& floors,
                               const ParticleFilterOptions& options, uint64_t seed)
    : floors_(floors), options_(options), rng_(seed) {}

bool ParticleFilter::SampleFromHypotheses(const std::vector<PositionHypothesis>& h,
                                          double total_weight, int* floor, Vec2* p) {
  double u = Uniform() * total_weight;
  size_t k = 0;
  for (; k + 1 < h.size(); ++k) {
    if (h[k].weight > 0) u -= h[k].weight;
    if (u < 0) break;
  }
  const PositionHypothesis& hyp = h[k];
  if (hyp.floor < 0 || hyp.floor >= static_cast<int>(floors_.size())) return false;
  const FloorPlan* plan = floors_[hyp.floor];
  *floor = hyp.floor;
  for (int attempt = 0; attempt < 20; ++attempt) {
    Vec2 q = hyp.position + hyp.sigma_m * Vec2(Gaussian(), Gaussian());
    if (plan->empty() || plan->IsWalkable(q)) {
      *p = q;
      return true;
    }
  }
  if (plan->ProjectToWalkable(hyp.position, 3 * hyp.sigma_m + 5.0, p)) return true;
  return plan->SampleWalkablePoint(rng_, p);
}

bool ParticleFilter::Initialize(const std::vector<PositionHypothesis>& hypotheses) {
  double total = 0;
  for (const auto& h : hypotheses) {
    if (h.weight > 0 && std::isfinite(h.weight) && h.sigma_m > 0 && h.position.allFinite()) {
      total += h.weight;
    }
  }
  if (!(total > 0)) return false;
  const int n = options_.initial_particles;
  x_.clear();
  y_.clear();
  offset_.clear();
  scale_.clear();
  floor_.clear();
  landmark_.clear();
  for (int i = 0; i < n * 3 && static_cast<int>(x_.size()) < n; ++i) {
    int floor = 0;
    Vec2 p;
    if (!SampleFromHypotheses(hypotheses, total, &floor, &p)) continue;
    x_.push_back(p.x());
    y_.push_back(p.y());
    floor_.push_back(floor);
    landmark_.push_back(-1);
    const bool prior = options_.offset_known || Uniform() < options_.offset_prior_weight;
    offset_.push_back(prior ? options_.initial_offset_rad +
                                  options_.initial_offset_sigma_rad * Gaussian()
                            : (Uniform() * 2 - 1) * kPi);
    scale_.push_back(std::clamp(1.0 + options_.initial_scale_sigma * Gaussian(),
                                options_.min_scale, options_.max_scale));
  }
  if (x_.empty()) return false;
  w_.assign(x_.size(), 1.0 / x_.size());
  collapsed_ = false;
  return true;
}

void ParticleFilter::Step(const StepInput& step) {
  if (!initialized() || !std::isfinite(step.length_m) || !std::isfinite(step.yaw_rad)) return;
  last_yaw_ = step.yaw_rad;
  const size_t n = x_.size();
  scratch_x_.resize(n);
  scratch_y_.resize(n);
  std::vector<double>& new_w = scratch_w_;
  new_w.resize(n);
  const bool use_vem = options_.vem_kappa > 0 && step.vem_confidence > 0 &&
                       std::isfinite(step.vem_axis_rad);
  const double kappa = options_.vem_kappa * std::clamp(step.vem_confidence, 0.0, 1.0);
  double sum = 0;
  for (size_t i = 0; i < n; ++i) {
    offset_[i] = WrapAngle(offset_[i] + options_.sigma_offset_rad * Gaussian());
    scale_[i] = std::clamp(scale_[i] + options_.sigma_scale * Gaussian(), options_.min_scale,
                           options_.max_scale);
    const double l = step.length_m * scale_[i] * (1 + options_.sigma_length_frac * Gaussian());
    const double theta = step.yaw_rad + offset_[i] + options_.sigma_heading_rad * Gaussian();
    const Vec2 a(x_[i], y_[i]);
    const Vec2 b = a + std::max(0.0, l) * Vec2(std::sin(theta), std::cos(theta));
    scratch_x_[i] = b.x();
    scratch_y_[i] = b.y();
    double p = 1.0;
    if (options_.use_walls) {
      p = floors_[floor_[i]]->GetCrossPossibility(a, b);
      if (p <= 0) p = options_.wall_crossing_floor;
    }
    if (use_vem && p > 0) p *= std::exp(kappa * (std::cos(2 * (theta - step.vem_axis_rad)) - 1));
    new_w[i] = w_[i] * p;
    sum += new_w[i];
    if (!(p > 0)) {  // dead: leave it where it was, with no weight, until resampled
      scratch_x_[i] = a.x();
      scratch_y_[i] = a.y();
    }
  }
  if (!(sum > 0) || !std::isfinite(sum)) {
    collapsed_ = true;  // every particle hit a wall: keep the pre-step cloud
    return;
  }
  collapsed_ = false;
  x_.swap(scratch_x_);
  y_.swap(scratch_y_);
  for (size_t i = 0; i < n; ++i) w_[i] = new_w[i] / sum;
  MaybeResample();
}

void ParticleFilter::Observe(const XSignalLikelihood& observation, double tempering,
                             const std::vector<PositionHypothesis>& recovery,
                             double recovery_fraction) {
  if (!initialized()) return;
  const size_t n = x_.size();
  std::vector<double>& ll = scratch_w_;
  double best = -std::numeric_limits<double>::infinity();
  observation.LogLikelihoods(floor_, x_, y_, &ll);  // sizes ll to n
  for (size_t i = 0; i < n; ++i) {
    ll[i] *= tempering;
    if (std::isnan(ll[i])) ll[i] = -std::numeric_limits<double>::infinity();
    best = std::max(best, ll[i]);
  }
  // Is the cloud far from the evidence? Compare with the hypotheses' own fit.
  double best_hyp = -std::numeric_limits<double>::infinity();
  for (const auto& h : recovery) {
    if (h.floor >= 0 && h.floor < static_cast<int>(floors_.size())) {
      best_hyp = std::max(best_hyp, tempering * observation.LogLikelihood(h.floor, h.position.x(), h.position.y()));
    }
  }
  const bool lost = !std::isfinite(best) || (std::isfinite(best_hyp) && best < best_hyp - options_.recovery_margin);
  if (lost && !recovery.empty()) {
    double total = 0;
    for (const auto& h : recovery) total += std::max(0.0, h.weight);
    const size_t k = std::isfinite(best) ? static_cast<size_t>(recovery_fraction * n) : n;
    for (size_t j = 0; j < k && total > 0; ++j) {
      const size_t i = static_cast<size_t>(Uniform() * n) % n;
      int floor;
      Vec2 p;
      if (!SampleFromHypotheses(recovery, total, &floor, &p)) continue;
      x_[i] = p.x();
      y_[i] = p.y();
      floor_[i] = floor;
      w_[i] = 1.0 / n;
      ll[i] = tempering * observation.LogLikelihood(floor, p.x(), p.y());
      if (std::isnan(ll[i])) ll[i] = -std::numeric_limits<double>::infinity();
      best = std::max(best, ll[i]);
    }
    Normalize();
  }
  if (!std::isfinite(best)) return;  // nothing can explain it; ignore the observation
  double sum = 0;
  for (size_t i = 0; i < n; ++i) {
    w_[i] *= std::exp(ll[i] - best);
    sum += w_[i];
  }
  if (!(sum > 0)) {
    w_.assign(n, 1.0 / n);
    return;
  }
  for (double& w : w_) w /= sum;
  collapsed_ = false;
  MaybeResample();
}

void ParticleFilter::ChangeFloor(const std::vector<int>& floor_ordinals, int delta) {
  if (!initialized() || delta == 0) return;
  std::map<int, int> by_ordinal;
  for (size_t f = 0; f < floor_ordinals.size() && f < floors_.size(); ++f) {
    by_ordinal[floor_ordinals[f]] = static_cast<int>(f);
  }
  for (size_t i = 0; i < x_.size(); ++i) {
    if (floor_[i] >= static_cast<int>(floor_ordinals.size())) continue;
    auto it = by_ordinal.find(floor_ordinals[floor_[i]] + delta);
    if (it == by_ordinal.end()) continue;
    const FloorPlan* plan = floors_[it->second];
    Vec2 p(x_[i], y_[i]);
    if (!plan->empty() && !plan->IsWalkable(p) && !plan->ProjectToWalkable(p, 10.0, &p)) {
      if (!plan->SampleWalkablePoint(rng_, &p)) continue;
    }
    floor_[i] = it->second;
    x_[i] = p.x();
    y_[i] = p.y();
  }
}

void ParticleFilter::Normalize() {
  double sum = 0;
  for (double w : w_) sum += w;
  if (!(sum > 0)) {
    w_.assign(w_.size(), 1.0 / w_.size());
    return;
  }
  for (double& w : w_) w /= sum;
}

double ParticleFilter::EffectiveSampleSize() const {
  double s2 = 0;
  for (double w : w_) s2 += w * w;
  return s2 > 0 ? 1.0 / s2 : 0.0;
}

void ParticleFilter::MaybeResample() {
  if (EffectiveSampleSize() < options_.resample_ess_fraction * x_.size()) Resample();
}

int ParticleFilter::KldTarget(int bins) const {
  if (bins <= 1) return options_.min_particles;
  const double k1 = bins - 1;
  const double a = 2.0 / (9.0 * k1);
  const double c = 1.0 - a + std::sqrt(a) * options_.kld_z;
  const double n = k1 / (2.0 * options_.kld_epsilon) * c * c * c;
  return static_cast<int>(std::min<double>(std::ceil(n), options_.max_particles));
}

void ParticleFilter::Resample() {
  const size_t n = x_.size();
  // Cumulative weights for multinomial draws by binary search.
  std::vector<double> cdf(n);
  double acc = 0;
  for (size_t i = 0; i < n; ++i) cdf[i] = (acc += w_[i]);
  auto draw = [&]() {
    const double u = Uniform() * acc;
    size_t i = std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin();
    return std::min(i, n - 1);
  };
  const int target_fixed = static_cast<int>(n);
  std::vector<double> nx, ny, noff, nscale;
  std::vector<int> nfloor, nlandmark;
  std::unordered_set<uint64_t> bins;
  int target = options_.fixed_count ? target_fixed : options_.min_particles;
  while (static_cast<int>(nx.size()) < options_.max_particles) {
    const size_t i = draw();
    nx.push_back(x_[i]);
    ny.push_back(y_[i]);
    noff.push_back(offset_[i]);
    nscale.push_back(scale_[i]);
    nfloor.push_back(floor_[i]);
    nlandmark.push_back(landmark_[i]);
    if (!options_.fixed_count) {
      const int64_t bx = static_cast<int64_t>(std::floor(x_[i] / options_.bin_size_m));
      const int64_t by = static_cast<int64_t>(std::floor(y_[i] / options_.bin_size_m));
      const int64_t bh = static_cast<int64_t>(
          std::floor((WrapAngle(last_yaw_ + offset_[i]) + kPi) / options_.bin_heading_rad));
      const uint64_t key = (static_cast<uint64_t>(bx & 0xFFFFF) << 40) ^
                           (static_cast<uint64_t>(by & 0xFFFFF) << 20) ^
                           (static_cast<uint64_t>(bh & 0xFF) << 12) ^
                           static_cast<uint64_t>(floor_[i] & 0xFFF);
      if (bins.insert(key).second) {
        target = std::max(options_.min_particles, KldTarget(static_cast<int>(bins.size())));
      }
    }
    if (static_cast<int>(nx.size()) >= target) break;
  }
  x_.swap(nx);
  y_.swap(ny);
  offset_.swap(noff);
  scale_.swap(nscale);
  floor_.swap(nfloor);
  landmark_.swap(nlandmark);
  w_.assign(x_.size(), 1.0 / x_.size());
}

FilterEstimate ParticleFilter::Estimate() const {
  FilterEstimate e;
  if (!initialized()) return e;
  std::map<int, double> floor_weight;
  for (size_t i = 0; i < x_.size(); ++i) floor_weight[floor_[i]] += w_[i];
  auto best = std::max_element(floor_weight.begin(), floor_weight.end(),
                               [](const auto& a, const auto& b) { return a.second < b.second; });
  e.floor = best->first;
  e.floor_probability = best->second;
  double sw = 0, mx = 0, my = 0, hs = 0, hc = 0, ms = 0;
  for (size_t i = 0; i < x_.size(); ++i) {
    if (floor_[i] != e.floor) continue;
    const double w = w_[i];
    sw += w;
    mx += w * x_[i];
    my += w * y_[i];
    hs += w * std::sin(last_yaw_ + offset_[i]);
    hc += w * std::cos(last_yaw_ + offset_[i]);
    ms += w * scale_[i];
  }
  if (!(sw > 0)) return e;
  mx /= sw;
  my /= sw;
  double var = 0;
  for (size_t i = 0; i < x_.size(); ++i) {
    if (floor_[i] != e.floor) continue;
    var += w_[i] * ((x_[i] - mx) * (x_[i] - mx) + (y_[i] - my) * (y_[i] - my));
  }
  e.valid = true;
  e.position = Vec2(mx, my);
  e.heading_rad = std::atan2(hs, hc);
  if (e.heading_rad < 0) e.heading_rad += 2 * kPi;
  e.uncertainty_m = std::sqrt(std::max(0.0, var / sw));
  e.particles = static_cast<int>(x_.size());
  e.mean_scale = ms / sw;
  return e;
}

}  // namespace xins::engine
