// WiFi likelihoods: GetWiFiProbabilityAt and GetWiFiTransitPossibility
// (XINS "X Signals and Landmark Detection", Algorithm 2), on a WifiModel.
//
// GetWiFiProbabilityAt(P, WiFi_P) is "the probability of a WiFi signature
// WiFi_P at point P". With the heat map of wifi_model.h, for a scan with
// device offset d (observed = survey + d, see rssi_offset.h):
//
//   log L(P) = sum_{a heard, a in floor model}   s_a [log max(p_a(P), p_min)
//                                                  + log f(r_a - d - mu_a(P);
//                                                  sigma_a(P))]
//            + sum_{a heard, known on another floor only}
//                                                s_a [log p_absent + log f(r_a
//                                                - d - m0; s0)]
//            + sum_{a not heard, a expected at P}  log max(1 - p_a(P), q_min)
//
//  - s_a is the entry's staleness weight (as in the model: 1 when fresh,
//    linear to 0 between fresh_age_ms and max_age_ms, dropped beyond).
//  - f is a Gaussian or (default, robust to multipath and body shadowing) a
//    Student-t with nu degrees of freedom and scale sigma; each heard term
//    is floored at min_term_log.
//  - "Expected" means p_a(P) >= 0.5 and mu_a(P) >= -80 dBm at P's nearest
//    cell (strong APs only: weak ones are often missing from real scans);
//    q_min = 0.05 bounds the penalty of one missing AP (WifiModel::MissLog).
//    The model keeps the sum over all expected APs per cell, so the term costs
//    that sum minus the heard APs' share, not a lookup per expected AP.
//  - APs the survey never heard on any floor are ignored: they carry no
//    information about P (new APs, phones' hotspots), so adding one cannot
//    change the result.
//
// Tempering. Terms of one scan are far from independent (one body, one
// device, one moment), so the raw sum makes a particle filter collapse onto
// few particles. The reported value is
//   log L_t = exponent * k * log L,   k = n_eff / max(n_eff, n_terms)
// if normalize_by_ap_count (n_terms = number of heard terms used; a scan
// then counts as at most n_eff independent APs), else k = 1. Tempering does
// not move the argmax over P.
//
// GetWiFiTransitPossibility(A, B), as Algorithm 2 says:
//   L_A = GetLandmark(A, WiFi_A, Map), L_B = GetLandmark(B, WiFi_B, Map)
//   p_A = 1 if L_A != null else GetWiFiProbabilityAt(A, WiFi_A); same for B
//   return p_A * p_B.
// The landmark test lives in the map component, so callers pass whether A
// and B are covered by a landmark. A null scan means "no WiFi signature at
// that point" and gives p = 1. Note for the particle filter (Algorithm 3):
// p_A is the previous step's p_B; when weights accumulate over steps, pass
// scan_a = nullptr so that a scan is not counted twice.
//
// Speed. Prepare() resolves a scan against one floor once (binary searches,
// offset, tempering factor); LogProbabilityAt() then costs one grid lookup
// per heard AP plus one for the missing ones.
#ifndef XINS_ENGINE_X_WIFI_LIKELIHOOD_H_
#define XINS_ENGINE_X_WIFI_LIKELIHOOD_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "xins/engine/x/wifi_model.h"
#include "xins/engine/x/wifi_types.h"

namespace xins::engine {

namespace wifi_terms {
struct TermParams;
}

struct WifiLikelihoodOptions {
  enum class Density { kGaussian, kStudentT };
  Density density = Density::kStudentT;
  double student_nu = 4.0;
  bool bilinear = false;  // Nearest cell (default) or bilinear lookup.
  int32_t fresh_age_ms = 2000;
  int32_t max_age_ms = 5000;
  double min_p_heard = 1e-3;     // p_min.
  double p_absent_floor = 0.01;  // p_absent.
  double min_term_log = -20.0;   // Floor of one heard term.
  bool use_missed_aps = true;  // (which APs count, and q_min: wifi_model.h, MissLog)
  double exponent = 1.0;
  bool normalize_by_ap_count = true;
  double effective_aps = 8.0;  // n_eff.

  bool IsValid(std::string* why) const;
};

// A scan resolved against one floor of a model (see Prepare).
struct PreparedScan {
  struct Heard {
    int32_t ap = 0;       // Index in the floor's model.
    float rssi = 0.0f;    // Observed RSSI minus the device offset.
    float weight = 1.0f;  // Staleness weight s_a.
    // HeardTerm against the outside-support values (m0, s0): the same for
    // every point outside the AP's support.
    double outside_term = 0.0;
  };
  int floor = -1;
  double offset_db = 0.0;
  std::vector<Heard> heard;
  // Constant part from APs known on other floors only.
  double absent_log = 0.0;
  int n_terms = 0;                  // Heard terms (in-floor + other-floor APs).
  double scale = 1.0;               // Tempering factor exponent * k.
  std::vector<uint8_t> heard_mask;  // Per floor AP: 1 if heard.
};

class WifiLikelihood {
 public:
  // `model` must outlive this object. Options are assumed valid (check
  // IsValid first); invalid ones are replaced by the defaults.
  explicit WifiLikelihood(const WifiModel* model,
                          const WifiLikelihoodOptions& options = {});

  const WifiModel& model() const { return *model_; }
  const WifiLikelihoodOptions& options() const { return options_; }

  // Resolves `scan` against `floor` (index in the model) for device offset
  // `offset_db`. Empty or unknown-only scans give n_terms == 0, and then
  // every LogProbabilityAt is 0 (no information).
  PreparedScan Prepare(const WifiScan& scan, int floor, double offset_db) const;
  void Prepare(const WifiScan& scan, int floor, double offset_db,
               PreparedScan* out) const;

  // Tempered log GetWiFiProbabilityAt at (x, y) (see the file comment).
  // Always finite.
  double LogProbabilityAt(const PreparedScan& scan, double x, double y) const;
  // The untempered log L.
  double RawLogProbabilityAt(const PreparedScan& scan, double x,
                             double y) const;
  // LogProbabilityAt at many points: out[i] is bit-for-bit
  // LogProbabilityAt(scan, x[i], y[i]). Faster for grids and particle clouds:
  // with nearest-cell lookups it evaluates each distinct cell once (every term
  // depends on the point's cell only), and it walks one AP's heat map over all
  // the points before the next AP's (cache locality), adding each point's
  // terms in the same order as the one-point call.
  // nearest_cell: look the heat maps up at the nearest cell instead of the
  // options' bilinear interpolation (a quarter of the lookups; for coarse
  // grid searches, whose step is several cells anyway).
  void LogProbabilities(const PreparedScan& scan, const std::vector<double>& x,
                        const std::vector<double>& y, std::vector<double>* out,
                        bool nearest_cell = false) const;

  // LogProbabilities (nearest cells) at the lattice points ((is[k] + 1/2) s,
  // (js[k] + 1/2) s) of `lattice` (WifiModel::LatticeOf(s)), bit-for-bit the
  // same values, with every AP's cells read from the lattice's dense copy.
  void LatticeLogProbabilities(const PreparedScan& scan, const WifiModel::Lattice& lattice,
                               const std::vector<int>& is, const std::vector<int>& js,
                               std::vector<double>* out) const;

  // XINS Algorithm 2's GetWiFiProbabilityAt(P, WiFi_P): exp of the tempered
  // log-likelihood (may underflow to 0 far from the scan's area; prefer the
  // log form in filters).
  double GetWiFiProbabilityAt(int floor, double x, double y,
                              const WifiScan& scan, double offset_db) const;

  // XINS Algorithm 2 in log form: log(p_A * p_B). scan_a / scan_b may be
  // null (p = 1); a_in_landmark / b_in_landmark are the GetLandmark results.
  double LogWiFiTransitPossibility(double ax, double ay,
                                   const PreparedScan* scan_a,
                                   bool a_in_landmark, double bx, double by,
                                   const PreparedScan* scan_b,
                                   bool b_in_landmark) const;
  double GetWiFiTransitPossibility(double ax, double ay,
                                   const PreparedScan* scan_a,
                                   bool a_in_landmark, double bx, double by,
                                   const PreparedScan* scan_b,
                                   bool b_in_landmark) const;

  // An upper bound of LogProbabilityAt(scan, P) over all P: every heard
  // term at its best (residual 0, the model's min_sigma_db, p_heard = 1) and
  // no missed-AP penalty. Used to skip hopeless floors.
  double UpperBound(const PreparedScan& scan) const;

  // Staleness weight of an entry of age `age_ms` (0 = drop).
  double EntryWeight(int32_t age_ms) const;

 private:
  double HeardTerm(double residual, double sigma) const;
  // The two parts of RawLogProbabilityAt, shared by the one-point and batch
  // paths: one heard AP's weighted term at (x, y), which also adds to *heard_miss
  // the missed-AP penalty that the model's per-cell sum counts for that AP
  // there; and the missed-AP term, that sum minus the heard APs' share.
  // outside_lp is log max(p_heard outside any support, p_min) at the point
  // (OutsideLogP; one log per point, shared by the APs whose support misses it).
  double WeightedHeardTerm(const PreparedScan& scan, const PreparedScan::Heard& h,
                           double x, double y, bool bilinear, double outside_lp,
                           double* heard_miss) const;
  double OutsideLogP(const PreparedScan& scan, double x, double y) const;
  // A heard AP's term parameters (src/x/wifi_terms.h: the nearest-cell term of a packed cell,
  // one point at a time or in batches).
  wifi_terms::TermParams TermsOf(const PreparedScan::Heard& h) const;
  // AP `ap`'s packed heat-map cell at (x, y) (nearest cell), 0 where its map stores nothing
  // (wifi_terms.h's convention).
  uint32_t PackedCellAt(const PreparedScan& scan, int ap, double x, double y) const;
  // The AP-major sum over n points (RawLogProbabilityAt's loop, transposed), with the
  // nearest-cell terms: packed_at(h, packed) writes AP h's packed cell at every point (the
  // lookups' or the lattice's; 0 where not stored, as at a non-finite point, whose sum is the
  // floor anyway).
  template <typename PackedAt>
  void PointLogProbabilities(const PreparedScan& scan, const double* xs, const double* ys,
                             size_t n, PackedAt packed_at, double* sum) const;
  // The sum at each point with the heat maps looked up (bilinear: one point at a time),
  // without the per-cell sharing.
  void LookupLogProbabilities(const PreparedScan& scan, const double* xs, const double* ys,
                              size_t n, bool bilinear, double* sum) const;
  // log f of a standardised residual z = r / sigma, given log sigma.
  double HeardTermOfZ(double z, double log_sigma) const;
  // -0.5 (nu + 1) log1p(z^2 / nu), from student_table_ where it has one (.cc: its accuracy).
  double StudentLogKernel(double z) const;
  // log max(p, p_min), p_heard as a cell holds it.
  double LogPHeard(float p) const;
  double MissedApsTerm(const PreparedScan& scan, double x, double y, double heard_miss) const;

  const WifiModel* model_;
  WifiLikelihoodOptions options_;
  double t_norm_ = 0.0;  // Student-t log normaliser without log(sigma).
  double log_min_p_heard_ = 0.0;  // log p_min.
  std::shared_ptr<const std::vector<double>> student_table_;  // null: exact log1p
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_X_WIFI_LIKELIHOOD_H_
