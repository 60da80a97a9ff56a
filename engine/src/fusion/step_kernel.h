// The particle filter's vectorised loops (particle_filter.h, "Speed"): the propagation (eqs.
// 4-6), the step's and the WiFi correction's weight updates and the first attempts of its bulk
// ziggurat normals (random.h), in a translation unit of their own so that they can be compiled
// for vectorisation: -O3 (gcc 12's -O2 cost model refuses the loops) and, on x86-64 with gcc,
// AVX-512 and AVX2 clones picked at load time (target_clones, kernel_clones.h) beside the
// baseline SSE2 one. Every clone computes every particle with the same IEEE operations in the
// same order (no FMA contraction: -ffp-contract=off for this file; sums stay in particle order),
// so the results are the same bits on every machine and in every build.
#ifndef XINS_ENGINE_SRC_FUSION_STEP_KERNEL_H_
#define XINS_ENGINE_SRC_FUSION_STEP_KERNEL_H_

#include <cstddef>
#include <cstdint>

namespace xins::engine {

struct PropagationInput {
  size_t n = 0;
  // Four planes of n standard normals: offset, scale, length, heading.
  const double* noise = nullptr;
  double yaw = 0;  // the step's attitude yaw, wrapped to [-pi, pi]
  double length = 0;
  double cos2a = 1, sin2a = 0;  // cos and sin of twice the VEM axis
  double vem_kappa = 0;         // the VEM weight's concentration (0: every weight 1)
  double sigma_offset = 0, sigma_scale = 0, sigma_length = 0, sigma_heading = 0;
  double min_scale = 0, max_scale = 0;
};

// For each particle i: offset[i] and scale[i] take their random-walk step (in place); the end
// of the step (bx[i], by[i]) from (x[i], y[i]); vem_w[i] = exp(kappa (cos 2 (theta_i - alpha) - 1))
// (fast_trig.h's Exp).
void PropagateParticles(const PropagationInput& in, double* offset, double* scale,
                        const double* x, const double* y, double* bx, double* by,
                        double* vem_w);

// The step's correction (Algorithm 3, particle_filter.cc's Step), for i < n: with wall the
// step's wall factor wall_p[i], or wall_floor where that is not > 0 (a solid wall, or NaN),
// p = wall vem_w[i] and new_w[i] = w[i] p; a particle with p not > 0 stays where it was
// ((bx[i], by[i]) = (x[i], y[i])). Returns the sum of new_w in particle order.
double WeighStep(size_t n, const double* wall_p, double wall_floor, const double* vem_w,
                 const double* w, double* new_w, const double* x, const double* y, double* bx,
                 double* by);

// The smoother's moments of a step (particle_filter.h, StepMoments) with weights w: out[0] the
// weights' sum; when it is > 0, out[1..4] the weighted means of ax, ay, bx, by (the particles
// before and after propagation) and out[5..11] the weighted covariances (bx, bx), (bx, by),
// (by, by), (ax, bx), (ax, by), (ay, bx), (ay, by). Two passes of four-lane partial sums.
void StepMoments(size_t n, const double* w, const double* ax, const double* ay,
                 const double* bx, const double* by, double* out);

// out[i] = w[i] inv_sum; returns the sum of out[i]^2 in order (the effective sample size's).
double NormalizeWeights(size_t n, const double* w, double inv_sum, double* out);

// The WiFi correction's weight update (Algorithm 3, particle_filter.cc's Observe): w[i] *=
// exp(ll[i] - best) with fast_trig.h's Exp, the exponent clamped at -600 (a particle more than
// 600 nats below the best, or impossible (ll = -inf), keeps e^-600 of its weight, which no draw
// picks, so that later products stay normal numbers). ll is overwritten with the exponents.
void WeighByLikelihood(size_t n, double* ll, double best, double* w);

// The first attempts of n ziggurat draws (random.h, FillNormal) from four interleaved
// xoshiro256++ generators, lane[w][j] their state word w of generator j, draw k from generator
// k % 4 (n a multiple of 4): with bits its 64 bits, layer i = bits & 127 and the signed uniform
// u = 2 m - 3 from the mantissa m in [1, 2) of bits >> 12, out[k] = u x_i and layer[k] = i;
// miss[k] = 1 when |out[k]| >= x_{i+1} (outside the layer's core rectangle: the caller finishes
// that draw), else 0. edges: the table's x_0 .. x_128.
void ZigguratFirstAttempts(uint64_t (*lane)[4], const double* edges, size_t n, double* out,
                           uint8_t* layer, uint8_t* miss);

}  // namespace xins::engine

#endif  // XINS_ENGINE_SRC_FUSION_STEP_KERNEL_H_
