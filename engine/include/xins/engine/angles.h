// Angle constants and wrapping shared by the engine, the server, the simulator and the tools.
#ifndef XINS_ENGINE_ANGLES_H_
#define XINS_ENGINE_ANGLES_H_

#include <cmath>

namespace xins::engine {

inline constexpr double kPi = 3.14159265358979323846;

// `a` wrapped into [-period / 2, period / 2): WrapCentered(a, 2 * kPi) for radians,
// WrapCentered(d, 360.0) for degrees. Exact for |a| up to about 1e15 periods (std::fmod).
inline double WrapCentered(double a, double period) {
  a = std::fmod(a + period / 2, period);
  if (a < 0) a += period;
  return a - period / 2;
}

}  // namespace xins::engine

#endif  // XINS_ENGINE_ANGLES_H_
