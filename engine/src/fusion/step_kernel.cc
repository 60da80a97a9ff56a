#include "step_kernel.h"

#include <algorithm>

#include "xins/engine/fusion/fast_trig.h"

namespace xins::engine {
namespace {

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define XINS_KERNEL_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define XINS_KERNEL_CLONES
#endif

XINS_KERNEL_CLONES
void Propagate(size_t n, const double* __restrict g_offset, const double* __restrict g_scale,
               const double* __restrict g_length, const double* __restrict g_heading,
               double* __restrict offset, double* __restrict scale,
               const double* __restrict x, const double* __restrict y, double* __restrict bx,
               double* __restrict by, double* __restrict vem_cos, double yaw, double length,
               double cos2a, double sin2a, double sigma_offset, double sigma_scale,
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
    vem_cos[i] = (c * c - s * s) * cos2a + 2 * s * c * sin2a;
  }
}

}  // namespace

void PropagateParticles(const PropagationInput& in, double* offset, double* scale,
                        const double* x, const double* y, double* bx, double* by,
                        double* vem_cos) {
  const size_t n = in.n;
  Propagate(n, in.noise, in.noise + n, in.noise + 2 * n, in.noise + 3 * n, offset, scale, x, y,
            bx, by, vem_cos, in.yaw, in.length, in.cos2a, in.sin2a, in.sigma_offset,
            in.sigma_scale, in.sigma_length, in.sigma_heading, in.min_scale, in.max_scale);
}

}  // namespace xins::engine
