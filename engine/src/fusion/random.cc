#include "xins/engine/fusion/random.h"

#include <algorithm>
#include <cmath>

#include "step_kernel.h"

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
  auto splitmix64 = [&seed] {
    seed += 0x9e3779b97f4a7c15ULL;
    uint64_t z = seed;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  for (uint64_t& s : s_) s = splitmix64();
  for (int j = 0; j < 4; ++j) {
    for (int w = 0; w < 4; ++w) lane_[w][j] = splitmix64();
  }
}

// The rest of a ziggurat draw whose first attempt (layer i, x = u x_i for a
// signed uniform u) missed the layer's core rectangle: the tail or the wedge
// test, then, if that rejects too, a fresh Normal().
double FilterRng::NormalAfterMiss(int i, double x) {
  const Ziggurat& t = Table();
  if (i == 0) {  // the tail beyond R
    double a, b;
    do {
      a = -std::log(1.0 - Uniform()) / kR;
      b = -std::log(1.0 - Uniform());
    } while (b + b < a * a);
    return x < 0 ? -(kR + a) : kR + a;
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
  return NormalAfterMiss(i, x);
}

void FilterRng::FillNormal(double* out, size_t n) {
  const Ziggurat& t = Table();
  constexpr size_t kChunk = 256;  // a multiple of the 4 generators
  uint8_t layer[kChunk], miss[kChunk];
  const size_t bulk = n & ~size_t{3};  // the generators' share; the last n % 4 from Normal()
  for (size_t k = 0; k < bulk; k += kChunk) {
    const size_t m = std::min(kChunk, bulk - k);
    ZigguratFirstAttempts(lane_, t.x, m, out + k, layer, miss);
    for (size_t j = 0; j < m; ++j) {
      if (miss[j]) out[k + j] = NormalAfterMiss(layer[j], out[k + j]);
    }
  }
  for (size_t k = bulk; k < n; ++k) out[k] = Normal();
}

void FilterRng::SaveState(StateWriter& w) const {
  for (uint64_t s : s_) w.U64(s);
  for (const auto& word : lane_) {
    for (uint64_t s : word) w.U64(s);
  }
}

bool FilterRng::LoadState(StateReader& r) {
  uint64_t s[4], lane[4][4];
  for (uint64_t& v : s) {
    if (!r.U64(&v)) return false;
  }
  for (auto& word : lane) {
    for (uint64_t& v : word) {
      if (!r.U64(&v)) return false;
    }
  }
  if ((s[0] | s[1] | s[2] | s[3]) == 0) return r.Fail("the random generator's state is all zero");
  for (int j = 0; j < 4; ++j) {
    if ((lane[0][j] | lane[1][j] | lane[2][j] | lane[3][j]) == 0) {
      return r.Fail("a random generator lane's state is all zero");
    }
  }
  std::copy(&s[0], &s[0] + 4, s_);
  std::copy(&lane[0][0], &lane[0][0] + 16, &lane_[0][0]);
  return true;
}

const double* FilterRng::LayerEdges() { return Table().x; }
const double* FilterRng::LayerHeights() { return Table().f; }

}  // namespace xins::engine
