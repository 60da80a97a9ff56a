#include "xins/engine/fusion/random.h"

#include <cmath>

namespace xins::engine {
namespace {

struct Ziggurat {
  double x[FilterRng::kLayers + 1];
  double f[FilterRng::kLayers + 1];
  Ziggurat() {
    const double r = FilterRng::kR, v = FilterRng::kV;
    auto pdf = [](double t) { return std::exp(-0.5 * t * t); };
    x[0] = v / pdf(r);
    x[1] = r;
    // Layer i spans [0, x_i] x [f(x_i), f(x_{i+1})] with area V.
    for (int i = 1; i < FilterRng::kLayers - 1; ++i) {
      x[i + 1] = std::sqrt(-2.0 * std::log(v / x[i] + pdf(x[i])));
    }
    x[FilterRng::kLayers] = 0.0;
    for (int i = 0; i <= FilterRng::kLayers; ++i) f[i] = pdf(x[i]);
  }
};

const Ziggurat& Table() {
  static const Ziggurat* const table = new Ziggurat();
  return *table;
}

}  // namespace

FilterRng::FilterRng(uint64_t seed) {
  for (uint64_t& s : s_) {  // splitmix64
    seed += 0x9e3779b97f4a7c15ULL;
    uint64_t z = seed;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    s = z ^ (z >> 31);
  }
}

// The rest of a ziggurat draw whose first attempt (layer i, signed uniform u,
// x = u x_i) missed the layer's core rectangle: the tail or the wedge test,
// then, if that rejects too, a fresh Normal().
double FilterRng::NormalAfterMiss(int i, double u, double x) {
  const Ziggurat& t = Table();
  if (i == 0) {  // the tail beyond R
    double a, b;
    do {
      a = -std::log(1.0 - Uniform()) / kR;
      b = -std::log(1.0 - Uniform());
    } while (b + b < a * a);
    return u < 0 ? -(kR + a) : kR + a;
  }
  // The wedge between the rectangle and the curve.
  if (t.f[i] + Uniform() * (t.f[i + 1] - t.f[i]) < std::exp(-0.5 * x * x)) return x;
  return Normal();
}

double FilterRng::Normal() {
  const Ziggurat& t = Table();
  const uint64_t bits = (*this)();
  const int i = static_cast<int>(bits & (kLayers - 1));
  const double u = 2.0 * (static_cast<double>(bits >> 11) * 0x1.0p-53) - 1.0;
  const double x = u * t.x[i];
  if (std::fabs(x) < t.x[i + 1]) return x;  // inside the layer's core rectangle
  return NormalAfterMiss(i, u, x);
}

void FilterRng::FillNormal(double* out, size_t n) {
  const Ziggurat& t = Table();
  for (size_t k = 0; k < n; ++k) {  // Normal(), with the table looked up once
    const uint64_t bits = (*this)();
    const int i = static_cast<int>(bits & (kLayers - 1));
    const double u = 2.0 * (static_cast<double>(bits >> 11) * 0x1.0p-53) - 1.0;
    const double x = u * t.x[i];
    out[k] = std::fabs(x) < t.x[i + 1] ? x : NormalAfterMiss(i, u, x);
  }
}

const double* FilterRng::LayerEdges() { return Table().x; }
const double* FilterRng::LayerHeights() { return Table().f; }

}  // namespace xins::engine
