// tests/core/kmeans_tree_test.cc: the index tree against brute force.

#include "core/kmeans_tree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>
#include <set>
#include <string>
#include <vector>

namespace kinematch {
namespace {

// Gaussian blobs: `clusters` centres in [-10, 10]^d, unit spread.
std::vector<float> Clustered(int n, int d, int clusters, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> centre(-10.0f, 10.0f);
  std::normal_distribution<float> spread(0.0f, 1.0f);
  std::vector<float> centres(static_cast<size_t>(clusters) * d);
  for (float& c : centres) c = centre(rng);
  std::uniform_int_distribution<int> which(0, clusters - 1);
  std::vector<float> x(static_cast<size_t>(n) * d);
  for (int i = 0; i < n; ++i) {
    const int c = which(rng);
    for (int k = 0; k < d; ++k) x[i * d + k] = centres[c * d + k] + spread(rng);
  }
  return x;
}

float Dist(const float* a, const float* b, int d) {
  float s = 0;
  for (int k = 0; k < d; ++k) s += (a[k] - b[k]) * (a[k] - b[k]);
  return s;
}

std::vector<TreeNeighbor> BruteForce(const std::vector<float>& x, int d,
                                     const float* q, int k) {
  std::vector<TreeNeighbor> all;
  const int n = static_cast<int>(x.size()) / d;
  for (int i = 0; i < n; ++i) all.push_back({i, Dist(q, x.data() + i * d, d)});
  std::sort(all.begin(), all.end(),
            [](const TreeNeighbor& a, const TreeNeighbor& b) {
              return a.distance < b.distance ||
                     (a.distance == b.distance && a.id < b.id);
            });
  all.resize(std::min<size_t>(k, all.size()));
  return all;
}

KMeansTree BuildTree(const std::vector<float>& x, int d,
                     const KMeansTreeOptions& o, KMeansTreeBuildStats* stats) {
  KMeansTree tree;
  const Status s =
      tree.Build(x.data(), static_cast<int>(x.size()) / d, d, o, stats);
  EXPECT_TRUE(s.ok()) << s.ToString();
  return tree;
}

template <typename T>
std::vector<T> Vec(Span<T> s) {
  return std::vector<T>(s.begin(), s.end());
}

TEST(KMeansTree, BuildsAValidFlatTree) {
  const int d = 4;
  const std::vector<float> x = Clustered(2000, d, 20, 1);
  KMeansTreeOptions o;
  KMeansTreeBuildStats stats;
  const KMeansTree tree = BuildTree(x, d, o, &stats);
  EXPECT_EQ(2000, tree.num_points());
  EXPECT_EQ(stats.leaves, tree.num_leaves());
  EXPECT_EQ(stats.nodes, tree.num_nodes());
  EXPECT_GE(stats.depth, 2);
  EXPECT_GT(stats.lloyd_iterations, 0);
  EXPECT_EQ(0, stats.oversized_leaves);
  for (const KMeansTreeNode& node : tree.nodes()) {
    if (node.is_leaf()) {
      EXPECT_LE(node.point_end - node.point_begin, o.leaf_size);
      EXPECT_GT(node.point_end - node.point_begin, 0);
    } else {
      EXPECT_LE(node.num_children, o.branching);
    }
  }
  // The arrays pass the same validation as a file read back.
  KMeansTree copy;
  EXPECT_TRUE(copy.FromArrays(d, Vec(tree.nodes()), Vec(tree.centroids()),
                              Vec(tree.permutation()), Vec(tree.points()))
                  .ok());
}

// A non-finite value anywhere in the points or centroids (first, inside a
// later block of the check, last; NaN, +inf, -inf, a NaN's other payloads)
// is refused by name; the largest finite values and the smallest subnormal
// pass. A bad node is named by its index.
TEST(KMeansTree, FromArraysRefusesEveryNonFiniteValueAndNamesABadNode) {
  const int d = 3;
  const std::vector<float> x = Clustered(3000, d, 10, 4);
  const KMeansTree tree = BuildTree(x, d, KMeansTreeOptions(), nullptr);
  const std::vector<float> points = Vec(tree.points());
  ASSERT_GT(points.size(), 8192u);  // more than two blocks of the check
  auto load = [&](std::vector<float> p, std::vector<float> c) {
    KMeansTree copy;
    return copy.FromArrays(d, Vec(tree.nodes()), std::move(c),
                           Vec(tree.permutation()), std::move(p));
  };
  uint32_t other_nan_bits = 0x7fc00123u;
  float other_nan;
  std::memcpy(&other_nan, &other_nan_bits, sizeof other_nan);
  for (size_t at : {size_t{0}, size_t{4095}, size_t{4096}, size_t{6001},
                    points.size() - 1}) {
    for (float bad : {std::numeric_limits<float>::quiet_NaN(),
                      std::numeric_limits<float>::infinity(),
                      -std::numeric_limits<float>::infinity(), other_nan}) {
      std::vector<float> p = points;
      p[at] = bad;
      const Status s = load(p, Vec(tree.centroids()));
      EXPECT_NE(s.ToString().find("non-finite point"), std::string::npos)
          << at << " " << bad << ": " << s.ToString();
    }
  }
  std::vector<float> c = Vec(tree.centroids());
  c.back() = std::numeric_limits<float>::infinity();
  EXPECT_NE(load(points, c).ToString().find("non-finite centroid"),
            std::string::npos);
  std::vector<float> p = points;
  p[1] = std::numeric_limits<float>::max();
  p[2] = -std::numeric_limits<float>::max();
  p[3] = std::numeric_limits<float>::denorm_min();
  EXPECT_TRUE(load(p, Vec(tree.centroids())).ok());

  std::vector<KMeansTreeNode> nodes = Vec(tree.nodes());
  ASSERT_GT(nodes.size(), 3u);
  nodes[2].num_children = -1;
  KMeansTree copy;
  const Status s = copy.FromArrays(d, nodes, Vec(tree.centroids()),
                                   Vec(tree.permutation()), points);
  EXPECT_NE(s.ToString().find("node 2: negative child count"),
            std::string::npos)
      << s.ToString();
}

TEST(KMeansTree, AllLeavesReturnEveryPointAndExactKnn) {
  const int d = 5;
  const std::vector<float> x = Clustered(1500, d, 12, 2);
  const KMeansTree tree = BuildTree(x, d, KMeansTreeOptions(), nullptr);
  const int all = tree.num_leaves();
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> pick(0, 1499);
  for (int trial = 0; trial < 10; ++trial) {
    const int at = pick(rng) * d;
    std::vector<float> q(x.begin() + at, x.begin() + at + d);
    q[0] += 0.5f;
    std::vector<int> ids;
    TreeSearchStats stats;
    tree.Search(q.data(), all, &ids, &stats);
    std::sort(ids.begin(), ids.end());
    std::vector<int> expected(1500);
    std::iota(expected.begin(), expected.end(), 0);
    EXPECT_EQ(expected, ids);
    EXPECT_EQ(all, stats.leaves_visited);
    EXPECT_EQ(1500, stats.points_returned);

    std::vector<TreeNeighbor> knn;
    tree.SearchKnn(q.data(), 10, all, &knn, nullptr);
    const std::vector<TreeNeighbor> brute = BruteForce(x, d, q.data(), 10);
    ASSERT_EQ(brute.size(), knn.size());
    for (size_t i = 0; i < brute.size(); ++i) {
      EXPECT_EQ(brute[i].id, knn[i].id);
      // SquaredL2 sums in Eigen's packet order: equal to the plain loop to
      // rounding.
      EXPECT_FLOAT_EQ(brute[i].distance, knn[i].distance);
    }
  }
}

TEST(KMeansTree, EveryPointFindsItsOwnLeafWithOneLeaf) {
  const int d = 3;
  const std::vector<float> x = Clustered(1200, d, 15, 4);
  KMeansTreeOptions o;
  o.branching = 4;
  o.leaf_size = 16;
  o.iterations = 3;  // not converged: the stored centres still match
  const KMeansTree tree = BuildTree(x, d, o, nullptr);
  std::vector<int> ids;
  for (int i = 0; i < 1200; ++i) {
    ids.clear();
    tree.Search(x.data() + i * d, 1, &ids, nullptr);
    ASSERT_LE(static_cast<int>(ids.size()), o.leaf_size);
    EXPECT_NE(ids.end(), std::find(ids.begin(), ids.end(), i)) << "point " << i;
  }
}

// A root with three leaves on a line, at 1, 2 and 10, queried at 0: the
// first leaf is at distance 1; ratio 2.5 admits the one at 2 (2 <= 2.5) and
// not the one at 10.
TEST(KMeansTree, AdaptiveLeavesHandBuiltTree) {
  std::vector<KMeansTreeNode> nodes(4);
  nodes[0] = {1, 3, 0, 3};
  nodes[1] = {0, 0, 0, 1};
  nodes[2] = {0, 0, 1, 2};
  nodes[3] = {0, 0, 2, 3};
  KMeansTree tree;
  ASSERT_TRUE(tree.FromArrays(1, nodes, {0.0f, 1.0f, 2.0f, 10.0f}, {0, 1, 2},
                              {1.0f, 2.0f, 10.0f})
                  .ok());
  const float q = 0.0f;
  TreeSearchScratch scratch;
  std::vector<int> ids;
  auto visit = [&](int min_leaves, int max_leaves, float ratio) {
    ids.clear();
    tree.Search(&q, LeafBudget{min_leaves, max_leaves, ratio}, &ids, nullptr,
                &scratch);
    std::sort(ids.begin(), ids.end());
    return ids;
  };
  EXPECT_EQ(visit(1, 3, 2.5f), (std::vector<int>{0, 1}));
  EXPECT_EQ(visit(1, 3, 1.5f), (std::vector<int>{0}));
  EXPECT_EQ(visit(1, 3, 10.5f), (std::vector<int>{0, 1, 2}));
  // min_leaves is always visited; max_leaves caps.
  EXPECT_EQ(visit(3, 3, 1.5f), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(visit(1, 1, 10.5f), (std::vector<int>{0}));
  // ratio 0: no adaptive stop, exactly max_leaves.
  EXPECT_EQ(visit(1, 2, 0.0f), (std::vector<int>{0, 1}));
}

// On clustered data the adaptive leaves are a prefix of the fixed search's
// best-first order, at least min and at most max long, and grow with ratio.
TEST(KMeansTree, AdaptiveLeavesArePrefixesOfTheFixedOrder) {
  const int d = 4;
  const std::vector<float> x = Clustered(3000, d, 20, 9);
  KMeansTreeOptions o;
  o.branching = 4;
  o.leaf_size = 16;
  const KMeansTree tree = BuildTree(x, d, o, nullptr);
  TreeSearchScratch fixed, adaptive;
  std::vector<int> ids;
  int fewer = 0;
  for (int i = 0; i < 3000; i += 37) {
    const float* q = x.data() + i * d;
    ids.clear();
    tree.Search(q, 24, &ids, nullptr, &fixed);
    ASSERT_EQ(fixed.leaves.size(), 24u);
    size_t last = 0;
    for (float ratio : {1.0f, 1.2f, 1.5f, 2.0f, 4.0f, 1000.0f}) {
      ids.clear();
      tree.Search(q, LeafBudget{3, 24, ratio}, &ids, nullptr, &adaptive);
      const std::vector<int>& got = adaptive.leaves;
      ASSERT_GE(got.size(), 3u);
      ASSERT_LE(got.size(), 24u);
      EXPECT_TRUE(std::equal(got.begin(), got.end(), fixed.leaves.begin()))
          << "point " << i << " ratio " << ratio;
      EXPECT_GE(got.size(), last) << "point " << i << " ratio " << ratio;
      last = got.size();
      if (ratio == 1.5f && got.size() < 24u) ++fewer;
    }
    EXPECT_EQ(last, 24u);  // ratio 1000 admits everything up to the cap
  }
  EXPECT_GT(fewer, 0);  // the rule does stop early on clustered data
}

TEST(KMeansTree, RecallAt10OnClusteredData) {
  const int d = 8;
  const std::vector<float> x = Clustered(4000, d, 40, 5);
  const KMeansTree tree = BuildTree(x, d, KMeansTreeOptions(), nullptr);
  // Fresh queries from the same blobs: the same generator and seed extended
  // past the indexed points (rows 4000..4199 are not in the tree).
  const std::vector<float> more = Clustered(4200, d, 40, 5);
  int hits = 0, total = 0;
  TreeSearchStats stats;
  for (int qi = 4000; qi < 4200; ++qi) {
    const float* q = more.data() + static_cast<size_t>(qi) * d;
    std::vector<TreeNeighbor> knn;
    tree.SearchKnn(q, 10, 8, &knn, &stats);
    const std::vector<TreeNeighbor> brute = BruteForce(x, d, q, 10);
    std::set<int> found;
    for (const TreeNeighbor& t : knn) found.insert(t.id);
    for (const TreeNeighbor& b : brute) hits += found.count(b.id);
    total += static_cast<int>(brute.size());
  }
  const double recall = static_cast<double>(hits) / total;
  // 8 of ~190 leaves (about 4% of the points scanned); measured 0.988.
  EXPECT_GE(recall, 0.95) << "recall@10 = " << recall;
  EXPECT_LT(stats.point_distances, 200 * 8 * 32 + 1);
  ::testing::Test::RecordProperty("recall_at_10", std::to_string(recall));
}

TEST(KMeansTree, RebuildFromArraysGivesIdenticalResults) {
  const int d = 6;
  const std::vector<float> x = Clustered(1000, d, 10, 6);
  const KMeansTree tree = BuildTree(x, d, KMeansTreeOptions(), nullptr);
  KMeansTree owned;
  ASSERT_TRUE(owned
                  .FromArrays(d, Vec(tree.nodes()), Vec(tree.centroids()),
                              Vec(tree.permutation()), Vec(tree.points()))
                  .ok());
  // Borrowing (an index file's mapping), then moved: the arrays are still
  // the borrowed ones, not a copy.
  KMeansTree borrowed;
  ASSERT_TRUE(borrowed
                  .FromArrays(d, tree.nodes(), tree.centroids(),
                              tree.permutation(), tree.points(), nullptr)
                  .ok());
  const KMeansTree moved_owned = std::move(owned);
  const KMeansTree moved_borrowed = std::move(borrowed);
  EXPECT_EQ(moved_borrowed.points().data(), tree.points().data());
  EXPECT_NE(moved_owned.points().data(), tree.points().data());
  for (const KMeansTree* copy : {&moved_owned, &moved_borrowed}) {
    std::mt19937 rng(7);
    std::normal_distribution<float> normal(0.0f, 6.0f);
    for (int trial = 0; trial < 50; ++trial) {
      std::vector<float> q(d);
      for (float& v : q) v = normal(rng);
      for (int leaves : {1, 3, 10}) {
        std::vector<int> a, b;
        tree.Search(q.data(), leaves, &a, nullptr);
        copy->Search(q.data(), leaves, &b, nullptr);
        EXPECT_EQ(a, b);
        std::vector<TreeNeighbor> ka, kb;
        tree.SearchKnn(q.data(), 5, leaves, &ka, nullptr);
        copy->SearchKnn(q.data(), 5, leaves, &kb, nullptr);
        ASSERT_EQ(ka.size(), kb.size());
        for (size_t i = 0; i < ka.size(); ++i) {
          EXPECT_EQ(ka[i].id, kb[i].id);
          EXPECT_EQ(ka[i].distance, kb[i].distance);
        }
      }
    }
  }
}

TEST(KMeansTree, SameSeedSameTree) {
  const int d = 3;
  const std::vector<float> x = Clustered(800, d, 8, 8);
  const KMeansTree a = BuildTree(x, d, KMeansTreeOptions(), nullptr);
  const KMeansTree b = BuildTree(x, d, KMeansTreeOptions(), nullptr);
  EXPECT_EQ(Vec(a.permutation()), Vec(b.permutation()));
  EXPECT_EQ(Vec(a.centroids()), Vec(b.centroids()));
}

TEST(KMeansTree, RejectsCorruptArrays) {
  const int d = 2;
  const std::vector<float> x = Clustered(300, d, 5, 9);
  KMeansTreeOptions o;
  o.leaf_size = 10;
  const KMeansTree tree = BuildTree(x, d, o, nullptr);
  ASSERT_GT(tree.num_nodes(), 3);
  int inner = -1;
  for (int i = 0; i < tree.num_nodes(); ++i) {
    if (!tree.nodes()[i].is_leaf()) inner = i;
  }
  ASSERT_GE(inner, 0);
  auto expect_rejected = [&](std::vector<KMeansTreeNode> nodes,
                             std::vector<float> centroids,
                             std::vector<int> perm, std::vector<float> points,
                             int dim, const char* what) {
    // Borrowed arrays get the same checks.
    KMeansTree b;
    const Status sb =
        b.FromArrays(dim, nodes, centroids, perm, points, nullptr);
    EXPECT_EQ(Status::Code::kCorruption, sb.code()) << what;
    EXPECT_TRUE(b.empty()) << what;
    KMeansTree t;
    const Status s = t.FromArrays(dim, std::move(nodes), std::move(centroids),
                                  std::move(perm), std::move(points));
    EXPECT_FALSE(s.ok()) << what;
    EXPECT_EQ(Status::Code::kCorruption, s.code()) << what;
    EXPECT_TRUE(t.empty()) << what;
    EXPECT_EQ(s.message(), sb.message()) << what;
  };
  const std::vector<KMeansTreeNode> N = Vec(tree.nodes());
  const std::vector<float> C = Vec(tree.centroids());
  const std::vector<int> P = Vec(tree.permutation());
  const std::vector<float> X = Vec(tree.points());

  expect_rejected(N, C, P, X, 0, "dim 0");
  expect_rejected({}, {}, P, X, d, "no nodes");
  expect_rejected(N, std::vector<float>(C.begin(), C.end() - 1), P, X, d,
                  "short centroids");
  expect_rejected(N, C, P, std::vector<float>(X.begin(), X.end() - d), d,
                  "short points");
  {
    auto p = P;
    p[1] = p[0];
    expect_rejected(N, C, p, X, d, "duplicate id");
  }
  {
    auto p = P;
    p[5] = 300;
    expect_rejected(N, C, p, X, d, "id out of range");
  }
  {
    auto n = N;
    n[inner].first_child = static_cast<int>(n.size());
    expect_rejected(n, C, P, X, d, "child past the end");
  }
  {
    auto n = N;
    n[inner].first_child = inner;
    expect_rejected(n, C, P, X, d, "self loop");
  }
  {
    auto n = N;
    n[n[0].first_child].point_end += 1;
    expect_rejected(n, C, P, X, d, "ranges do not tile");
  }
  {
    auto n = N;
    n[0].point_end -= 1;
    expect_rejected(n, C, P, X, d, "root short");
  }
  {
    auto n = N;  // two parents share children: node 0 points at inner's
    n[0].first_child = n[inner].first_child;
    n[0].num_children = n[inner].num_children;
    expect_rejected(n, C, P, X, d, "shared children");
  }
  {
    auto c = C;
    c[3] = std::numeric_limits<float>::quiet_NaN();
    expect_rejected(N, c, P, X, d, "NaN centroid");
  }
}

TEST(KMeansTree, DuplicatePointsStayOneOversizedLeaf) {
  std::vector<float> x(2 * 100, 1.0f);
  KMeansTreeOptions o;
  o.leaf_size = 10;
  KMeansTreeBuildStats stats;
  const KMeansTree tree = BuildTree(x, 2, o, &stats);
  EXPECT_EQ(1, tree.num_leaves());
  EXPECT_EQ(1, stats.oversized_leaves);
  std::vector<int> ids;
  tree.Search(x.data(), 1, &ids, nullptr);
  EXPECT_EQ(100u, ids.size());
}

TEST(KMeansTree, EmptyAndTinyInputs) {
  KMeansTree tree;
  EXPECT_TRUE(tree.Build(nullptr, 0, 3, KMeansTreeOptions(), nullptr).ok());
  std::vector<int> ids;
  const float q[3] = {0, 0, 0};
  tree.Search(q, 1, &ids, nullptr);
  EXPECT_TRUE(ids.empty());
  const std::vector<float> x = {1, 2, 3};
  EXPECT_TRUE(tree.Build(x.data(), 1, 3, KMeansTreeOptions(), nullptr).ok());
  tree.Search(q, 4, &ids, nullptr);
  EXPECT_EQ(std::vector<int>{0}, ids);
  EXPECT_FALSE(tree.Build(x.data(), 1, 0, KMeansTreeOptions(), nullptr).ok());
}

TEST(KMeansTreeOptions, Validation) {
  std::string error;
  EXPECT_TRUE(KMeansTreeOptions().IsValid(&error));
  KMeansTreeOptions o;
  o.branching = 1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_FALSE(error.empty());
  o = KMeansTreeOptions();
  o.leaf_size = 0;
  EXPECT_FALSE(o.IsValid(&error));
  KMeansTree tree;
  const float x[2] = {0, 0};
  EXPECT_EQ(Status::Code::kInvalidArgument,
            tree.Build(x, 1, 2, o, nullptr).code());
}

}  // namespace
}  // namespace kinematch
