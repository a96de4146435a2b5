// kinematch_consumer: the smallest program built against an installed
// kinematch (find_package(kinematch), target kinematch::adapters).
//
//   kinematch_consumer build OUT.kmi FILE...  analyse motion files, write an
//                                             index (like `kinematch build`)
//   kinematch_consumer query INDEX QUERY      load an index, rank its motions
//                                             against QUERY, one JSON object
//                                             per hit (the fields of
//                                             `kinematch query --json`)
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "adapters/index_file.h"
#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/version.h"
#include "core/database.h"
#include "core/hubness.h"

namespace km = kinematch;

namespace {

// A motion file on the canonical body, or an error message.
bool LoadBody(const std::string& path, km::BodyMotion* body) {
  km::StatusOr<km::Motion> motion = km::LoadMotionFile(path);
  if (!motion.ok()) {
    std::fprintf(stderr, "error: %s\n", motion.status().ToString().c_str());
    return false;
  }
  km::StatusOr<std::vector<int>> map = km::MapToBody(motion->skeleton);
  if (!map.ok()) {
    std::fprintf(stderr, "error: %s: %s\n", path.c_str(),
                 map.status().ToString().c_str());
    return false;
  }
  *body = km::ExtractBody(*motion, *map);
  return true;
}

int Build(const std::string& out, const std::vector<std::string>& files) {
  km::Database db{km::DatabaseOptions{}};
  for (const std::string& path : files) {
    km::BodyMotion body;
    if (!LoadBody(path, &body)) return 1;
    km::MotionInfo info;
    info.name = path;
    info.source_fps = body.fps;
    info.source_frames = body.num_frames;
    db.Add(info, km::AnalyzeMotion(body, db.options()));
  }
  km::Status s = db.BuildIndex();
  if (s.ok()) {  // the hub correction's radii, as `kinematch build` has them
    km::StatusOr<std::vector<float>> radii =
        km::ComputeNeighbourRadii(db, km::NeighbourRadiusOptions{});
    s = radii.ok() ? db.SetNeighbourRadii(std::move(*radii)) : radii.status();
  }
  if (s.ok()) s = km::SaveIndex(db, out);
  if (!s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return 1;
  }
  std::fprintf(stderr, "kinematch %s: indexed %d motions -> %s\n",
               km::KinematchVersion(), db.num_motions(), out.c_str());
  return 0;
}

// A distance as `kinematch query --json` writes it (tools/cli/json.h): rounded
// to 6 significant digits, an integer when whole, null when not finite.
nlohmann::ordered_json Distance(double v) {
  if (!std::isfinite(v)) return nullptr;
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  const double r = std::strtod(buf, nullptr);
  if (r == std::floor(r) && std::fabs(r) < 9007199254740992.0) {
    return static_cast<int64_t>(r);
  }
  return r;
}

int Query(const std::string& index, const std::string& query) {
  km::StatusOr<std::unique_ptr<km::Database>> db = km::LoadIndex(index);
  if (!db.ok()) {
    std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
    return 1;
  }
  km::BodyMotion body;
  if (!LoadBody(query, &body)) return 1;
  const km::AnalyzedMotion q = km::AnalyzeMotion(body, (*db)->options());
  const std::vector<km::Hit> hits =
      (*db)->Search(q, km::SearchOptions{}, nullptr);
  for (size_t r = 0; r < hits.size(); ++r) {
    const km::Hit& h = hits[r];
    const nlohmann::ordered_json line = {{"rank", r + 1},
                                         {"motion", (*db)->info(h.motion).name},
                                         {"start", h.start_frame},
                                         {"end", h.end_frame},
                                         {"distance", Distance(h.distance)}};
    std::printf("%s\n",
                line.dump(-1, ' ', false,
                          nlohmann::ordered_json::error_handler_t::replace)
                    .c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string cmd = argc > 1 ? argv[1] : "";
  if (cmd == "build" && argc >= 4) {
    return Build(argv[2], std::vector<std::string>(argv + 3, argv + argc));
  }
  if (cmd == "query" && argc == 4) return Query(argv[2], argv[3]);
  std::fprintf(stderr,
               "usage: kinematch_consumer build OUT.kmi FILE...\n"
               "       kinematch_consumer query INDEX QUERY\n");
  return 2;
}
