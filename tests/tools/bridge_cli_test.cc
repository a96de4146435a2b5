// tests/tools/bridge_cli_test.cc: the vendor bridges end to end as
// processes. A real BVH and a real AMC file go `replay --as SCHEME` ->
// `bridge` -> `serve` -> `watch --json` and, at the same time into the same
// serve, `replay FILE` straight; both sessions must give the same MatchSets:
// the same seqs, reasons, windows, motions and frames, distances within
// 1e-4. serve runs with --rate 0 (MatchSets only when a kinetic interval
// closes, and the final one at drain) and --interval-spread 0 (two
// sessions' phases would put their interval MatchSets on different frames),
// so which MatchSets exist depends on the frames alone. The bridge gets --fps
// with the file's exact rate: VMC carries no rate, and a rate that differs in
// the 7th digit moves the frames at which intervals close (see
// docs/sources/vmc.md). Also: bad bridge / replay --as flags are usage errors
// naming the problem.
//
// To add a scheme (natnet, mvn), add it to kSchemes (its session is
// "bridged.<replay --session>", unless BridgedSession says otherwise).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "adapters/motion_io.h"
#include "tests/test_data.h"
#include "tests/tools/kinematch_process.h"

extern char** environ;

namespace kinematch {
namespace {

using ::kinematch::testing::DataDir;
using ::kinematch::testing::DataPath;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::Process;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;

const char* const kSchemes[] = {"vmc", "rokoko", "natnet", "mvn"};
const char* const kFiles[] = {
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_bow_normal_001.bvh",
    "hdm05/train/10/HDM_dg_squat1Reps_025_120.amc",
};

// The session the bridge gives `replay --as SCHEME --session take` with
// `bridge --session bridged`: VMC's performer is unnamed.
std::string BridgedSession(const std::string& scheme) {
  return scheme == "vmc" ? "bridged" : "bridged.take";
}

struct Hit {
  std::string motion;
  int64_t start = 0, end = 0;
  double distance = 0;
};
struct Set {
  std::string reason;
  int64_t window_first_seq = 0, window_frames = 0;
  std::vector<Hit> hits;
};

const std::string& DevIndex() {
  static const std::string index = [] {
    const std::string dir = TempDir() + "/bridge_index";
    std::filesystem::create_directories(dir);
    const std::string path = dir + "/dev.kmi";
    const RunResult b = Kinematch({"build", "--quiet", "--out", path, "--root",
                                   DataDir(), DataPath("splits/dev.csv")});
    EXPECT_EQ(b.code, 0) << Describe(b);
    return path;
  }();
  return index;
}

class BridgeEndToEnd
    : public ::testing::TestWithParam<std::tuple<const char*, const char*>> {};

using Sets = std::map<std::string, std::map<int64_t, Set>>;  // session, seq

// One run: serve, watch, bridge, and the two replays at once. Returns what
// watch printed, by session and seq.
Sets RunOnce(const std::string& scheme, const std::string& file,
             const Motion& m, const std::string& dir) {
  std::filesystem::create_directories(dir);
  char fps[64];
  std::snprintf(fps, sizeof(fps), "%.17g", m.fps);
  Process serve({"serve", "--index", DevIndex(), "--frames",
                 "tcp://127.0.0.1:*", "--matches", "tcp://127.0.0.1:*",
                 "--rate", "0", "--interval-spread", "0", "--stats-every", "0"},
                dir + "/serve.log");
  const std::string ep = "(tcp://127\\.0\\.0\\.1:[0-9]+)";
  const std::string frames = serve.WaitForLog("serving: frames on " + ep);
  const std::string matches = serve.WaitForLog("matches on " + ep);
  EXPECT_FALSE(frames.empty() || matches.empty()) << serve.log();
  if (frames.empty() || matches.empty()) return {};
  Process watch({"watch", "--from", matches, "--json"}, dir + "/watch.log",
                dir + "/watch.jsonl");
  Process bridge({"bridge", "--from", scheme + "://127.0.0.1:0", "--to", frames,
                  "--session", "bridged", "--fps", fps},
                 dir + "/bridge.log");
  const std::string port =
      bridge.WaitForLog("bridge: " + scheme + "://127\\.0\\.0\\.1:([0-9]+) ->");
  EXPECT_FALSE(port.empty()) << bridge.log();
  if (port.empty()) return {};
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // joiners
  Process direct(
      {"replay", file, "--to", frames, "--session", "direct", "--rate", "1"},
      dir + "/direct.log");
  Process vendor(
      {"replay", file, "--as", scheme, "--to", "udp://127.0.0.1:" + port,
       "--session", "take", "--rate", "1"},
      dir + "/vendor.log");
  EXPECT_EQ(direct.Wait(120), 0) << direct.log();
  EXPECT_EQ(vendor.Wait(120), 0) << vendor.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  serve.Signal(SIGINT);  // drains: the final MatchSets
  EXPECT_EQ(serve.Wait(30), 0) << serve.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  watch.Signal(SIGINT);
  watch.Wait(10);
  bridge.Signal(SIGINT);
  EXPECT_EQ(bridge.Wait(10), 0) << bridge.log();
  EXPECT_NE(bridge.log().find(std::to_string(m.num_frames) + " sent"),
            std::string::npos)
      << bridge.log();
  // Nothing dropped, but for the subject going quiet after its last frame:
  // the bridge is stopped after serve's drain, which on a loaded machine
  // can outlast the bridge's 2 s subject timeout.
  EXPECT_TRUE(bridge.log().find(" 0 dropped") != std::string::npos ||
              bridge.log().find(" 1 dropped (subject_lost=1)") !=
                  std::string::npos)
      << bridge.log();
  Sets sets;
  std::istringstream in(ReadAll(dir + "/watch.jsonl"));
  for (std::string line; std::getline(in, line);) {
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << line;
    if (j.is_discarded() || j.value("type", "") == "event" ||
        j.value("type", "") == "status") {
      continue;
    }
    Set s;
    s.reason = j["reason"];
    s.window_first_seq = j["window_first_seq"];
    s.window_frames = j["window_frames"];
    for (const auto& h : j["matches"]) {
      s.hits.push_back({h["motion"], h["start"], h["end"], h["distance"]});
    }
    sets[j["session"]][j["seq"].get<int64_t>()] = s;
  }
  return sets;
}

// The seqs, windows, motions and frames of two sessions' MatchSets agree.
bool SameShape(const std::map<int64_t, Set>& a,
               const std::map<int64_t, Set>& b) {
  if (a.size() != b.size()) return false;
  for (const auto& [seq, x] : a) {
    auto it = b.find(seq);
    if (it == b.end()) return false;
    const Set& y = it->second;
    if (x.reason != y.reason || x.window_first_seq != y.window_first_seq ||
        x.window_frames != y.window_frames || x.hits.size() != y.hits.size()) {
      return false;
    }
    for (size_t r = 0; r < x.hits.size(); ++r) {
      if (x.hits[r].motion != y.hits[r].motion ||
          x.hits[r].start != y.hits[r].start ||
          x.hits[r].end != y.hits[r].end) {
        return false;
      }
    }
  }
  return true;
}

// serve analyses a session's frames in batches when its worker falls behind
// (a loaded machine), and a batch moves the MatchSet of an interval that
// closed inside it to the batch's last frame, in either session (the
// straight replay too). So a run where the two sessions' MatchSets fall on
// different seqs is tried again, at most kAttempts times. If every run was
// disturbed, the last one is still checked where batching cannot reach:
// every seq both sessions have must carry the same MatchSet, they must share
// at least half their seqs, and the final MatchSet (the drain's, over the
// whole take) must be the same. The run count and the mode are printed.
constexpr int kAttempts = 4;

void ExpectSameSet(const Set& g, const Set& w, int64_t seq, double* worst) {
  EXPECT_EQ(g.reason, w.reason) << seq;
  EXPECT_EQ(g.window_first_seq, w.window_first_seq) << seq;
  EXPECT_EQ(g.window_frames, w.window_frames) << seq;
  ASSERT_EQ(g.hits.size(), w.hits.size()) << seq;
  for (size_t r = 0; r < w.hits.size(); ++r) {
    EXPECT_EQ(g.hits[r].motion, w.hits[r].motion) << seq << " rank " << r;
    EXPECT_EQ(g.hits[r].start, w.hits[r].start) << seq << " rank " << r;
    EXPECT_EQ(g.hits[r].end, w.hits[r].end) << seq << " rank " << r;
    EXPECT_NEAR(g.hits[r].distance, w.hits[r].distance, 1e-4)
        << seq << " rank " << r;
    *worst =
        std::max(*worst, std::fabs(g.hits[r].distance - w.hits[r].distance));
  }
}

TEST_P(BridgeEndToEnd, SameMatchSetsAsReplayingTheFile) {
  const std::string scheme = std::get<0>(GetParam());
  const std::string file = DataPath(std::get<1>(GetParam()));
  StatusOr<Motion> m = LoadMotionFile(file);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  const std::string bridged = BridgedSession(scheme);
  Sets sets;
  int attempt = 0;
  bool same = false;
  while (attempt < kAttempts && !same) {
    ++attempt;
    sets = RunOnce(scheme, file, *m,
                   TempDir() + "/bridge_e2e_" + scheme + "_" +
                       std::filesystem::path(file).stem().string() + "_" +
                       std::to_string(attempt));
    same = SameShape(sets["direct"], sets[bridged]);
  }
  const auto& want = sets["direct"];
  const auto& got = sets[bridged];
  ASSERT_GE(want.size(), 2u);
  ASSERT_GE(got.size(), 2u);
  double worst = 0;
  size_t common = 0;
  for (const auto& [seq, w] : want) {
    auto it = got.find(seq);
    if (same) {
      ASSERT_NE(it, got.end()) << "no MatchSet at seq " << seq;
    }
    if (it == got.end()) continue;
    ++common;
    ExpectSameSet(it->second, w, seq, &worst);
  }
  EXPECT_GE(2 * common, want.size());
  // The drain's MatchSet, over the newest frame, whatever batching did.
  EXPECT_EQ(want.rbegin()->first, m->num_frames);
  EXPECT_EQ(got.rbegin()->first, m->num_frames);
  ExpectSameSet(got.rbegin()->second, want.rbegin()->second,
                want.rbegin()->first, &worst);
  std::printf(
      "[ measured ] %s %s: %s: %zu of %zu MatchSets on the same seqs equal "
      "(run %d), max |distance difference| %.3g\n",
      scheme.c_str(), std::get<1>(GetParam()),
      same ? "all seqs" : "batched by a loaded serve", common, want.size(),
      attempt, worst);
}

INSTANTIATE_TEST_SUITE_P(
    Schemes, BridgeEndToEnd,
    ::testing::Combine(::testing::ValuesIn(kSchemes),
                       ::testing::ValuesIn(kFiles)),
    [](const auto& info) {
      std::string name = std::string(std::get<0>(info.param)) + "_" +
                         (std::string(std::get<1>(info.param)).find(".amc") !=
                                  std::string::npos
                              ? "amc"
                              : "bvh");
      return name;
    });

TEST(BridgeCli, BadFlagsAreUsageErrorsNamingTheProblem) {
  const std::pair<std::vector<std::string>, const char*> bad[] = {
      {{"bridge", "--to", "tcp://127.0.0.1:5555"}, "--from is required"},
      {{"bridge", "--from", "vmc://0.0.0.0:39539"}, "--to is required"},
      {{"bridge", "--from", "foo://h:1", "--to", "tcp://127.0.0.1:1"},
       "unknown source 'foo://' (known: vmc, rokoko"},
      {{"bridge", "--from", "127.0.0.1:39539", "--to", "tcp://127.0.0.1:1"},
       "is not SCHEME://HOST:PORT"},
      {{"bridge", "--from", "vmc://:1", "--to", "tcp://127.0.0.1:1"},
       "no host"},
      {{"bridge", "--from", "vmc://h:99999", "--to", "tcp://127.0.0.1:1"},
       "1-65535"},
      {{"bridge", "--from", "vmc://h:1", "--to", "tcp://127.0.0.1:1", "--fps",
        "5000"},
       "fps must be 0"},
      {{"replay", "f.bvh", "--as", "foo", "--to", "udp://127.0.0.1:1"},
       "--as foo: unknown (known: vmc, rokoko"},
      {{"replay", "f.bvh", "--as", "vmc", "--to", "tcp://127.0.0.1:1"},
       "with --as, --to is udp://HOST:PORT"},
  };
  for (const auto& [args, why] : bad) {
    const RunResult r = Kinematch(args);
    EXPECT_EQ(r.code, 2) << args[1] << Describe(r);
    EXPECT_NE(r.err.find(why), std::string::npos) << why << Describe(r);
  }
  // A host that does not resolve is found at start.
  const RunResult r =
      Kinematch({"bridge", "--from", "vmc://no-such-host.invalid:1", "--to",
                 "tcp://127.0.0.1:1"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_NE(r.err.find("cannot resolve host no-such-host.invalid"),
            std::string::npos)
      << Describe(r);
}

}  // namespace
}  // namespace kinematch
