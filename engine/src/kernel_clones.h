// XINS_KERNEL_CLONES: the engine's hot loops (fusion/step_kernel.cc, x/wifi_terms.cc), with gcc
// on x86-64, get AVX-512 and AVX2 clones beside the baseline one, picked at load time
// (target_clones; the AVX-512 clone of the propagation does 8 particles per instruction:
// about 8% faster on map_bench's FilterStepF1/2000). Those files are compiled without FMA
// contraction (engine/CMakeLists.txt), so every clone gives the same bits.
#ifndef XINS_ENGINE_SRC_KERNEL_CLONES_H_
#define XINS_ENGINE_SRC_KERNEL_CLONES_H_

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define XINS_KERNEL_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define XINS_KERNEL_CLONES
#endif

// XINS_KERNEL_AVX2: hand-written AVX2 paths (intrinsics in functions with the avx2 target
// attribute, gcc and clang on x86-64), taken when CpuHasAvx2(); each keeps its scalar twin's
// IEEE operations in the same order, so the bits do not depend on the path.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define XINS_KERNEL_AVX2 1
#include <immintrin.h>
namespace xins::engine {
inline bool CpuHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}
}  // namespace xins::engine
#endif

#endif  // XINS_ENGINE_SRC_KERNEL_CLONES_H_
