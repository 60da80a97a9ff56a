// Angle arithmetic for the particle filter's step loop: libm's sincos and fmod
// would take about a quarter of a particle step.
//
// RoundToEven(v): v rounded to the nearest integer (ties to even) by the
// 1.5 * 2^52 trick: adding it pushes the fraction bits out of a double's
// 52-bit mantissa under round-to-nearest, subtracting it gives the rounded
// value back; in between, the low mantissa bits hold the integer modulo 2^51.
// Exact for |v| < 2^51; no libm call, no branch. It relies on IEEE semantics:
// the build must not use -ffast-math (it would fold the add and subtract).
//
// WrapPi(a) = a - 2 pi RoundToEven(a / 2 pi), in [-pi, pi] for |a| < 1e6
// (the filter keeps offsets there; WrapAngle with fmod stays for arbitrary
// input).
//
// SinCos(t): Cody-Waite reduction t = k pi/2 + r, |r| <= pi/4 (pi/2 split in
// a 33-bit head and a tail, so k * head is exact for |k| < 2^20), then the
// Taylor polynomials of sin to r^13 and cos to r^14 (truncation error below
// 3e-14 at |r| = pi/4), then the quadrant k mod 4 picks and signs the pair.
// Absolute error below 1e-13 for |t| <= 1e5 (fast_trig_test checks it
// against std::sin/std::cos); for larger |t| the reduction loses bits, so
// callers keep their angles small.
//
// Exp(z): e^z for |z| <= 700 (callers keep it there: outside, the result is
// wrong, and a clamp here stopped gcc 12 vectorising its loop; NaN gives
// NaN), by z = k ln 2 + r (Cody-Waite,
// ln 2 in a 32-bit head and a tail), |r| <= ln 2 / 2, the Taylor polynomial
// of e^r to r^12 (truncation below 2e-16 relative), and 2^k built in the
// exponent bits from the shifted value's low mantissa bits (the RoundToEven
// trick), so it vectorises. Relative error below 1e-15 against std::exp
// (fast_trig_test); Exp(0) is 1 exactly.
#ifndef XINS_ENGINE_FUSION_FAST_TRIG_H_
#define XINS_ENGINE_FUSION_FAST_TRIG_H_

#include <cstdint>
#include <cstring>

namespace xins::engine {

constexpr double kRoundShift = 6755399441055744.0;  // 1.5 * 2^52

inline double RoundToEven(double v) { return (v + kRoundShift) - kRoundShift; }

inline double WrapPi(double a) {
  constexpr double kTwoPi = 6.28318530717958647692;
  constexpr double kInvTwoPi = 0.15915494309189533577;
  return a - kTwoPi * RoundToEven(a * kInvTwoPi);
}

inline void SinCos(double t, double* s, double* c) {
  constexpr double kTwoOverPi = 0.63661977236758134308;
  constexpr double kPio2Hi = 1.57079632673412561417;   // pi/2, 33 bits
  constexpr double kPio2Lo = 6.07710050650619224932e-11;  // pi/2 - kPio2Hi
  const double shifted = t * kTwoOverPi + kRoundShift;
  const double k = shifted - kRoundShift;
  const double r = (t - k * kPio2Hi) - k * kPio2Lo;
  const double r2 = r * r;
  const double sr =
      r + r * r2 *
              (-1.0 / 6 +
               r2 * (1.0 / 120 +
                     r2 * (-1.0 / 5040 +
                           r2 * (1.0 / 362880 +
                                 r2 * (-1.0 / 39916800 + r2 * (1.0 / 6227020800.0))))));
  const double cr =
      1.0 + r2 * (-0.5 +
                  r2 * (1.0 / 24 +
                        r2 * (-1.0 / 720 +
                              r2 * (1.0 / 40320 +
                                    r2 * (-1.0 / 3628800 +
                                          r2 * (1.0 / 479001600 +
                                                r2 * (-1.0 / 87178291200.0)))))));
  // Quadrant: k mod 4, the low two bits of the shifted value's mantissa.
  uint64_t bits;
  std::memcpy(&bits, &shifted, sizeof bits);
  const unsigned q = static_cast<unsigned>(bits) & 3u;
  const double a = (q & 1u) ? cr : sr;  // sin
  const double b = (q & 1u) ? sr : cr;  // cos
  *s = (q & 2u) ? -a : a;
  *c = ((q + 1u) & 2u) ? -b : b;
}

inline double Exp(double z) {
  constexpr double kInvLn2 = 1.44269504088896340736;
  constexpr double kLn2Hi = 0.693147180369123816490;  // ln 2, 32 bits
  constexpr double kLn2Lo = 1.90821492927058770002e-10;  // ln 2 - kLn2Hi
  const double shifted = z * kInvLn2 + kRoundShift;
  const double k = shifted - kRoundShift;
  const double r = (z - k * kLn2Hi) - k * kLn2Lo;
  const double p =
      1.0 + r * (1.0 + r * (1.0 / 2 + r * (1.0 / 6 + r * (1.0 / 24 + r * (1.0 / 120 +
            r * (1.0 / 720 + r * (1.0 / 5040 + r * (1.0 / 40320 + r * (1.0 / 362880 +
            r * (1.0 / 3628800 + r * (1.0 / 39916800 + r * (1.0 / 479001600))))))))))));
  // 2^k: k's two's complement sits in the low mantissa bits of `shifted`.
  uint64_t bits;
  std::memcpy(&bits, &shifted, sizeof bits);
  const uint64_t scale_bits = (bits + 1023u) << 52;
  double scale;
  std::memcpy(&scale, &scale_bits, sizeof scale);
  return p * scale;
}

}  // namespace xins::engine

#endif  // XINS_ENGINE_FUSION_FAST_TRIG_H_
