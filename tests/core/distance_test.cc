#include "core/distance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <tuple>
#include <vector>

namespace kinematch {
namespace {

// SquaredL2Block (whichever build this CPU takes) and its baseline build
// against a double-precision sum over the untransposed rows.
class SquaredL2BlockTest
    : public ::testing::TestWithParam<std::tuple<int, int, int>> {};

TEST_P(SquaredL2BlockTest, EqualsThePlainSumForEveryRowAndColumn) {
  const auto [rows, n, w] = GetParam();
  std::mt19937 rng(static_cast<uint32_t>(rows * 1000 + n * 10 + w));
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> x(static_cast<size_t>(rows) * w),
      y(static_cast<size_t>(n) * w);
  for (float& v : x) v = g(rng);
  for (float& v : y) v = g(rng) + 0.5f;
  std::vector<float> yt(static_cast<size_t>(w) * n);
  for (int j = 0; j < n; ++j) {
    for (int k = 0; k < w; ++k)
      yt[static_cast<size_t>(k) * n + j] = y[j * w + k];
  }
  std::vector<float> fast(static_cast<size_t>(rows) * n, -1.0f);
  std::vector<float> base(fast);
  SquaredL2Block(x.data(), rows, yt.data(), n, w, fast.data());
  internal::SquaredL2BlockBaseline(x.data(), rows, yt.data(), n, w,
                                   base.data());
  for (int r = 0; r < rows; ++r) {
    for (int j = 0; j < n; ++j) {
      double want = 0;
      for (int k = 0; k < w; ++k) {
        want += std::pow(static_cast<double>(x[r * w + k]) - y[j * w + k], 2);
      }
      const double tol = 1e-5 * (1 + want);
      EXPECT_NEAR(fast[r * n + j], want, tol) << "row " << r << " col " << j;
      EXPECT_NEAR(base[r * n + j], want, tol) << "row " << r << " col " << j;
      // The same as SquaredL2 on the rows, to rounding.
      EXPECT_NEAR(fast[r * n + j], SquaredL2(&x[r * w], &y[j * w], w), tol);
    }
  }
}

// The AVX2 block sums each cell's terms in order, k = 0, 1, ..., one fused
// multiply-add each, whatever its tile: bit for bit that sequence of
// std::fma (so that widening the tile changed no distance).
TEST_P(SquaredL2BlockTest, AvxCellsAreTheFusedSumInOrder) {
  if (!internal::SquaredL2BlockUsesAvx2()) GTEST_SKIP() << "no AVX2 here";
  const auto [rows, n, w] = GetParam();
  std::mt19937 rng(static_cast<uint32_t>(7 + rows * 1000 + n * 10 + w));
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> x(static_cast<size_t>(rows) * w),
      yt(static_cast<size_t>(w) * n);
  for (float& v : x) v = g(rng);
  for (float& v : yt) v = g(rng);
  std::vector<float> fast(static_cast<size_t>(rows) * n);
  SquaredL2Block(x.data(), rows, yt.data(), n, w, fast.data());
  for (int r = 0; r < rows; ++r) {
    for (int j = 0; j < n; ++j) {
      float sum = 0;
      for (int k = 0; k < w; ++k) {
        const float d = x[r * w + k] - yt[static_cast<size_t>(k) * n + j];
        sum = std::fma(d, d, sum);
      }
      ASSERT_EQ(fast[r * n + j], sum) << "row " << r << " col " << j;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    RowsColumnsWidths, SquaredL2BlockTest,
    ::testing::Combine(::testing::Values(1, 2, 3, 4),
                       ::testing::Values(kL2BlockColumns, 2 * kL2BlockColumns,
                                         5 * kL2BlockColumns),
                       ::testing::Values(1, 7, 98)));

TEST(SquaredL2Block, ZeroColumnsCostTheRowsSquaredNorm) {
  // The padding FillLevel1 adds: a column of zeros scores |x|^2.
  const int w = 5, n = kL2BlockColumns;
  const std::vector<float> x = {1, -2, 0.5f, 3, 0};
  std::vector<float> yt(static_cast<size_t>(w) * n, 0.0f);
  std::vector<float> out(n);
  SquaredL2Block(x.data(), 1, yt.data(), n, w, out.data());
  for (float v : out) EXPECT_FLOAT_EQ(v, 1 + 4 + 0.25f + 9);
}

// SquaredL2BlockStrided on a tile in the middle of a wider transposed
// array (CorridorDtw's use) equals SquaredL2Block on that tile copied out,
// bit for bit (the same sums), and writes only its rows x n outputs.
TEST(SquaredL2BlockStrided, EqualsTheBlockOnTheTileCopiedOut) {
  std::mt19937 rng(21);
  std::normal_distribution<float> g(0.0f, 1.0f);
  const int w = 19, stride = 6 * kL2BlockColumns;
  std::vector<float> yt(static_cast<size_t>(w) * stride);
  for (float& v : yt) v = g(rng);
  std::vector<float> x(static_cast<size_t>(kL2BlockRows) * w);
  for (float& v : x) v = g(rng);
  for (int rows = 1; rows <= kL2BlockRows; ++rows) {
    for (int t0 : {0, kL2BlockColumns, 3 * kL2BlockColumns}) {
      const int n = 2 * kL2BlockColumns;
      std::vector<float> tile(static_cast<size_t>(w) * n);
      for (int k = 0; k < w; ++k) {
        for (int j = 0; j < n; ++j) {
          tile[static_cast<size_t>(k) * n + j] =
              yt[static_cast<size_t>(k) * stride + t0 + j];
        }
      }
      std::vector<float> want(static_cast<size_t>(rows) * n);
      SquaredL2Block(x.data(), rows, tile.data(), n, w, want.data());
      std::vector<float> got(static_cast<size_t>(rows) * n + 1, -7.0f);
      SquaredL2BlockStrided(x.data(), rows, yt.data() + t0, stride, n, w,
                            got.data());
      for (size_t i = 0; i < want.size(); ++i) {
        EXPECT_EQ(got[i], want[i]) << rows << " rows, tile " << t0;
      }
      EXPECT_EQ(got.back(), -7.0f);
    }
  }
}

}  // namespace
}  // namespace kinematch
