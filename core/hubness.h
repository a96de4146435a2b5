// core/hubness.h: per-motion neighbourhood radii, so that motions that lie
// close to many others (hubs, dense classes of near-identical takes) do not
// take the first hits of queries that belong elsewhere.
//
// A motion's radius is the mean distance of its `k` nearest other database
// motions, found by searching the database with the whole motion as the
// query (its own file and that file's variants excluded, no hub correction).
// It is measured twice, in the two units a two-level search ranks by:
//   - frame radius: the search as configured, whose head (at least
//     refine_top hits, SearchOptions::HeadSize) is re-ranked by the frame
//     corridor (refine_top is raised to k when lower), so the k distances
//     are frame-level ones, the unit of exhaustive search and of the head;
//   - level-2 radius: the same search without the re-ranked head
//     (refine_top 0), whose distances are two-level (eq. 9) ones, the unit
//     in which candidates compete for the head.
// A motion with fewer than k others found averages those it has; one with
// none has radius 0 (no correction).
//
// A search then ranks a hit by HubScore(distance, hub_weight x radius)
// (Hit::score, SearchOptions::hub_weight): the distance less the motion's
// radius, after the cross-domain similarity local scaling of Conneau et al.
// (2018, "Word translation without parallel data"), 2 cos(x, y) - r(x) -
// r(y) with distances for similarities (the query's own radius is the same
// for all its hits and is left out), except that the correction takes off
// at most kMaxHubShare of the distance. Without that bound a motion whose
// neighbours all lie far away (a take unlike any other: a glitch, a lone
// style) scores below 0 against queries it is not close to, and takes their
// first hits (bandai2-content: one wave-left-hand take was the first hit of
// all seven raise-up-left-hand queries). The bound also keeps scores >= 0
// and a motion against itself at 0. The clip sketch route of the candidate
// stage ranks clips by HubScore of their sketch distance too, so that
// candidates are chosen by what they will be ranked by. docs/design.md
// ("Hubs") says why and what it measured.
//
// The radii describe the database they were computed in: a shard's radii
// are those within the shard, and adding motions invalidates them
// (Database::Add drops them). `kinematch build` computes them and the index
// file stores them.
//
// Thread safety: reads the database only; its threads each search with
// their own scratch.

#ifndef KINEMATCH_CORE_HUBNESS_H_
#define KINEMATCH_CORE_HUBNESS_H_

#include <algorithm>
#include <string>
#include <vector>

#include "core/search.h"
#include "core/status.h"

namespace kinematch {

class Database;

// The most of a distance the correction may take off.
constexpr float kMaxHubShare = 0.5f;

// A hit's score: max(distance - hub, (1 - kMaxHubShare) x distance), for a
// distance >= 0 and hub = hub_weight x radius >= 0. Increasing in the
// distance, 0 at 0.
inline float HubScore(float distance, float hub) {
  return distance - std::min(hub, kMaxHubShare * distance);
}
// The largest distance whose HubScore is <= bound (exactly: HubScore(d, hub)
// <= bound iff d <= HubDistanceBound(bound, hub)); a match may abandon
// past it. +inf for bound +inf.
inline float HubDistanceBound(float bound, float hub) {
  return std::min(bound + hub, bound / (1.0f - kMaxHubShare));
}

struct NeighbourRadiusOptions {
  int k = 5;        // neighbours averaged (>= 1)
  int threads = 1;  // searches in parallel (the result is the same)
  // The searches' options (hub_weight, top_k, exclusions and, for the
  // level-2 radius, refine_top are set here).
  SearchOptions search;

  bool IsValid(std::string* error) const;
};

// num_motions() x 2 floats (frame radius, level-2 radius), motion by
// motion, for Database::SetNeighbourRadii. REQUIRES: db.has_index() for
// two-level search. InvalidArgument for invalid options.
StatusOr<std::vector<float>> ComputeNeighbourRadii(
    const Database& db, const NeighbourRadiusOptions& o);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_HUBNESS_H_
