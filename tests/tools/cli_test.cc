// End-to-end tests of the kinematch CLI on real data: build / info / query /
// match / reconstruct through the binary (exit codes, stderr messages, JSON
// output), plus an in-process invariance check of retrieval under a rigid
// motion and a uniform scale of the query.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/database.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataDir;
using ::kinematch::testing::DataPath;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::KinematchBinary;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;
using ::kinematch::testing::WriteAll;

// Held-out queries: HDM05 takes of actor dg, whom splits/dev.csv (actor bd
// only) lacks; the first dg take of each class.
const char kKickQuery[] = "hdm05/train/6/HDM_dg_kickLFront1Reps_013_120.amc";
const char kSquatQuery[] = "hdm05/train/10/HDM_dg_squat1Reps_025_120.amc";
// Small real files.
const char kSmallAmc[] = "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc";
const char kSmallBvh[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_bow_normal_001.bvh";

// ---------------------------------------------------------------------------
// Running the binary.

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

// ---------------------------------------------------------------------------
// The JSON lines the CLI prints, read with nlohmann (keys kept in order).

using Json = nlohmann::ordered_json;

// One output line as JSON; a discarded value (not an object) when it does
// not parse.
Json ParseLine(const std::string& line) {
  return Json::parse(line, nullptr, /*allow_exceptions=*/false);
}

// An object's keys, in order.
std::vector<std::string> Keys(const Json& j) {
  std::vector<std::string> keys;
  if (!j.is_object()) return keys;
  for (const auto& item : j.items()) keys.push_back(item.key());
  return keys;
}

// The number at key; a test failure (and NaN) when it is missing or not a
// number.
double Number(const Json& j, const std::string& key) {
  if (!j.is_object() || !j.contains(key) || !j.at(key).is_number()) {
    ADD_FAILURE() << "no number \"" << key << "\" in " << j.dump();
    return std::nan("");
  }
  return j.at(key).get<double>();
}

// The string at key; a test failure (and "") when it is missing or not a
// string.
std::string String(const Json& j, const std::string& key) {
  if (!j.is_object() || !j.contains(key) || !j.at(key).is_string()) {
    ADD_FAILURE() << "no string \"" << key << "\" in " << j.dump();
    return "";
  }
  return j.at(key).get<std::string>();
}

// Class of an HDM05 file name HDM_<actor>_<class>_<take>_120.amc, or "".
std::string HdmClass(const std::string& path) {
  const std::string stem = std::filesystem::path(path).stem().string();
  std::vector<std::string> parts;
  std::istringstream in(stem);
  for (std::string p; std::getline(in, p, '_');) parts.push_back(p);
  if (parts.size() != 5 || parts[0] != "HDM") return "";
  return parts[2];
}

// Dev CSV paths (first column), in order.
std::vector<std::string> DevPaths() {
  std::ifstream f(DataPath("splits/dev.csv"));
  std::vector<std::string> paths;
  std::string line;
  std::getline(f, line);  // header
  while (std::getline(f, line)) {
    if (!line.empty()) paths.push_back(line.substr(0, line.find(',')));
  }
  return paths;
}

// ---------------------------------------------------------------------------
// The dev index, built once through the CLI.

class CliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    index_ = new std::string(TempDir() + "/dev.kmi");
    build_ = new RunResult(
        Kinematch({"build", "--out", *index_, "--root", DataDir(), "--threads",
                   "2", DataPath("splits/dev.csv")}));
  }
  static void TearDownTestSuite() {
    delete index_;
    delete build_;
  }

  // Runs query --json and checks the shape of every line; returns the hits.
  static std::vector<Json> Query(const std::string& query,
                                 const std::string& method, int top) {
    const RunResult r =
        Kinematch({"query", "--index", *index_, "--json", "--top",
                   std::to_string(top), "--method", method, DataPath(query)});
    EXPECT_EQ(r.code, 0) << Describe(r);
    std::vector<Json> hits;
    for (const std::string& line : Lines(r.out)) {
      hits.push_back(ParseLine(line));
      EXPECT_TRUE(hits.back().is_object()) << line;
    }
    return hits;
  }

  static std::string* index_;
  static RunResult* build_;
};

std::string* CliTest::index_ = nullptr;
RunResult* CliTest::build_ = nullptr;

TEST_F(CliTest, BuildOverTheDevSplitSucceeds) {
  EXPECT_EQ(build_->code, 0) << Describe(*build_);
  EXPECT_TRUE(std::filesystem::exists(*index_));
  EXPECT_CONTAINS(build_->err, "indexed 30 motions");
  EXPECT_CONTAINS(build_->err, "0 bad");
}

TEST_F(CliTest, InfoDescribesThirtyMotions) {
  const RunResult r = Kinematch({"info", *index_});
  ASSERT_EQ(r.code, 0) << Describe(r);
  EXPECT_CONTAINS(r.out, "motions        30 ");
}

TEST_F(CliTest, InfoDescribesAMotionFile) {
  const RunResult r = Kinematch({"info", DataPath(kSmallAmc)});
  ASSERT_EQ(r.code, 0) << Describe(r);
  EXPECT_CONTAINS(r.out, "82 at 120 Hz");
  EXPECT_CONTAINS(r.out, "body map:");
}

void ExpectWellFormedRanking(const std::vector<Json>& hits, int top) {
  ASSERT_EQ(static_cast<int>(hits.size()), top);
  // Then "label", "confidence" (in [0, 1], not rising with rank: the index
  // is calibrated, so a missing or null confidence fails) and "score", what
  // the hits rank by.
  const std::vector<std::string> keys = {"rank",       "motion",   "start",
                                         "end",        "distance", "label",
                                         "confidence", "score"};
  double previous = -1, previous_confidence = 2;
  int corrected = 0;  // hits the hub correction moved
  for (int r = 0; r < top; ++r) {
    const Json& h = hits[r];
    SCOPED_TRACE("rank " + std::to_string(r + 1));
    ASSERT_EQ(Keys(h), keys) << h.dump();
    const double c = Number(h, "confidence");
    EXPECT_GE(c, 0);
    EXPECT_LE(c, 1);
    EXPECT_LE(c, previous_confidence);
    previous_confidence = c;
    EXPECT_EQ(Number(h, "rank"), r + 1);
    EXPECT_FALSE(String(h, "motion").empty());
    EXPECT_GE(Number(h, "start"), 0);
    EXPECT_GT(Number(h, "end"), Number(h, "start"));
    const double d = Number(h, "distance");
    EXPECT_TRUE(std::isfinite(d));
    EXPECT_GE(d, 0);
    // The hub correction takes off at most half the distance
    // (core/hubness.h); hits come in score order.
    const double score = Number(h, "score");
    EXPECT_LE(score, d * (1 + 1e-5) + 1e-7);
    EXPECT_GE(score, d / 2 * (1 - 1e-5) - 1e-7);
    EXPECT_GE(score, previous);
    previous = score;
    corrected += score < d * (1 - 1e-6);
  }
  // `build` measured the radii: the correction is on.
  EXPECT_GT(corrected, 0);
}

TEST_F(CliTest, QueriesGiveWellFormedDistinctRankings) {
  ASSERT_EQ(build_->code, 0);
  const std::vector<std::string> dev = DevPaths();
  for (const char* query : {kKickQuery, kSquatQuery}) {
    ASSERT_EQ(std::count(dev.begin(), dev.end(), query), 0) << query;
    for (const char* method : {"two-level", "exhaustive"}) {
      SCOPED_TRACE(std::string(query) + " " + method);
      const std::vector<Json> hits = Query(query, method, 5);
      ExpectWellFormedRanking(hits, 5);
      // The motions are distinct (one hit per database motion).
      std::vector<std::string> motions;
      for (const Json& h : hits) motions.push_back(String(h, "motion"));
      std::sort(motions.begin(), motions.end());
      EXPECT_EQ(std::unique(motions.begin(), motions.end()), motions.end());
    }
  }
}

// Cross-subject through the CLI: an index of actor bd's clips (every class),
// queried with actor dg's first take of each of the 11 classes. The class of
// the first hit is the query's for (nearly) every class with both methods;
// `kinematch eval` gives the full figures.
TEST(CliCrossSubject, ActorDgQueriesFindTheirClassInActorBdsIndex) {
  const std::string csv = TempDir() + "/bd.csv";
  {
    std::ifstream labels(DataPath("labels.csv"));
    std::ofstream out(csv);
    out << "path\n";
    std::string line;
    while (std::getline(labels, line)) {
      if (line.rfind("hdm05/train/", 0) == 0 &&
          line.find("/HDM_bd_") != std::string::npos) {
        out << line.substr(0, line.find(',')) << "\n";
      }
    }
  }
  const std::string index = TempDir() + "/bd.kmi";
  const RunResult b =
      Kinematch({"build", "--quiet", "--out", index, "--root", DataDir(), csv});
  ASSERT_EQ(b.code, 0) << Describe(b);
  for (const char* method : {"two-level", "exhaustive"}) {
    int right = 0, total = 0;
    for (int c = 1; c <= 11; ++c) {
      std::vector<std::string> takes;
      const std::string folder = DataPath("hdm05/train/" + std::to_string(c));
      for (const auto& e : std::filesystem::directory_iterator(folder)) {
        const std::string name = e.path().filename().string();
        if (name.rfind("HDM_dg_", 0) == 0 && e.path().extension() == ".amc") {
          takes.push_back(e.path().string());
        }
      }
      ASSERT_FALSE(takes.empty()) << folder;
      std::sort(takes.begin(), takes.end());
      const RunResult r =
          Kinematch({"query", "--index", index, "--json", "--top", "1",
                     "--method", method, takes[0]});
      ASSERT_EQ(r.code, 0) << Describe(r);
      const Json hit = ParseLine(Lines(r.out).at(0));
      ASSERT_TRUE(hit.is_object()) << r.out;
      ++total;
      right += HdmClass(String(hit, "motion")) == HdmClass(takes[0]);
    }
    EXPECT_GE(right, total - 1) << method;
  }
}

TEST_F(CliTest, QueryRangeCropsTheQuery) {
  ASSERT_EQ(build_->code, 0);
  const RunResult r =
      Kinematch({"query", "--index", *index_, "--json", "--top", "3", "--range",
                 "20:140", DataPath(kSquatQuery)});
  ASSERT_EQ(r.code, 0) << Describe(r);
  std::vector<Json> hits;
  for (const std::string& line : Lines(r.out)) {
    hits.push_back(ParseLine(line));
    ASSERT_TRUE(hits.back().is_object()) << line;
  }
  ExpectWellFormedRanking(hits, 3);
}

TEST_F(CliTest, BadQueryRangeIsAnErrorWithAMessage) {
  ASSERT_EQ(build_->code, 0);
  for (const char* range : {"5:2", "abc", "-3:10", "7:7", "0:100000000"}) {
    SCOPED_TRACE(range);
    const RunResult r = Kinematch(
        {"query", "--index", *index_, "--range", range, DataPath(kSquatQuery)});
    EXPECT_TRUE(r.code == 1 || r.code == 2) << Describe(r);
    EXPECT_CONTAINS(r.err, "--range");
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}

TEST_F(CliTest, QueryWithACorruptIndexNamesTheFile) {
  ASSERT_EQ(build_->code, 0);
  const std::string bytes = ReadAll(*index_);
  const std::string cut = TempDir() + "/cut.kmi";
  WriteAll(cut, bytes.substr(0, bytes.size() / 2));
  std::string flipped_bytes = bytes;
  flipped_bytes[40] ^= 0x01;  // in the header's checksummed bytes
  const std::string flipped = TempDir() + "/flipped.kmi";
  WriteAll(flipped, flipped_bytes);
  // The middle of the file is in the bulk feature column: only --verify
  // reads its checksum (index_file.h), a plain query searches it as it is.
  std::string bulk_bytes = bytes;
  bulk_bytes[bytes.size() / 2] ^= 0x01;
  const std::string bulk = TempDir() + "/flipped_bulk.kmi";
  WriteAll(bulk, bulk_bytes);
  const std::string foreign = DataPath(kSmallBvh);
  for (const std::string& index : {cut, flipped, foreign, bulk}) {
    SCOPED_TRACE(index);
    std::vector<std::string> args = {"query", "--index", index,
                                     DataPath(kSquatQuery)};
    if (index == bulk) args.push_back("--verify");
    const RunResult r = Kinematch(args);
    EXPECT_EQ(r.code, 1) << Describe(r);
    EXPECT_CONTAINS(r.err, index);
    if (index == bulk) {
      EXPECT_CONTAINS(r.err, "checksum mismatch in section");
    }
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
  const RunResult plain =
      Kinematch({"query", "--index", bulk, DataPath(kSquatQuery)});
  EXPECT_EQ(plain.code, 0) << Describe(plain);
  const RunResult info = Kinematch({"info", "--verify", bulk});
  EXPECT_EQ(info.code, 1) << Describe(info);
  EXPECT_CONTAINS(info.err, "checksum mismatch in section");
  EXPECT_EQ(Kinematch({"info", "--verify", *index_}).code, 0);
}

// bench load times --help, query, query --verify (and a baseline binary)
// as whole processes, each against --help in the same run. Timings are
// printed, never asserted; what is checked is the rows, the JSON record's
// consistency and that a failing baseline is an error.
TEST_F(CliTest, BenchLoadTimesEachProcessAgainstHelp) {
  ASSERT_EQ(build_->code, 0);
  const std::string json = TempDir() + "/bench_load.json";
  std::remove(json.c_str());
  const RunResult r = Kinematch(
      {"bench", "load", "--json", json, "--index", *index_, "--repeat", "2",
       "--query", DataPath(kSquatQuery), "--baseline", KinematchBinary()});
  ASSERT_EQ(r.code, 0) << Describe(r);
  for (const char* row :
       {"kinematch --help", "kinematch query ", "kinematch query --verify",
        "baseline query", "ratio to --help", "1.00x",
        "load average (1 min): "}) {
    EXPECT_CONTAINS(r.out, row);
  }
  const nlohmann::json j = nlohmann::json::parse(ReadAll(json), nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << ReadAll(json);
  EXPECT_EQ(j["workload"], "load");
  EXPECT_GT(j["help_process_ms"].get<double>(), 0);
  EXPECT_GT(j["query_faults"].get<double>(), 0);
  // The machine is shared: the load average beside the timings (Linux has
  // one; -1 where getloadavg has none).
  EXPECT_TRUE(j["load_average_before"].is_number());
  EXPECT_TRUE(j["load_average_after"].is_number());
  EXPECT_NEAR(
      j["query_to_help"].get<double>(),
      j["query_process_ms"].get<double>() / j["help_process_ms"].get<double>(),
      1e-3 * j["query_to_help"].get<double>() + 1e-3);
  const RunResult bad =
      Kinematch({"bench", "load", "--index", *index_, "--repeat", "1",
                 "--query", DataPath(kSquatQuery), "--baseline", "/bin/false"});
  EXPECT_EQ(bad.code, 1) << Describe(bad);
  EXPECT_CONTAINS(bad.err, "a process failed (/bin/false query)");
}

TEST_F(CliTest, QueryWithAMissingIndexIsExitOne) {
  const std::string missing = TempDir() + "/missing.kmi";
  const RunResult r =
      Kinematch({"query", "--index", missing, DataPath(kSquatQuery)});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, missing);
}

// ---------------------------------------------------------------------------
// build with bad inputs, usage errors, --help.

class CliBadFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = TempDir() + "/mixed";
    bad_dir_ = TempDir() + "/only-bad";
    std::filesystem::create_directories(dir_);
    std::filesystem::create_directories(bad_dir_);
    const std::string bvh = ReadAll(DataPath(kSmallBvh));
    ASSERT_GT(bvh.size(), 1000u);
    WriteAll(dir_ + "/good.bvh", bvh);
    for (const std::string& d : {dir_, bad_dir_}) {
      WriteAll(d + "/truncated.bvh", bvh.substr(0, bvh.size() / 2 + 7));
      WriteAll(d + "/garbage.bvh", "this is not a motion file\n\x01\x02\x03");
    }
  }
  std::string dir_, bad_dir_;
};

TEST_F(CliBadFilesTest, BadFilesAreListedAndSkipped) {
  const std::string out = TempDir() + "/mixed.kmi";
  const RunResult r = Kinematch({"build", "--out", out, dir_});
  ASSERT_EQ(r.code, 0) << Describe(r);
  EXPECT_CONTAINS(r.err, "truncated.bvh");
  EXPECT_CONTAINS(r.err, "garbage.bvh");
  EXPECT_CONTAINS(r.err, "indexed 1 motions");
  EXPECT_CONTAINS(r.err, "2 bad");
  const RunResult info = Kinematch({"info", out});
  ASSERT_EQ(info.code, 0) << Describe(info);
  EXPECT_CONTAINS(info.out, "motions        1 ");
}

TEST_F(CliBadFilesTest, StrictBuildFailsOnAnyBadFile) {
  const RunResult r = Kinematch(
      {"build", "--strict", "--out", TempDir() + "/strict.kmi", dir_});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, "truncated.bvh");
  EXPECT_CONTAINS(r.err, "garbage.bvh");
}

TEST_F(CliBadFilesTest, BuildOfOnlyBadFilesFailsAndWritesNothing) {
  const std::string out = TempDir() + "/none.kmi";
  const RunResult r = Kinematch({"build", "--out", out, bad_dir_});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, "truncated.bvh");
  EXPECT_CONTAINS(r.err, "garbage.bvh");
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(Cli, MissingInputPathIsExitOneNamingIt) {
  const std::string missing = TempDir() + "/no-such-file.bvh";
  const RunResult r =
      Kinematch({"build", "--out", TempDir() + "/x.kmi", missing});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, missing);
}

TEST(Cli, UsageErrorsAreExitTwo) {
  const std::vector<std::vector<std::string>> cases = {
      {},
      {"no-such-command"},
      {"build"},
      {"build", "--out", TempDir() + "/u.kmi"},
      {"build", "--bogus-flag", DataPath(kSmallAmc)},
      {"build", DataPath(kSmallAmc)},
      {"query", DataPath(kSmallAmc)},
      {"query", "--index", TempDir() + "/u.kmi", "--method", "nope",
       DataPath(kSmallAmc)},
      {"match", DataPath(kSmallAmc)},
      {"match", "--method", "nope", DataPath(kSmallAmc), DataPath(kSmallAmc)},
      {"reconstruct"},
      {"info"},
  };
  for (const auto& args : cases) {
    std::string joined;
    for (const std::string& a : args) joined += a + " ";
    SCOPED_TRACE(joined);
    const RunResult r = Kinematch(args);
    EXPECT_EQ(r.code, 2) << Describe(r);
    EXPECT_FALSE(r.err.empty());
  }
  EXPECT_FALSE(std::filesystem::exists(TempDir() + "/u.kmi"));
}

// serve binds real loopback sockets, then drains and exits 0 on SIGTERM and
// on SIGINT (what a process manager and Ctrl-C send).
TEST(Cli, ServeExitsZeroOnSigtermAndSigint) {
  const std::string index = TempDir() + "/serve.kmi";
  const RunResult b = Kinematch({"build", "--quiet", "--out", index,
                                 DataPath(kSmallAmc), DataPath(kSmallBvh)});
  ASSERT_EQ(b.code, 0) << Describe(b);
  for (const char* signal : {"TERM", "INT"}) {
    SCOPED_TRACE(signal);
    // Wildcard ports: the system picks free ones, serve logs what it bound.
    const std::string frames = "'tcp://127.0.0.1:*'";
    const std::string matches = "'tcp://127.0.0.1:*'";
    const std::string log = TempDir() + "/serve_" + signal + ".log";
    const std::string script =
        "'" + KinematchBinary() + "' serve --index '" + index + "' --frames " +
        frames + " --matches " + matches + " --stats-every 0 >'" + log +
        "' 2>&1 & pid=$!; sleep 1; kill -" + signal +
        " $pid; for i in $(seq 50); do kill -0 $pid 2>/dev/null || break; "
        "sleep 0.1; done; wait $pid";
    const std::string file = TempDir() + "/serve_" + signal + ".sh";
    WriteAll(file, script + "\n");
    const int status = std::system(("bash '" + file + "'").c_str());
    ASSERT_TRUE(WIFEXITED(status)) << ReadAll(log);
    EXPECT_EQ(WEXITSTATUS(status), 0) << ReadAll(log);
    // It was serving (both endpoints bound) before the signal, and drained.
    EXPECT_CONTAINS(ReadAll(log), "serving: frames on tcp://127.0.0.1:");
    EXPECT_CONTAINS(ReadAll(log), "draining");
  }
}

TEST(Cli, HelpIsExitZeroForEveryCommand) {
  for (const char* command : {"build", "query", "match", "reconstruct", "info",
                              "eval", "serve", "replay", "watch", "bench"}) {
    SCOPED_TRACE(command);
    const RunResult r = Kinematch({command, "--help"});
    EXPECT_EQ(r.code, 0) << Describe(r);
    EXPECT_CONTAINS(r.out + r.err, std::string("kinematch ") + command);
  }
  const RunResult top = Kinematch({"--help"});
  EXPECT_EQ(top.code, 0) << Describe(top);
  EXPECT_CONTAINS(top.out, "commands:");
}

// ---------------------------------------------------------------------------
// match.

TEST(Cli, MatchOfAMotionWithItselfIsZero) {
  for (const char* method : {"two-level", "ddtw"}) {
    SCOPED_TRACE(method);
    const RunResult r =
        Kinematch({"match", DataPath(kSmallAmc), DataPath(kSmallAmc), "--json",
                   "--repeat", "1", "--method", method});
    ASSERT_EQ(r.code, 0) << Describe(r);
    const std::vector<std::string> lines = Lines(r.out);
    ASSERT_EQ(lines.size(), 1u) << r.out;
    const Json obj = ParseLine(lines[0]);
    ASSERT_TRUE(obj.is_object()) << lines[0];
    const std::vector<std::string> keys = Keys(obj);
    ASSERT_GE(keys.size(), 2u);
    EXPECT_EQ(keys[0], "distance");
    EXPECT_EQ(keys[1], "seconds");
    EXPECT_LE(std::abs(Number(obj, "distance")), 1e-6);
    EXPECT_GE(Number(obj, "seconds"), 0);
    EXPECT_EQ(String(obj, "method"), method);
  }
}

TEST(Cli, MatchOfDifferentMotionsIsPositiveAndSymmetricForDdtw) {
  const std::string a = DataPath(kSmallAmc), b = DataPath(kSquatQuery);
  double d[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const RunResult r =
        Kinematch({"match", k == 0 ? a : b, k == 0 ? b : a, "--json",
                   "--repeat", "1", "--method", "ddtw", "--fps", "30"});
    ASSERT_EQ(r.code, 0) << Describe(r);
    const Json obj = ParseLine(Lines(r.out).at(0));
    ASSERT_TRUE(obj.is_object()) << r.out;
    d[k] = Number(obj, "distance");
  }
  EXPECT_GT(d[0], 0);
  EXPECT_NEAR(d[0], d[1], 1e-4 * d[0]);
}

// ---------------------------------------------------------------------------
// reconstruct.

// Mean over frames and joints of |a - b| in cm, joints paired by name.
double MeanErrorCm(const Motion& a, const Motion& b) {
  double sum = 0;
  int64_t n = 0;
  for (int j = 0; j < a.num_joints(); ++j) {
    const int k = b.skeleton.Find(a.skeleton.names[j]);
    EXPECT_GE(k, 0) << a.skeleton.names[j];
    if (k < 0) continue;
    for (int f = 0; f < a.num_frames; ++f) {
      sum += (a.joint(f, j) - b.joint(f, k)).cast<double>().norm() * 100.0;
      ++n;
    }
  }
  return n > 0 ? sum / n : 0;
}

TEST(Cli, ReconstructReportsTheErrorOfTheFileItWrites) {
  for (const char* input : {kSmallAmc, kSmallBvh}) {
    SCOPED_TRACE(input);
    const std::string out = TempDir() + "/rebuilt_" +
                            std::filesystem::path(input).stem().string() +
                            ".bvh";
    const RunResult r =
        Kinematch({"reconstruct", DataPath(input), "--out", out, "--json"});
    ASSERT_EQ(r.code, 0) << Describe(r);
    const std::vector<std::string> lines = Lines(r.out);
    ASSERT_EQ(lines.size(), 1u) << r.out;
    const Json obj = ParseLine(lines[0]);
    ASSERT_TRUE(obj.is_object()) << lines[0];
    const double mean_cm = Number(obj, "mean_cm");
    EXPECT_GT(mean_cm, 0);
    EXPECT_GE(Number(obj, "max_cm"), mean_cm);
    EXPECT_GT(Number(obj, "ratio"), 1);

    StatusOr<Motion> original = LoadMotionFile(DataPath(input));
    ASSERT_TRUE(original.ok()) << original.status().ToString();
    StatusOr<Motion> rebuilt = LoadMotionFile(out);
    ASSERT_TRUE(rebuilt.ok()) << rebuilt.status().ToString();
    EXPECT_EQ(rebuilt->num_frames, original->num_frames);
    EXPECT_EQ(rebuilt->num_joints(), original->num_joints());
    // Independent oracle: the error recomputed from the two files. The BVH's
    // decimal printing costs well under a micrometre.
    EXPECT_NEAR(MeanErrorCm(*original, *rebuilt), mean_cm,
                1e-3 + 1e-4 * mean_cm);
  }
}

TEST(Cli, ReconstructOfAMissingFileIsExitOne) {
  const std::string missing = TempDir() + "/missing.amc";
  const RunResult r = Kinematch(
      {"reconstruct", missing, "--out", TempDir() + "/never.bvh", "--json"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, missing);
  EXPECT_FALSE(std::filesystem::exists(TempDir() + "/never.bvh"));
}

// ---------------------------------------------------------------------------
// Invariance of retrieval (in-process, library path).

StatusOr<BodyMotion> ToBody(const Motion& motion) {
  StatusOr<std::vector<int>> map = MapToBody(motion.skeleton);
  if (!map.ok()) return map.status();
  return ExtractBody(motion, *map);
}

// Rotates every global position about +Y by `angle`, scales it by `scale`
// and translates it by `t` (metres).
Motion Transform(const Motion& m, float angle, float scale,
                 const Eigen::Vector3f& t) {
  Motion out = m;
  const Eigen::Matrix3f r =
      Eigen::AngleAxisf(angle, Eigen::Vector3f::UnitY()).toRotationMatrix();
  for (size_t i = 0; i + 2 < out.positions.size(); i += 3) {
    const Eigen::Vector3f p(m.positions[i], m.positions[i + 1],
                            m.positions[i + 2]);
    const Eigen::Vector3f q = scale * (r * p) + t;
    out.positions[i] = q.x();
    out.positions[i + 1] = q.y();
    out.positions[i + 2] = q.z();
  }
  for (Eigen::Vector3f& o : out.skeleton.offsets) o *= scale;
  return out;
}

TEST(Invariance, RankingIgnoresWhereFacingAndHowTallTheQueryIs) {
  DatabaseOptions options;
  Database db(options);
  for (const std::string& path : DevPaths()) {
    StatusOr<Motion> motion = LoadMotionFile(DataPath(path));
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    StatusOr<BodyMotion> body = ToBody(*motion);
    ASSERT_TRUE(body.ok()) << body.status().ToString();
    MotionInfo info;
    info.name = path;
    info.source_fps = motion->fps;
    info.source_frames = motion->num_frames;
    db.Add(std::move(info), AnalyzeMotion(*body, options));
  }
  ASSERT_EQ(db.num_motions(), 30);
  ASSERT_TRUE(db.BuildIndex().ok());

  for (const char* query : {kKickQuery, kSquatQuery}) {
    SCOPED_TRACE(query);
    StatusOr<Motion> original = LoadMotionFile(DataPath(query));
    ASSERT_TRUE(original.ok()) << original.status().ToString();
    const std::string moved_path =
        TempDir() + "/moved_" + std::filesystem::path(query).stem().string() +
        ".bvh";
    ASSERT_TRUE(
        WriteBvhPositions(Transform(*original, 1.0f, 1.2f, {3.0f, 0.0f, -2.0f}),
                          moved_path)
            .ok());
    StatusOr<Motion> moved = LoadMotionFile(moved_path);
    ASSERT_TRUE(moved.ok()) << moved.status().ToString();
    ASSERT_EQ(moved->num_frames, original->num_frames);
    // The copy really moved: its first root sample is metres away.
    ASSERT_GT((moved->joint(0, 0) - original->joint(0, 0)).norm(), 1.0f);
    StatusOr<BodyMotion> a = ToBody(*original);
    StatusOr<BodyMotion> b = ToBody(*moved);
    ASSERT_TRUE(a.ok() && b.ok());
    const AnalyzedMotion qa = AnalyzeMotion(*a, options);
    const AnalyzedMotion qb = AnalyzeMotion(*b, options);
    EXPECT_EQ(qa.num_intervals(), qb.num_intervals());
    EXPECT_EQ(qa.segments.size(), qb.segments.size());
    for (SearchMethod method :
         {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
      SCOPED_TRACE(method == SearchMethod::kTwoLevel ? "two-level"
                                                     : "exhaustive");
      SearchOptions so;
      so.method = method;
      so.top_k = 10;
      const std::vector<Hit> ha = db.Search(qa, so, nullptr);
      const std::vector<Hit> hb = db.Search(qb, so, nullptr);
      ASSERT_FALSE(ha.empty());
      ASSERT_EQ(hb.size(), ha.size());
      for (size_t r = 0; r < ha.size(); ++r) {
        EXPECT_EQ(hb[r].motion, ha[r].motion) << "rank " << r + 1;
        EXPECT_NEAR(hb[r].distance, ha[r].distance,
                    1e-3 * std::abs(ha[r].distance) + 1e-5)
            << "rank " << r + 1;
      }
    }
  }
}

}  // namespace
}  // namespace kinematch
