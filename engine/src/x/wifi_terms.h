// The WiFi likelihood's heard-AP term from a packed heat-map cell (wifi_likelihood.h: one AP's
// log p_heard + log f(r - mu; sigma), floored at min_term_log and weighted by staleness, plus the
// missed-AP penalty that the cell's per-cell sum counts for that AP), in one branch-free form
// shared by the one-point path and a batch kernel over many points (AccumulatePackedTerms, in
// wifi_terms.cc, compiled like fusion/step_kernel.cc: -O3, no FMA contraction, AVX-512 and AVX2
// clones beside the baseline one). Every path computes a term with the same IEEE operations in the
// same order, so one point and a batch give the same bits on every machine. gcc 12 does not
// vectorise the batch's term loop (it does not if-convert it), and GCC's vector extensions
// gain about 1%, because they read the tables by gathers; so on a CPU with AVX2 the Student
// terms run four lanes at a time in intrinsics that load each lane's table entries (the
// (log, inverse) pairs below, the kernel's 4 coefficients) and transpose them (map_bench's
// cloud likelihood 1.47x; docs/results.md, "Engine kernels"), every other CPU and the Gaussian
// density the scalar loop. The batch's other gains: the AP's cells read in one pass before its
// terms (map_bench's cloud likelihood about 16% faster), and the points outside the AP's support
// (about half of a WiFi search's on site2) taking the constant outside term alone
// (xins-wifi-eval's session search about 22% faster per scan).
//
// The terms are the largest cost of xinsd: the session's WiFi search (wifi_locate.h) and every
// particle update evaluate ~100 heard APs at hundreds of points per scan.
#ifndef XINS_ENGINE_SRC_X_WIFI_TERMS_H_
#define XINS_ENGINE_SRC_X_WIFI_TERMS_H_

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "xins/engine/x/wifi_model.h"

namespace xins::engine::wifi_terms {

// Tables of a packed cell's quantised fields (WifiModel::Decode), in one struct so that a term
// pays one static-initialisation check for all of them:
// - log k of a 16-bit p_heard code k >= 1 (p = k / 65535) without a 65536-entry table: such a
//   table (with its partner for the missed-AP penalty, 1 MB) misses the caches at nearly every
//   term under load, 12% of xinsd's CPU. k = 2^e m with m in [1, 2), m = m_j (1 + r) where
//   m_j = 1 + j/256 keeps m's top 8 fraction bits and r is in [0, 1/256):
//   log k = e ln 2 + log m_j + r - r^2/2 + r^3/3, error below 1e-10 (LogOfCode);
// - log and inverse of every 8-bit sigma code.
// 8 KB in all, in L1.
// Each entry is a (log, inverse) pair, adjacent so that one 16-byte load reads both.
struct CodeTables {
  struct Pair {
    double log, inv;
  };
  alignas(16) Pair m[256];      // of m_j
  alignas(16) Pair sigma[256];  // of sigma code j
};
const CodeTables& Codes();

constexpr double kLn2 = 0.69314718055994530942;
inline const double kLogCodeScale = std::log(65535.0);
inline const double kMissFloorLog = std::log(WifiModel::kMissedMinProb);
// Student-t kernel table (wifi_likelihood.cc builds it): a cubic per 1/kStudentKnotsPerUnit of
// |z| below kStudentZMax, 4 coefficients each.
constexpr int kStudentKnotsPerUnit = 16;
constexpr double kStudentZMax = 32.0;

inline double LogOfCode(const CodeTables& t, uint32_t k) {
  uint64_t bits;
  const double d = static_cast<double>(k);
  std::memcpy(&bits, &d, sizeof bits);
  const int e = static_cast<int>(bits >> 52) - 1023;
  const int j = static_cast<int>((bits >> 44) & 0xff);
  const uint64_t mbits = (bits & 0x000FFFFFFFFFFFFFull) | 0x3FF0000000000000ull;
  double m;
  std::memcpy(&m, &mbits, sizeof m);
  const double r = m * t.m[j].inv - 1.0;
  return e * kLn2 + t.m[j].log + r * (1.0 - r * (0.5 - r * (1.0 / 3.0)));
}

// One heard AP of a prepared scan, with the likelihood's options.
struct TermParams {
  float rssi = 0;             // offset-corrected
  double weight = 1;          // staleness weight
  double outside_term = 0;    // the heard term outside the AP's support, less outside_lp
  double min_term_log = 0;    // floor of a term
  double min_p_heard = 0;     // p_heard at or below this counts as ...
  double log_min_p_heard = 0; // ... log of it
  bool use_missed = true;     // add the missed-AP share of expected cells
  bool gaussian = false;      // Gaussian density instead of Student-t
  double t_norm = 0;          // Student-t log normaliser without log sigma
  const double* student = nullptr;  // the kernel table; null: exact log1p always
  double student_nu = 4;
};

// -0.5 (nu + 1) log1p(z^2 / nu), exactly.
inline double StudentKernel(double nu, double z) {
  return -0.5 * (nu + 1.0) * std::log1p(z * z / nu);
}

// The same from the kernel's table at a = |z| kStudentKnotsPerUnit, for 0 <= a <
// kStudentZMax kStudentKnotsPerUnit.
inline double StudentFromTable(const double* table, double a) {
  const int knot = static_cast<int>(a);
  const double t = a - knot;
  const double* q = table + 4 * knot;
  return q[0] + t * (q[1] + t * (q[2] + t * q[3]));
}

// The Gaussian density's heard term log f(z sigma; sigma) of a standardised residual z.
inline double GaussianHeardTerm(double z, double log_sigma) {
  return -0.5 * std::log(2.0 * 3.14159265358979323846) - log_sigma - 0.5 * z * z;
}

// AP p's weighted term at a point whose cell of its heat map packs `packed` (0: not stored
// there; a stored cell never packs 0, its sigma code is at least the model's minimum), with
// outside_lp the point's log p_heard outside any support; student is StudentTable(p, c).
// *miss gets the missed-AP log to add (0 when the cell does not expect the AP). *exact is set
// when the Student kernel is beyond its table (|z| >= kStudentZMax, or no table): the caller
// recomputes that term with ExactPackedTerm. Branch-free.
template <bool kGaussian>
inline double PackedTerm(const TermParams& p, const CodeTables& c, const double* student,
                         uint32_t packed, double outside_lp, double* miss, bool* exact) {
  const bool stored = packed != 0;
  const uint32_t k = packed >> 16;
  const uint32_t s = (packed >> 8) & 0xff;
  const float mean = static_cast<float>(packed & 0xff) * 0.5f - 128.0f;
  const float p_heard = static_cast<float>(k) * (1.0f / 65535.0f);
  // (& rather than &&, and both sides of each choice computed, every load unconditional: no
  // branch to mispredict.)
  const bool expected = p.use_missed & stored & (p_heard >= WifiModel::kExpectedPHeard) &
                        (mean >= WifiModel::kExpectedMeanDbm);
  const uint32_t q = 65535u - k;
  const double log_q = LogOfCode(c, q) - kLogCodeScale;
  const double miss_log = q > WifiModel::kMissedMinProb * 65535.0 ? log_q : kMissFloorLog;
  *miss = expected ? miss_log : 0.0;
  const double log_k = LogOfCode(c, k) - kLogCodeScale;
  const double lp = static_cast<double>(p_heard) > p.min_p_heard ? log_k : p.log_min_p_heard;
  const double log_sigma = c.sigma[s].log;
  const double z = static_cast<double>(p.rssi - mean) * c.sigma[s].inv;
  double heard;
  if (kGaussian) {
    heard = GaussianHeardTerm(z, log_sigma);
    *exact = false;
  } else {
    const double az = std::fabs(z) * kStudentKnotsPerUnit;
    const bool in_table = (p.student != nullptr) & (az < kStudentZMax * kStudentKnotsPerUnit);
    const double a = in_table ? az : 0.0;  // false for NaN
    heard = p.t_norm - log_sigma + StudentFromTable(student, a);
    *exact = stored & !in_table;
  }
  const double term = stored ? lp + heard : outside_lp + p.outside_term;
  return p.weight * std::max(term, p.min_term_log);
}

// The table PackedTerm reads for the Student kernel: p's, or (none: every term exact) any
// 4 readable doubles.
inline const double* StudentTable(const TermParams& p, const CodeTables& c) {
  return p.student != nullptr ? p.student : &c.m[0].log;
}

// PackedTerm for a term it flagged: the Student kernel from log1p.
inline double ExactPackedTerm(const TermParams& p, const CodeTables& c, uint32_t packed) {
  const uint32_t k = packed >> 16;
  const uint32_t s = (packed >> 8) & 0xff;
  const float mean = static_cast<float>(packed & 0xff) * 0.5f - 128.0f;
  const float p_heard = static_cast<float>(k) * (1.0f / 65535.0f);
  const double lp = static_cast<double>(p_heard) > p.min_p_heard ? LogOfCode(c, k) - kLogCodeScale
                                                                 : p.log_min_p_heard;
  const double z = static_cast<double>(p.rssi - mean) * c.sigma[s].inv;
  const double heard = p.t_norm - c.sigma[s].log + StudentKernel(p.student_nu, z);
  return p.weight * std::max(lp + heard, p.min_term_log);
}

// For i < n: sum[i] += AP p's term at point i (packed[i], outside_lp[i]) and miss[i] += its
// missed-AP log, the same bits as PackedTerm / ExactPackedTerm one point at a time. term,
// miss_term, flag, index and stored are scratch of n.
void AccumulatePackedTerms(const TermParams& p, size_t n, const uint32_t* packed,
                           const double* outside_lp, double* sum, double* miss, double* term,
                           double* miss_term, uint8_t* flag, uint32_t* index, uint32_t* stored);

// One term, exact where PackedTerm flags it.
inline double OnePackedTerm(const TermParams& p, uint32_t packed, double outside_lp,
                            double* miss) {
  const CodeTables& c = Codes();
  bool exact;
  const double t = p.gaussian
                       ? PackedTerm<true>(p, c, StudentTable(p, c), packed, outside_lp, miss, &exact)
                       : PackedTerm<false>(p, c, StudentTable(p, c), packed, outside_lp, miss, &exact);
  return exact ? ExactPackedTerm(p, c, packed) : t;
}

}  // namespace xins::engine::wifi_terms

#endif  // XINS_ENGINE_SRC_X_WIFI_TERMS_H_
