#include "step_kernel.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "xins/engine/fusion/fast_trig.h"
#include "../kernel_clones.h"

namespace xins::engine {
namespace {

XINS_KERNEL_CLONES
void Propagate(size_t n, const double* __restrict g_offset, const double* __restrict g_scale,
               const double* __restrict g_length, const double* __restrict g_heading,
               double* __restrict offset, double* __restrict scale,
               const double* __restrict x, const double* __restrict y, double* __restrict bx,
               double* __restrict by, double* __restrict vem_w, double yaw, double length,
               double cos2a, double sin2a, double kappa, double sigma_offset, double sigma_scale,
               double sigma_length, double sigma_heading, double min_scale, double max_scale) {
  for (size_t i = 0; i < n; ++i) {
    const double off = WrapPi(offset[i] + sigma_offset * g_offset[i]);
    const double sc = std::min(max_scale, std::max(min_scale, scale[i] + sigma_scale * g_scale[i]));
    const double l = std::max(0.0, length * sc * (1 + sigma_length * g_length[i]));
    double s, c;
    SinCos(yaw + off + sigma_heading * g_heading[i], &s, &c);
    offset[i] = off;
    scale[i] = sc;
    bx[i] = x[i] + l * s;
    by[i] = y[i] + l * c;
    // cos 2 (theta - alpha) = cos 2theta cos 2alpha + sin 2theta sin 2alpha.
    vem_w[i] = Exp(kappa * (((c * c - s * s) * cos2a + 2 * s * c * sin2a) - 1));
  }
}

// Four lanes in GCC's vector extensions (gcc and clang): the loop-vectoriser does not take the
// four generators' straight-line code, and these lower to AVX2 or to SSE2 pairs in each clone.
typedef uint64_t U64x4 __attribute__((vector_size(32)));
typedef int64_t I64x4 __attribute__((vector_size(32)));
typedef double F64x4 __attribute__((vector_size(32)));

XINS_KERNEL_CLONES
void FirstAttempts(uint64_t (*__restrict lane)[4], const double* __restrict edges, size_t n,
                   double* __restrict out, uint8_t* __restrict layer, uint8_t* __restrict miss) {
  U64x4 s0, s1, s2, s3;
  std::memcpy(&s0, lane[0], sizeof s0);
  std::memcpy(&s1, lane[1], sizeof s1);
  std::memcpy(&s2, lane[2], sizeof s2);
  std::memcpy(&s3, lane[3], sizeof s3);
  const U64x4 one_exponent = {0x3FF0000000000000ull, 0x3FF0000000000000ull,
                              0x3FF0000000000000ull, 0x3FF0000000000000ull};
  for (size_t k = 0; k < n; k += 4) {
    // xoshiro256++, four generators side by side.
    const U64x4 sum = s0 + s3;
    const U64x4 bits = ((sum << 23) | (sum >> 41)) + s0;
    const U64x4 t = s1 << 17;
    s2 ^= s0;
    s3 ^= s1;
    s1 ^= s2;
    s0 ^= s3;
    s2 ^= t;
    s3 = (s3 << 45) | (s3 >> 19);
    // u = 2 m - 3 in [-1, 1), m the mantissa of bits >> 12 in [1, 2).
    const U64x4 mantissa = (bits >> 12) | one_exponent;
    F64x4 m;
    std::memcpy(&m, &mantissa, sizeof m);
    const U64x4 i = bits & 127;
    const F64x4 edge = {edges[i[0]], edges[i[1]], edges[i[2]], edges[i[3]]};
    const F64x4 core = {edges[i[0] + 1], edges[i[1] + 1], edges[i[2] + 1], edges[i[3] + 1]};
    const F64x4 x = (2.0 * m - 3.0) * edge;
    const I64x4 inside = (x < core) & (x > -core);  // -1 inside the core rectangle, else 0
    std::memcpy(out + k, &x, sizeof x);
    for (int j = 0; j < 4; ++j) {
      layer[k + j] = static_cast<uint8_t>(i[j]);
      miss[k + j] = static_cast<uint8_t>(inside[j] + 1);
    }
  }
  std::memcpy(lane[0], &s0, sizeof s0);
  std::memcpy(lane[1], &s1, sizeof s1);
  std::memcpy(lane[2], &s2, sizeof s2);
  std::memcpy(lane[3], &s3, sizeof s3);
}

XINS_KERNEL_CLONES
double StepWeights(size_t n, const double* __restrict wall_p, double wall_floor,
                   const double* __restrict vem_w, const double* __restrict w,
                   double* __restrict new_w, const double* __restrict x, const double* __restrict y,
                   double* __restrict bx, double* __restrict by) {
  // The element-wise part vectorised, the sum in particle order after it.
  for (size_t i = 0; i < n; ++i) {
    const double wall = wall_p[i] > 0 ? wall_p[i] : wall_floor;
    const double p = wall * vem_w[i];
    new_w[i] = w[i] * p;
    const bool alive = p > 0;
    bx[i] = alive ? bx[i] : x[i];
    by[i] = alive ? by[i] : y[i];
  }
  double sum = 0;
  for (size_t i = 0; i < n; ++i) sum += new_w[i];
  return sum;
}

XINS_KERNEL_CLONES
double Normalized(size_t n, const double* __restrict in, double inv_sum, double* __restrict out) {
  for (size_t i = 0; i < n; ++i) out[i] = in[i] * inv_sum;
  double s2 = 0;
  for (size_t i = 0; i < n; ++i) s2 += out[i] * out[i];
  return s2;
}

XINS_KERNEL_CLONES
void Weigh(size_t n, double* __restrict ll, double best, double* __restrict w) {
  // Two loops: with the clamp and Exp in one, gcc 12 does not vectorise it.
  for (size_t i = 0; i < n; ++i) ll[i] = std::max(ll[i] - best, -600.0);
  for (size_t i = 0; i < n; ++i) w[i] *= Exp(ll[i]);
}

// Four lanes of partial sums, lane l taking the particles i = l mod 4, added up as
// (l0 + l1) + (l2 + l3): the same order in every clone, so the same bits.
XINS_KERNEL_CLONES
void Moments(size_t n, const double* __restrict w, const double* __restrict ax,
             const double* __restrict ay, const double* __restrict bx,
             const double* __restrict by, double* __restrict out) {
  double s[5][4] = {};
  const size_t n4 = n & ~size_t{3};
  for (size_t i = 0; i < n4; i += 4) {
    for (int l = 0; l < 4; ++l) {
      const double wi = w[i + l];
      s[0][l] += wi;
      s[1][l] += wi * ax[i + l];
      s[2][l] += wi * ay[i + l];
      s[3][l] += wi * bx[i + l];
      s[4][l] += wi * by[i + l];
    }
  }
  for (size_t i = n4; i < n; ++i) {
    const int l = static_cast<int>(i & 3);
    s[0][l] += w[i];
    s[1][l] += w[i] * ax[i];
    s[2][l] += w[i] * ay[i];
    s[3][l] += w[i] * bx[i];
    s[4][l] += w[i] * by[i];
  }
  double m[5];
  for (int k = 0; k < 5; ++k) m[k] = (s[k][0] + s[k][1]) + (s[k][2] + s[k][3]);
  out[0] = m[0];
  if (!(m[0] > 0)) return;
  const double inv = 1.0 / m[0];
  const double max = m[1] * inv, may = m[2] * inv, mbx = m[3] * inv, mby = m[4] * inv;
  double c[7][4] = {};
  for (size_t i = 0; i < n4; i += 4) {
    for (int l = 0; l < 4; ++l) {
      const double wi = w[i + l];
      const double dax = ax[i + l] - max, day = ay[i + l] - may;
      const double dbx = bx[i + l] - mbx, dby = by[i + l] - mby;
      c[0][l] += wi * dbx * dbx;
      c[1][l] += wi * dbx * dby;
      c[2][l] += wi * dby * dby;
      c[3][l] += wi * dax * dbx;
      c[4][l] += wi * dax * dby;
      c[5][l] += wi * day * dbx;
      c[6][l] += wi * day * dby;
    }
  }
  for (size_t i = n4; i < n; ++i) {
    const int l = static_cast<int>(i & 3);
    const double dax = ax[i] - max, day = ay[i] - may, dbx = bx[i] - mbx, dby = by[i] - mby;
    c[0][l] += w[i] * dbx * dbx;
    c[1][l] += w[i] * dbx * dby;
    c[2][l] += w[i] * dby * dby;
    c[3][l] += w[i] * dax * dbx;
    c[4][l] += w[i] * dax * dby;
    c[5][l] += w[i] * day * dbx;
    c[6][l] += w[i] * day * dby;
  }
  out[1] = max, out[2] = may, out[3] = mbx, out[4] = mby;
  for (int k = 0; k < 7; ++k) out[5 + k] = ((c[k][0] + c[k][1]) + (c[k][2] + c[k][3])) * inv;
}

}  // namespace

void StepMoments(size_t n, const double* w, const double* ax, const double* ay,
                 const double* bx, const double* by, double* out) {
  Moments(n, w, ax, ay, bx, by, out);
}

void WeighByLikelihood(size_t n, double* ll, double best, double* w) { Weigh(n, ll, best, w); }

double WeighStep(size_t n, const double* wall_p, double wall_floor, const double* vem_w,
                 const double* w, double* new_w, const double* x, const double* y, double* bx,
                 double* by) {
  return StepWeights(n, wall_p, wall_floor, vem_w, w, new_w, x, y, bx, by);
}

double NormalizeWeights(size_t n, const double* w, double inv_sum, double* out) {
  return Normalized(n, w, inv_sum, out);
}

void ZigguratFirstAttempts(uint64_t (*lane)[4], const double* edges, size_t n, double* out,
                           uint8_t* layer, uint8_t* miss) {
  FirstAttempts(lane, edges, n, out, layer, miss);
}

void PropagateParticles(const PropagationInput& in, double* offset, double* scale,
                        const double* x, const double* y, double* bx, double* by,
                        double* vem_w) {
  const size_t n = in.n;
  Propagate(n, in.noise, in.noise + n, in.noise + 2 * n, in.noise + 3 * n, offset, scale, x, y,
            bx, by, vem_w, in.yaw, in.length, in.cos2a, in.sin2a, in.vem_kappa, in.sigma_offset,
            in.sigma_scale, in.sigma_length, in.sigma_heading, in.min_scale, in.max_scale);
}

}  // namespace xins::engine
