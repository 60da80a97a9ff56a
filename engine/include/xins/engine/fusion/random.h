// The particle filter's random numbers: every particle step draws four
// normals, and std::normal_distribution over std::mt19937_64 (polar method: a
// log, a sqrt and rejections per pair) would take about 40% of a step's CPU.
//
// FilterRng: xoshiro256++ (Blackman and Vigna, "Scrambled linear pseudorandom
// number generators", 2021), 256 bits of state, seeded through splitmix64. It
// is a C++ UniformRandomBitGenerator (FloorPlan::SampleWalkablePoint takes it).
//   Uniform(): the top 53 bits as a double in [0, 1).
//   Normal():  the ziggurat method (Marsaglia and Tsang, "The Ziggurat Method
//              for Generating Random Variables", J. Stat. Softw. 2000), 128
//              layers of equal area V = 9.91256303526217e-3 under
//              f(x) = exp(-x^2 / 2), base layer edge R = 3.442619855899: one
//              64-bit draw gives the layer (7 bits) and a signed uniform
//              (53 bits); 98.8% of draws return x = u x_i at once, the rest
//              take the wedge test or the tail (x > R, Marsaglia's method).
// Deterministic given the seed, no global state (the layer table is a
// constant computed once).
#ifndef XINS_ENGINE_FUSION_RANDOM_H_
#define XINS_ENGINE_FUSION_RANDOM_H_

#include <cstddef>
#include <cstdint>

#include "xins/engine/state_io.h"

namespace xins::engine {

class FilterRng {
 public:
  using result_type = uint64_t;
  explicit FilterRng(uint64_t seed = 0);
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return ~result_type{0}; }
  result_type operator()() {
    const uint64_t r = Rotl(s_[0] + s_[3], 23) + s_[0];
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return r;
  }
  double Uniform() { return static_cast<double>((*this)() >> 11) * 0x1.0p-53; }
  double Normal();
  // n standard normals into out, by the same ziggurat as Normal() but from
  // four more xoshiro256++ generators of this one's, interleaved so that the
  // first attempts vectorise (src/fusion/step_kernel.h); the draws that miss
  // the core (about 1.2%) are finished, in order, from operator()'s stream.
  // Deterministic given the seed and the calls; not the values of n Normal()s.
  void FillNormal(double* out, size_t n);

  // Layer edges x_0 > x_1 = R > ... > x_127 > x_128 = 0 (x_0 = V / f(R): the
  // base layer with its tail as one rectangle) and f(x_i); for tests.
  // The generator's whole state (the main stream and FillNormal's four), so that a loaded
  // generator draws exactly what the saved one would have drawn next (state_io.h). LoadState
  // refuses an all-zero xoshiro state (a generator stuck at 0) and then leaves this one alone.
  void SaveState(StateWriter& w) const;
  bool LoadState(StateReader& r);

  static const double* LayerEdges();
  static const double* LayerHeights();
  static constexpr int kLayers = 128;
  static constexpr double kR = 3.442619855899;
  static constexpr double kV = 9.91256303526217e-3;

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  // The rest of a draw whose first attempt x (layer i) missed the core.
  double NormalAfterMiss(int i, double x);
  uint64_t s_[4];
  uint64_t lane_[4][4];  // FillNormal's generators: lane_[w][j] is word w of generator j
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_FUSION_RANDOM_H_
