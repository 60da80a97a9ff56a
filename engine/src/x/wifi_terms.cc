#include "wifi_terms.h"

#include "../kernel_clones.h"

namespace xins::engine::wifi_terms {
namespace {

#ifdef XINS_KERNEL_AVX2
// The (log, inverse) pairs at four table indices: one 16-byte load each, then the logs in one
// vector and the inverses in another, lane k from index[k].
__attribute__((target("avx2"), always_inline)) inline void LoadPairs(
    const CodeTables::Pair* table, const int32_t* index, __m256d* log, __m256d* inv) {
  const __m256d a =
      _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_load_pd(&table[index[0]].log)),
                           _mm_load_pd(&table[index[2]].log), 1);
  const __m256d b =
      _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_load_pd(&table[index[1]].log)),
                           _mm_load_pd(&table[index[3]].log), 1);
  *log = _mm256_unpacklo_pd(a, b);
  *inv = _mm256_unpackhi_pd(a, b);
}

// LogOfCode on four codes (as doubles, exact): e ln 2 + log m_j + r - r^2/2 + r^3/3.
__attribute__((target("avx2"), always_inline)) inline __m256d LogOfCodeAvx2(
    const CodeTables& codes, __m256d d) {
  const __m256i bits = _mm256_castpd_si256(d);
  // e + 1023 as a double, exactly: the 11 exponent bits under 2^52's.
  const __m256d biased = _mm256_sub_pd(
      _mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64(bits, 52),
                                          _mm256_set1_epi64x(0x4330000000000000ll))),
      _mm256_set1_pd(4503599627370496.0));
  const __m256d e = _mm256_sub_pd(biased, _mm256_set1_pd(1023.0));
  // j in the low half of each 64-bit lane: as four int32s, the even ones.
  alignas(32) int32_t j[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(j),
                     _mm256_and_si256(_mm256_srli_epi64(bits, 44), _mm256_set1_epi64x(0xff)));
  const int32_t index[4] = {j[0], j[2], j[4], j[6]};
  const __m256d m = _mm256_castsi256_pd(
      _mm256_or_si256(_mm256_and_si256(bits, _mm256_set1_epi64x(0x000FFFFFFFFFFFFFll)),
                      _mm256_set1_epi64x(0x3FF0000000000000ll)));
  __m256d log_m, inv_m;
  LoadPairs(codes.m, index, &log_m, &inv_m);
  const __m256d one = _mm256_set1_pd(1.0);
  const __m256d r = _mm256_sub_pd(_mm256_mul_pd(m, inv_m), one);
  const __m256d cubic = _mm256_sub_pd(_mm256_set1_pd(0.5),
                                      _mm256_mul_pd(r, _mm256_set1_pd(1.0 / 3.0)));
  const __m256d poly = _mm256_mul_pd(r, _mm256_sub_pd(one, _mm256_mul_pd(r, cubic)));
  return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(e, _mm256_set1_pd(kLn2)), log_m), poly);
}

// Terms<false> (the Student kernel, every point stored) four points at a time in AVX2: the same
// IEEE operations as PackedTerm<false> on each lane, in the same order (no FMA: this file is
// compiled without contraction, and the intrinsics name each operation), so the bits are the
// scalar loop's; the tables are read lane by lane (gathers measured slower here). The remainder
// below a multiple of 4 takes the scalar loop.
__attribute__((target("avx2"))) size_t StudentTermsAvx2(const TermParams& p,
                                                        const CodeTables& codes, size_t n,
                                                        const uint32_t* __restrict packed,
                                                        double* __restrict term,
                                                        double* __restrict miss_term,
                                                        uint8_t* __restrict flag) {
  const double* student = StudentTable(p, codes);
  const __m256d code_scale = _mm256_set1_pd(kLogCodeScale);
  const __m128i low8 = _mm_set1_epi32(0xff);
  const __m128i all16 = _mm_set1_epi32(65535);
  const __m128 half_f = _mm_set1_ps(0.5f), mean0 = _mm_set1_ps(128.0f);
  const __m128 inv_code_f = _mm_set1_ps(1.0f / 65535.0f);
  const __m128 expected_p = _mm_set1_ps(WifiModel::kExpectedPHeard);
  const __m128 expected_mean = _mm_set1_ps(WifiModel::kExpectedMeanDbm);
  const __m128 rssi = _mm_set1_ps(p.rssi);
  const __m128i use_missed = _mm_set1_epi32(p.use_missed ? -1 : 0);
  const __m256d miss_min = _mm256_set1_pd(WifiModel::kMissedMinProb * 65535.0);
  const __m256d miss_floor = _mm256_set1_pd(kMissFloorLog);
  const __m256d min_p_heard = _mm256_set1_pd(p.min_p_heard);
  const __m256d log_min_p_heard = _mm256_set1_pd(p.log_min_p_heard);
  const __m256d abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7FFFFFFFFFFFFFFFll));
  const __m256d knots = _mm256_set1_pd(kStudentKnotsPerUnit);
  const __m256d table_end =
      _mm256_set1_pd(p.student != nullptr ? kStudentZMax * kStudentKnotsPerUnit : 0.0);
  const __m256d t_norm = _mm256_set1_pd(p.t_norm);
  const __m256d min_term = _mm256_set1_pd(p.min_term_log);
  const __m256d weight = _mm256_set1_pd(p.weight);
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(packed + i));
    const __m128i k = _mm_srli_epi32(c, 16);
    const __m128i s = _mm_and_si128(_mm_srli_epi32(c, 8), low8);
    const __m128 mean =
        _mm_sub_ps(_mm_mul_ps(_mm_cvtepi32_ps(_mm_and_si128(c, low8)), half_f), mean0);
    const __m128 p_heard = _mm_mul_ps(_mm_cvtepi32_ps(k), inv_code_f);
    const __m128i expected = _mm_and_si128(
        use_missed, _mm_castps_si128(_mm_and_ps(_mm_cmpge_ps(p_heard, expected_p),
                                                _mm_cmpge_ps(mean, expected_mean))));
    const __m256d q = _mm256_cvtepi32_pd(_mm_sub_epi32(all16, k));
    const __m256d log_q = _mm256_sub_pd(LogOfCodeAvx2(codes, q), code_scale);
    const __m256d miss_log =
        _mm256_blendv_pd(miss_floor, log_q, _mm256_cmp_pd(q, miss_min, _CMP_GT_OQ));
    const __m256d miss =
        _mm256_and_pd(_mm256_castsi256_pd(_mm256_cvtepi32_epi64(expected)), miss_log);
    _mm256_storeu_pd(miss_term + i, miss);
    const __m256d log_k = _mm256_sub_pd(LogOfCodeAvx2(codes, _mm256_cvtepi32_pd(k)), code_scale);
    const __m256d lp = _mm256_blendv_pd(
        log_min_p_heard, log_k, _mm256_cmp_pd(_mm256_cvtps_pd(p_heard), min_p_heard, _CMP_GT_OQ));
    alignas(16) int32_t sigma_code[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(sigma_code), s);
    __m256d log_sigma, inv_sigma;
    LoadPairs(codes.sigma, sigma_code, &log_sigma, &inv_sigma);
    const __m256d z = _mm256_mul_pd(_mm256_cvtps_pd(_mm_sub_ps(rssi, mean)), inv_sigma);
    const __m256d az = _mm256_mul_pd(_mm256_and_pd(z, abs_mask), knots);
    const __m256d in_table = _mm256_cmp_pd(az, table_end, _CMP_LT_OQ);  // false for NaN
    const __m256d a = _mm256_and_pd(in_table, az);
    const __m128i knot = _mm256_cvttpd_epi32(a);
    const __m256d t = _mm256_sub_pd(a, _mm256_cvtepi32_pd(knot));
    // Each lane's 4 coefficients in one load, transposed into one vector per coefficient.
    alignas(16) int32_t at[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(at), knot);
    const __m256d r0 = _mm256_loadu_pd(student + 4 * at[0]);
    const __m256d r1 = _mm256_loadu_pd(student + 4 * at[1]);
    const __m256d r2 = _mm256_loadu_pd(student + 4 * at[2]);
    const __m256d r3 = _mm256_loadu_pd(student + 4 * at[3]);
    const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
    const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
    const __m256d q0 = _mm256_permute2f128_pd(t0, t2, 0x20);
    const __m256d q1 = _mm256_permute2f128_pd(t1, t3, 0x20);
    const __m256d q2 = _mm256_permute2f128_pd(t0, t2, 0x31);
    const __m256d q3 = _mm256_permute2f128_pd(t1, t3, 0x31);
    const __m256d inner = _mm256_add_pd(q2, _mm256_mul_pd(t, q3));
    const __m256d kernel = _mm256_add_pd(
        q0, _mm256_mul_pd(t, _mm256_add_pd(q1, _mm256_mul_pd(t, inner))));
    const __m256d heard = _mm256_add_pd(_mm256_sub_pd(t_norm, log_sigma), kernel);
    const __m256d sum = _mm256_add_pd(lp, heard);
    _mm256_storeu_pd(term + i, _mm256_mul_pd(weight, _mm256_max_pd(min_term, sum)));
    // flag: not in the table (every point here is stored)
    const int out = _mm256_movemask_pd(in_table) ^ 0xf;
    flag[i] = out & 1;
    flag[i + 1] = (out >> 1) & 1;
    flag[i + 2] = (out >> 2) & 1;
    flag[i + 3] = (out >> 3) & 1;
  }
  return i;
}
#endif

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
    size_t done = 0;
#ifdef XINS_KERNEL_AVX2
    if (CpuHasAvx2()) done = StudentTermsAvx2(p, codes, m, stored, term, miss_term, flag);
#endif
    Terms<false>(p, codes, m - done, stored + done, term + done, miss_term + done, flag + done);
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
      t->m[j] = {std::log(m), 1.0 / m};
      const double sigma = WifiModel::Decode(static_cast<uint32_t>(j) << 8).sigma_db;
      t->sigma[j] = {std::log(sigma), 1.0 / sigma};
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
