// core/distance.cc: see distance.h.
//
// SquaredL2Block: one body, inlined into a baseline function (4-float
// vectors: SSE2, NEON) and, on x86-64, into one compiled for AVX2 + FMA
// (8-float vectors); the first call asks the CPU which to take. The body is
// written with GCC/Clang vector extensions, not Eigen, whose packets are
// fixed at compile time by the build's -m flags and so cannot be chosen per
// function. Measured on the shared VM (AMD EPYC, 98 floats per row, the F15
// level-1 width), ns per cell: Eigen's per-cell SquaredL2 8.4, the baseline
// block 7.3, the AVX2 block 3.6.

#include "core/distance.h"

#include <algorithm>
#include <cstddef>
#include <cstring>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define KINEMATCH_L2_AVX2 1
#else
#define KINEMATCH_L2_AVX2 0
#endif

namespace kinematch {
namespace {

#if defined(__GNUC__) || defined(__clang__)
#define KINEMATCH_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define KINEMATCH_ALWAYS_INLINE inline
#endif

// Four or eight floats as one value (GCC and Clang vector extensions): one
// SSE or AVX register.
typedef float Float4 __attribute__((vector_size(16)));
typedef float Float8 __attribute__((vector_size(32)));
static_assert(kL2BlockColumns % 8 == 0, "column tiles of Float4 and Float8");

// R query rows against T * V columns from column j0 (term k of column j at
// yt[k * stride + j]): the tile's R * T sums stay in registers while k runs
// over the w terms (T loads of column values and R broadcasts per k). Each
// cell's terms are summed in order k = 0, 1, ..., whatever the tile.
template <int R, int T, typename V>
KINEMATCH_ALWAYS_INLINE void Tile(const float* __restrict x,
                                  const float* __restrict yt, int j0, int n,
                                  size_t stride, int w, float* __restrict out) {
  constexpr int kLanes = sizeof(V) / sizeof(float);
  V acc[R][T];
  for (int r = 0; r < R; ++r) {
    for (int t = 0; t < T; ++t) acc[r][t] = V{};
  }
  for (int k = 0; k < w; ++k) {
    V c[T];
    for (int t = 0; t < T; ++t) {
      std::memcpy(&c[t], yt + k * stride + j0 + t * kLanes, sizeof c[t]);
    }
    for (int r = 0; r < R; ++r) {
      const float xr = x[static_cast<size_t>(r) * w + k];
      for (int t = 0; t < T; ++t) {
        const V d = xr - c[t];
        acc[r][t] += d * d;
      }
    }
  }
  for (int r = 0; r < R; ++r) {
    for (int t = 0; t < T; ++t) {
      std::memcpy(out + static_cast<size_t>(r) * n + j0 + t * kLanes,
                  &acc[r][t], sizeof acc[r][t]);
    }
  }
}

// R query rows against n columns: two vectors of columns a tile, so that
// 2R sums are in flight (with R of them, each k waited for the last FMA's
// latency; kernels_benchmark's BM_Level1Block/200, the same hour: 143 ->
// 224 M cells/s), then a last single vector where n is an odd multiple of
// it.
template <int R, typename V>
KINEMATCH_ALWAYS_INLINE void Block(const float* __restrict x,
                                   const float* __restrict yt, int n,
                                   size_t stride, int w,
                                   float* __restrict out) {
  constexpr int kLanes = sizeof(V) / sizeof(float);
  int j0 = 0;
  for (; j0 + 2 * kLanes <= n; j0 += 2 * kLanes) {
    Tile<R, 2, V>(x, yt, j0, n, stride, w, out);
  }
  for (; j0 < n; j0 += kLanes) Tile<R, 1, V>(x, yt, j0, n, stride, w, out);
}

template <typename V>
KINEMATCH_ALWAYS_INLINE void Rows(const float* x, int rows, const float* yt,
                                  int n, size_t stride, int w, float* out) {
  switch (rows) {
    case 4:
      Block<4, V>(x, yt, n, stride, w, out);
      break;
    case 3:
      Block<3, V>(x, yt, n, stride, w, out);
      break;
    case 2:
      Block<2, V>(x, yt, n, stride, w, out);
      break;
    default:
      Block<1, V>(x, yt, n, stride, w, out);
      break;
  }
}

#if KINEMATCH_L2_AVX2
__attribute__((target("avx2,fma"))) void BlockAvx2(const float* x, int rows,
                                                   const float* yt, int n,
                                                   size_t stride, int w,
                                                   float* out) {
  Rows<Float8>(x, rows, yt, n, stride, w, out);
}

bool CpuHasAvx2() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
#endif

}  // namespace

namespace internal {

void SquaredL2BlockBaseline(const float* x, int rows, const float* yt, int n,
                            int w, float* out) {
  Rows<Float4>(x, rows, yt, n, static_cast<size_t>(n), w, out);
}

bool SquaredL2BlockUsesAvx2() {
#if KINEMATCH_L2_AVX2
  static const bool avx2 = CpuHasAvx2();
  return avx2;
#else
  return false;
#endif
}

}  // namespace internal

void SquaredL2Block(const float* x, int rows, const float* yt, int n, int w,
                    float* out) {
  SquaredL2BlockStrided(x, rows, yt, static_cast<size_t>(n), n, w, out);
}

void SquaredL2BlockStrided(const float* x, int rows, const float* yt,
                           size_t stride, int n, int w, float* out) {
#if KINEMATCH_L2_AVX2
  if (internal::SquaredL2BlockUsesAvx2()) {
    BlockAvx2(x, rows, yt, n, stride, w, out);
    return;
  }
#endif
  Rows<Float4>(x, rows, yt, n, stride, w, out);
}

}  // namespace kinematch
