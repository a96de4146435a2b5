// core/hubness.cc: see hubness.h.

#include "core/hubness.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <string>
#include <thread>

#include "core/database.h"
#include "core/variants.h"

namespace kinematch {

bool NeighbourRadiusOptions::IsValid(std::string* error) const {
  if (k < 1) {
    *error = "neighbour radius k must be >= 1";
    return false;
  }
  if (threads < 1) {
    *error = "threads must be >= 1";
    return false;
  }
  return search.IsValid(error);
}

StatusOr<std::vector<float>> ComputeNeighbourRadii(
    const Database& db, const NeighbourRadiusOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) return Status::InvalidArgument(error);
  const int n = db.num_motions();
  std::vector<float> radii(static_cast<size_t>(n) * 2, 0.0f);
  // Frame radius: the head re-ranks (at least) the k kept hits by frames.
  SearchOptions frames = o.search;
  frames.top_k = o.k;
  frames.hub_weight = 0;  // the radii measure the plain distances
  frames.min_confidence = 0;
  frames.exclude_label.clear();
  frames.refine_top = std::max(frames.refine_top, o.k);
  // Level-2 radius: the same candidates ranked by two-level matching alone.
  SearchOptions level2 = frames;
  level2.refine_top = 0;
  // A motion's neighbours are those of other files: its own file and that
  // file's variants (core/variants.h) are skipped, by id.
  std::map<std::string, std::vector<int>> ids_of_file;
  for (int id = 0; id < n; ++id) {
    std::string file = VariantBase(db.info(id).name);
    if (!file.empty()) ids_of_file[std::move(file)].push_back(id);
  }
  const std::vector<int> no_ids;
  std::atomic<int> next{0};
  auto worker = [&] {
    SearchScratch scratch;
    std::vector<Hit> hits;
    auto mean = [&hits] {
      double sum = 0;
      int count = 0;
      for (const Hit& h : hits) {
        if (!std::isfinite(h.distance)) continue;
        sum += h.distance;
        ++count;
      }
      return count > 0 ? static_cast<float>(sum / count) : 0.0f;
    };
    SearchOptions f = frames, l2 = level2;
    for (int id = next.fetch_add(1); id < n; id = next.fetch_add(1)) {
      const MotionView m = db.motion(id);
      if (m.num_frames == 0) continue;
      const auto own = ids_of_file.find(VariantBase(db.info(id).name));
      f.exclude_motions = l2.exclude_motions =
          own != ids_of_file.end() ? own->second : no_ids;
      db.Search(m, f, &scratch, nullptr, &hits);
      radii[2 * static_cast<size_t>(id)] = mean();
      // Exhaustive search has one unit: its radius serves both.
      if (o.search.method == SearchMethod::kExhaustive) {
        radii[2 * static_cast<size_t>(id) + 1] = radii[2 * id];
        continue;
      }
      db.Search(m, l2, &scratch, nullptr, &hits);
      radii[2 * static_cast<size_t>(id) + 1] = mean();
    }
  };
  const int threads = std::max(1, std::min(o.threads, n));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  return radii;
}

}  // namespace kinematch
