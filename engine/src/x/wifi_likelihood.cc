#include "xins/engine/x/wifi_likelihood.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace xins::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}
bool Positive(double v) { return std::isfinite(v) && v > 0.0; }
bool Prob(double v) { return std::isfinite(v) && v > 0.0 && v < 1.0; }

// Tables of a packed cell's quantised fields (WifiModel::Decode), in one struct so that a term
// pays one static-initialisation check for all of them:
// - log k of a 16-bit p_heard code k >= 1 (p = k / 65535) without a 65536-entry table: such a
//   table (with its partner for the missed-AP penalty, 1 MB) missed the caches at nearly every
//   term under load, 12% of xinsd's CPU. k = 2^e m with m in [1, 2), m = m_j (1 + r) where
//   m_j = 1 + j/256 keeps m's top 8 fraction bits and r is in [0, 1/256):
//   log k = e ln 2 + log m_j + r - r^2/2 + r^3/3, error below 1e-10 (LogOfCode);
// - log and inverse of every 8-bit sigma code.
// 8 KB in all, in L1.
struct CodeTables {
  double log_m[256];
  double inv_m[256];
  double log_sigma[256];
  double inv_sigma[256];
};

const CodeTables& Codes() {
  static const CodeTables* const tables = [] {
    auto* t = new CodeTables;
    for (int j = 0; j < 256; ++j) {
      const double m = 1.0 + j / 256.0;
      t->log_m[j] = std::log(m);
      t->inv_m[j] = 1.0 / m;
      const double sigma = WifiModel::Decode(static_cast<uint32_t>(j) << 8).sigma_db;
      t->log_sigma[j] = std::log(sigma);
      t->inv_sigma[j] = 1.0 / sigma;
    }
    return t;
  }();
  return *tables;
}

inline double LogOfCode(const CodeTables& t, uint32_t k) {
  constexpr double kLn2 = 0.69314718055994530942;
  uint64_t bits;
  const double d = static_cast<double>(k);
  std::memcpy(&bits, &d, sizeof bits);
  const int e = static_cast<int>(bits >> 52) - 1023;
  const int j = static_cast<int>((bits >> 44) & 0xff);
  const uint64_t mbits = (bits & 0x000FFFFFFFFFFFFFull) | 0x3FF0000000000000ull;
  double m;
  std::memcpy(&m, &mbits, sizeof m);
  const double r = m * t.inv_m[j] - 1.0;
  return e * kLn2 + t.log_m[j] + r * (1.0 - r * (0.5 - r * (1.0 / 3.0)));
}

const double kLogCodeScale = std::log(65535.0);
const double kMissFloorLog = std::log(WifiModel::kMissedMinProb);

// log p_heard and the missed-AP penalty log max(1 - p_heard, kMissedMinProb) of a code.
inline double LogPOfCode(const CodeTables& t, uint32_t k) {
  return LogOfCode(t, k) - kLogCodeScale;
}
inline double MissLogOfCode(const CodeTables& t, uint32_t k) {
  const uint32_t q = 65535u - k;
  return q > WifiModel::kMissedMinProb * 65535.0 ? LogOfCode(t, q) - kLogCodeScale
                                                 : kMissFloorLog;
}

// The Student-t kernel -0.5 (nu + 1) log1p(z^2 / nu) for 0 <= z < kStudentZMax, a cubic per
// 1/kStudentKnotsPerUnit of z (Hermite: exact values and slopes at the knots; 4 coefficients
// per interval, 16 KB). Max error 7.4e-8 at nu = 4, 1.8e-7 at nu = 2, 1.2e-6 at nu = 1 (below
// that the likelihood computes it exactly). It replaces a log1p (~10 ns) and a division per
// heard term with 4 loads and 3 FMAs; a sum of ~100 terms moves by less than 1e-5.
constexpr int kStudentKnotsPerUnit = 16;
constexpr double kStudentZMax = 32.0;
constexpr double kStudentMinNu = 1.0;

double StudentKernel(double nu, double z) { return -0.5 * (nu + 1.0) * std::log1p(z * z / nu); }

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
    const int k = static_cast<int>(az);
    const double t = az - k;
    const double* q = student_table_->data() + 4 * k;
    return q[0] + t * (q[1] + t * (q[2] + t * q[3]));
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
    return -0.5 * std::log(2.0 * kPi) - log_sigma - 0.5 * z * z;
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

double WifiLikelihood::WeightedHeardTerm(const PreparedScan& scan,
                                         const PreparedScan::Heard& h, double x,
                                         double y, bool bilinear, double outside_lp,
                                         double* heard_miss) const {
  if (!bilinear) {
    uint32_t packed = 0;
    const bool stored = model_->LookupPacked(scan.floor, h.ap, x, y, &packed);
    return PackedHeardTerm(h, stored, packed, outside_lp, heard_miss);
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

inline double WifiLikelihood::PackedHeardTerm(const PreparedScan::Heard& h, bool stored,
                                       uint32_t packed, double outside_lp,
                                       double* heard_miss) const {
  // The hot path: the logs of a stored cell's quantised fields come from
  // small tables (CodeTables; within 1e-10 of std::log), the Student-t
  // kernel from its cubic table, the outside-support term is precomputed per
  // AP (h.outside_term) and per point (outside_lp).
  double t;
  if (stored) {
    const CodeTables& codes = Codes();
    const WifiModel::Cell cell = WifiModel::Decode(packed);
    const uint32_t k = packed >> 16;
    if (options_.use_missed_aps && WifiModel::IsExpected(cell)) {
      *heard_miss += MissLogOfCode(codes, k);
    }
    const double lp = cell.p_heard > options_.min_p_heard ? LogPOfCode(codes, k) : log_min_p_heard_;
    const uint32_t s = (packed >> 8) & 0xff;
    t = lp + HeardTermOfZ((h.rssi - cell.mean_dbm) * codes.inv_sigma[s], codes.log_sigma[s]);
  } else {
    t = outside_lp + h.outside_term;
  }
  return h.weight * std::max(t, options_.min_term_log);
}

template <typename HeardTermAt>
void WifiLikelihood::PointLogProbabilities(const PreparedScan& scan, const double* xs,
                                           const double* ys, size_t n,
                                           HeardTermAt heard_term, double* sum) const {
  std::vector<double> heard_miss(n, 0.0), outside_lp(n, 0.0);
  std::vector<uint8_t> finite(n);
  for (size_t i = 0; i < n; ++i) {
    finite[i] = std::isfinite(xs[i]) && std::isfinite(ys[i]);
    sum[i] = scan.absent_log;
    if (finite[i]) outside_lp[i] = OutsideLogP(scan, xs[i], ys[i]);
  }
  // The heard terms, AP by AP (RawLogProbabilityAt's loop, transposed).
  for (const PreparedScan::Heard& h : scan.heard) {
    for (size_t i = 0; i < n; ++i) {
      if (finite[i]) sum[i] += heard_term(h, i, outside_lp[i], &heard_miss[i]);
    }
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
  PointLogProbabilities(
      scan, xs, ys, n,
      [&](const PreparedScan::Heard& h, size_t i, double outside_lp, double* heard_miss) {
        return WeightedHeardTerm(scan, h, xs[i], ys[i], bilinear, outside_lp, heard_miss);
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
      [&](const PreparedScan::Heard& h, size_t k, double outside_lp, double* heard_miss) {
        const uint32_t packed = lattice.At(scan.floor, h.ap, is[k], js[k]);
        return PackedHeardTerm(h, packed != 0, packed, outside_lp, heard_miss);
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
