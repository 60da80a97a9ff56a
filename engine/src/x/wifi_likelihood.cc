#include "xins/engine/x/wifi_likelihood.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "wifi_terms.h"
#include "xins/engine/angles.h"

namespace xins::engine {
namespace {


bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}
bool Positive(double v) { return std::isfinite(v) && v > 0.0; }
bool Prob(double v) { return std::isfinite(v) && v > 0.0 && v < 1.0; }

// The Student-t kernel -0.5 (nu + 1) log1p(z^2 / nu) for 0 <= z < kStudentZMax, a cubic per
// 1/kStudentKnotsPerUnit of z (Hermite: exact values and slopes at the knots; 4 coefficients
// per interval, 16 KB). Max error 7.4e-8 at nu = 4, 1.8e-7 at nu = 2, 1.2e-6 at nu = 1 (below
// that the likelihood computes it exactly). It replaces a log1p (~10 ns) and a division per
// heard term with 4 loads and 3 FMAs; a sum of ~100 terms moves by less than 1e-5.
using wifi_terms::kStudentKnotsPerUnit;
using wifi_terms::kStudentZMax;
using wifi_terms::StudentKernel;
constexpr double kStudentMinNu = 1.0;

std::shared_ptr<const std::vector<double>> BuildStudentTable(double nu) {
  const int n = static_cast<int>(kStudentZMax) * kStudentKnotsPerUnit;
  const double h = 1.0 / kStudentKnotsPerUnit;
  auto slope = [nu](double z) { return -(nu + 1.0) * z / (nu + z * z); };
  auto c = std::make_shared<std::vector<double>>(4 * static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double f0 = StudentKernel(nu, k * h), f1 = StudentKernel(nu, (k + 1) * h);
    const double d0 = slope(k * h) * h, d1 = slope((k + 1) * h) * h;
    double* q = c->data() + 4 * k;  // f(k h + t h) = q0 + t (q1 + t (q2 + t q3)), t in [0, 1)
    q[0] = f0;
    q[1] = d0;
    q[2] = 3.0 * (f1 - f0) - 2.0 * d0 - d1;
    q[3] = 2.0 * (f0 - f1) + d0 + d1;
  }
  return c;
}

// One table per nu, shared by every likelihood (sessions) that uses it.
std::shared_ptr<const std::vector<double>> StudentTableFor(double nu) {
  if (!(nu >= kStudentMinNu)) return nullptr;
  static std::mutex mu;
  static std::vector<std::pair<double, std::shared_ptr<const std::vector<double>>>> cache;
  std::lock_guard<std::mutex> lock(mu);
  for (const auto& [v, table] : cache) {
    if (v == nu) return table;
  }
  auto table = BuildStudentTable(nu);
  if (cache.size() < 8) cache.emplace_back(nu, table);
  return table;
}

}  // namespace

bool WifiLikelihoodOptions::IsValid(std::string* why) const {
  if (!Positive(student_nu)) return Fail(why, "student_nu must be positive");
  if (fresh_age_ms < 0 || max_age_ms <= fresh_age_ms) {
    return Fail(why, "need 0 <= fresh_age_ms < max_age_ms");
  }
  if (!Prob(min_p_heard) || !Prob(p_absent_floor)) {
    return Fail(why, "min_p_heard, p_absent_floor in (0, 1)");
  }
  if (!std::isfinite(min_term_log) || min_term_log >= 0.0) {
    return Fail(why, "min_term_log must be finite and negative");
  }
  if (!Positive(exponent) || exponent > 1.0) {
    return Fail(why, "exponent must be in (0, 1]");
  }
  if (!Positive(effective_aps)) {
    return Fail(why, "effective_aps must be positive");
  }
  return true;
}

WifiLikelihood::WifiLikelihood(const WifiModel* model,
                               const WifiLikelihoodOptions& options)
    : model_(model), options_(options) {
  if (!options_.IsValid(nullptr)) options_ = WifiLikelihoodOptions();
  const double nu = options_.student_nu;
  t_norm_ = std::lgamma(0.5 * (nu + 1.0)) - std::lgamma(0.5 * nu) -
            0.5 * std::log(nu * kPi);
  log_min_p_heard_ = std::log(options_.min_p_heard);
  if (options_.density == WifiLikelihoodOptions::Density::kStudentT) {
    student_table_ = StudentTableFor(nu);
  }
}

inline double WifiLikelihood::StudentLogKernel(double z) const {
  const double az = std::fabs(z) * kStudentKnotsPerUnit;
  if (student_table_ && az < kStudentZMax * kStudentKnotsPerUnit) {  // false for NaN
    return wifi_terms::StudentFromTable(student_table_->data(), az);
  }
  return StudentKernel(options_.student_nu, z);
}

double WifiLikelihood::LogPHeard(float p) const {
  return p > options_.min_p_heard ? std::log(static_cast<double>(p)) : log_min_p_heard_;
}

double WifiLikelihood::EntryWeight(int32_t age_ms) const {
  return StalenessWeight(age_ms, options_.fresh_age_ms, options_.max_age_ms);
}

double WifiLikelihood::HeardTerm(double residual, double sigma) const {
  return HeardTermOfZ(residual / sigma, std::log(sigma));
}

inline double WifiLikelihood::HeardTermOfZ(double z, double log_sigma) const {
  if (options_.density == WifiLikelihoodOptions::Density::kGaussian) {
    return wifi_terms::GaussianHeardTerm(z, log_sigma);
  }
  return t_norm_ - log_sigma + StudentLogKernel(z);
}

PreparedScan WifiLikelihood::Prepare(const WifiScan& scan, int floor,
                                     double offset_db) const {
  PreparedScan out;
  Prepare(scan, floor, offset_db, &out);
  return out;
}

void WifiLikelihood::Prepare(const WifiScan& scan, int floor, double offset_db,
                             PreparedScan* out) const {
  out->floor = floor;
  out->offset_db = std::isfinite(offset_db) ? offset_db : 0.0;
  out->heard.clear();
  out->absent_log = 0.0;
  out->n_terms = 0;
  out->scale = 1.0;
  if (floor < 0 || floor >= model_->num_floors()) {
    out->heard_mask.clear();
    out->floor = -1;
    return;
  }
  out->heard_mask.assign(model_->num_aps(floor), 0);
  const double absent_rssi_term_sigma = model_->options().prior_sigma_db;
  const double m0 = model_->options().prior_mean_dbm;
  for (const WifiEntry& e : scan.entries) {
    if (!std::isfinite(e.rssi_dbm)) continue;
    const double w = EntryWeight(std::max(0, e.age_ms));
    if (w <= 0.0) continue;
    const int ap = model_->FindAp(floor, e.id);
    const double r = e.rssi_dbm - out->offset_db;
    if (ap >= 0) {
      if (out->heard_mask[ap]) continue;  // Duplicate entry: first wins.
      out->heard_mask[ap] = 1;
      const float rf = static_cast<float>(r);
      const double outside_term =
          HeardTerm(rf - static_cast<float>(m0), static_cast<float>(absent_rssi_term_sigma));
      out->heard.push_back({ap, rf, static_cast<float>(w), outside_term});
      ++out->n_terms;
    } else if (model_->IsKnownAp(e.id)) {
      const double t = std::log(options_.p_absent_floor) +
                       HeardTerm(r - m0, absent_rssi_term_sigma);
      out->absent_log += w * std::max(t, options_.min_term_log);
      ++out->n_terms;
    }
  }
  double k = 1.0;
  if (options_.normalize_by_ap_count && out->n_terms > 0) {
    k = options_.effective_aps /
        std::max(options_.effective_aps, static_cast<double>(out->n_terms));
  }
  out->scale = options_.exponent * k;
}

double WifiLikelihood::OutsideLogP(const PreparedScan& scan, double x, double y) const {
  // As Lookup gives it: a float p_heard.
  return LogPHeard(static_cast<float>(model_->OutsideSupportPHeard(scan.floor, x, y)));
}

uint32_t WifiLikelihood::PackedCellAt(const PreparedScan& scan, int ap, double x,
                                      double y) const {
  uint32_t packed = 0;
  return model_->LookupPacked(scan.floor, ap, x, y, &packed) ? packed : 0u;
}

wifi_terms::TermParams WifiLikelihood::TermsOf(const PreparedScan::Heard& h) const {
  wifi_terms::TermParams p;
  p.rssi = h.rssi;
  p.weight = h.weight;
  p.outside_term = h.outside_term;
  p.min_term_log = options_.min_term_log;
  p.min_p_heard = options_.min_p_heard;
  p.log_min_p_heard = log_min_p_heard_;
  p.use_missed = options_.use_missed_aps;
  p.gaussian = options_.density == WifiLikelihoodOptions::Density::kGaussian;
  p.t_norm = t_norm_;
  p.student = student_table_ ? student_table_->data() : nullptr;
  p.student_nu = options_.student_nu;
  return p;
}

double WifiLikelihood::WeightedHeardTerm(const PreparedScan& scan,
                                         const PreparedScan::Heard& h, double x,
                                         double y, bool bilinear, double outside_lp,
                                         double* heard_miss) const {
  if (!bilinear) {
    double miss;
    const double t =
        wifi_terms::OnePackedTerm(TermsOf(h), PackedCellAt(scan, h.ap, x, y), outside_lp, &miss);
    *heard_miss += miss;
    return t;
  }
  WifiModel::Cell cell;
  model_->Lookup(scan.floor, h.ap, x, y, true, &cell);
  if (options_.use_missed_aps) {
    WifiModel::Cell nearest;
    *heard_miss += WifiModel::MissLog(
        nearest, model_->Lookup(scan.floor, h.ap, x, y, false, &nearest));
  }
  const double t = LogPHeard(cell.p_heard) + HeardTerm(h.rssi - cell.mean_dbm, cell.sigma_db);
  return h.weight * std::max(t, options_.min_term_log);
}

template <typename PackedAt>
void WifiLikelihood::PointLogProbabilities(const PreparedScan& scan, const double* xs,
                                           const double* ys, size_t n, PackedAt packed_at,
                                           double* sum) const {
  // Per-thread scratch: a search or a cloud update calls this a few times per scan.
  thread_local std::vector<double> heard_miss, outside_lp, term, miss_term;
  thread_local std::vector<uint32_t> packed, index, stored;
  thread_local std::vector<uint8_t> finite, flag;
  heard_miss.assign(n, 0.0);
  outside_lp.assign(n, 0.0);
  term.resize(n);
  miss_term.resize(n);
  packed.resize(n);
  index.resize(n);
  stored.resize(n);
  finite.resize(n);
  flag.resize(n);
  for (size_t i = 0; i < n; ++i) {
    finite[i] = std::isfinite(xs[i]) && std::isfinite(ys[i]);
    sum[i] = scan.absent_log;
    if (finite[i]) outside_lp[i] = OutsideLogP(scan, xs[i], ys[i]);
  }
  // The heard terms, AP by AP (RawLogProbabilityAt's loop, transposed): the AP's cells at every
  // point, then its terms in one batch (a non-finite point's sums are replaced below).
  for (const PreparedScan::Heard& h : scan.heard) {
    packed_at(h, packed.data());
    wifi_terms::AccumulatePackedTerms(TermsOf(h), n, packed.data(), outside_lp.data(), sum,
                                      heard_miss.data(), term.data(), miss_term.data(),
                                      flag.data(), index.data(), stored.data());
  }
  for (size_t i = 0; i < n; ++i) {
    sum[i] = finite[i] ? sum[i] + MissedApsTerm(scan, xs[i], ys[i], heard_miss[i])
                       : options_.min_term_log * scan.n_terms;
    sum[i] *= scan.scale;
  }
}

void WifiLikelihood::LookupLogProbabilities(const PreparedScan& scan, const double* xs,
                                            const double* ys, size_t n, bool bilinear,
                                            double* sum) const {
  if (bilinear) {
    for (size_t i = 0; i < n; ++i) sum[i] = LogProbabilityAt(scan, xs[i], ys[i]);
    return;
  }
  // Each point's cell once, for every AP's lookup (PackedCellAt in its two steps).
  thread_local std::vector<int> ci, cj;
  ci.resize(n);
  cj.resize(n);
  for (size_t i = 0; i < n; ++i) {
    ci[i] = model_->CellIndex(scan.floor, xs[i]);
    cj[i] = model_->CellIndex(scan.floor, ys[i]);
  }
  PointLogProbabilities(
      scan, xs, ys, n,
      [&](const PreparedScan::Heard& h, uint32_t* packed) {
        model_->LookupPackedAtCells(scan.floor, h.ap, n, ci.data(), cj.data(), packed);
      },
      sum);
}

void WifiLikelihood::LatticeLogProbabilities(const PreparedScan& scan,
                                             const WifiModel::Lattice& lattice,
                                             const std::vector<int>& is,
                                             const std::vector<int>& js,
                                             std::vector<double>* out) const {
  const size_t n = std::min(is.size(), js.size());
  out->assign(n, 0.0);
  if (scan.floor < 0 || scan.n_terms == 0) return;
  std::vector<double> xs(n), ys(n);
  for (size_t k = 0; k < n; ++k) {
    xs[k] = (is[k] + 0.5) * lattice.step_m;  // the lattice's points, as the lattice was built
    ys[k] = (js[k] + 0.5) * lattice.step_m;
  }
  // The lookups' sum, with the cells read from the lattice.
  PointLogProbabilities(
      scan, xs.data(), ys.data(), n,
      [&](const PreparedScan::Heard& h, uint32_t* packed) {
        lattice.AtMany(scan.floor, h.ap, n, is.data(), js.data(), packed);
      },
      out->data());
}

double WifiLikelihood::MissedApsTerm(const PreparedScan& scan, double x, double y,
                                     double heard_miss) const {
  if (!options_.use_missed_aps) return 0.0;
  return model_->MissedLogAt(scan.floor, x, y) - heard_miss;
}

double WifiLikelihood::RawLogProbabilityAt(const PreparedScan& scan, double x,
                                           double y) const {
  if (scan.floor < 0 || scan.n_terms == 0) return 0.0;
  if (!std::isfinite(x) || !std::isfinite(y))
    return options_.min_term_log * scan.n_terms;
  double sum = scan.absent_log;
  double heard_miss = 0.0;
  const double outside_lp = OutsideLogP(scan, x, y);
  for (const PreparedScan::Heard& h : scan.heard) {
    sum += WeightedHeardTerm(scan, h, x, y, options_.bilinear, outside_lp, &heard_miss);
  }
  return sum + MissedApsTerm(scan, x, y, heard_miss);
}

double WifiLikelihood::LogProbabilityAt(const PreparedScan& scan, double x,
                                        double y) const {
  return scan.scale * RawLogProbabilityAt(scan, x, y);
}

void WifiLikelihood::LogProbabilities(const PreparedScan& scan,
                                      const std::vector<double>& xs,
                                      const std::vector<double>& ys,
                                      std::vector<double>* out,
                                      bool nearest_cell) const {
  const size_t n = std::min(xs.size(), ys.size());
  out->assign(n, 0.0);
  if (scan.floor < 0 || scan.n_terms == 0) return;
  const bool bilinear = options_.bilinear && !nearest_cell;
  if (bilinear) {
    LookupLogProbabilities(scan, xs.data(), ys.data(), n, true, out->data());
    return;
  }
  // Nearest-cell lookups: every term at a point on the grid depends on its cell only (the heat
  // maps, the coverage and the missed-AP sums share the floor's cell arithmetic), so each
  // distinct cell is evaluated once, at the first of its points. A particle cloud holds a few
  // particles per cell, a converged one dozens. Open addressing on the cell index, at most
  // half full.
  const WifiModel& m = *model_;
  const double inv = 1.0 / m.cell_size(scan.floor);
  const int nx = m.grid_nx(scan.floor), ny = m.grid_ny(scan.floor);
  constexpr uint32_t kEmpty = ~uint32_t{0};
  size_t capacity = 16;
  while (capacity < 2 * n) capacity *= 2;
  std::vector<uint32_t> slot_cell(capacity, kEmpty), slot_unique(capacity);
  std::vector<uint32_t> unique_of(n);
  std::vector<double> ux, uy, uvalue;
  for (size_t i = 0; i < n; ++i) {
    const double fx = xs[i] * inv, fy = ys[i] * inv;
    if (!(fx >= 0.0 && fy >= 0.0 && fx < nx && fy < ny)) {  // off the grid or not finite
      unique_of[i] = kEmpty;
      continue;
    }
    const uint32_t cell = static_cast<uint32_t>(static_cast<int>(fy)) * static_cast<uint32_t>(nx) +
                          static_cast<uint32_t>(static_cast<int>(fx));
    size_t s = (cell * 0x9E3779B1u) & (capacity - 1);
    while (slot_cell[s] != kEmpty && slot_cell[s] != cell) s = (s + 1) & (capacity - 1);
    if (slot_cell[s] == kEmpty) {
      slot_cell[s] = cell;
      slot_unique[s] = static_cast<uint32_t>(ux.size());
      ux.push_back(xs[i]);
      uy.push_back(ys[i]);
    }
    unique_of[i] = slot_unique[s];
  }
  uvalue.resize(ux.size());
  LookupLogProbabilities(scan, ux.data(), uy.data(), ux.size(), false, uvalue.data());
  for (size_t i = 0; i < n; ++i) {
    (*out)[i] = unique_of[i] != kEmpty ? uvalue[unique_of[i]] : LogProbabilityAt(scan, xs[i], ys[i]);
  }
}

double WifiLikelihood::UpperBound(const PreparedScan& scan) const {
  if (scan.floor < 0 || scan.n_terms == 0) return 0.0;
  const double best = std::max(HeardTerm(0.0, model_->options().min_sigma_db),
                               options_.min_term_log);
  double sum = scan.absent_log;
  for (const PreparedScan::Heard& h : scan.heard) sum += h.weight * best;
  return scan.scale * sum;
}

double WifiLikelihood::GetWiFiProbabilityAt(int floor, double x, double y,
                                            const WifiScan& scan,
                                            double offset_db) const {
  const PreparedScan p = Prepare(scan, floor, offset_db);
  return std::exp(LogProbabilityAt(p, x, y));
}

double WifiLikelihood::LogWiFiTransitPossibility(double ax, double ay,
                                                 const PreparedScan* scan_a,
                                                 bool a_in_landmark, double bx,
                                                 double by,
                                                 const PreparedScan* scan_b,
                                                 bool b_in_landmark) const {
  double log_p = 0.0;  // p_A, p_B <- 100%.
  if (!a_in_landmark && scan_a != nullptr) {
    log_p += LogProbabilityAt(*scan_a, ax, ay);
  }
  if (!b_in_landmark && scan_b != nullptr) {
    log_p += LogProbabilityAt(*scan_b, bx, by);
  }
  return log_p;  // log(p_A * p_B).
}

double WifiLikelihood::GetWiFiTransitPossibility(double ax, double ay,
                                                 const PreparedScan* scan_a,
                                                 bool a_in_landmark, double bx,
                                                 double by,
                                                 const PreparedScan* scan_b,
                                                 bool b_in_landmark) const {
  return std::exp(LogWiFiTransitPossibility(ax, ay, scan_a, a_in_landmark, bx,
                                            by, scan_b, b_in_landmark));
}

}  // namespace xins::engine
