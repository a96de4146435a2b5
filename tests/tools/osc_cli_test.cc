// tests/tools/osc_cli_test.cc: `kinematch serve --osc-out` as processes.
// Real files replayed into a serve built on the dev split reach a UDP socket
// in this test as OSC, read raw and decoded with tests/osc_spec_decoder.h
// (written from the OSC 1.0 specification, not liblo, which sends them);
// every MatchSet and SessionStatus must say what `kinematch watch --json`
// printed for the same run: same sessions, seqs, windows, motions, frames,
// labels and confidences, rank by rank. Bad --osc-out values are usage
// errors naming the problem.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "tests/osc_spec_decoder.h"
#include "tests/test_data.h"
#include "tests/tools/kinematch_process.h"

extern char** environ;

namespace kinematch {
namespace {

using ::kinematch::testing::DataDir;
using ::kinematch::testing::DataPath;
using ::kinematch::testing::DecodeOscPacket;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::KinematchBinary;
using ::kinematch::testing::OscMessage;
using ::kinematch::testing::OscPacket;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;
using ::kinematch::testing::UdpReceiver;

using ::kinematch::testing::Process;

TEST(OscCli, BadOscUrlsAreUsageErrorsNamingTheProblem) {
  const std::vector<std::string> base = {"serve",
                                         "--index",
                                         "i.kmi",
                                         "--frames",
                                         "tcp://127.0.0.1:*",
                                         "--matches",
                                         "tcp://127.0.0.1:*",
                                         "--osc-out"};
  const std::pair<const char*, const char*> bad[] = {
      {"tcp://127.0.0.1:9000",
       "--osc-out tcp://127.0.0.1:9000: OSC goes over udp:// only"},
      {"127.0.0.1:9000", "did you mean udp://127.0.0.1:9000?"},
      {"udp://:9000", "--osc-out udp://:9000: no host"},
      {"udp://127.0.0.1", "--osc-out udp://127.0.0.1: no port"},
      {"udp://127.0.0.1:70000", "the port must be a number in 1-65535"},
      {"udp://127.0.0.1:9000,udp://x", "--osc-out udp://x: no port"},
  };
  for (const auto& [url, why] : bad) {
    std::vector<std::string> args = base;
    args.push_back(url);
    const RunResult r = Kinematch(args);
    EXPECT_EQ(r.code, 2) << url << Describe(r);
    EXPECT_NE(r.err.find(why), std::string::npos) << url << Describe(r);
  }
  std::vector<std::string> args = base;
  args.push_back("udp://127.0.0.1:9000");
  args.push_back("--matches-connect");
  RunResult r = Kinematch(args);
  EXPECT_EQ(r.code, 2) << Describe(r);
  EXPECT_NE(r.err.find("not go with --matches-connect"), std::string::npos)
      << Describe(r);
  // A host that does not resolve is found at start, before any frame.
  const std::string dir = TempDir() + "/osc_bad";
  std::filesystem::create_directories(dir);
  const std::string index = dir + "/one.kmi";
  r = Kinematch(
      {"build", "--quiet", "--out", index,
       DataPath("hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc")});
  ASSERT_EQ(r.code, 0) << Describe(r);
  r = Kinematch({"serve", "--index", index, "--frames", "tcp://127.0.0.1:*",
                 "--matches", "tcp://127.0.0.1:*", "--osc-out",
                 "udp://no-such-host.invalid:9000"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_NE((r.out + r.err).find("cannot resolve host no-such-host.invalid"),
            std::string::npos)
      << Describe(r);
}

struct Hit {
  std::string motion, label;
  int64_t start = 0, end = 0;
  double distance = 0, confidence = -1;  // -1: unknown
};
struct Set {
  int64_t window_first_seq = 0, window_frames = 0;
  std::string reason;
  std::vector<Hit> hits;
};
using Key = std::pair<std::string, int64_t>;  // session, seq
// session, state, reason, detail, seq
using StatusLine =
    std::tuple<std::string, std::string, std::string, std::string, int64_t>;

TEST(OscCli, OscOutCarriesTheSameTopMatchesAsWatch) {
  const std::string dir = TempDir() + "/osc_e2e";
  std::filesystem::create_directories(dir);
  const std::string index = dir + "/dev.kmi";
  RunResult b = Kinematch({"build", "--quiet", "--out", index, "--root",
                           DataDir(), DataPath("splits/dev.csv")});
  ASSERT_EQ(b.code, 0) << Describe(b);

  UdpReceiver rx;
  ASSERT_GT(rx.port(), 0);
  const std::string osc = "udp://127.0.0.1:" + std::to_string(rx.port());
  Process serve(
      {"serve", "--index", index, "--frames", "tcp://127.0.0.1:*", "--matches",
       "tcp://127.0.0.1:*", "--osc-out", osc, "--stats-every", "0"},
      dir + "/serve.log");
  const std::string ep = "(tcp://127\\.0\\.0\\.1:[0-9]+)";
  const std::string frames = serve.WaitForLog("serving: frames on " + ep);
  const std::string matches = serve.WaitForLog("matches on " + ep);
  ASSERT_FALSE(frames.empty() || matches.empty()) << serve.log();
  ASSERT_FALSE(serve.WaitForLog("osc out: udp://127\\.0\\.0\\.1").empty())
      << serve.log();
  Process watch({"watch", "--from", matches, "--json"}, dir + "/watch.log",
                dir + "/watch.jsonl");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // joiners

  // Two actors the dev index does not hold (HDM05's dg), at once.
  const std::pair<const char*, const char*> takes[] = {
      {"lie", "hdm05/train/7/HDM_dg_lieDownFloor_011_120.amc"},
      {"squat", "hdm05/train/10/HDM_dg_squat1Reps_025_120.amc"}};
  std::vector<std::unique_ptr<Process>> replays;
  for (const auto& [session, path] : takes) {
    replays.push_back(std::make_unique<Process>(
        std::vector<std::string>{"replay", DataPath(path), "--to", frames,
                                 "--session", session, "--rate", "2"},
        dir + "/replay_" + session + ".log"));
  }
  for (auto& r : replays) ASSERT_EQ(r->Wait(120), 0) << r->log();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  serve.Signal(SIGINT);  // drains: last MatchSets go to watch and OSC
  ASSERT_EQ(serve.Wait(30), 0) << serve.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  watch.Signal(SIGINT);
  watch.Wait(10);

  // What watch printed.
  std::map<Key, Set> want;
  std::vector<StatusLine> want_status;
  {
    std::istringstream in(ReadAll(dir + "/watch.jsonl"));
    for (std::string line; std::getline(in, line);) {
      const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
      ASSERT_FALSE(j.is_discarded()) << line;
      // Recognition events (v1.4) are checked by the relay's unit test.
      if (j.value("type", "") == "event") continue;
      if (j.value("type", "") == "status") {
        want_status.emplace_back(j["session"], j["state"], j["reason"],
                                 j["detail"], j["seq"].get<int64_t>());
        continue;
      }
      Set s;
      s.window_first_seq = j["window_first_seq"];
      s.window_frames = j["window_frames"];
      s.reason = j["reason"];
      for (const auto& m : j["matches"]) {
        Hit h;
        h.motion = m["motion"];
        h.label = m["label"];
        h.start = m["start"];
        h.end = m["end"];
        h.distance = m["distance"];
        h.confidence =
            m["confidence"].is_null() ? -1.0 : m["confidence"].get<double>();
        s.hits.push_back(h);
      }
      want[{j["session"], j["seq"].get<int64_t>()}] = s;
    }
  }
  // What came over OSC.
  std::map<Key, Set> got;
  std::vector<StatusLine> got_status;
  std::string datagram;
  int packets = 0, events = 0;
  while (rx.Receive(&datagram, 1000)) {
    ++packets;
    OscPacket p;
    std::string error;
    ASSERT_TRUE(DecodeOscPacket(datagram, &p, &error)) << error;
    ASSERT_FALSE(p.messages.empty());
    const OscMessage& first = p.messages[0];
    if (first.address == "/kinematch/status") {
      ASSERT_FALSE(p.bundle);
      ASSERT_EQ(first.tags, "ssssiiii");
      got_status.emplace_back(first.args[0].s, first.args[1].s, first.args[2].s,
                              first.args[3].s, first.args[4].i);
      continue;
    }
    if (first.address == "/kinematch/event") {  // the relay's unit test
      ++events;
      continue;
    }
    ASSERT_TRUE(p.bundle);
    ASSERT_EQ(first.address, "/kinematch/matchset");
    ASSERT_EQ(first.tags, "siiisi");
    ASSERT_EQ(static_cast<size_t>(first.args[5].i) + 1, p.messages.size());
    const Key key{first.args[0].s, first.args[1].i};
    EXPECT_EQ(got.count(key), 0u) << key.first << " " << key.second;
    Set& s = got[key];
    s.window_first_seq = first.args[2].i;
    s.window_frames = first.args[3].i;
    s.reason = first.args[4].s;
    for (size_t k = 1; k < p.messages.size(); ++k) {
      const OscMessage& m = p.messages[k];
      ASSERT_EQ(m.address, "/kinematch/match");
      ASSERT_EQ(m.tags, "sisfsiifi");
      EXPECT_EQ(m.args[0].s, key.first);
      EXPECT_EQ(m.args[1].i, static_cast<int>(k));  // rank
      EXPECT_EQ(m.args[8].i, key.second);           // seq
      Hit h;
      h.label = m.args[2].s;
      h.confidence = m.args[3].f;
      h.motion = m.args[4].s;
      h.start = m.args[5].i;
      h.end = m.args[6].i;
      h.distance = m.args[7].f;
      s.hits.push_back(h);
    }
  }
  // Both sessions: 22 MatchSets in the run this test was written with.
  EXPECT_GE(want.size(), 10u) << ReadAll(dir + "/watch.jsonl");
  EXPECT_EQ(packets, static_cast<int>(got.size() + got_status.size()) + events);
  ASSERT_EQ(got.size(), want.size()) << serve.log();
  size_t hits = 0, with_confidence = 0;
  for (const auto& [key, w] : want) {
    SCOPED_TRACE(key.first + " seq " + std::to_string(key.second));
    ASSERT_EQ(got.count(key), 1u);
    const Set& g = got.at(key);
    EXPECT_EQ(g.window_first_seq, w.window_first_seq);
    EXPECT_EQ(g.window_frames, w.window_frames);
    EXPECT_EQ(g.reason, w.reason);
    ASSERT_EQ(g.hits.size(), w.hits.size());
    for (size_t r = 0; r < w.hits.size(); ++r) {
      SCOPED_TRACE("rank " + std::to_string(r + 1));
      EXPECT_EQ(g.hits[r].motion, w.hits[r].motion);
      EXPECT_EQ(g.hits[r].label, w.hits[r].label);
      EXPECT_EQ(g.hits[r].start, w.hits[r].start);
      EXPECT_EQ(g.hits[r].end, w.hits[r].end);
      // watch prints 4 decimals of confidence and 6 digits of distance.
      EXPECT_NEAR(g.hits[r].confidence, w.hits[r].confidence, 5.1e-5);
      EXPECT_NEAR(g.hits[r].distance, w.hits[r].distance,
                  1e-5 * std::fabs(w.hits[r].distance) + 1e-9);
      ++hits;
      if (w.hits[r].confidence >= 0) ++with_confidence;
    }
  }
  EXPECT_GT(hits, 0u);
  EXPECT_GT(with_confidence, 0u);  // the dev index is calibrated
  EXPECT_EQ(got_status, want_status);
  EXPECT_GE(got_status.size(), 2u);  // each session's "started"
  EXPECT_NE(serve.log().find("0 send failure(s)"), std::string::npos)
      << serve.log();
}

// With CURVE on, the match PUB admits only known keys: serve admits a key
// of the relay's own, so OSC still gets the MatchSets.
TEST(OscCli, TheRelayIsAdmittedWhenCurveIsOn) {
  const std::string dir = TempDir() + "/osc_curve";
  std::filesystem::create_directories(dir + "/authorized");
  for (const std::string& name : {dir + "/server", dir + "/authorized/a"}) {
    const RunResult k = Kinematch({"keygen", name});
    ASSERT_EQ(k.code, 0) << Describe(k);
  }
  const std::string index = dir + "/two.kmi";
  const RunResult b =
      Kinematch({"build", "--quiet", "--out", index,
                 DataPath("hdm05/train/7/HDM_bd_lieDownFloor_001_120.amc"),
                 DataPath("hdm05/train/10/HDM_bd_squat1Reps_001_120.amc")});
  ASSERT_EQ(b.code, 0) << Describe(b);
  UdpReceiver rx;
  Process serve({"serve", "--index", index, "--frames", "tcp://127.0.0.1:*",
                 "--matches", "tcp://127.0.0.1:*", "--osc-out",
                 "udp://127.0.0.1:" + std::to_string(rx.port()),
                 "--curve-secret", dir + "/server.secret", "--curve-authorized",
                 dir + "/authorized", "--stats-every", "0"},
                dir + "/serve.log");
  const std::string frames =
      serve.WaitForLog("serving: frames on (tcp://127\\.0\\.0\\.1:[0-9]+)");
  ASSERT_FALSE(frames.empty()) << serve.log();
  ASSERT_FALSE(serve.WaitForLog("osc out: udp://").empty()) << serve.log();
  Process replay(
      {"replay", DataPath("hdm05/train/10/HDM_dg_squat1Reps_025_120.amc"),
       "--to", frames, "--session", "sealed", "--rate", "4", "--curve-server",
       dir + "/server.public", "--curve-secret", dir + "/authorized/a.secret"},
      dir + "/replay.log");
  ASSERT_EQ(replay.Wait(120), 0) << replay.log();
  serve.Signal(SIGINT);
  ASSERT_EQ(serve.Wait(30), 0) << serve.log();
  int sets = 0, statuses = 0;
  std::string datagram;
  while (rx.Receive(&datagram, 1000)) {
    OscPacket p;
    std::string error;
    ASSERT_TRUE(DecodeOscPacket(datagram, &p, &error)) << error;
    ASSERT_FALSE(p.messages.empty());
    EXPECT_EQ(p.messages[0].args.at(0).s, "sealed");
    if (p.messages[0].address == "/kinematch/matchset") ++sets;
    if (p.messages[0].address == "/kinematch/status") ++statuses;
  }
  EXPECT_GE(sets, 3) << serve.log();
  EXPECT_EQ(statuses, 1) << serve.log();  // accepted (started)
  EXPECT_EQ(serve.log().find("refused"), std::string::npos) << serve.log();
}

}  // namespace
}  // namespace kinematch
