#include "xins/engine/fusion/particle_filter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "step_kernel.h"
#include "xins/engine/angles.h"
#include "xins/engine/fusion/fast_trig.h"

namespace xins::engine {
namespace {



// floor(v) as an integer without a libm call; |v| is clamped to 1e15 first.
int64_t FloorToInt(double v) {
  v = std::clamp(v, -1e15, 1e15);
  const int64_t i = static_cast<int64_t>(v);
  return i - (v < static_cast<double>(i));
}

// Per-thread working memory of Step, Observe and Resample (see "Speed" in the
// header): a session's filter runs on one thread at a time, so the buffers
// that live only within one call are the thread's, not each filter's, and a
// server with thousands of sessions keeps one set per worker thread.
struct Scratch {
  std::vector<double> noise, x, y, offset, scale, vem_w, w, wall_p, cdf, bx, by;
  std::vector<int> floor;
  std::vector<uint32_t> open;
  // KLD-sampling's set of occupied bins: open addressing, stamped per
  // resampling so that it is never cleared; grown at half load.
  struct BinSlot {
    uint64_t key = 0;
    uint32_t stamp = 0;
  };
  std::vector<BinSlot> bins = std::vector<BinSlot>(1024);
  uint32_t stamp = 0;
  int bin_count = 0;

  void NewBinSet() {
    bin_count = 0;
    if (++stamp == 0) {  // wrapped: forget every stamp
      std::fill(bins.begin(), bins.end(), BinSlot{});
      stamp = 1;
    }
  }
  static size_t SlotOf(uint64_t key, size_t capacity) {
    return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> 32) & (capacity - 1);
  }
  // Adds the bin; true if it was not in the set yet.
  bool InsertBin(uint64_t key) {
    size_t slot = SlotOf(key, bins.size());
    while (bins[slot].stamp == stamp) {
      if (bins[slot].key == key) return false;
      slot = (slot + 1) & (bins.size() - 1);
    }
    bins[slot] = {key, stamp};
    if (2 * ++bin_count > static_cast<int>(bins.size())) Grow();
    return true;
  }
  void Grow() {
    std::vector<BinSlot> old(2 * bins.size());
    old.swap(bins);
    for (const BinSlot& b : old) {
      if (b.stamp != stamp) continue;
      size_t slot = SlotOf(b.key, bins.size());
      while (bins[slot].stamp == stamp) slot = (slot + 1) & (bins.size() - 1);
      bins[slot] = b;
    }
  }
};

// The effective sample size 1 / sum w^2 of normalised weights from that sum (0 for 0).
double EssOfSquares(double sum_of_squares) {
  return sum_of_squares > 0 ? 1.0 / sum_of_squares : 0.0;
}

Scratch& ThreadScratch() {
  thread_local Scratch scratch;
  return scratch;
}

// Keeps a per-particle array's capacity near its size after the cloud shrank
// (a converged KLD cloud holds a fraction of the start-up one).
template <typename T>
void Fit(std::vector<T>* v) {
  if (v->capacity() > 2 * v->size() + 256) v->shrink_to_fit();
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
  if (sigma_heading_rad > 2 * kPi || sigma_offset_rad > 2 * kPi ||
      initial_offset_sigma_rad > 2 * kPi) {
    return fail("angle noise parameters must be <= 2 pi");
  }
  if (!(min_scale > 0 && max_scale >= min_scale)) return fail("need 0 < min_scale <= max_scale");
  if (!(recovery_margin >= 0)) return fail("recovery_margin must be >= 0");
  if (!(recovery_penalty >= 0 && recovery_penalty <= 350) ||
      !(recovery_floor_penalty >= 0 && recovery_floor_penalty <= 350)) {
    return fail("recovery_penalty and recovery_floor_penalty must be in [0, 350] nats");
  }
  if (!(offset_prior_weight >= 0 && offset_prior_weight <= 1)) {
    return fail("offset_prior_weight must be in [0, 1]");
  }
  if (!(wifi_bias_sigma_m >= 0 && wifi_bias_sigma_m <= 100) ||
      !(wifi_bias_time_s > 0 && std::isfinite(wifi_bias_time_s))) {
    return fail("wifi_bias_sigma_m must be in [0, 100] and wifi_bias_time_s finite and > 0");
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
                                          double total_weight,
                                          std::vector<Projection>* projected, int* floor,
                                          Vec2* p, Vec2* bias) {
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
  const double sb = options_.wifi_bias_sigma_m;
  const bool biased = hyp.biased && UsesBias();
  const double s2 = hyp.sigma_m * hyp.sigma_m;
  const double sigma = biased ? std::sqrt(s2 + sb * sb) : hyp.sigma_m;
  // The bias given the position: for a biased blob, the Gaussian conditional of the file
  // comment; else its prior.
  auto draw_bias = [&](const Vec2& at) {
    if (!UsesBias()) {
      *bias = Vec2::Zero();
    } else if (biased) {
      const double gain = sb * sb / (s2 + sb * sb);
      const double sd = std::sqrt(s2 * gain);
      *bias = gain * (hyp.position - at) + sd * Vec2(Gaussian(), Gaussian());
    } else {
      *bias = sb * Vec2(Gaussian(), Gaussian());
    }
  };
  for (int attempt = 0; attempt < 20; ++attempt) {
    Vec2 q = hyp.position + sigma * Vec2(Gaussian(), Gaussian());
    if (plan->empty() || plan->IsWalkable(q)) {
      *p = q;
      draw_bias(q);
      return true;
    }
  }
  Projection& proj = (*projected)[k];
  if (proj.state == 0) {
    proj.state = plan->ProjectToWalkable(hyp.position, 3 * sigma + 5.0, &proj.point) ? 1 : -1;
  }
  if (proj.state > 0) {
    *p = proj.point;
    draw_bias(*p);
    return true;
  }
  if (!plan->SampleWalkablePoint(rng_, p)) return false;
  draw_bias(*p);
  return true;
}

bool ParticleFilter::Initialize(const std::vector<PositionHypothesis>& hypotheses) {
  estimate_cached_ = false;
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
  bx_.clear();
  by_.clear();
  std::vector<Projection> projected(hypotheses.size());
  for (int i = 0; i < n * 3 && static_cast<int>(x_.size()) < n; ++i) {
    int floor = 0;
    Vec2 p, b;
    if (!SampleFromHypotheses(hypotheses, total, &projected, &floor, &p, &b)) continue;
    x_.push_back(p.x());
    y_.push_back(p.y());
    if (UsesBias()) {
      bx_.push_back(b.x());
      by_.push_back(b.y());
    }
    floor_.push_back(floor);
    const bool prior = options_.offset_known || Uniform() < options_.offset_prior_weight;
    offset_.push_back(prior ? WrapCentered(options_.initial_offset_rad +
                                        options_.initial_offset_sigma_rad * Gaussian(), 2 * kPi)
                            : (Uniform() * 2 - 1) * kPi);  // in [-pi, pi], as Step keeps it
    scale_.push_back(std::clamp(1.0 + options_.initial_scale_sigma * Gaussian(),
                                options_.min_scale, options_.max_scale));
  }
  if (x_.empty()) return false;
  w_.assign(x_.size(), 1.0 / x_.size());
  collapsed_ = false;
  return true;
}

void ParticleFilter::Step(const StepInput& step) {
  estimate_cached_ = false;
  step_moments_.valid = false;
  if (!initialized() || !std::isfinite(step.length_m) || !std::isfinite(step.yaw_rad)) return;
  last_yaw_ = step.yaw_rad;
  const size_t n = x_.size();
  const ParticleFilterOptions& o = options_;
  Scratch& t = ThreadScratch();
  // Pass 1: four normals per particle, one plane each.
  t.noise.resize(4 * n);
  rng_.FillNormal(t.noise.data(), t.noise.size());
  // Pass 2: propagation (eqs. 4-6), branch-free and vectorised (step_kernel.h), with the VEM
  // weight exp(kappa (cos 2 (theta - alpha) - 1)) from the step's (sin, cos) of theta.
  const bool use_vem = o.vem_kappa > 0 && step.vem_confidence > 0 &&
                       std::isfinite(step.vem_axis_rad);
  PropagationInput in;
  in.n = n;
  in.noise = t.noise.data();
  in.yaw = WrapCentered(step.yaw_rad, 2 * kPi);  // keeps |theta| small for SinCos
  in.length = step.length_m;
  in.cos2a = use_vem ? std::cos(2 * step.vem_axis_rad) : 1.0;  // finite when unused
  in.sin2a = use_vem ? std::sin(2 * step.vem_axis_rad) : 0.0;
  // kappa <= 300 keeps the exponent, kappa (cos - 1) >= -2 kappa, in Exp's range.
  in.vem_kappa =
      use_vem ? std::min(300.0, o.vem_kappa * std::clamp(step.vem_confidence, 0.0, 1.0)) : 0.0;
  in.sigma_offset = o.sigma_offset_rad;
  in.sigma_scale = o.sigma_scale;
  in.sigma_length = o.sigma_length_frac;
  in.sigma_heading = o.sigma_heading_rad;
  in.min_scale = o.min_scale;
  in.max_scale = o.max_scale;
  t.x.resize(n);
  t.y.resize(n);
  t.vem_w.resize(n);
  PropagateParticles(in, offset_.data(), scale_.data(), x_.data(), y_.data(), t.x.data(),
                     t.y.data(), t.vem_w.data());
  // The smoother's moments of the propagation, with the weights before the step.
  {
    double m[12];
    StepMoments(n, w_.data(), x_.data(), y_.data(), t.x.data(), t.y.data(), m);
    if (m[0] > 0) {
      step_moments_.pred.mean = Vec2(m[3], m[4]);
      step_moments_.pred.cov << m[5], m[6], m[6], m[7];
      step_moments_.cross << m[8], m[9], m[10], m[11];
      step_moments_.valid = true;
    }
  }
  // Pass 3: correction (Algorithm 3): the walls, then the weights with pass 2's VEM factor.
  std::vector<double>& new_w = t.w;
  new_w.resize(n);
  // The walls: on one floor, the usual case, one call on its plan for the whole cloud
  // (FloorPlan::CrossPossibilities: the clearance test first, the wall lists only for the steps
  // it does not clear), else one per particle; the same values either way.
  std::vector<double>& wall_p = t.wall_p;
  if (o.use_walls) {
    wall_p.resize(n);
    bool one_floor = true;
    for (size_t i = 0; i < n; ++i) one_floor &= floor_[i] == floor_[0];
    if (one_floor && n > 0) {
      floors_[floor_[0]]->CrossPossibilities(n, x_.data(), y_.data(), t.x.data(), t.y.data(),
                                             wall_p.data());
    } else {
      for (size_t i = 0; i < n; ++i) {
        wall_p[i] =
            floors_[floor_[i]]->GetCrossPossibility(Vec2(x_[i], y_[i]), Vec2(t.x[i], t.y[i]));
      }
    }
  } else {
    wall_p.assign(n, 1.0);
  }
  // The weights with pass 2's VEM factor, a solid wall's 0 raised to wall_crossing_floor; a
  // particle left with no weight stays where it was until resampled (vectorised, step_kernel.h).
  const double sum = WeighStep(n, wall_p.data(), o.wall_crossing_floor, t.vem_w.data(),
                               w_.data(), new_w.data(), x_.data(), y_.data(), t.x.data(),
                               t.y.data());
  if (!(sum > 0) || !std::isfinite(sum)) {
    collapsed_ = true;  // every particle hit a wall: keep the pre-step cloud
    step_moments_.valid = false;
    return;
  }
  collapsed_ = false;
  x_.swap(t.x);  // the moved cloud; the scratch takes the old buffers
  y_.swap(t.y);
  // EffectiveSampleSize's sum, in the same order.
  MaybeResample(EssOfSquares(NormalizeWeights(n, new_w.data(), 1.0 / sum, w_.data())));
}

int ParticleFilter::SnapHeadings(const AxesAt& axes, double max_snap_rad) {
  estimate_cached_ = false;
  int moved = 0;
  for (size_t i = 0; i < x_.size(); ++i) {
    const double heading = last_yaw_ + offset_[i];
    const std::vector<double>* a = axes(floor_[i], x_[i], y_[i], heading);
    if (a == nullptr) continue;
    double best = max_snap_rad;
    bool found = false;
    for (double axis : *a) {
      const double d = WrapPi(WrapCentered(axis, 2 * kPi) - WrapCentered(heading, 2 * kPi));
      if (std::abs(d) <= std::abs(best)) best = d, found = true;
    }
    if (!found) continue;
    offset_[i] = WrapPi(offset_[i] + best);
    ++moved;
  }
  return moved;
}

bool ParticleFilter::Observe(const XSignalLikelihood& observation, double tempering,
                             const std::vector<PositionHypothesis>& recovery,
                             double recovery_fraction) {
  estimate_cached_ = false;
  if (!initialized()) return false;
  const size_t n = x_.size();
  Scratch& t = ThreadScratch();
  std::vector<double>& ll = t.w;
  double best = -std::numeric_limits<double>::infinity();
  // A walk-correlated signal sees each particle at its position plus its bias.
  const bool shifted = UsesBias() && observation.CorrelatedAlongWalk();
  if (shifted) {
    t.bx.resize(n);
    t.by.resize(n);
    for (size_t i = 0; i < n; ++i) {
      t.bx[i] = x_[i] + bx_[i];
      t.by[i] = y_[i] + by_[i];
    }
    observation.LogLikelihoods(floor_, t.bx, t.by, &ll);  // sizes ll to n
  } else {
    observation.LogLikelihoods(floor_, x_, y_, &ll);
  }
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
  const bool reseed = lost && !recovery.empty();
  if (reseed) {
    double total = 0;
    for (const auto& h : recovery) total += std::max(0.0, h.weight);
    const size_t k = std::isfinite(best) ? static_cast<size_t>(recovery_fraction * n) : n;
    const double seeded_weight = std::exp(-options_.recovery_penalty) / static_cast<double>(n);
    // (With no particle left that explains the observation, the whole cloud is re-seeded and
    // its floor means nothing.)
    const double other_floor_factor =
        std::isfinite(best) ? std::exp(-options_.recovery_floor_penalty) : 1.0;
    const int cloud_floor = MostProbableFloor(nullptr);
    std::vector<Projection> projected(recovery.size());
    for (size_t j = 0; j < k && total > 0; ++j) {
      const size_t i = static_cast<size_t>(Uniform() * n) % n;
      int floor;
      Vec2 p, b;
      if (!SampleFromHypotheses(recovery, total, &projected, &floor, &p, &b)) continue;
      x_[i] = p.x();
      y_[i] = p.y();
      if (UsesBias()) {
        bx_[i] = b.x();
        by_[i] = b.y();
      }
      floor_[i] = floor;
      w_[i] = floor == cloud_floor ? seeded_weight : seeded_weight * other_floor_factor;
      const Vec2 seen = shifted ? p + b : p;
      ll[i] = tempering * observation.LogLikelihood(floor, seen.x(), seen.y());
      if (std::isnan(ll[i])) ll[i] = -std::numeric_limits<double>::infinity();
      best = std::max(best, ll[i]);
    }
    Normalize();
  }
  if (!std::isfinite(best)) return reseed;  // nothing can explain it; ignore the observation
  WeighByLikelihood(n, ll.data(), best, w_.data());  // vectorised (step_kernel.h)
  double sum = 0;
  for (size_t i = 0; i < n; ++i) sum += w_[i];
  if (!(sum > 0)) {
    w_.assign(n, 1.0 / n);
    return reseed;
  }
  for (double& w : w_) w /= sum;
  collapsed_ = false;
  MaybeResample();
  return reseed;
}

void ParticleFilter::DiffuseBias(double dt_s) {
  if (!UsesBias() || !initialized() || !(dt_s > 0)) return;
  const double rho = std::exp(-dt_s / options_.wifi_bias_time_s);
  const double sd = options_.wifi_bias_sigma_m * std::sqrt(std::max(0.0, 1 - rho * rho));
  for (size_t i = 0; i < bx_.size(); ++i) {
    bx_[i] = rho * bx_[i] + sd * Gaussian();
    by_[i] = rho * by_[i] + sd * Gaussian();
  }
}

void ParticleFilter::ChangeFloor(const std::vector<int>& floor_ordinals, int delta) {
  estimate_cached_ = false;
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

void ParticleFilter::SaveState(StateWriter& w) const {
  const size_t n = x_.size();
  w.Bool(UsesBias());
  w.U32(static_cast<uint32_t>(n));
  for (const std::vector<double>* v : {&x_, &y_, &offset_, &scale_, &w_}) w.F64Array(v->data(), n);
  if (UsesBias()) {
    w.F64Array(bx_.data(), n);
    w.F64Array(by_.data(), n);
  }
  const std::vector<int32_t> floors(floor_.begin(), floor_.end());
  w.I32Array(floors.data(), n);
  w.F64(last_yaw_);
  w.Bool(collapsed_);
  rng_.SaveState(w);
}

bool ParticleFilter::LoadState(StateReader& r) {
  bool biased;
  if (!r.Bool(&biased)) return false;
  if (biased != UsesBias()) {
    return r.Fail(biased ? "the particles carry a WiFi bias, which this filter's options turn off"
                         : "the particles carry no WiFi bias, which this filter's options turn on");
  }
  size_t n;
  const size_t particle_bytes = (biased ? 7 : 5) * sizeof(double) + sizeof(int32_t);
  if (!r.Count(particle_bytes, static_cast<size_t>(options_.max_particles), &n)) return false;
  std::vector<double> x, y, offset, scale, w, bx, by;
  std::vector<int32_t> floors;
  for (std::vector<double>* v : {&x, &y, &offset, &scale, &w}) {
    if (!r.F64Array(n, v)) return false;
  }
  if (biased && (!r.F64Array(n, &bx) || !r.F64Array(n, &by))) return false;
  if (!r.I32Array(n, &floors)) return false;
  double last_yaw;
  bool collapsed;
  FilterRng rng;
  if (!r.F64(&last_yaw) || !r.Bool(&collapsed) || !rng.LoadState(r)) return false;
  double weight_sum = 0;
  for (size_t i = 0; i < n; ++i) {
    if (floors[i] < 0 || floors[i] >= static_cast<int>(floors_.size())) {
      return r.Fail("a particle is on floor " + std::to_string(floors[i]) + ", not one of the " +
                    std::to_string(floors_.size()) + " floors here");
    }
    const bool bias_finite = !biased || (std::isfinite(bx[i]) && std::isfinite(by[i]));
    if (!std::isfinite(x[i]) || !std::isfinite(y[i]) || !std::isfinite(offset[i]) ||
        !(scale[i] > 0) || !std::isfinite(scale[i]) || !(w[i] >= 0) || !std::isfinite(w[i]) ||
        !bias_finite) {
      return r.Fail("a particle's position, heading, scale, weight or bias is not finite");
    }
    weight_sum += w[i];
  }
  if ((n > 0 && !(weight_sum > 0)) || !std::isfinite(last_yaw)) {
    return r.Fail("the particles' weights sum to 0, or the last yaw is not finite");
  }
  x_ = std::move(x);
  y_ = std::move(y);
  offset_ = std::move(offset);
  scale_ = std::move(scale);
  w_ = std::move(w);
  bx_ = std::move(bx);
  by_ = std::move(by);
  floor_.assign(floors.begin(), floors.end());
  last_yaw_ = last_yaw;
  collapsed_ = collapsed;
  rng_ = rng;
  step_moments_ = decltype(step_moments_)();
  estimate_cached_ = false;
  return true;
}

CloudMoments ParticleFilter::Moments() const {
  // The step kernel's moments with the cloud as both ends of the step: its mean and covariance.
  CloudMoments m;
  double k[12];
  StepMoments(x_.size(), w_.data(), x_.data(), y_.data(), x_.data(), y_.data(), k);
  if (!(k[0] > 0)) return m;
  m.mean = Vec2(k[3], k[4]);
  m.cov << k[5], k[6], k[6], k[7];
  return m;
}

double ParticleFilter::EffectiveSampleSize() const {
  double s2 = 0;
  for (double w : w_) s2 += w * w;
  return EssOfSquares(s2);
}

void ParticleFilter::MaybeResample(double ess) {
  if (ess < options_.resample_ess_fraction * x_.size()) Resample();
}

void ParticleFilter::MaybeResample() { MaybeResample(EffectiveSampleSize()); }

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
  Scratch& t = ThreadScratch();
  // Systematic draws (one uniform per chunk of k: the points (u + j) / k of the weights'
  // cumulative sum, walked in one pass). cdf[j] is the sum of w_[0..j].
  std::vector<double>& cdf = t.cdf;
  cdf.resize(n);
  double total = 0;
  for (size_t j = 0; j < n; ++j) cdf[j] = total += w_[j];
  if (!(total > 0)) {  // no weight at all: keep everyone alike
    for (size_t j = 0; j < n; ++j) cdf[j] = static_cast<double>(j + 1);
    total = static_cast<double>(n);
  }
  auto draw_chunk = [&](uint32_t* out, size_t k) {
    const double step = total / static_cast<double>(k);
    double u = Uniform() * step;
    size_t j = 0;
    for (size_t d = 0; d < k; ++d, u += step) {
      while (j + 1 < n && cdf[j] <= u) ++j;
      out[d] = static_cast<uint32_t>(j);
    }
  };
  // KLD-sampling: draw until the count reaches the bound for the bins seen. The bound only
  // grows, so the draws come in chunks of (bound - count), each a systematic sample of the
  // whole cloud; each chunk is drawn, then binned; the particles are gathered at the end.
  t.NewBinSet();
  const double inv_bin = 1.0 / options_.bin_size_m;
  const double inv_heading = 1.0 / options_.bin_heading_rad;
  const double yaw = WrapCentered(last_yaw_, 2 * kPi);
  const size_t max_particles = static_cast<size_t>(options_.max_particles);
  size_t target = options_.fixed_count ? n : static_cast<size_t>(options_.min_particles);
  std::vector<uint32_t>& pick = t.open;
  pick.clear();
  while (pick.size() < std::min(target, max_particles)) {
    const size_t from = pick.size();
    pick.resize(std::min(target, max_particles));
    draw_chunk(pick.data() + from, pick.size() - from);
    if (options_.fixed_count) break;
    for (size_t k = from; k < pick.size(); ++k) {
      const size_t i = pick[k];
      // A systematic sample lists a particle's copies together; the first put its bin in.
      if (k > 0 && i == pick[k - 1]) continue;
      const uint64_t bx = static_cast<uint64_t>(FloorToInt(x_[i] * inv_bin));
      const uint64_t by = static_cast<uint64_t>(FloorToInt(y_[i] * inv_bin));
      const uint64_t bh =
          static_cast<uint64_t>(FloorToInt((WrapPi(yaw + offset_[i]) + kPi) * inv_heading));
      const uint64_t key = ((bx & 0xFFFFF) << 40) ^ ((by & 0xFFFFF) << 20) ^
                           ((bh & 0xFF) << 12) ^ static_cast<uint64_t>(floor_[i] & 0xFFF);
      if (t.InsertBin(key)) {
        target = std::max(target, static_cast<size_t>(std::max(options_.min_particles,
                                                               KldTarget(t.bin_count))));
      }
    }
  }
  const size_t m = pick.size();
  auto gather = [&](auto* member, auto* scratch) {
    scratch->resize(m);
    for (size_t k = 0; k < m; ++k) (*scratch)[k] = (*member)[pick[k]];
    member->swap(*scratch);
  };
  gather(&x_, &t.x);
  gather(&y_, &t.y);
  gather(&offset_, &t.offset);
  gather(&scale_, &t.scale);
  gather(&floor_, &t.floor);
  if (UsesBias()) {
    gather(&bx_, &t.bx);
    gather(&by_, &t.by);
    Fit(&bx_);
    Fit(&by_);
  }
  w_.assign(x_.size(), 1.0 / x_.size());
  Fit(&x_);
  Fit(&y_);
  Fit(&offset_);
  Fit(&scale_);
  Fit(&floor_);
  Fit(&w_);
}

FilterEstimate ParticleFilter::Estimate() const {
  if (!estimate_cached_) {
    estimate_ = ComputeEstimate();
    estimate_cached_ = true;
  }
  return estimate_;
}

int ParticleFilter::MostProbableFloor(double* probability) const {
  std::vector<double> floor_weight(floors_.size(), 0.0);
  for (size_t i = 0; i < x_.size(); ++i) floor_weight[floor_[i]] += w_[i];
  const auto best = std::max_element(floor_weight.begin(), floor_weight.end());
  if (probability) *probability = *best;
  return static_cast<int>(best - floor_weight.begin());
}

Vec2 ParticleFilter::LocalMode(int floor, Vec2 from, double radius_m) const {
  const double r2 = radius_m * radius_m;
  constexpr double kTolerance2 =
      ParticleFilterOptions::kModeToleranceM * ParticleFilterOptions::kModeToleranceM;
  for (int it = 0; it < ParticleFilterOptions::kModeIterations; ++it) {
    double sw = 0, sx = 0, sy = 0;
    for (size_t i = 0; i < x_.size(); ++i) {
      const double dx = x_[i] - from.x(), dy = y_[i] - from.y();
      if (floor_[i] != floor || dx * dx + dy * dy > r2) continue;
      sw += w_[i];
      sx += w_[i] * x_[i];
      sy += w_[i] * y_[i];
    }
    if (!(sw > 0)) break;
    const Vec2 next(sx / sw, sy / sw);
    const bool settled = (next - from).squaredNorm() < kTolerance2;
    from = next;
    if (settled) break;
  }
  return from;
}

FilterEstimate ParticleFilter::ComputeEstimate() const {
  FilterEstimate e;
  if (!initialized()) return e;
  e.floor = MostProbableFloor(&e.floor_probability);
  double sw = 0, mx = 0, my = 0, hs = 0, hc = 0, ms = 0;
  const double yaw = WrapCentered(last_yaw_, 2 * kPi);  // offsets are in [-pi, pi]: SinCos's range
  for (size_t i = 0; i < x_.size(); ++i) {
    if (floor_[i] != e.floor) continue;
    const double w = w_[i];
    sw += w;
    mx += w * x_[i];
    my += w * y_[i];
    double s, c;
    SinCos(yaw + offset_[i], &s, &c);
    hs += w * s;
    hc += w * c;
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
  const double spread = std::sqrt(std::max(0.0, var / sw));
  Vec2 at(mx, my);
  // (A floor without a plan has no walkable area: nothing to test the mean against.)
  const FloorPlan& plan = *floors_[e.floor];
  if (options_.mode_if_mean_unwalkable && plan.walkable_area_m2() > 0 && !plan.IsWalkable(at)) {
    const double radius = std::max(ParticleFilterOptions::kModeMinRadiusM,
                                   ParticleFilterOptions::kModeRadiusPerSpread * spread);
    at = LocalMode(e.floor, at, radius);
  }
  e.valid = true;
  e.position = at;
  e.heading_rad = std::atan2(hs, hc);
  if (e.heading_rad < 0) e.heading_rad += 2 * kPi;
  // The RMS distance from the estimate: the spread about the mean and the mode's offset.
  e.uncertainty_m = std::sqrt(spread * spread + (at - Vec2(mx, my)).squaredNorm());
  e.particles = static_cast<int>(x_.size());
  e.mean_scale = ms / sw;
  return e;
}

}  // namespace xins::engine
