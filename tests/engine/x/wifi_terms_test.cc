// Tests for engine/src/x/wifi_terms.cc, the WiFi likelihood's batch term kernel: on any packed
// cell, with any options, AccumulatePackedTerms must add the same bits as OnePackedTerm one
// point at a time. On a machine with AVX2 the batch takes the four-lane path for the Student
// kernel, so this compares it lane by lane with the scalar form, on codes the heat-map builder
// rarely makes (p_heard 0 or 1, the largest sigma, means at the "expected" edges, residuals
// beyond the kernel's table) as well as random ones, and on every length mod 4.
#include "../../../engine/src/x/wifi_terms.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace xins::engine::wifi_terms {
namespace {

uint32_t Pack(uint32_t k, uint32_t sigma_code, uint32_t mean_code) {
  return (k << 16) | (sigma_code << 8) | mean_code;
}

std::vector<uint32_t> EdgeCodes() {
  std::vector<uint32_t> codes;
  for (uint32_t k : {0u, 1u, 2u, 255u, 256u, 3276u, 3277u, 32767u, 32768u, 32769u, 62258u,
                     62259u, 65534u, 65535u}) {
    for (uint32_t s : {1u, 4u, 8u, 40u, 255u}) {
      for (uint32_t mean : {0u, 95u, 96u, 97u, 160u, 255u}) codes.push_back(Pack(k, s, mean));
    }
  }
  return codes;
}

TEST(WifiTermsTest, BatchAddsTheBitsOfOnePointAtATime) {
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // The kernel table's values do not matter here, only that both forms read the same ones.
  std::vector<double> table(4 * static_cast<size_t>(kStudentZMax * kStudentKnotsPerUnit) + 4);
  for (double& v : table) v = -3.0 * unit(rng);
  const std::vector<uint32_t> edges = EdgeCodes();
  int checked = 0;
  for (int round = 0; round < 240; ++round) {
    TermParams p;
    p.rssi = static_cast<float>(-100.0 + 90.0 * unit(rng));
    if (round % 7 == 0) p.rssi = -20.0f;  // far above any mean: beyond the table at small sigma
    p.weight = round % 5 == 0 ? 1.0 : 0.2 + unit(rng);
    p.outside_term = -2.0 - 4.0 * unit(rng);
    p.min_term_log = -6.0 - 10.0 * unit(rng);
    p.min_p_heard = round % 3 == 0 ? 0.0 : 0.01 * unit(rng);
    p.log_min_p_heard = p.min_p_heard > 0 ? std::log(p.min_p_heard) : -20.0;
    p.use_missed = round % 4 != 1;
    p.gaussian = round % 6 == 5;
    p.t_norm = -1.0 * unit(rng);
    p.student = round % 8 == 3 ? nullptr : table.data();  // none: every term exact
    p.student_nu = 4.0;
    const size_t n = round < 40 ? static_cast<size_t>(round % 14) : 4 + rng() % 1200;
    std::vector<uint32_t> packed(n);
    std::vector<double> outside_lp(n), sum(n), miss(n);
    for (size_t i = 0; i < n; ++i) {
      const uint64_t r = rng();
      packed[i] = r % 5 == 0 ? 0u  // outside the AP's support
                  : r % 5 == 1 ? edges[(r >> 8) % edges.size()]
                               : Pack(static_cast<uint32_t>(r >> 8) & 0xffff,
                                      1 + static_cast<uint32_t>(r >> 24) % 255,
                                      static_cast<uint32_t>(r >> 32) & 0xff);
      outside_lp[i] = -5.0 * unit(rng);
      sum[i] = -40.0 * unit(rng);
      miss[i] = -3.0 * unit(rng);
    }
    std::vector<double> want_sum(sum), want_miss(miss);
    for (size_t i = 0; i < n; ++i) {
      double m = 0;
      want_sum[i] += OnePackedTerm(p, packed[i], outside_lp[i], &m);
      want_miss[i] += m;
    }
    std::vector<double> term(n), miss_term(n);
    std::vector<uint8_t> flag(n);
    std::vector<uint32_t> index(n), stored(n);
    AccumulatePackedTerms(p, n, packed.data(), outside_lp.data(), sum.data(), miss.data(),
                          term.data(), miss_term.data(), flag.data(), index.data(),
                          stored.data());
    for (size_t i = 0; i < n; ++i) {
      ASSERT_EQ(sum[i], want_sum[i]) << "round " << round << " point " << i << " packed "
                                     << packed[i];
      ASSERT_EQ(miss[i], want_miss[i]) << "round " << round << " point " << i << " packed "
                                       << packed[i];
      ASSERT_TRUE(std::isfinite(sum[i]));
      ++checked;
    }
  }
  EXPECT_GT(checked, 100000);
}

}  // namespace
}  // namespace xins::engine::wifi_terms
