// The particle filter's propagation loop (eqs. 4-6; particle_filter.h, "Speed"), in a
// translation unit of its own so that it can be compiled for vectorisation: -O3 (gcc 12's -O2
// cost model refuses the loop) and, on x86-64 with gcc, a second AVX2 clone picked at load time
// (target_clones) beside the baseline SSE2 one. Both clones compute every particle with the
// same IEEE operations in the same order (no FMA contraction: -ffp-contract=off for this file),
// so the results are the same bits on every machine and in every build.
#ifndef XINS_ENGINE_SRC_FUSION_STEP_KERNEL_H_
#define XINS_ENGINE_SRC_FUSION_STEP_KERNEL_H_

#include <cstddef>

namespace xins::engine {

struct PropagationInput {
  size_t n = 0;
  // Four planes of n standard normals: offset, scale, length, heading.
  const double* noise = nullptr;
  double yaw = 0;  // the step's attitude yaw, wrapped to [-pi, pi]
  double length = 0;
  double cos2a = 1, sin2a = 0;  // cos and sin of twice the VEM axis
  double sigma_offset = 0, sigma_scale = 0, sigma_length = 0, sigma_heading = 0;
  double min_scale = 0, max_scale = 0;
};

// For each particle i: offset[i] and scale[i] take their random-walk step (in place); the end
// of the step (bx[i], by[i]) from (x[i], y[i]); vem_cos[i] = cos 2 (theta_i - alpha).
void PropagateParticles(const PropagationInput& in, double* offset, double* scale,
                        const double* x, const double* y, double* bx, double* by,
                        double* vem_cos);

}  // namespace xins::engine

#endif  // XINS_ENGINE_SRC_FUSION_STEP_KERNEL_H_
