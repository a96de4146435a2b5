// One vocabulary across the CLI (issue 10, part 4): help CMD, --version,
// build --strict writes nothing, endpoints without a transport, query
// --quiet, info --json, reconstruct's units and --amc-fps, watch --json's
// window_frames, and exclusive end frames checked against known windows
// (whole files at rates that do not divide the feature rate, and crops).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::KinematchBinary;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;
using ::kinematch::testing::WriteAll;
using Json = nlohmann::json;

const char kBandai[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_bow_normal_001.bvh";  // 30 Hz
const char kAmc[] = "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc";  // 120
const char kMocapbank[] = "peer/test_mocapbank.bvh";  // 30.0003 Hz, 455 frames
const char kMixamo[] = "peer/test_freebvh.bvh";       // 30.00003 Hz

std::vector<Json> JsonLines(const std::string& text) {
  std::vector<Json> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    Json j = Json::parse(line, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << line;
    out.push_back(j);
  }
  return out;
}

// Frames of a motion file, from `info --json`.
int FramesOf(const std::string& path) {
  const RunResult r = Kinematch({"info", "--json", path});
  EXPECT_EQ(r.code, 0) << Describe(r);
  return JsonLines(r.out).at(0).at("frames").get<int>();
}

class VocabularyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    index_ = new std::string(TempDir() + "/vocab.kmi");
    const RunResult r =
        Kinematch({"build", "--quiet", "--out", *index_, DataPath(kBandai),
                   DataPath(kAmc), DataPath(kMocapbank), DataPath(kMixamo)});
    ASSERT_EQ(r.code, 0) << Describe(r);
  }
  static void TearDownTestSuite() { delete index_; }
  static std::string* index_;
};
std::string* VocabularyTest::index_ = nullptr;

TEST(Vocabulary, HelpCmdPrintsThatCommandsHelp) {
  for (const std::vector<std::string>& cmd : {std::vector<std::string>{"query"},
                                              {"build"},
                                              {"info"},
                                              {"plot", "match"}}) {
    std::vector<std::string> help = {"help"}, direct = cmd;
    help.insert(help.end(), cmd.begin(), cmd.end());
    direct.push_back("--help");
    const RunResult a = Kinematch(help), b = Kinematch(direct);
    EXPECT_EQ(a.code, 0) << Describe(a);
    EXPECT_EQ(a.out, b.out);
    EXPECT_EQ(a.out.rfind("usage: kinematch " + cmd[0], 0), 0u) << a.out;
  }
  const RunResult top = Kinematch({"help"});
  EXPECT_EQ(top.code, 0);
  EXPECT_NE(top.out.find("commands:"), std::string::npos);
  const RunResult bad = Kinematch({"help", "nosuch"});
  EXPECT_EQ(bad.code, 2) << Describe(bad);
  EXPECT_NE(bad.err.find("unknown command 'nosuch'"), std::string::npos);
}

TEST(Vocabulary, VersionIsPrintedBothWays) {
  const RunResult a = Kinematch({"--version"}), b = Kinematch({"version"});
  EXPECT_EQ(a.code, 0);
  EXPECT_EQ(a.out, b.out);
  EXPECT_TRUE(std::regex_match(
      a.out, std::regex("kinematch [0-9]+\\.[0-9]+\\.[0-9]+\n")))
      << a.out;
}

TEST(Vocabulary, StrictBuildWithABadFileWritesNoIndex) {
  const std::string dir = TempDir() + "/strict";
  std::filesystem::create_directories(dir);
  WriteAll(dir + "/bad.bvh", "HIERARCHY\nROOT Hips\n{\n");
  const std::string out = dir + "/s.kmi";
  const RunResult strict = Kinematch(
      {"build", "--quiet", "--strict", "--out", out, DataPath(kBandai), dir});
  EXPECT_EQ(strict.code, 1) << Describe(strict);
  EXPECT_NE(strict.err.find("bad.bvh"), std::string::npos) << strict.err;
  EXPECT_NE(strict.err.find("not written"), std::string::npos) << strict.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  // An index already there is left as it was.
  WriteAll(out, "previous");
  EXPECT_EQ(Kinematch({"build", "--quiet", "--strict", "--out", out,
                       DataPath(kBandai), dir})
                .code,
            1);
  EXPECT_EQ(ReadAll(out), "previous");
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos)
        << entry.path();
  }
  // Without --strict the good file is indexed, exit 0.
  const RunResult lax =
      Kinematch({"build", "--quiet", "--out", out, DataPath(kBandai), dir});
  EXPECT_EQ(lax.code, 0) << Describe(lax);
  EXPECT_NE(ReadAll(out), "previous");
}

TEST(Vocabulary, EndpointsWithoutATransportNameTcp) {
  const RunResult r =
      Kinematch({"replay", "--to", "127.0.0.1:5855", DataPath(kBandai)});
  EXPECT_EQ(r.code, 2) << Describe(r);
  EXPECT_NE(r.err.find("did you mean tcp://127.0.0.1:5855?"), std::string::npos)
      << r.err;
  const RunResult w = Kinematch({"watch", "--from", "localhost:5856"});
  EXPECT_EQ(w.code, 2) << Describe(w);
  EXPECT_NE(w.err.find("tcp://localhost:5856"), std::string::npos) << w.err;
  const RunResult s = Kinematch({"serve", "--index", "x.kmi", "--frames",
                                 "tcp://127.0.0.1:1", "--matches", "5856"});
  EXPECT_EQ(s.code, 2) << Describe(s);
  EXPECT_NE(s.err.find("--matches 5856 is not a ZeroMQ endpoint"),
            std::string::npos)
      << s.err;
}

TEST_F(VocabularyTest, QueryQuietPrintsOnlyTheHits) {
  const RunResult loud =
      Kinematch({"query", "--json", "--index", *index_, DataPath(kBandai)});
  const RunResult quiet = Kinematch(
      {"query", "--json", "--quiet", "--index", *index_, DataPath(kBandai)});
  ASSERT_EQ(quiet.code, 0) << Describe(quiet);
  EXPECT_FALSE(loud.err.empty());
  EXPECT_EQ(quiet.err, "");
  EXPECT_EQ(quiet.out, loud.out);
  EXPECT_FALSE(quiet.out.empty());
  // Errors are still printed.
  const RunResult missing = Kinematch(
      {"query", "--quiet", "--index", *index_, TempDir() + "/none.bvh"});
  EXPECT_EQ(missing.code, 1);
  EXPECT_FALSE(missing.err.empty());
}

TEST_F(VocabularyTest, InfoJsonAgreesWithTheTextForm) {
  const RunResult text = Kinematch({"info", *index_});
  const RunResult json = Kinematch({"info", "--json", *index_});
  ASSERT_EQ(json.code, 0) << Describe(json);
  const std::vector<Json> j = JsonLines(json.out);
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0].at("kind"), "index");
  EXPECT_EQ(j[0].at("motions"), 4);
  EXPECT_NE(text.out.find("motions        4 ("), std::string::npos);
  EXPECT_NE(text.out.find("written by     " +
                          j[0].at("written_by").get<std::string>()),
            std::string::npos)
      << text.out;
  const RunResult file = Kinematch({"info", "--json", DataPath(kBandai)});
  const Json f = JsonLines(file.out).at(0);
  EXPECT_EQ(f.at("kind"), "motion");
  EXPECT_EQ(f.at("rig"), "Bandai-Namco");
  EXPECT_EQ(f.at("body_map").at("pelvis"), "Hips");
  EXPECT_EQ(f.at("joints"), 22);
}

TEST(Vocabulary, ReconstructTauIsInBodySizesAndTheAmcRateIsAmcFps) {
  const std::string amc = DataPath(kAmc);
  const RunResult info = Kinematch({"info", "--json", amc});
  const double body = JsonLines(info.out).at(0).at("body_size_m").get<double>();
  ASSERT_GT(body, 1.0);
  auto run = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> args = {"reconstruct", amc, "--json", "--tau",
                                     "0.01"};
    args.insert(args.end(), extra.begin(), extra.end());
    const RunResult r = Kinematch(args);
    EXPECT_EQ(r.code, 0) << Describe(r);
    Json j = JsonLines(r.out).at(0);
    j.erase("compress_us_per_frame");  // a timing
    return j;
  };
  const Json a = run({"--amc-fps", "120"});
  EXPECT_DOUBLE_EQ(a.at("tau").get<double>(), 0.01);
  EXPECT_NEAR(a.at("body_size_m").get<double>(), body, 1e-5);
  EXPECT_NEAR(a.at("tau_cm").get<double>(), 0.01 * body * 100, 1e-4);
  EXPECT_EQ(run({"--fps", "120"}), a);  // the old spelling, an alias
  // The rate reaches the loader under both spellings.
  for (const char* flag : {"--amc-fps", "--fps"}) {
    const RunResult r = Kinematch({"reconstruct", amc, flag, "60"});
    EXPECT_EQ(r.code, 0) << Describe(r);
    EXPECT_NE(r.out.find("joints, 60 Hz, tau 0.0065 body sizes"),
              std::string::npos)
        << r.out;
  }
  // A smaller body-size tau cuts more intervals.
  const Json fine = run({"--tau", "0.002"});
  EXPECT_GT(fine.at("intervals").get<int>(), a.at("intervals").get<int>());
}

// Every file queried whole finds itself as [0, frames), for both methods;
// the mocapbank rate (30.0003 Hz) leaves 455 frames as 454 feature frames.
TEST_F(VocabularyTest, SelfQueriesEndAtTheFilesFrameCount) {
  for (const char* rel : {kBandai, kAmc, kMocapbank, kMixamo}) {
    const std::string path = DataPath(rel);
    const int frames = FramesOf(path);
    for (const char* method : {"two-level", "exhaustive"}) {
      SCOPED_TRACE(std::string(rel) + " " + method);
      const RunResult r = Kinematch({"query", "--json", "--quiet", "--method",
                                     method, "--index", *index_, path});
      ASSERT_EQ(r.code, 0) << Describe(r);
      const Json top = JsonLines(r.out).at(0);
      EXPECT_EQ(top.at("motion"), path);
      EXPECT_EQ(top.at("start"), 0);
      EXPECT_EQ(top.at("end"), frames);
      EXPECT_EQ(top.at("distance"), 0);
    }
  }
}

// A crop [A, B) of an indexed file is found as exactly [A, B) by the
// exhaustive search (the oracle: the window the query was cut from). At
// 120 Hz every 4th source frame is a feature frame, so the crops start and
// end on multiples of 4; a crop to the end of the mocapbank file (30.0003 Hz)
// ends at its frame count. (Crops inside files whose rate is a rounded
// 30 Hz, e.g. Bandai's 30.00003, lose their last frame in the resampler:
// see docs/design.md, "Frame numbers".)
TEST_F(VocabularyTest, CropsAreFoundAsTheirExactWindow) {
  const std::vector<std::pair<const char*, std::vector<std::pair<int, int>>>>
      cases = {{kAmc, {{0, 40}, {8, 64}, {20, 80}, {4, 82}}},
               {kMocapbank, {{350, 455}}}};
  for (const auto& [rel, ranges] : cases) {
    const std::string path = DataPath(rel);
    const int frames = FramesOf(path);
    for (const auto& [a, b] : ranges) {
      SCOPED_TRACE(std::string(rel) + " " + std::to_string(a) + ":" +
                   std::to_string(b));
      ASSERT_LE(b, frames);
      const RunResult r = Kinematch(
          {"query", "--json", "--quiet", "--method", "exhaustive", "--match",
           "window", "--range", std::to_string(a) + ":" + std::to_string(b),
           "--index", *index_, path});
      ASSERT_EQ(r.code, 0) << Describe(r);
      const Json top = JsonLines(r.out).at(0);
      EXPECT_EQ(top.at("motion"), path);
      EXPECT_EQ(top.at("start"), a);
      EXPECT_EQ(top.at("end"), b);
      // Not 0: a crop's features are normalised from its own first frame.
    }
  }
}

// serve + replay + watch --json over ipc endpoints in this test's own
// folder: every MatchSet carries window_frames, and it is the frames from
// window_first_seq to seq.
TEST_F(VocabularyTest, WatchJsonCarriesWindowFrames) {
  const std::string dir = TempDir() + "/watch";
  std::filesystem::create_directories(dir);
  const std::string frames = "ipc://" + dir + "/f.ipc";
  const std::string matches = "ipc://" + dir + "/m.ipc";
  const std::string km = "'" + KinematchBinary() + "'";
  const std::string script =
      km + " serve --index '" + *index_ + "' --frames '" + frames +
      "' --matches '" + matches + "' --stats-every 0 >'" + dir +
      "/serve.log' 2>&1 & spid=$!\n" + km + " watch --json --from '" + matches +
      "' --count 3 --timeout 30 >'" + dir + "/watch.out' 2>'" + dir +
      "/watch.err' & wpid=$!\n" + km + " replay --to '" + frames +
      "' --rate 4 --delay 1 --loop --max-frames 2000 '" + DataPath(kBandai) +
      "' >'" + dir + "/replay.log' 2>&1 & rpid=$!\n" +
      "wait $wpid; wrc=$?\nkill $rpid $spid 2>/dev/null\nwait $rpid $spid\n"
      "exit $wrc\n";
  WriteAll(dir + "/run.sh", script);
  const int status =
      std::system(("timeout 120 bash '" + dir + "/run.sh'").c_str());
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0)
      << ReadAll(dir + "/watch.err") << ReadAll(dir + "/serve.log");
  // watch also prints SessionStatus and event lines ("type":"status",
  // "type":"event"); --count
  // counts MatchSets.
  std::vector<Json> sets;
  for (const Json& line : JsonLines(ReadAll(dir + "/watch.out"))) {
    if (!line.contains("type")) sets.push_back(line);
  }
  ASSERT_EQ(sets.size(), 3u) << ReadAll(dir + "/serve.log");
  for (const Json& s : sets) {
    ASSERT_TRUE(s.contains("window_frames")) << s.dump();
    EXPECT_EQ(s.at("window_frames").get<uint64_t>(),
              s.at("seq").get<uint64_t>() -
                  s.at("window_first_seq").get<uint64_t>() + 1)
        << s.dump();
    EXPECT_GT(s.at("window_frames").get<uint64_t>(), 0u);
  }
}

}  // namespace
}  // namespace kinematch
