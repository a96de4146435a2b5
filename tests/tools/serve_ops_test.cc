// tests/tools/serve_ops_test.cc: `kinematch serve` and `kinematch proxy` as
// processes: serve survives its index file being truncated and overwritten
// in place and reloads a renamed one; two proxies and three `serve --shard`
// processes serve each of 24 replayed sessions on exactly the shard its hash
// names (each shard's /metrics and /sessions), with the rankings of one
// unsharded `serve` on the same frames.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/test_data.h"
#include "tests/tools/kinematch_process.h"

// Last: <httplib.h> pulls in <resolv.h>, whose _res macro breaks Eigen.
#include <httplib.h>

extern char** environ;

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::KinematchBinary;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;

const char kDir[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/";

std::string Bvh(const char* name) {
  return DataPath(std::string(kDir) + "dataset-1_" + name + "_normal_001.bvh");
}

using ::kinematch::testing::Process;

std::string Series(const std::string& metrics, const std::string& series) {
  const std::string text = "\n" + metrics;
  const std::string key = "\n" + series + " ";
  const size_t at = text.find(key);
  if (at == std::string::npos) return "";
  const size_t b = at + key.size();
  return text.substr(b, text.find('\n', b) - b);
}

// FNV-1a 64 of the session name mod n: the documented shard hash,
// recomputed here from its definition (docs/operations.md).
int ShardOfName(const std::string& name, int n) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : name) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return static_cast<int>(h % static_cast<uint64_t>(n));
}

TEST(ServeOps, UsageAndBadFlagsOfProxyAndServe) {
  RunResult r = Kinematch({"proxy", "--help"});
  EXPECT_EQ(r.code, 0) << Describe(r);
  EXPECT_NE((r.out + r.err).find("kinematch proxy"), std::string::npos);
  r = Kinematch({"proxy", "--frontend", "tcp://127.0.0.1:*"});
  EXPECT_EQ(r.code, 2) << Describe(r);
  EXPECT_NE(r.err.find("--backend is required"), std::string::npos);
  r = Kinematch({"proxy", "--frontend", "nonsense://x", "--backend",
                 "tcp://127.0.0.1:*"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_NE((r.out + r.err).find("proxy frontend nonsense://x"),
            std::string::npos);
  for (const char* bad : {"3/3", "1", "x/2"}) {
    r = Kinematch({"serve", "--index", "i.kmi", "--frames", "tcp://127.0.0.1:*",
                   "--matches", "tcp://127.0.0.1:*", "--shard", bad});
    EXPECT_EQ(r.code, 2) << bad << Describe(r);
    EXPECT_NE(r.err.find("--shard: shard must be I/N"), std::string::npos);
  }
  r = Kinematch({"serve", "--index", "i.kmi", "--frames", "tcp://127.0.0.1:*",
                 "--matches", "tcp://127.0.0.1:*", "--http", "no-port"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_NE((r.out + r.err).find("http address must be HOST:PORT"),
            std::string::npos);
}

TEST(ServeOps, SurvivesInPlaceChangesOfItsIndexAndReloadsARename) {
  const std::string dir = TempDir() + "/ops_watch";
  std::filesystem::create_directories(dir);
  const std::string index = dir + "/live.kmi";
  RunResult b = Kinematch({"build", "--quiet", "--out", index, Bvh("kick"),
                           Bvh("walk"), Bvh("punch")});
  ASSERT_EQ(b.code, 0) << Describe(b);
  b = Kinematch({"build", "--quiet", "--out", dir + "/next.kmi", Bvh("kick"),
                 Bvh("walk"), Bvh("punch"), Bvh("slash"), Bvh("byebye")});
  ASSERT_EQ(b.code, 0) << Describe(b);

  Process serve({"serve", "--index", index, "--frames", "tcp://127.0.0.1:*",
                 "--matches", "tcp://127.0.0.1:*", "--http", "127.0.0.1:0",
                 "--watch-index", "--watch-every", "0.1", "--stats-every", "0"},
                dir + "/serve.log");
  const std::string port = serve.WaitForLog("on port ([0-9]+)");
  const std::string frames =
      serve.WaitForLog("serving: frames on (tcp://127\\.0\\.0\\.1:[0-9]+)");
  ASSERT_FALSE(frames.empty()) << serve.log();
  httplib::Client http("127.0.0.1", std::stoi(port));
  http.set_read_timeout(10, 0);
  Process replay({"replay", Bvh("walk"), "--to", frames, "--session", "w",
                  "--loop", "--rate", "1"},
                 dir + "/replay.log");
  auto accepted = [&] {
    auto r = http.Get("/metrics");
    const std::string v =
        r ? Series(r->body, "kinematch_frames_accepted_total") : "";
    return v.empty() ? 0ull : std::stoull(v);
  };
  auto wait_more = [&](uint64_t than) {
    for (int i = 0; i < 600 && accepted() <= than; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return accepted();
  };
  uint64_t n = wait_more(0);
  ASSERT_GT(n, 0u) << serve.log();

  // Truncated in place: a mapped index would SIGBUS on the next search.
  ASSERT_EQ(::truncate(index.c_str(), 0), 0);
  ASSERT_FALSE(serve.WaitForLog("not a kinematch index").empty())
      << serve.log();
  n = wait_more(n + 30);  // a second of frames: still matching them
  EXPECT_TRUE(serve.alive());
  // Another index copied over it in place (same inode, new size), then the
  // same size overwritten with garbage in the middle.
  const std::string next = ReadAll(dir + "/next.kmi");
  {
    std::ofstream f(index, std::ios::binary | std::ios::trunc);
    f << next;
  }
  ASSERT_FALSE(
      serve.WaitForLog("reloaded \\(file changed\\).*5 motions").empty())
      << serve.log();
  {
    std::fstream f(index, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(next.size() / 2));
    f.write("overwritten in place", 20);
  }
  ASSERT_FALSE(serve.WaitForLog("checksum mismatch").empty()) << serve.log();
  n = wait_more(n + 30);
  EXPECT_TRUE(serve.alive());
  {
    auto r = http.Get("/metrics");
    ASSERT_TRUE(r);
    EXPECT_EQ(Series(r->body, "kinematch_index_motions"), "5");
    EXPECT_EQ(Series(r->body, "kinematch_sessions_reset_total"), "0");
    auto h = http.Get("/healthz");
    ASSERT_TRUE(h);
    EXPECT_EQ(h->status, 200);
  }
  // The documented way: build --out renames over the path; SIGHUP too.
  b = Kinematch({"build", "--quiet", "--out", index, Bvh("kick"), Bvh("bow")});
  ASSERT_EQ(b.code, 0) << Describe(b);
  ASSERT_FALSE(
      serve.WaitForLog("reloaded \\(file changed\\).*2 motions").empty())
      << serve.log();
  serve.Signal(SIGHUP);
  ASSERT_FALSE(serve.WaitForLog("reloaded \\(SIGHUP\\)").empty())
      << serve.log();
  replay.Signal(SIGINT);
  EXPECT_EQ(replay.Wait(30), 0) << replay.log();
  serve.Signal(SIGINT);
  EXPECT_EQ(serve.Wait(30), 0) << serve.log();
  const std::string log = serve.log();
  EXPECT_NE(log.find("changed in place"), std::string::npos) << log;
  EXPECT_NE(log.find("still serving the previous index"), std::string::npos);
  EXPECT_NE(log.find("sessions=1 (created=1 reset=0"), std::string::npos)
      << log;
}

// (session, seq) -> the motions ranked, from `watch --json` output.
std::map<std::pair<std::string, uint64_t>, std::vector<std::string>> Ranked(
    const std::string& jsonl) {
  std::map<std::pair<std::string, uint64_t>, std::vector<std::string>> out;
  std::istringstream in(jsonl);
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] != '{') continue;
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    // watch also prints SessionStatus and recognition event lines
    // ("type":"status", "type":"event").
    if (j.is_discarded() || j.contains("type")) continue;
    std::vector<std::string> motions;
    for (const auto& m : j["matches"]) motions.push_back(m["motion"]);
    out[{j["session"].get<std::string>(), j["seq"].get<uint64_t>()}] = motions;
  }
  return out;
}

TEST(ServeOps, TwoProxiesAndThreeShardProcessesSplitTheSessionsByHash) {
  const std::string dir = TempDir() + "/ops_shards";
  std::filesystem::create_directories(dir);
  const std::string index = dir + "/s.kmi";
  const RunResult b = Kinematch({"build", "--quiet", "--out", index,
                                 Bvh("kick"), Bvh("walk"), Bvh("punch")});
  ASSERT_EQ(b.code, 0) << Describe(b);
  Process fp({"proxy", "--frontend", "tcp://127.0.0.1:*", "--backend",
              "tcp://127.0.0.1:*", "--stats-every", "0"},
             dir + "/frames_proxy.log");
  Process mp({"proxy", "--frontend", "tcp://127.0.0.1:*", "--backend",
              "tcp://127.0.0.1:*", "--stats-every", "0"},
             dir + "/matches_proxy.log");
  const std::string ep = "(tcp://127\\.0\\.0\\.1:[0-9]+)";
  const std::string f_in = fp.WaitForLog("frontend \\(XSUB\\) " + ep);
  const std::string f_out = fp.WaitForLog("backend \\(XPUB\\) " + ep);
  const std::string m_in = mp.WaitForLog("frontend \\(XSUB\\) " + ep);
  const std::string m_out = mp.WaitForLog("backend \\(XPUB\\) " + ep);
  ASSERT_FALSE(f_in.empty() || f_out.empty() || m_in.empty() || m_out.empty())
      << fp.log() << mp.log();
  constexpr int kShards = 3;
  std::vector<std::unique_ptr<Process>> shards;
  std::vector<int> ports;
  for (int i = 0; i < kShards; ++i) {
    shards.push_back(std::make_unique<Process>(
        std::vector<std::string>{
            "serve", "--index", index, "--frames", f_out, "--frames-connect",
            "--matches", m_in, "--matches-connect", "--shard",
            std::to_string(i) + "/" + std::to_string(kShards), "--http",
            "127.0.0.1:0", "--stats-every", "0"},
        dir + "/shard" + std::to_string(i) + ".log"));
    const std::string port = shards.back()->WaitForLog("on port ([0-9]+)");
    ASSERT_FALSE(port.empty()) << shards.back()->log();
    ports.push_back(std::stoi(port));
  }
  for (auto& s : shards) {
    ASSERT_FALSE(s->WaitForLog("serving: frames").empty()) << s->log();
  }
  // One unsharded serve on the same frames, for reference.
  Process single({"serve", "--index", index, "--frames", f_out,
                  "--frames-connect", "--matches", "tcp://127.0.0.1:*",
                  "--idle-timeout", "120", "--stats-every", "0"},
                 dir + "/single.log");
  const std::string single_out =
      single.WaitForLog("matches on (tcp://127\\.0\\.0\\.1:[0-9]+)");
  ASSERT_FALSE(single_out.empty()) << single.log();
  Process watch({"watch", "--from", m_out, "--json"}, dir + "/watch.log");
  Process watch_single({"watch", "--from", single_out, "--json"},
                       dir + "/watch_single.log");
  std::this_thread::sleep_for(std::chrono::seconds(2));  // subscriptions

  // 24 sessions, each a whole file replayed at 4x real time.
  const char* files[] = {"kick", "walk", "punch"};
  constexpr int kSessions = 24;
  std::map<std::string, int> frames_of;  // from replay's own report
  std::vector<std::string> names;
  std::vector<std::unique_ptr<Process>> replays;
  for (int s = 0; s < kSessions; ++s) {
    const std::string name = "stage" + std::to_string(s);
    names.push_back(name);
    replays.push_back(std::make_unique<Process>(
        std::vector<std::string>{"replay", Bvh(files[s % 3]), "--to", f_in,
                                 "--session", name, "--rate", "4", "--delay",
                                 "1"},
        dir + "/replay_" + name + ".log"));
  }
  for (int s = 0; s < kSessions; ++s) {
    ASSERT_EQ(replays[s]->Wait(120), 0) << replays[s]->log();
    const std::string sent = replays[s]->WaitForLog("replayed ([0-9]+) frames");
    ASSERT_FALSE(sent.empty()) << replays[s]->log();
    frames_of[names[s]] = std::stoi(sent);
  }
  std::map<int, uint64_t> want_accepted;
  std::map<int, std::set<std::string>> want_sessions;
  uint64_t total = 0;
  for (const auto& kv : frames_of) {
    want_accepted[ShardOfName(kv.first, kShards)] += kv.second;
    want_sessions[ShardOfName(kv.first, kShards)].insert(kv.first);
    total += kv.second;
  }
  for (int i = 0; i < kShards; ++i) {
    SCOPED_TRACE("shard " + std::to_string(i));
    httplib::Client http("127.0.0.1", ports[i]);
    http.set_read_timeout(10, 0);
    std::string metrics;
    for (int k = 0; k < 600; ++k) {
      auto r = http.Get("/metrics");
      if (r && Series(r->body, "kinematch_frames_received_total") ==
                   std::to_string(total)) {
        metrics = r->body;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_FALSE(metrics.empty()) << shards[i]->log();
    EXPECT_EQ(Series(metrics, "kinematch_frames_accepted_total"),
              std::to_string(want_accepted[i]));
    EXPECT_EQ(Series(metrics, "kinematch_frames_other_shard_total"),
              std::to_string(total - want_accepted[i]));
    EXPECT_EQ(Series(metrics, "kinematch_sessions_created_total"),
              std::to_string(want_sessions[i].size()));
    EXPECT_EQ(Series(metrics,
                     "kinematch_info{shard=\"" + std::to_string(i) + "/3\"}"),
              "1");
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // snapshot
    auto s = http.Get("/sessions");
    ASSERT_TRUE(s);
    std::set<std::string> listed;
    const nlohmann::json doc = nlohmann::json::parse(s->body);
    for (const auto& e : doc["sessions"]) {
      listed.insert(e["name"].get<std::string>());
    }
    EXPECT_EQ(listed, want_sessions[i]) << s->body;
  }
  for (auto& s : shards) s->Signal(SIGTERM);
  single.Signal(SIGTERM);
  for (auto& s : shards) EXPECT_EQ(s->Wait(30), 0) << s->log();
  EXPECT_EQ(single.Wait(30), 0) << single.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // last sets
  watch.Signal(SIGINT);
  watch_single.Signal(SIGINT);
  watch.Wait(10);
  watch_single.Wait(10);
  fp.Signal(SIGTERM);
  mp.Signal(SIGINT);
  EXPECT_EQ(fp.Wait(30), 0) << fp.log();
  EXPECT_EQ(mp.Wait(30), 0) << mp.log();
  // Every session's MatchSets came through the matches proxy.
  std::set<std::string> matched;
  const std::string w = watch.log();
  for (const std::string& name : names) {
    if (w.find("\"session\":\"" + name + "\"") != std::string::npos)
      matched.insert(name);
  }
  EXPECT_EQ(matched.size(), names.size()) << w.substr(0, 2000);
  // Same (session, newest frame) -> the same ranking as the single serve;
  // at least every session's last window (the drain matches it) lines up.
  const auto sharded = Ranked(w);
  const auto reference = Ranked(watch_single.log());
  int compared = 0;
  for (const auto& kv : sharded) {
    auto it = reference.find(kv.first);
    if (it == reference.end()) continue;
    ++compared;
    EXPECT_EQ(kv.second, it->second)
        << kv.first.first << " " << kv.first.second;
  }
  EXPECT_GE(compared, kSessions)
      << sharded.size() << " sharded, " << reference.size() << " single";
  // The frames proxy took in every frame once.
  EXPECT_NE(
      fp.log().find("proxy stopped: published in=" + std::to_string(total)),
      std::string::npos)
      << fp.log();
}

}  // namespace
}  // namespace kinematch
