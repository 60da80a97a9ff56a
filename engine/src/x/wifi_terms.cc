#include "wifi_terms.h"

#include "../kernel_clones.h"

namespace xins::engine::wifi_terms {
namespace {

// Inlined into each clone of Accumulate; p by value, so that its fields are loop invariants
// (loaded once, before the loop) rather than loads that a store might alias.
template <bool kGaussian>
__attribute__((always_inline)) inline void Terms(const TermParams p, const CodeTables& codes, size_t n,
           const uint32_t* __restrict packed, const double* __restrict outside_lp,
           double* __restrict term, double* __restrict miss_term, uint8_t* __restrict flag) {
  const double* student = StudentTable(p, codes);
  for (size_t i = 0; i < n; ++i) {
    bool exact;
    term[i] = PackedTerm<kGaussian>(p, codes, student, packed[i], outside_lp[i], &miss_term[i],
                                    &exact);
    flag[i] = exact;
  }
}

XINS_KERNEL_CLONES
void Accumulate(const TermParams& params, const CodeTables& codes, size_t n,
                const uint32_t* __restrict packed, const double* __restrict outside_lp,
                double* __restrict sum, double* __restrict miss, double* __restrict term,
                double* __restrict miss_term, uint8_t* __restrict flag) {
  const TermParams p = params;
  // Pass 1: every term with the table kernel, and which need the exact one.
  if (p.gaussian) {
    Terms<true>(p, codes, n, packed, outside_lp, term, miss_term, flag);
  } else {
    Terms<false>(p, codes, n, packed, outside_lp, term, miss_term, flag);
  }
  // Pass 2: the few beyond the table.
  for (size_t i = 0; i < n; ++i) {
    if (flag[i]) term[i] = ExactPackedTerm(p, codes, packed[i]);
  }
  // Pass 3, vectorised: the sums.
  for (size_t i = 0; i < n; ++i) {
    sum[i] += term[i];
    miss[i] += miss_term[i];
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
                           double* miss_term, uint8_t* flag) {
  Accumulate(p, Codes(), n, packed, outside_lp, sum, miss, term, miss_term, flag);
}

}  // namespace xins::engine::wifi_terms
