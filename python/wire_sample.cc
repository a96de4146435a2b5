// python/wire_sample.cc: the C++ side of the Python module's wire tests
// (tests/python/test_kinematch.py), through the library's own codec
// (adapters/wire/wire_codec.h), not the module's:
//   kinematch_wire_sample encode DIR   writes DIR/match_set.bin,
//       DIR/session_status.bin and DIR/frame.bin, and prints one JSON
//       object with the values encoded in each;
//   kinematch_wire_sample decode FILE  decodes the Frame in FILE and prints
//       it as JSON (session, seq, capture_time_us, fps, positions, joints,
//       parents), or "error: ..." on stderr and exit 1.
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "tools/cli/json.h"

namespace kinematch {
namespace {

bool WriteFile(const std::string& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return static_cast<bool>(out);
}

int Encode(const std::string& dir) {
  using tools::Json;
  WireEncoder encoder;
  MatchSetData set;
  set.session = "actor-1";
  set.seq = 521;
  set.capture_time_us = 1234567890123ull;
  set.window_first_seq = 81;
  set.window_frames = 441;
  set.reason = wire::MatchReason::IntervalClosed;
  set.matches.push_back({"hdm05/train/7/HDM_bd_lieDownFloor_001_120.amc", 236,
                         676, 0.184f, 0.52f, "lieDownFloor", 120.0f});
  set.matches.push_back({"bandai-namco/dataset-1_dance-short_normal_001.bvh",
                         1656, 1668, 0.3691f, -1.0f, "dance-short", 30.0f});
  if (!WriteFile(dir + "/match_set.bin", encoder.EncodeMatchSet(set))) {
    return 1;
  }
  const SessionStatusData status{"actor-1",
                                 wire::SessionState::Dropped,
                                 /*reason=*/"bad_positions",
                                 /*detail=*/"positions[3][1] is not finite",
                                 /*seq=*/17,
                                 /*frames_accepted=*/16,
                                 /*frames_dropped=*/1,
                                 /*suppressed=*/2};
  if (!WriteFile(dir + "/session_status.bin",
                 encoder.EncodeSessionStatus(status))) {
    return 1;
  }
  Skeleton skeleton;
  skeleton.names = {"root", "spine", "head"};
  skeleton.parents = {-1, 0, 1};
  const std::vector<float> positions = {0, 1, 0, 0, 1.25f, 0, 0, 1.5f, 0.125f};
  const FrameData frame{"actor-1",
                        /*seq=*/3,
                        /*capture_time_us=*/99,
                        /*fps=*/120,
                        &skeleton,
                        positions.data(),
                        positions.size()};
  if (!WriteFile(dir + "/frame.bin", encoder.EncodeFrame(frame))) return 1;

  Json matches = Json::array();
  for (const MatchData& m : set.matches) {
    matches.push_back({{"motion", m.motion},
                       {"label", m.label},
                       {"start", m.start_frame},
                       {"end", m.end_frame},
                       {"distance", m.distance},
                       {"confidence", m.confidence},
                       {"fps", m.fps}});
  }
  const Json out = {{"match_set",
                     {{"session", set.session},
                      {"seq", set.seq},
                      {"capture_time_us", set.capture_time_us},
                      {"window_first_seq", set.window_first_seq},
                      {"window_frames", set.window_frames},
                      {"reason", "interval_closed"},
                      {"matches", matches}}},
                    {"session_status",
                     {{"session", status.session},
                      {"state", SessionStateName(status.state)},
                      {"reason", status.reason},
                      {"detail", status.detail},
                      {"seq", status.seq},
                      {"frames_accepted", status.frames_accepted},
                      {"frames_dropped", status.frames_dropped},
                      {"suppressed", status.suppressed}}},
                    {"frame",
                     {{"session", std::string(frame.session)},
                      {"seq", frame.seq},
                      {"capture_time_us", frame.capture_time_us},
                      {"fps", frame.fps},
                      {"positions", positions},
                      {"joints", skeleton.names},
                      {"parents", skeleton.parents}}}};
  std::printf("%s\n", out.dump().c_str());
  return 0;
}

int Decode(const std::string& path) {
  using tools::Json;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "error: cannot read %s\n", path.c_str());
    return 1;
  }
  const std::string bytes((std::istreambuf_iterator<char>(in)),
                          std::istreambuf_iterator<char>());
  FrameView f;
  if (Status s = DecodeFrame(bytes.data(), bytes.size(), &f); !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return 1;
  }
  Json out = {{"session", std::string(f.session)},
              {"seq", f.seq},
              {"capture_time_us", f.capture_time_us},
              {"fps", f.fps},
              {"positions",
               std::vector<float>(f.positions, f.positions + f.num_positions)},
              {"joints", nullptr},
              {"parents", nullptr}};
  if (f.skeleton != nullptr) {
    Skeleton s;
    if (Status st = SkeletonFromWire(*f.skeleton, &s); !st.ok()) {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return 1;
    }
    out["joints"] = s.names;
    out["parents"] = s.parents;
  }
  std::printf("%s\n", out.dump().c_str());
  return 0;
}

}  // namespace
}  // namespace kinematch

int main(int argc, char** argv) {
  const std::string mode = argc == 3 ? argv[1] : "";
  if (mode == "encode") return kinematch::Encode(argv[2]);
  if (mode == "decode") return kinematch::Decode(argv[2]);
  std::fprintf(stderr,
               "usage: kinematch_wire_sample encode DIR | decode FILE\n");
  return 2;
}
