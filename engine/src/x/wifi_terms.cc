#include "wifi_terms.h"

#include "../kernel_clones.h"

namespace xins::engine::wifi_terms {
namespace {

// Inlined into each clone of Accumulate; p by value, so that its fields are loop invariants
// (loaded once, before the loop) rather than loads that a store might alias.
template <bool kGaussian>
__attribute__((always_inline)) inline void Terms(const TermParams p, const CodeTables& codes, size_t n,
           const uint32_t* __restrict packed, double* __restrict term,
           double* __restrict miss_term, uint8_t* __restrict flag) {
  const double* student = StudentTable(p, codes);
  for (size_t i = 0; i < n; ++i) {
    bool exact;
    term[i] = PackedTerm<kGaussian>(p, codes, student, packed[i], 0.0, &miss_term[i], &exact);
    flag[i] = exact;
  }
}

XINS_KERNEL_CLONES
void Accumulate(const TermParams& params, const CodeTables& codes, size_t n,
                const uint32_t* __restrict packed, const double* __restrict outside_lp,
                double* __restrict sum, double* __restrict miss, double* __restrict term,
                double* __restrict miss_term, uint8_t* __restrict flag,
                uint32_t* __restrict index, uint32_t* __restrict stored) {
  const TermParams p = params;
  // Pass 1: a point outside the AP's support (nothing stored) gets the outside term, the same
  // IEEE operations as PackedTerm's, and no missed-AP share (PackedTerm's 0, whose addition
  // changes no bits); the others are gathered, branch-free. On a floor-wide search grid about
  // half the (point, AP) pairs are outside.
  size_t m = 0;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t c = packed[i];
    const bool outside = c == 0;
    const double t = p.weight * std::max(outside_lp[i] + p.outside_term, p.min_term_log);
    sum[i] = outside ? sum[i] + t : sum[i];
    index[m] = static_cast<uint32_t>(i);
    stored[m] = c;
    m += !outside;
  }
  // Pass 2: the stored cells' terms with the table kernel, and which need the exact one
  // (outside_lp is not read for a stored cell).
  if (p.gaussian) {
    Terms<true>(p, codes, m, stored, term, miss_term, flag);
  } else {
    Terms<false>(p, codes, m, stored, term, miss_term, flag);
  }
  // Pass 3: the few beyond the table.
  for (size_t k = 0; k < m; ++k) {
    if (flag[k]) term[k] = ExactPackedTerm(p, codes, stored[k]);
  }
  // Pass 4: the sums (one entry per point, so each point's terms still add in AP order); when
  // every point is inside the AP's support, vectorised.
  if (m == n) {
    for (size_t i = 0; i < n; ++i) {
      sum[i] += term[i];
      miss[i] += miss_term[i];
    }
    return;
  }
  for (size_t k = 0; k < m; ++k) {
    sum[index[k]] += term[k];
    miss[index[k]] += miss_term[k];
  }
}

}  // namespace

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

void AccumulatePackedTerms(const TermParams& p, size_t n, const uint32_t* packed,
                           const double* outside_lp, double* sum, double* miss, double* term,
                           double* miss_term, uint8_t* flag, uint32_t* index, uint32_t* stored) {
  Accumulate(p, Codes(), n, packed, outside_lp, sum, miss, term, miss_term, flag, index, stored);
}

}  // namespace xins::engine::wifi_terms
