// core/kmeans_tree.cc: see kmeans_tree.h.

#include "core/kmeans_tree.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <functional>
#include <numeric>
#include <queue>
#include <random>
#include <utility>

#include "core/distance.h"

namespace kinematch {
namespace {

// SquaredL2 (core/distance.h) is the one function for every distance, so
// that building and searching compare bit-identical values (a point's
// descent must retrace its assignment).

// Nearest of `k` centres (k x d), lowest index on ties.
inline int Nearest(const float* x, const float* centres, int k, int d,
                   float* best_distance) {
  int best = 0;
  float best_d = SquaredL2(x, centres, d);
  for (int c = 1; c < k; ++c) {
    const float dist = SquaredL2(x, centres + static_cast<size_t>(c) * d, d);
    if (dist < best_d) {
      best_d = dist;
      best = c;
    }
  }
  if (best_distance) *best_distance = best_d;
  return best;
}

// k-means over rows ids[0..n) of `points`. Leaves `*centres` (k' x d, k' <=
// k) and `*assign` consistent: every point is assigned to its nearest centre
// (the last step is always an assignment). Returns Lloyd iterations run.
int KMeans(const float* points, int d, const int* ids, int n, int k,
           int iterations, std::mt19937* rng, std::vector<float>* centres,
           std::vector<int>* assign) {
  auto row = [points, d](int id) {
    return points + static_cast<size_t>(id) * d;
  };
  // k-means++ seeding.
  centres->clear();
  std::vector<float> d2(n);
  std::uniform_int_distribution<int> pick(0, n - 1);
  const float* first = row(ids[pick(*rng)]);
  centres->insert(centres->end(), first, first + d);
  for (int i = 0; i < n; ++i) d2[i] = SquaredL2(row(ids[i]), first, d);
  while (static_cast<int>(centres->size()) < k * d) {
    double total = 0;
    for (int i = 0; i < n; ++i) total += d2[i];
    if (!(total > 0)) break;  // every point coincides with a centre
    std::uniform_real_distribution<double> u(0.0, total);
    const double target = u(*rng);
    double acc = 0;
    int chosen = n - 1;
    for (int i = 0; i < n; ++i) {
      acc += d2[i];
      if (acc >= target && d2[i] > 0) {
        chosen = i;
        break;
      }
    }
    while (d2[chosen] <= 0) --chosen;  // rounding at the tail
    const float* c = row(ids[chosen]);
    centres->insert(centres->end(), c, c + d);
    for (int i = 0; i < n; ++i) {
      d2[i] = std::min(d2[i], SquaredL2(row(ids[i]), c, d));
    }
  }
  const int kk = static_cast<int>(centres->size()) / d;

  assign->assign(n, 0);
  for (int i = 0; i < n; ++i) {
    (*assign)[i] = Nearest(row(ids[i]), centres->data(), kk, d, nullptr);
  }
  int run = 0;
  std::vector<double> sums(static_cast<size_t>(kk) * d);
  std::vector<int> counts(kk);
  for (; run < iterations; ++run) {
    std::fill(sums.begin(), sums.end(), 0.0);
    std::fill(counts.begin(), counts.end(), 0);
    for (int i = 0; i < n; ++i) {
      const int c = (*assign)[i];
      const float* x = row(ids[i]);
      ++counts[c];
      for (int t = 0; t < d; ++t) sums[static_cast<size_t>(c) * d + t] += x[t];
    }
    for (int c = 0; c < kk; ++c) {
      if (counts[c] == 0) continue;  // an empty cluster keeps its centre
      for (int t = 0; t < d; ++t) {
        (*centres)[static_cast<size_t>(c) * d + t] = static_cast<float>(
            sums[static_cast<size_t>(c) * d + t] / counts[c]);
      }
    }
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      const int c = Nearest(row(ids[i]), centres->data(), kk, d, nullptr);
      if (c != (*assign)[i]) {
        (*assign)[i] = c;
        changed = true;
      }
    }
    if (!changed) {
      ++run;
      break;
    }
  }
  return run;
}

// Whether no value is an infinity or NaN (exponent bits all ones), tested
// on the bits a block at a time without a branch per value, so that it
// vectorises: a load checks the tree's 10^5-10^7 point values.
bool AllFinite(Span<float> v) {
  constexpr size_t kBlock = 4096;
  for (size_t begin = 0; begin < v.size(); begin += kBlock) {
    const size_t end = std::min(v.size(), begin + kBlock);
    uint32_t non_finite = 0;
    for (size_t i = begin; i < end; ++i) {
      uint32_t bits;
      std::memcpy(&bits, &v[i], sizeof bits);
      non_finite |= static_cast<uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
    }
    if (non_finite != 0) return false;
  }
  return true;
}

}  // namespace

bool KMeansTreeOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) { return InvalidOption(error, m); };
  if (branching < 2) return fail("branching must be >= 2");
  if (leaf_size < 1) return fail("leaf_size must be >= 1");
  if (iterations < 0) return fail("iterations must be >= 0");
  return true;
}

void KMeansTree::Clear() {
  dim_ = 0;
  owned_nodes_.clear();
  owned_centroids_.clear();
  owned_permutation_.clear();
  owned_points_.clear();
  borrowed_owner_.reset();
  BindOwned();
}

void KMeansTree::BindOwned() {
  nodes_ = owned_nodes_;
  centroids_ = owned_centroids_;
  permutation_ = owned_permutation_;
  points_ = owned_points_;
}

int KMeansTree::num_leaves() const {
  int leaves = 0;
  for (const KMeansTreeNode& node : nodes_) leaves += node.is_leaf();
  return leaves;
}

Status KMeansTree::Build(const float* points, int num_points, int dim,
                         const KMeansTreeOptions& options,
                         KMeansTreeBuildStats* stats) {
  Clear();
  std::string error;
  if (!options.IsValid(&error)) return Status::InvalidArgument(error);
  if (dim < 1) return Status::InvalidArgument("dim must be >= 1");
  if (num_points < 0 || (num_points > 0 && points == nullptr)) {
    return Status::InvalidArgument("no points");
  }
  KMeansTreeBuildStats st;
  const int d = dim;
  std::vector<int> perm(num_points);
  std::iota(perm.begin(), perm.end(), 0);

  std::vector<KMeansTreeNode> nodes(1);
  nodes[0].point_begin = 0;
  nodes[0].point_end = num_points;
  std::vector<float> centroids(d, 0.0f);
  {
    std::vector<double> sum(d, 0.0);
    for (int i = 0; i < num_points; ++i) {
      for (int t = 0; t < d; ++t)
        sum[t] += points[static_cast<size_t>(i) * d + t];
    }
    for (int t = 0; t < d; ++t) {
      centroids[t] =
          num_points ? static_cast<float>(sum[t] / num_points) : 0.0f;
    }
  }
  std::vector<int> depth(1, 0);
  std::deque<int> todo = {0};
  std::vector<float> centres;
  std::vector<int> assign, order, counts;
  while (!todo.empty()) {
    const int node = todo.front();
    todo.pop_front();
    const int begin = nodes[node].point_begin;
    const int end = nodes[node].point_end;
    const int n = end - begin;
    st.depth = std::max(st.depth, depth[node]);
    if (n <= options.leaf_size) continue;
    // Seeded per node, so the tree does not depend on the processing order.
    std::mt19937 rng(options.seed + 0x9E3779B9u * static_cast<uint32_t>(node));
    const int k = std::min(options.branching, n);
    st.lloyd_iterations += KMeans(points, d, perm.data() + begin, n, k,
                                  options.iterations, &rng, &centres, &assign);
    ++st.splits;
    const int kk = static_cast<int>(centres.size()) / d;
    counts.assign(kk, 0);
    for (int c : assign) ++counts[c];
    const int nonempty = static_cast<int>(std::count_if(
        counts.begin(), counts.end(), [](int c) { return c > 0; }));
    if (nonempty <= 1) {
      ++st.oversized_leaves;
      continue;
    }
    // Stable reorder of the node's run by cluster.
    order.assign(perm.begin() + begin, perm.begin() + end);
    std::vector<int> offset(kk + 1, 0);
    for (int c = 0; c < kk; ++c) offset[c + 1] = offset[c] + counts[c];
    {
      std::vector<int> cursor(offset.begin(), offset.end() - 1);
      for (int i = 0; i < n; ++i) perm[begin + cursor[assign[i]]++] = order[i];
    }
    const int first_child = static_cast<int>(nodes.size());
    nodes[node].first_child = first_child;
    nodes[node].num_children = nonempty;
    for (int c = 0; c < kk; ++c) {
      if (counts[c] == 0) continue;  // dropped: nobody's nearest centre
      KMeansTreeNode child;
      child.point_begin = begin + offset[c];
      child.point_end = begin + offset[c + 1];
      nodes.push_back(child);
      centroids.insert(centroids.end(),
                       centres.begin() + static_cast<size_t>(c) * d,
                       centres.begin() + static_cast<size_t>(c + 1) * d);
      depth.push_back(depth[node] + 1);
      todo.push_back(static_cast<int>(nodes.size()) - 1);
    }
  }

  dim_ = d;
  owned_nodes_ = std::move(nodes);
  owned_centroids_ = std::move(centroids);
  owned_points_.resize(static_cast<size_t>(num_points) * d);
  for (int r = 0; r < num_points; ++r) {
    std::copy_n(points + static_cast<size_t>(perm[r]) * d, d,
                owned_points_.data() + static_cast<size_t>(r) * d);
  }
  owned_permutation_ = std::move(perm);
  BindOwned();
  st.nodes = num_nodes();
  st.leaves = num_leaves();
  if (stats) *stats = st;
  return Status::Ok();
}

namespace {

// The checks FromArrays documents.
Status CheckTreeArrays(int dim, Span<KMeansTreeNode> nodes,
                       Span<float> centroids, Span<int> permutation,
                       Span<float> points) {
  auto bad = [](const std::string& what) {
    return Status::Corruption("k-means tree: " + what);
  };
  if (dim < 1) return bad("dim " + std::to_string(dim) + " < 1");
  if (nodes.empty()) return bad("no nodes");
  const int64_t num_nodes = static_cast<int64_t>(nodes.size());
  const int64_t n = static_cast<int64_t>(permutation.size());
  if (static_cast<int64_t>(centroids.size()) != num_nodes * dim) {
    return bad("centroid array has " + std::to_string(centroids.size()) +
               " floats, expected " + std::to_string(num_nodes * dim));
  }
  if (static_cast<int64_t>(points.size()) != n * dim) {
    return bad("point array has " + std::to_string(points.size()) +
               " floats, expected " + std::to_string(n * dim));
  }
  if (!AllFinite(centroids)) return bad("non-finite centroid");
  if (!AllFinite(points)) return bad("non-finite point");
  {
    std::vector<char> seen(n, 0);
    for (int64_t r = 0; r < n; ++r) {
      const int id = permutation[r];
      if (id < 0 || id >= n || seen[id]) {
        return bad("permutation is not a permutation (row " +
                   std::to_string(r) + ")");
      }
      seen[id] = 1;
    }
  }
  if (nodes[0].point_begin != 0 || nodes[0].point_end != n) {
    return bad("root does not cover every point");
  }
  std::vector<int> parents(num_nodes, 0);
  for (int64_t i = 0; i < num_nodes; ++i) {
    const KMeansTreeNode& node = nodes[i];
    // Spelled out only for an error: a load checks 10^3-10^5 nodes.
    const auto where = [i] { return "node " + std::to_string(i) + ": "; };
    if (node.point_begin < 0 || node.point_end > n ||
        node.point_begin > node.point_end) {
      return bad(where() + "bad point range");
    }
    if (node.num_children < 0) return bad(where() + "negative child count");
    if (node.num_children == 0) {
      if (node.point_begin == node.point_end && n > 0) {
        return bad(where() + "empty leaf");
      }
      continue;
    }
    const int64_t first = node.first_child;
    if (first <= i || first + node.num_children > num_nodes) {
      return bad(where() + "child link out of range");
    }
    int expect = node.point_begin;
    for (int64_t c = first; c < first + node.num_children; ++c) {
      ++parents[c];
      if (nodes[c].point_begin != expect || nodes[c].point_end <= expect) {
        return bad(where() + "children's point ranges do not tile it");
      }
      expect = nodes[c].point_end;
    }
    if (expect != node.point_end) {
      return bad(where() + "children's point ranges do not tile it");
    }
  }
  for (int64_t i = 1; i < num_nodes; ++i) {
    if (parents[i] != 1) {
      return bad("node " + std::to_string(i) + " has " +
                 std::to_string(parents[i]) + " parents");
    }
  }
  if (parents[0] != 0) return bad("root has a parent");
  return Status::Ok();
}

}  // namespace

Status KMeansTree::FromArrays(int dim, std::vector<KMeansTreeNode> nodes,
                              std::vector<float> centroids,
                              std::vector<int> permutation,
                              std::vector<float> points) {
  Clear();
  if (Status s = CheckTreeArrays(dim, nodes, centroids, permutation, points);
      !s.ok()) {
    return s;
  }
  dim_ = dim;
  owned_nodes_ = std::move(nodes);
  owned_centroids_ = std::move(centroids);
  owned_permutation_ = std::move(permutation);
  owned_points_ = std::move(points);
  BindOwned();
  return Status::Ok();
}

Status KMeansTree::FromArrays(int dim, Span<KMeansTreeNode> nodes,
                              Span<float> centroids, Span<int> permutation,
                              Span<float> points,
                              std::shared_ptr<const void> owner) {
  Clear();
  if (Status s = CheckTreeArrays(dim, nodes, centroids, permutation, points);
      !s.ok()) {
    return s;
  }
  dim_ = dim;
  nodes_ = nodes;
  centroids_ = centroids;
  permutation_ = permutation;
  points_ = points;
  borrowed_owner_ = std::move(owner);
  return Status::Ok();
}

void KMeansTree::CollectLeaves(const float* query, const LeafBudget& budget,
                               TreeSearchScratch* scratch,
                               TreeSearchStats* stats) const {
  scratch->leaves.clear();
  const int max_leaves = budget.max_leaves;
  if (nodes_.empty() || max_leaves < 1) return;
  // Squared distances throughout: the plain-distance ratio squared.
  const bool adaptive = budget.ratio > 0;
  const float ratio2 = budget.ratio * budget.ratio;
  float first_leaf = 0;
  // A min-heap on (centroid distance, node), as std::priority_queue with
  // std::greater keeps it, in storage that outlives the search.
  using Entry = std::pair<float, int>;
  std::vector<Entry>& heap = scratch->heap;
  const std::greater<Entry> later;
  auto push = [&](Entry e) {
    heap.push_back(e);
    std::push_heap(heap.begin(), heap.end(), later);
  };
  heap.clear();
  push(Entry(0.0f, 0));
  int64_t visited = 0, distances = 0;
  int found = 0;
  while (!heap.empty() && found < max_leaves) {
    if (adaptive && found >= budget.min_leaves &&
        heap.front().first > ratio2 * first_leaf) {
      break;  // the nearest unexplored branch is too far: unambiguous
    }
    std::pop_heap(heap.begin(), heap.end(), later);
    const Entry top = heap.back();  // read before pop_back invalidates it
    heap.pop_back();
    int node = top.second;
    float node_d = top.first;
    ++visited;
    while (!nodes_[node].is_leaf()) {
      const KMeansTreeNode& inner = nodes_[node];
      int best = -1;
      float best_d = 0;
      for (int c = inner.first_child;
           c < inner.first_child + inner.num_children; ++c) {
        const float dist = SquaredL2(
            query, centroids_.data() + static_cast<size_t>(c) * dim_, dim_);
        ++distances;
        if (best < 0 || dist < best_d) {
          if (best >= 0) push(Entry(best_d, best));
          best = c;
          best_d = dist;
        } else {
          push(Entry(dist, c));
        }
      }
      node = best;
      node_d = best_d;
      ++visited;
    }
    if (found == 0) first_leaf = node_d;
    scratch->leaves.push_back(node);
    ++found;
  }
  if (stats) {
    stats->nodes_visited += visited;
    stats->centroid_distances += distances;
    stats->leaves_visited += found;
  }
}

void KMeansTree::Search(const float* query, int max_leaves,
                        std::vector<int>* point_ids,
                        TreeSearchStats* stats) const {
  TreeSearchScratch scratch;
  Search(query, max_leaves, point_ids, stats, &scratch);
}

void KMeansTree::Search(const float* query, int max_leaves,
                        std::vector<int>* point_ids, TreeSearchStats* stats,
                        TreeSearchScratch* scratch) const {
  LeafBudget budget;
  budget.min_leaves = budget.max_leaves = max_leaves;
  Search(query, budget, point_ids, stats, scratch);
}

void KMeansTree::Search(const float* query, const LeafBudget& budget,
                        std::vector<int>* point_ids, TreeSearchStats* stats,
                        TreeSearchScratch* scratch) const {
  CollectLeaves(query, budget, scratch, stats);
  int64_t returned = 0;
  for (int leaf : scratch->leaves) {
    const KMeansTreeNode& node = nodes_[leaf];
    point_ids->insert(point_ids->end(), permutation_.begin() + node.point_begin,
                      permutation_.begin() + node.point_end);
    returned += node.point_end - node.point_begin;
  }
  if (stats) stats->points_returned += returned;
}

void KMeansTree::SearchKnn(const float* query, int k, int max_leaves,
                           std::vector<TreeNeighbor>* out,
                           TreeSearchStats* stats) const {
  out->clear();
  TreeSearchScratch scratch;
  LeafBudget budget;
  budget.min_leaves = budget.max_leaves = max_leaves;
  CollectLeaves(query, budget, &scratch, stats);
  for (int leaf : scratch.leaves) {
    const KMeansTreeNode& node = nodes_[leaf];
    for (int r = node.point_begin; r < node.point_end; ++r) {
      out->push_back(TreeNeighbor{
          permutation_[r],
          SquaredL2(query, points_.data() + static_cast<size_t>(r) * dim_,
                    dim_)});
    }
  }
  if (stats) {
    stats->points_returned += static_cast<int64_t>(out->size());
    stats->point_distances += static_cast<int64_t>(out->size());
  }
  auto closer = [](const TreeNeighbor& a, const TreeNeighbor& b) {
    return a.distance < b.distance || (a.distance == b.distance && a.id < b.id);
  };
  const size_t keep =
      std::min(out->size(), static_cast<size_t>(std::max(0, k)));
  std::partial_sort(out->begin(), out->begin() + keep, out->end(), closer);
  out->resize(keep);
}

}  // namespace kinematch
