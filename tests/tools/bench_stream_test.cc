// `kinematch bench stream`: reading /metrics (tools/cli/prometheus.h)
// against the service's own exposition of known samples, the floor row
// end to end (a serve child and a proxy child, real sockets), and
// --check-sessions (every frame counted, and another client's frames in a
// session seen as a mix-up).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "stream/metrics.h"
#include "tests/test_data.h"
#include "tests/tools/kinematch_process.h"
#include "tools/cli/prometheus.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataDir;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::Process;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;
using tools::HistogramQuantile;
using tools::ParsePrometheus;

TEST(Prometheus, ParsesTheSamplesTheServiceExposes) {
  ServiceStats stats;
  stats.ingest.frames_accepted = 1234;
  stats.match_coalesced = 7;
  const std::map<std::string, double> m =
      ParsePrometheus(FormatPrometheus(stats, true, "0/1"));
  EXPECT_EQ(m.at("kinematch_frames_accepted_total"), 1234);
  EXPECT_EQ(m.at("kinematch_match_coalesced_total"), 7);
  EXPECT_EQ(m.at("kinematch_ready"), 1);
  EXPECT_EQ(m.at("kinematch_info{shard=\"0/1\"}"), 1);
  // No comment line becomes a sample.
  for (const auto& [series, value] : m) EXPECT_NE(series[0], '#');
}

// Hand-computed: 100 samples, 60 at 0.15 ms, 30 at 0.4 ms, 10 at 4 ms, in
// the service's buckets (edges 0.1, 0.2, 0.3, 0.5, 0.75, 1, 1.5, 2, 3, 5 ms
// ...). The 0.5-quantile (rank 50) lies in (0.1, 0.2] holding ranks 1-60:
// 0.1 + 0.1 x 50 / 60. The 0.99-quantile (rank 99) lies in (3, 5], holding
// ranks 91-100: 3 + 2 x 9 / 10.
TEST(Prometheus, HistogramQuantileInterpolatesInsideTheBucket) {
  ServiceStats stats;
  for (int i = 0; i < 60; ++i) stats.latency.Add(150);
  for (int i = 0; i < 30; ++i) stats.latency.Add(400);
  for (int i = 0; i < 10; ++i) stats.latency.Add(4000);
  const std::map<std::string, double> m =
      ParsePrometheus(FormatPrometheus(stats, true, "0/1"));
  EXPECT_NEAR(HistogramQuantile(m, "kinematch_latency_seconds", 0.5),
              1e-3 * (0.1 + 0.1 * 50 / 60), 1e-12);
  EXPECT_NEAR(HistogramQuantile(m, "kinematch_latency_seconds", 0.99),
              1e-3 * (3 + 2.0 * 9 / 10), 1e-12);
  // The exact percentiles lie in the same buckets.
  EXPECT_GT(stats.latency.Percentile(99), 3000);
  EXPECT_LE(stats.latency.Percentile(99), 5000);
  // Empty and absent histograms are 0.
  EXPECT_EQ(HistogramQuantile(m, "kinematch_search_seconds", 0.99), 0);
  EXPECT_EQ(HistogramQuantile(m, "no_such_histogram", 0.99), 0);
}

TEST(Prometheus, AQuantileBeyondTheLastEdgeIsThatEdge) {
  std::map<std::string, double> m = {{"h_bucket{le=\"0.1\"}", 1},
                                     {"h_bucket{le=\"+Inf\"}", 4}};
  EXPECT_DOUBLE_EQ(HistogramQuantile(m, "h", 0.9), 0.1);
  EXPECT_DOUBLE_EQ(HistogramQuantile(m, "h", 0.25), 0.1);
  EXPECT_DOUBLE_EQ(HistogramQuantile(m, "h", 0.125), 0.05);
}

// The floor row and the service row over real sockets: every frame sent
// comes back through the proxy (matches = frames), serve accepts every
// frame (read from its /metrics), and the medians read each service row
// against the floor.
TEST(BenchStream, TheFloorHandsEveryFrameBackAndServeIsReadFromMetrics) {
  const std::string dir = TempDir();
  const std::string index = dir + "/dev.kmi";
  RunResult b = Kinematch({"build", "--out", index, "--root", DataDir(),
                           DataDir() + "/splits/dev.csv"});
  ASSERT_EQ(b.code, 0) << Describe(b);
  const std::string json = dir + "/rows.jsonl";
  RunResult r = Kinematch({"bench", "stream", "--index", index, "--json", json,
                           "--root", DataDir(), "--sessions", "2", "--seconds",
                           "1", "--lockstep", "--client-process"});
  ASSERT_EQ(r.code, 0) << Describe(r);
  std::ifstream in(json);
  std::map<std::string, nlohmann::json> rows;
  for (std::string line; std::getline(in, line);) {
    nlohmann::json j = nlohmann::json::parse(line);
    rows[j.at("server").get<std::string>()] = j;
  }
  ASSERT_EQ(rows.count("floor"), 1u) << r.out;
  ASSERT_EQ(rows.count("self"), 1u) << r.out;
  const nlohmann::json& floor = rows["floor"];
  const nlohmann::json& self = rows["self"];
  EXPECT_TRUE(floor.at("ok").get<bool>());
  EXPECT_TRUE(self.at("ok").get<bool>());
  EXPECT_EQ(floor.at("frames").get<int>(), 2 * 120);
  EXPECT_EQ(floor.at("matches").get<int>(), floor.at("frames").get<int>());
  EXPECT_EQ(self.at("frames").get<int>(), 2 * 120);
  EXPECT_EQ(self.at("dropped").get<int>(), 0);  // /metrics: all accepted
  EXPECT_GT(self.at("matches").get<int>(), 0);
  EXPECT_LT(self.at("matches").get<int>(), self.at("frames").get<int>());
  EXPECT_NE(r.out.find("added_p99"), std::string::npos) << r.out;
}

// The rows of a --json file, by server.
std::map<std::string, nlohmann::json> JsonRows(const std::string& path) {
  std::ifstream in(path);
  std::map<std::string, nlohmann::json> rows;
  for (std::string line; std::getline(in, line);) {
    nlohmann::json j = nlohmann::json::parse(line);
    rows[j.at("server").get<std::string>()] = j;
  }
  return rows;
}

std::string BuildDevIndex(const std::string& dir) {
  const std::string index = dir + "/dev.kmi";
  RunResult b = Kinematch({"build", "--quiet", "--out", index, "--root",
                           DataDir(), DataDir() + "/splits/dev.csv"});
  EXPECT_EQ(b.code, 0) << Describe(b);
  return index;
}

// A clean run: 3 sessions x 120 frames each, all accepted by serve (each
// session's expiry status counts its 120; oracle: frames sent), nothing
// mixed up, the expiry of all 3 seen.
TEST(BenchStream, CheckSessionsCountsEveryFrameOfEachSession) {
  const std::string dir = TempDir();
  const std::string index = BuildDevIndex(dir);
  const std::string json = dir + "/rows.jsonl";
  RunResult r = Kinematch({"bench",
                           "stream",
                           "--index",
                           index,
                           "--json",
                           json,
                           "--root",
                           DataDir(),
                           "--sessions",
                           "3",
                           "--seconds",
                           "1",
                           "--lockstep",
                           "--client-process",
                           "--floor=false",
                           "--serve-args",
                           "--idle-timeout 1",
                           "--check-sessions",
                           "--check-wait",
                           "10"});
  ASSERT_EQ(r.code, 0) << Describe(r);
  std::map<std::string, nlohmann::json> rows = JsonRows(json);
  ASSERT_EQ(rows.count("self"), 1u) << r.out;
  const nlohmann::json& self = rows["self"];
  EXPECT_EQ(self.at("frames").get<int>(), 3 * 120);
  EXPECT_EQ(self.at("mixed").get<int>(), 0) << r.out;
  EXPECT_EQ(self.at("lost").get<int>(), 0) << r.out;
  EXPECT_EQ(self.at("dropped").get<int>(), 0) << r.out;
  EXPECT_EQ(self.at("finals").get<int>(), 3) << r.out;
  EXPECT_GT(self.at("matches").get<int>(), 0);
  EXPECT_NE(r.out.find("0 mixed up; frames 360 sent, 360 accepted, 0 lost; "
                       "final status from 3 of 3"),
            std::string::npos)
      << r.out;
}

// Two clients with the same session names on one serve: the second's
// frames land in the checked run's sessions (seqs 1, 2, ... beside the
// checked run's 10^9 + 1, ...), and the statuses and MatchSets that carry
// them are counted as mixed up.
TEST(BenchStream, CheckSessionsSeesAnotherClientsFramesInASession) {
  const std::string dir = TempDir();
  const std::string index = BuildDevIndex(dir);
  Process serve(
      {"serve", "--index", index, "--frames", "tcp://127.0.0.1:*", "--matches",
       "tcp://127.0.0.1:*", "--idle-timeout", "1", "--stats-every", "0"},
      dir + "/serve.log");
  const std::string ends = serve.WaitForLog(
      "serving: (frames on tcp://127\\.0\\.0\\.1:[0-9]+, matches on "
      "tcp://127\\.0\\.0\\.1:[0-9]+)");
  ASSERT_FALSE(ends.empty()) << serve.log();
  const std::string frames =
      ends.substr(10, ends.find(',') - 10);  // after "frames on "
  const std::string matches = ends.substr(ends.find("matches on ") + 11);
  const std::vector<std::string> client = {
      "bench",   "stream",         "--index", index,        "--root",
      DataDir(), "--sessions",     "2",       "--lockstep", "--frames-to",
      frames,    "--matches-from", matches};
  std::vector<std::string> intruder = client;
  intruder.insert(intruder.end(), {"--seconds", "6"});
  Process other(intruder, dir + "/intruder.log");
  std::vector<std::string> checked = client;
  checked.insert(checked.end(),
                 {"--seconds", "3", "--check-sessions", "--check-wait", "0"});
  RunResult r = Kinematch(checked);
  ASSERT_EQ(r.code, 0) << Describe(r);
  const size_t at = r.out.find(" mixed up;");
  ASSERT_NE(at, std::string::npos) << r.out;
  const size_t from = r.out.rfind(' ', at - 1) + 1;
  EXPECT_GT(std::stoi(r.out.substr(from, at - from)), 0) << r.out;
  EXPECT_NE(r.out.find("mixed up: "), std::string::npos) << r.out;
  EXPECT_EQ(other.Wait(30), 0) << other.log();
}

}  // namespace
}  // namespace kinematch
