// core/kmeans_tree.h: the multilayer clustered index tree (paper section 5).
//
// N points of dimension d (segment descriptors) are clustered by k-means
// (k-means++ seeding from a fixed seed, then Lloyd iterations); every cluster
// with more than leaf_size points is clustered again, until each leaf holds
// at most leaf_size points. Each node of the tree is "a category of motion";
// deeper nodes are finer.
//
// Storage is flat, so the index file code can write and read it as arrays:
//   nodes        node 0 is the root; the children of a node are the
//                contiguous run [first_child, first_child + num_children),
//                always after their parent; a leaf has num_children == 0.
//                Every node covers the contiguous run [point_begin, point_end)
//                of the permuted order, and its children's runs tile it in
//                order.
//   centroids    num_nodes x d floats: the centre each node's points were
//                assigned to in the last Lloyd step (so a point descending by
//                nearest centroid reaches its own leaf).
//   permutation  N ints: permutation[r] is the original id of row r.
//   points       N x d floats, the points in permuted order (rows of a leaf
//                are contiguous, for exact re-ranking).
// Layout, stated once: row-major, x[i * d + k].
//
// A cluster whose points cannot be split (all equal) stays a leaf even when
// it has more than leaf_size points (counted in the build stats).
//
// Search is best-first over squared Euclidean centroid distances (as in
// FLANN's k-means tree): descend to the nearest child down to a leaf, keeping
// the other children in a priority queue, then restart from the closest
// unexplored node, until max_leaves leaves are collected. The adaptive form
// (LeafBudget) stops earlier where the query is unambiguous: past
// min_leaves it takes a further branch only while that branch's centroid
// distance is within `ratio` times the first leaf's, so a query unit near
// one tight cluster visits few leaves and one between many visits up to
// max_leaves.
//
// Thread safety: const methods may be called from many threads at once;
// Build and FromArrays need exclusive access.

#ifndef KINEMATCH_CORE_KMEANS_TREE_H_
#define KINEMATCH_CORE_KMEANS_TREE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/span.h"
#include "core/status.h"

namespace kinematch {

struct KMeansTreeOptions {
  // Clusters per split (k). At most this many children per node.
  int branching = 8;
  // A node with at most this many points is a leaf.
  int leaf_size = 32;
  // Lloyd iterations per split (stops earlier once assignments are stable).
  int iterations = 20;
  // Seed of the k-means++ seeding; the same seed gives the same tree.
  uint32_t seed = 1;

  bool IsValid(std::string* error) const;
};

struct KMeansTreeNode {
  int first_child = 0;   // index of the first child; unused for a leaf
  int num_children = 0;  // 0 for a leaf
  int point_begin = 0;   // rows [point_begin, point_end) of the permuted order
  int point_end = 0;
  bool is_leaf() const { return num_children == 0; }
};

struct KMeansTreeBuildStats {
  int nodes = 0;
  int leaves = 0;
  int depth = 0;                 // root alone = 0
  int splits = 0;                // k-means runs
  int64_t lloyd_iterations = 0;  // summed over all splits
  int oversized_leaves = 0;      // leaves above leaf_size that could not split
};

struct TreeSearchStats {
  int64_t nodes_visited = 0;       // nodes popped or descended through
  int64_t centroid_distances = 0;  // centroid distance evaluations
  int64_t leaves_visited = 0;
  int64_t points_returned = 0;
  int64_t point_distances = 0;  // exact distances (SearchKnn)
};

// What a search allocates, kept between searches of one thread (the
// best-first frontier and the leaves reached).
struct TreeSearchScratch {
  std::vector<std::pair<float, int>> heap;  // (centroid distance, node)
  std::vector<int> leaves;
};

// How many leaves a search visits: at least min_leaves (best-first), then
// further ones while the next branch's centroid distance (plain, not
// squared) is <= ratio x the first leaf's, up to max_leaves. ratio <= 0
// means no adaptive stop (exactly max_leaves leaves, as Search(query,
// max_leaves, ...)).
struct LeafBudget {
  int min_leaves = 1;
  int max_leaves = 16;
  float ratio = 0;
};

struct TreeNeighbor {
  int id = -1;         // original point id
  float distance = 0;  // squared Euclidean
};

class KMeansTree {
 public:
  KMeansTree() = default;
  KMeansTree(const KMeansTree&) = delete;
  KMeansTree& operator=(const KMeansTree&) = delete;
  KMeansTree(KMeansTree&&) = default;
  KMeansTree& operator=(KMeansTree&&) = default;

  // Builds the tree over `points` (num_points x dim, copied). Invalid options
  // or sizes give InvalidArgument and leave the tree empty. stats may be
  // nullptr. num_points == 0 gives a root leaf with no points.
  Status Build(const float* points, int num_points, int dim,
               const KMeansTreeOptions& options, KMeansTreeBuildStats* stats);

  // Replaces the tree with the given arrays (see the layout above) after
  // checking them: sizes, child links (each non-root node has exactly one
  // parent, children after their parent), runs that tile, a permutation of
  // [0, N), finite floats. Corruption on any inconsistency, and the tree is
  // left empty.
  Status FromArrays(int dim, std::vector<KMeansTreeNode> nodes,
                    std::vector<float> centroids, std::vector<int> permutation,
                    std::vector<float> points);
  // The same checks, but the tree borrows the arrays (a mapped index file's
  // bytes: no copy), which `owner` keeps alive for the tree's lifetime.
  Status FromArrays(int dim, Span<KMeansTreeNode> nodes, Span<float> centroids,
                    Span<int> permutation, Span<float> points,
                    std::shared_ptr<const void> owner);

  // Appends to *point_ids (original ids) the points of the max_leaves leaves
  // reached first by best-first search. stats (accumulated, may be nullptr).
  // REQUIRES: query has dim() floats; max_leaves >= 1.
  void Search(const float* query, int max_leaves, std::vector<int>* point_ids,
              TreeSearchStats* stats) const;
  // The same with the frontier in *scratch: allocates nothing once scratch
  // and *point_ids have grown to the search's size.
  void Search(const float* query, int max_leaves, std::vector<int>* point_ids,
              TreeSearchStats* stats, TreeSearchScratch* scratch) const;
  // The same with an adaptive budget; scratch->leaves holds the leaves
  // visited, in best-first order (a prefix of the fixed search's).
  // REQUIRES: 1 <= budget.min_leaves <= budget.max_leaves.
  void Search(const float* query, const LeafBudget& budget,
              std::vector<int>* point_ids, TreeSearchStats* stats,
              TreeSearchScratch* scratch) const;

  // The k nearest of those candidate points by exact squared distance,
  // ascending (ties by id), into *out.
  void SearchKnn(const float* query, int k, int max_leaves,
                 std::vector<TreeNeighbor>* out, TreeSearchStats* stats) const;

  bool empty() const { return nodes_.empty(); }
  int dim() const { return dim_; }
  int num_points() const { return static_cast<int>(permutation_.size()); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }
  int num_leaves() const;

  // The flat arrays, read-only (for serialisation).
  Span<KMeansTreeNode> nodes() const { return nodes_; }
  Span<float> centroids() const { return centroids_; }
  Span<int> permutation() const { return permutation_; }
  Span<float> points() const { return points_; }

 private:
  // Appends the leaf node indices in best-first order.
  void CollectLeaves(const float* query, const LeafBudget& budget,
                     TreeSearchScratch* scratch, TreeSearchStats* stats) const;
  void Clear();
  // Points the spans at the owned vectors.
  void BindOwned();

  int dim_ = 0;
  // The arrays: the owned vectors (Build, FromArrays of vectors) or memory
  // that borrowed_owner_ keeps alive. A move keeps the vectors' buffers, so
  // the spans stay valid.
  Span<KMeansTreeNode> nodes_;
  Span<float> centroids_;
  Span<int> permutation_;
  Span<float> points_;
  std::vector<KMeansTreeNode> owned_nodes_;
  std::vector<float> owned_centroids_;
  std::vector<int> owned_permutation_;
  std::vector<float> owned_points_;
  std::shared_ptr<const void> borrowed_owner_;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_KMEANS_TREE_H_
