#include "xins/engine/x/wifi_locate.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

namespace xins::engine {
namespace {

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}
bool Positive(double v) { return std::isfinite(v) && v > 0.0; }

struct Scored {
  double x, y, ll;
};

// Tempered log-likelihood on the coarse grid of surveyed cells of a floor;
// with `focus`, only at the grid points within o.focus_radius_m of one of them.
std::vector<Scored> CoarseScores(const WifiLikelihood& lik,
                                 const PreparedScan& prepared,
                                 const WifiLocateOptions& o, double step_factor = 1.0,
                                 const std::vector<Scored>* focus = nullptr) {
  std::vector<Scored> out;
  const WifiModel& model = lik.model();
  const int floor = prepared.floor;
  if (floor < 0) return out;
  const WifiFloorSpec& spec = model.floor_spec(floor);
  const double step = o.coarse_step_m * step_factor;
  const int nx = std::max(1, static_cast<int>(spec.width_m / step));
  const int ny = std::max(1, static_cast<int>(spec.height_m / step));
  // With a focus, only the grid's rows and columns within focus_radius_m of a focus point can
  // hold a point near one: the same points, in the same order, as the whole grid gives.
  int i0 = 0, i1 = nx, j0 = 0, j1 = ny;
  if (focus != nullptr) {
    double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
    for (const Scored& c : *focus) {
      x0 = std::min(x0, c.x);
      x1 = std::max(x1, c.x);
      y0 = std::min(y0, c.y);
      y1 = std::max(y1, c.y);
    }
    // Point i lies at (i + 1/2) step; one more on each side against rounding.
    auto first = [&](double v, int n) {
      return std::clamp(static_cast<int>(std::floor((v - o.focus_radius_m) / step - 0.5)) - 1, 0, n);
    };
    auto last = [&](double v, int n) {
      return std::clamp(static_cast<int>(std::ceil((v + o.focus_radius_m) / step - 0.5)) + 2, 0, n);
    };
    if (!focus->empty()) {
      i0 = first(x0, nx), i1 = last(x1, nx), j0 = first(y0, ny), j1 = last(y1, ny);
    }
  }
  std::vector<double> xs, ys, ll;
  std::vector<int> is, js;
  for (int j = j0; j < j1; ++j) {
    const double y = (j + 0.5) * step;
    for (int i = i0; i < i1; ++i) {
      const double x = (i + 0.5) * step;
      if (focus != nullptr &&
          std::none_of(focus->begin(), focus->end(), [&](const Scored& c) {
            return (c.x - x) * (c.x - x) + (c.y - y) * (c.y - y) <=
                   o.focus_radius_m * o.focus_radius_m;
          })) {
        continue;
      }
      if (model.CoverageAt(floor, x, y) < o.min_coverage) continue;
      xs.push_back(x);
      ys.push_back(y);
      is.push_back(i);
      js.push_back(j);
    }
  }
  // Nearest-cell lookups: the grid step is several heat-map cells (docs/tuning.md), read from
  // the model's dense copy of this grid when it has one (the same values).
  if (const WifiModel::Lattice* lattice = model.LatticeOf(step)) {
    lik.LatticeLogProbabilities(prepared, *lattice, is, js, &ll);
  } else {
    lik.LogProbabilities(prepared, xs, ys, &ll, /*nearest_cell=*/true);
  }
  out.reserve(xs.size());
  for (size_t k = 0; k < xs.size(); ++k) out.push_back({xs[k], ys[k], ll[k]});
  return out;
}

double FloorScore(const std::vector<Scored>& s, const WifiLocateOptions& o) {
  double mx = -std::numeric_limits<double>::infinity();
  for (const Scored& c : s) mx = std::max(mx, c.ll);
  if (s.empty() || o.floor_score == WifiLocateOptions::FloorScore::kMax) {
    return mx;
  }
  double sum = 0.0;
  for (const Scored& c : s) sum += std::exp(c.ll - mx);
  return mx + std::log(sum / static_cast<double>(s.size()));
}

// The prescreen's focus_top_k best points (all of them when fewer).
std::vector<Scored> FocusOf(std::vector<Scored> pre, const WifiLocateOptions& o) {
  const size_t k = std::min(pre.size(), static_cast<size_t>(o.focus_top_k));
  std::partial_sort(pre.begin(), pre.begin() + k, pre.end(),
                    [](const Scored& a, const Scored& b) { return a.ll > b.ll; });
  pre.resize(k);
  return pre;
}

std::vector<double> Softmax(const std::vector<double>& scores, double temp) {
  std::vector<double> p(scores.size(), 0.0);
  double mx = -std::numeric_limits<double>::infinity();
  for (double s : scores) mx = std::max(mx, s);
  if (!std::isfinite(mx)) return p;
  double sum = 0.0;
  for (size_t f = 0; f < scores.size(); ++f) {
    if (!std::isfinite(scores[f])) continue;
    p[f] = std::exp((scores[f] - mx) / temp);
    sum += p[f];
  }
  for (double& v : p) v /= sum;
  return p;
}

WifiFix Refine(const WifiLikelihood& lik, const PreparedScan& prepared,
               std::vector<Scored> coarse, const WifiLocateOptions& o) {
  WifiFix fix;
  fix.floor = prepared.floor;
  fix.n_terms = prepared.n_terms;
  if (coarse.empty() || prepared.n_terms == 0) return fix;
  const WifiModel& model = lik.model();
  const int k = std::min<int>(o.top_k_coarse, static_cast<int>(coarse.size()));
  std::partial_sort(
      coarse.begin(), coarse.begin() + k, coarse.end(),
      [](const Scored& a, const Scored& b) { return a.ll > b.ll; });
  const WifiFloorSpec& spec = model.floor_spec(prepared.floor);
  const double step = o.fine_step_m;
  const int r = static_cast<int>(std::ceil(o.refine_radius_m / step));
  std::unordered_set<int64_t> seen;
  std::vector<double> fx, fy;
  std::vector<Scored> fine;
  for (int c = 0; c < k; ++c) {
    const int ci = static_cast<int>(std::floor(coarse[c].x / step));
    const int cj = static_cast<int>(std::floor(coarse[c].y / step));
    for (int dj = -r; dj <= r; ++dj) {
      for (int di = -r; di <= r; ++di) {
        if ((di * di + dj * dj) * step * step >
            o.refine_radius_m * o.refine_radius_m + 1e-9) {
          continue;
        }
        const int i = ci + di, j = cj + dj;
        const double x = (i + 0.5) * step, y = (j + 0.5) * step;
        if (x < 0.0 || y < 0.0 || x > spec.width_m || y > spec.height_m) {
          continue;
        }
        if (!seen.insert((int64_t{j} << 32) ^ static_cast<uint32_t>(i))
                 .second) {
          continue;
        }
        if (model.CoverageAt(prepared.floor, x, y) < o.min_coverage) continue;
        fx.push_back(x);
        fy.push_back(y);
      }
    }
  }
  // One batch (AP by AP, each cell once), the same values as point by point.
  std::vector<double> fll;
  lik.LogProbabilities(prepared, fx, fy, &fll);
  for (size_t i = 0; i < fx.size(); ++i) fine.push_back({fx[i], fy[i], fll[i]});
  for (int c = 0; c < k; ++c) fine.push_back(coarse[c]);
  const int kf = std::min<int>(o.top_k_fine, static_cast<int>(fine.size()));
  std::partial_sort(
      fine.begin(), fine.begin() + kf, fine.end(),
      [](const Scored& a, const Scored& b) { return a.ll > b.ll; });
  const double mx = fine[0].ll;
  double sw = 0.0, sx = 0.0, sy = 0.0;
  for (int i = 0; i < kf; ++i) {
    const double w = std::exp(fine[i].ll - mx);
    sw += w;
    sx += w * fine[i].x;
    sy += w * fine[i].y;
  }
  fix.x_m = sx / sw;
  fix.y_m = sy / sw;
  double var = 0.0;
  for (int i = 0; i < kf; ++i) {
    const double w = std::exp(fine[i].ll - mx);
    const double dx = fine[i].x - fix.x_m, dy = fine[i].y - fix.y_m;
    var += w * (dx * dx + dy * dy);
  }
  fix.sigma_m = std::sqrt(o.min_sigma_m * o.min_sigma_m + var / sw);
  fix.log_likelihood = mx;
  fix.valid = true;
  return fix;
}

std::vector<Scored> FocusedCoarseScores(const WifiLikelihood& lik, const PreparedScan& prepared,
                                        const WifiLocateOptions& o,
                                        const std::vector<Scored>& focus) {
  return CoarseScores(lik, prepared, o, 1.0, focus.empty() ? nullptr : &focus);
}

// One floor's prescreen: its score on the grid prescreen_step_factor times coarser and, with
// focus_radius_m > 0, the points its coarse search is then restricted to (empty: whole floor).
struct Prescreen {
  double score = -std::numeric_limits<double>::infinity();
  std::vector<Scored> focus;
};
Prescreen PrescreenFloor(const WifiLikelihood& lik, const PreparedScan& prepared,
                         const WifiLocateOptions& o) {
  std::vector<Scored> pre = CoarseScores(lik, prepared, o, o.prescreen_step_factor);
  Prescreen p;
  if (!pre.empty()) p.score = FloorScore(pre, o);
  if (o.focus_radius_m > 0.0) p.focus = FocusOf(std::move(pre), o);
  return p;
}

// One floor's coarse search as ScoreFloors runs it (for LocateOnFloor).
std::vector<Scored> FloorCoarseScores(const WifiLikelihood& lik, const PreparedScan& prepared,
                                      const WifiLocateOptions& o) {
  if (o.prescreen_step_factor > 1.0 && o.focus_radius_m > 0.0) {
    return FocusedCoarseScores(lik, prepared, o, PrescreenFloor(lik, prepared, o).focus);
  }
  return CoarseScores(lik, prepared, o);
}

// ScoreFloors' result, per floor index.
struct FloorSearch {
  std::vector<PreparedScan> prepared;
  std::vector<std::vector<Scored>> coarse;  // Empty: not searched (pruned, or no coverage).
  std::vector<double> scores;
  std::vector<std::vector<Scored>> focus;  // Prescreen focus (empty: whole floor).
  bool any = false;                        // Some floor has a heard term.
};

// Scores every floor (coarse grid), best upper bound first; a floor whose
// upper bound is below the best score so far by more than prune_margin
// keeps its bound as score (its probability is then at most
// exp(-prune_margin) relative) and is not searched.
FloorSearch ScoreFloors(const WifiLikelihood& lik, const WifiScan& scan, double offset_db,
                        const WifiLocateOptions& o) {
  constexpr double kPruneMargin = 10.0;
  const int n = lik.model().num_floors();
  FloorSearch s;
  s.prepared.assign(n, PreparedScan());
  s.coarse.assign(n, {});
  s.focus.assign(n, {});
  s.scores.assign(n, -std::numeric_limits<double>::infinity());
  std::vector<double> bound(n, -std::numeric_limits<double>::infinity());
  std::vector<std::pair<double, int>> order;
  for (int f = 0; f < n; ++f) {
    lik.Prepare(scan, f, offset_db, &s.prepared[f]);
    if (s.prepared[f].n_terms == 0) continue;
    bound[f] = lik.UpperBound(s.prepared[f]);
    order.emplace_back(bound[f], f);
  }
  s.any = !order.empty();
  if (!s.any) return s;
  // Prescreen: floors are searched best prescore first, and one whose prescore trails the
  // best searched floor by more than the margin keeps its prescore.
  // Floors are prescreened best upper bound first, and one whose bound trails the best
  // prescore by more than the margin is not: the coarse search below would keep its bound
  // anyway (with FloorScore kMax, a floor's coarse score is at least its prescore, as the
  // prescreen's grid points are among the coarse grid's and its best ones are in the focus).
  std::vector<double> prescore(n, std::numeric_limits<double>::infinity());
  if (o.prescreen_step_factor > 1.0) {
    std::sort(order.begin(), order.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    double best_prescore = -std::numeric_limits<double>::infinity();
    for (auto& [key, f] : order) {
      if (bound[f] < best_prescore - kPruneMargin) continue;
      Prescreen p = PrescreenFloor(lik, s.prepared[f], o);
      prescore[f] = p.score;
      best_prescore = std::max(best_prescore, p.score);
      key = std::min(key, prescore[f]);
      s.focus[f] = std::move(p.focus);
    }
  }
  std::sort(order.begin(), order.end(),
            [](const auto& a, const auto& b) { return a.first > b.first; });
  double best = -std::numeric_limits<double>::infinity();
  for (const auto& [key, f] : order) {
    if (bound[f] < best - kPruneMargin) {
      s.scores[f] = bound[f];
      continue;
    }
    if (prescore[f] < best - kPruneMargin) {
      s.scores[f] = prescore[f];
      continue;
    }
    s.coarse[f] = FocusedCoarseScores(lik, s.prepared[f], o, s.focus[f]);
    if (s.coarse[f].empty()) continue;
    s.scores[f] = FloorScore(s.coarse[f], o);
    best = std::max(best, s.scores[f]);
  }
  return s;
}

WifiLocateOptions Checked(const WifiLocateOptions& o) {
  return o.IsValid(nullptr) ? o : WifiLocateOptions();
}

}  // namespace

bool WifiLocateOptions::IsValid(std::string* why) const {
  if (!Positive(floor_temperature)) return Fail(why, "bad floor_temperature");
  if (!Positive(coarse_step_m) || coarse_step_m < 0.25) {
    return Fail(why, "coarse_step_m must be >= 0.25");
  }
  if (!Positive(fine_step_m) || fine_step_m < 0.1) {
    return Fail(why, "fine_step_m must be >= 0.1");
  }
  if (!std::isfinite(refine_radius_m) || refine_radius_m < 0.0 ||
      refine_radius_m > 50.0) {
    return Fail(why, "refine_radius_m must be in [0, 50]");
  }
  if (!std::isfinite(min_coverage) || min_coverage < 0.0) {
    return Fail(why, "min_coverage must be >= 0");
  }
  if (top_k_coarse < 1 || top_k_fine < 1 || focus_top_k < 1)
    return Fail(why, "top_k must be >= 1");
  if (!std::isfinite(focus_radius_m) || focus_radius_m < 0.0) {
    return Fail(why, "focus_radius_m must be >= 0");
  }
  if (!std::isfinite(min_sigma_m) || min_sigma_m < 0.0) {
    return Fail(why, "min_sigma_m must be >= 0");
  }
  return true;
}

std::vector<double> ClassifyFloor(const WifiLikelihood& likelihood,
                                  const WifiScan& scan, double offset_db,
                                  const WifiLocateOptions& options) {
  const WifiLocateOptions o = Checked(options);
  const FloorSearch s = ScoreFloors(likelihood, scan, offset_db, o);
  if (!s.any) return std::vector<double>(likelihood.model().num_floors(), 0.0);
  return Softmax(s.scores, o.floor_temperature);
}

WifiFix LocateOnFloor(const WifiLikelihood& likelihood, const WifiScan& scan,
                      int floor, double offset_db,
                      const WifiLocateOptions& options) {
  const WifiLocateOptions o = Checked(options);
  WifiFix fix;
  if (floor < 0 || floor >= likelihood.model().num_floors()) return fix;
  const PreparedScan prepared = likelihood.Prepare(scan, floor, offset_db);
  return Refine(likelihood, prepared, FloorCoarseScores(likelihood, prepared, o), o);
}

std::vector<WifiFix> LocateEachFloor(const WifiLikelihood& likelihood,
                                     const WifiScan& scan, double offset_db,
                                     double min_probability,
                                     const WifiLocateOptions& options) {
  const WifiLocateOptions o = Checked(options);
  FloorSearch s = ScoreFloors(likelihood, scan, offset_db, o);
  std::vector<WifiFix> out;
  if (!s.any) return out;
  const std::vector<double> probs = Softmax(s.scores, o.floor_temperature);
  for (int f = 0; f < static_cast<int>(probs.size()); ++f) {
    if (probs[f] < min_probability || s.prepared[f].n_terms == 0) continue;
    // A pruned floor (score = its bound) still gets its own coarse search.
    std::vector<Scored> c = s.coarse[f].empty()
                                ? FocusedCoarseScores(likelihood, s.prepared[f], o, s.focus[f])
                                : std::move(s.coarse[f]);
    WifiFix fix = Refine(likelihood, s.prepared[f], std::move(c), o);
    if (!fix.valid) continue;
    fix.floor = f;
    fix.floor_probabilities = probs;
    out.push_back(std::move(fix));
  }
  return out;
}

WifiFix Locate(const WifiLikelihood& likelihood, const WifiScan& scan,
               double offset_db, const WifiLocateOptions& options) {
  const WifiLocateOptions o = Checked(options);
  FloorSearch s = ScoreFloors(likelihood, scan, offset_db, o);
  WifiFix fix;
  if (!s.any) {
    fix.floor_probabilities.assign(likelihood.model().num_floors(), 0.0);
    return fix;
  }
  std::vector<double> probs = Softmax(s.scores, o.floor_temperature);
  // The best floor among the searched ones (a pruned floor's score is only
  // a bound).
  int best = -1;
  for (int f = 0; f < static_cast<int>(probs.size()); ++f) {
    if (s.coarse[f].empty()) continue;
    if (best < 0 || s.scores[f] > s.scores[best]) best = f;
  }
  if (best < 0) {
    fix.floor_probabilities = std::move(probs);
    return fix;
  }
  fix = Refine(likelihood, s.prepared[best], std::move(s.coarse[best]), o);
  fix.floor = best;
  fix.floor_probabilities = std::move(probs);
  return fix;
}

void PrepareSearch(const WifiModel& model, const WifiLocateOptions& options) {
  const WifiLocateOptions o = Checked(options);
  model.LatticeOf(o.coarse_step_m);
  if (o.prescreen_step_factor > 1.0) model.LatticeOf(o.coarse_step_m * o.prescreen_step_factor);
}

}  // namespace xins::engine
