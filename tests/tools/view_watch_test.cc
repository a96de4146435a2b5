// tests/tools/view_watch_test.cc: `kinematch view` writes a self-contained
// page whose data is right (a motion matched against itself plays along the
// diagonal: the DTW path of identical sequences is the identity), and
// `kinematch watch` prints the SessionStatus a service publishes for a rig
// it cannot map, over loopback (serve and watch as processes, frames from
// this test).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "stream/match_publisher.h"
#include "tests/test_data.h"

// After the project's headers: httplib.h (with OpenSSL) breaks Eigen's
// headers when it comes first.
#include <httplib.h>  // NOLINT(build/include_order)

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::KinematchBinary;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;

const char kBow[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_bow_normal_001.bvh";
const char kWalk[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_walk_normal_001.bvh";
const char kHop[] = "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc";

// The KM_DATA object inlined in a viewer page.
nlohmann::json PageData(const std::string& html) {
  const std::string mark = "window.KM_DATA = ";
  const size_t a = html.find(mark);
  if (a == std::string::npos) return nullptr;
  const size_t b = html.find("</script>", a);
  std::string js = html.substr(a + mark.size(), b - a - mark.size());
  while (!js.empty() && (js.back() == '\n' || js.back() == ';')) js.pop_back();
  return nlohmann::json::parse(js, nullptr, false);
}

void ExpectSelfContained(const std::string& html) {
  for (const char* bad : {"http:", "https:", "src=", "fetch("}) {
    EXPECT_EQ(html.find(bad), std::string::npos) << bad;
  }
  EXPECT_NE(html.find("KM_SET_DATA"), std::string::npos);  // script inline
}

TEST(View, AMotionMatchedAgainstItselfPlaysAlongTheDiagonal) {
  const std::string index = TempDir() + "/view.kmi";
  RunResult r = Kinematch({"build", "--quiet", "--out", index, DataPath(kBow),
                           DataPath(kWalk), DataPath(kHop)});
  ASSERT_EQ(r.code, 0) << Describe(r);
  const std::string out = TempDir() + "/view_self.html";
  r = Kinematch({"view", DataPath(kWalk), "--index", index, "--out", out,
                 "--top", "2", "--root", ""});
  ASSERT_EQ(r.code, 0) << Describe(r);
  const std::string html = ReadAll(out);
  ExpectSelfContained(html);
  const nlohmann::json d = PageData(html);
  ASSERT_TRUE(d.is_object()) << html.substr(0, 500);
  ASSERT_EQ(d["figures"].size(), 3u);
  const nlohmann::json& q = d["figures"][0];
  const nlohmann::json& self = d["figures"][1];
  const int steps = d["steps"];
  EXPECT_EQ(q["frames"].size(), static_cast<size_t>(steps));
  EXPECT_EQ(q["total"], steps);
  // The best match is the query's own file, its whole length, distance 0.
  EXPECT_NE(self["lines"][2].get<std::string>().find("walk_normal_001"),
            std::string::npos)
      << self.dump().substr(0, 300);
  EXPECT_EQ(self["lines"][0], "distance 0");
  EXPECT_EQ(self["window"][0], 0);
  EXPECT_EQ(self["window"][1], steps);
  EXPECT_EQ(self["total"], steps);
  ASSERT_EQ(self["path"].size(), static_cast<size_t>(steps));
  for (int i = 0; i < steps; ++i) {
    ASSERT_EQ(self["path"][i], i) << "step " << i;
    ASSERT_EQ(q["path"][i], i);
  }
  // The same poses (the file drawn twice): pose arrays of 19 x 3 numbers.
  for (int i = 0; i < steps; i += 17) {
    ASSERT_EQ(q["frames"][i].size(), 57u);
    EXPECT_EQ(q["frames"][i], self["frames"][i]) << "frame " << i;
  }
  // The other match: its path stays in its window and never goes back.
  const nlohmann::json& other = d["figures"][2];
  const int w0 = other["window"][0], w1 = other["window"][1];
  int prev = w0;
  for (const auto& f : other["path"]) {
    const int v = f;
    EXPECT_GE(v, prev);
    EXPECT_LT(v, w1);
    prev = v;
  }
  EXPECT_EQ(other["path"][0], w0);
  EXPECT_EQ(other["path"][steps - 1], w1 - 1);
  // Timelines: intervals tile [0, total) in order.
  int end = 0;
  for (const auto& iv : q["intervals"]) {
    EXPECT_EQ(iv[0], end);
    end = iv[1];
  }
  EXPECT_EQ(end, steps);
}

TEST(View, AFileAloneIsOneFigure) {
  const std::string out = TempDir() + "/view_file.html";
  RunResult r = Kinematch({"view", DataPath(kHop), "--out", out});
  ASSERT_EQ(r.code, 0) << Describe(r);
  const std::string html = ReadAll(out);
  ExpectSelfContained(html);
  const nlohmann::json d = PageData(html);
  ASSERT_TRUE(d.is_object());
  ASSERT_EQ(d["figures"].size(), 1u);
  EXPECT_EQ(d["figures"][0]["frames"].size(),
            static_cast<size_t>(d["steps"].get<int>()));
  EXPECT_GT(d["figures"][0]["segments"].size(), 0u);
  EXPECT_EQ(d["bones"].size(), 18u);  // 19 body joints, one root
}

TEST(View, BadUseIsAnError) {
  EXPECT_EQ(Kinematch({"view", DataPath(kHop)}).code, 2);  // no --out
  EXPECT_EQ(Kinematch({"view", "--out", TempDir() + "/x.html"}).code, 2);
  EXPECT_EQ(Kinematch({"view", DataPath(kHop), "--out", TempDir() + "/x.html",
                       "--index", TempDir() + "/none.kmi"})
                .code,
            1);
  const RunResult r =
      Kinematch({"view", TempDir() + "/missing.bvh", "--out", "/tmp/y.html"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("missing.bvh"), std::string::npos) << Describe(r);
}

// serve and watch as processes; this test is the client with a rig that
// does not map (Bandai's with the left hand and right foot renamed).
TEST(Watch, PrintsTheStatusOfAnUnmappableRig) {
  const std::string index = TempDir() + "/watch.kmi";
  RunResult b = Kinematch(
      {"build", "--quiet", "--out", index, DataPath(kBow), DataPath(kHop)});
  ASSERT_EQ(b.code, 0) << Describe(b);
  const std::string log = TempDir() + "/watch_serve.log";
  const std::string wout = TempDir() + "/watch.out";
  const pid_t serve = fork();
  ASSERT_GE(serve, 0);
  if (serve == 0) {
    const std::string cmd = "exec '" + KinematchBinary() + "' serve --index '" +
                            index +
                            "' --frames 'tcp://127.0.0.1:*' --matches "
                            "'tcp://127.0.0.1:*' --stats-every 0 >'" +
                            log + "' 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  std::string frames_ep, matches_ep;
  const std::regex re(
      "serving: frames on (tcp://127\\.0\\.0\\.1:[0-9]+), matches on "
      "(tcp://127\\.0\\.0\\.1:[0-9]+)");
  for (int i = 0; i < 300 && frames_ep.empty(); ++i) {
    std::smatch m;
    const std::string text = ReadAll(log);
    if (std::regex_search(text, m, re)) {
      frames_ep = m[1];
      matches_ep = m[2];
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  pid_t watch = -1;
  if (!frames_ep.empty()) {
    watch = fork();
    if (watch == 0) {
      const std::string cmd =
          "exec '" + KinematchBinary() + "' watch --from " + matches_ep +
          " --json --timeout 60 --http 127.0.0.1:0 >'" + wout + "' 2>&1";
      execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  std::string printed;
  if (watch > 0) {
    StatusOr<Motion> m = LoadMotionFile(DataPath(kBow));
    ASSERT_TRUE(m.ok());
    Skeleton alien = m->skeleton;
    for (std::string& n : alien.names) {
      if (n == "Hand_L") n = "Paw_L";
      if (n == "Foot_R") n = "Hoof_R";
    }
    FramePublisher pub;
    PublisherOptions p;
    p.endpoint = frames_ep;
    p.connect = true;
    ASSERT_TRUE(pub.Open(p).ok());
    WireEncoder enc;
    FrameData d;
    d.session = "ue-take";
    d.fps = static_cast<float>(m->fps);
    d.skeleton = &alien;
    d.positions = m->frame(0);
    d.num_positions = static_cast<size_t>(m->num_joints()) * 3;
    // Until watch has printed it (both subscriptions take a moment).
    for (int i = 0; i < 300; ++i) {
      d.seq = i + 1;
      pub.Publish(FrameTopic("ue-take"), enc.EncodeFrame(d));
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      printed = ReadAll(wout);
      if (printed.find("unmappable_skeleton") != std::string::npos) break;
    }
  }
  // The live page (watch --http) marks the session and says why.
  nlohmann::json state;
  std::smatch pm;
  if (std::regex_search(
          printed, pm,
          std::regex("live page on http://127\\.0\\.0\\.1:([0-9]+)/"))) {
    httplib::Client http("127.0.0.1", std::stoi(pm[1]));
    http.set_read_timeout(30, 0);
    for (int i = 0; i < 100; ++i) {
      auto res = http.Get("/state");
      if (res && res->status == 200) {
        state = nlohmann::json::parse(res->body, nullptr, false);
        if (state.is_object() && !state["figures"].empty() &&
            state["figures"][0].value("alert", false))
          break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  // A rig that maps: its MatchSets carry the v1.3 Match fields.
  double bow_fps = 0;
  if (watch > 0) {
    StatusOr<Motion> m = LoadMotionFile(DataPath(kBow));
    if (m.ok()) {
      bow_fps = m->fps;
      FramePublisher pub;
      PublisherOptions p;
      p.endpoint = frames_ep;
      p.connect = true;
      WireEncoder enc;
      FrameData d;
      d.session = "bow-take";
      d.fps = static_cast<float>(m->fps);
      d.skeleton = &m->skeleton;
      d.num_positions = static_cast<size_t>(m->num_joints()) * 3;
      const bool open = pub.Open(p).ok();
      for (int i = 0; open && i < 900; ++i) {
        d.seq = i + 1;
        d.positions = m->frame(i % m->num_frames);
        pub.Publish(FrameTopic("bow-take"), enc.EncodeFrame(d));
        std::this_thread::sleep_for(std::chrono::milliseconds(33));
        if (i % 15 == 0) {
          printed = ReadAll(wout);
          if (printed.find("\"session\":\"bow-take\",\"seq\"") !=
              std::string::npos) {
            break;
          }
        }
      }
    }
  }
  if (watch > 0) kill(watch, SIGTERM);
  kill(serve, SIGTERM);
  int st = 0;
  if (watch > 0) waitpid(watch, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << printed;
  waitpid(serve, &st, 0);
  ASSERT_FALSE(frames_ep.empty()) << ReadAll(log);
  // One JSON line per status: the drop names the joints the rig lacks.
  bool found = false;
  for (size_t a = 0; a < printed.size();) {
    size_t e = printed.find('\n', a);
    if (e == std::string::npos) e = printed.size();
    const nlohmann::json j =
        nlohmann::json::parse(printed.substr(a, e - a), nullptr, false);
    a = e + 1;
    if (!j.is_object() || j.value("type", "") != "status") continue;
    if (j["session"] != "ue-take") continue;  // bow-take's: accepted
    if (j["reason"] == "unmappable_skeleton") {
      found = true;
      EXPECT_EQ(j["state"], "dropped");
      const std::string detail = j["detail"];
      EXPECT_NE(detail.find("l_wrist"), std::string::npos) << detail;
      EXPECT_NE(detail.find("r_ankle"), std::string::npos) << detail;
    }
  }
  EXPECT_TRUE(found) << printed;
  // watch --json prints each match's confidence (null when the index has no
  // calibration, else in [0, 1]), label and the source rate of the motion.
  int with_matches = 0;
  for (size_t a = 0; a < printed.size();) {
    size_t e = printed.find('\n', a);
    if (e == std::string::npos) e = printed.size();
    const nlohmann::json j =
        nlohmann::json::parse(printed.substr(a, e - a), nullptr, false);
    a = e + 1;
    if (!j.is_object() || !j.contains("matches") || j["matches"].empty()) {
      continue;
    }
    ++with_matches;
    EXPECT_EQ(j["session"], "bow-take");
    for (const nlohmann::json& match : j["matches"]) {
      ASSERT_TRUE(match.contains("confidence")) << match.dump();
      if (!match["confidence"].is_null()) {
        EXPECT_GE(match["confidence"].get<double>(), 0.0) << match.dump();
        EXPECT_LE(match["confidence"].get<double>(), 1.0) << match.dump();
      }
      EXPECT_TRUE(match["label"].is_string()) << match.dump();
      // The two indexed files: Bandai at its rate, HDM05 at 120 Hz.
      const double fps = match["fps"].get<double>();
      const bool bow =
          match["motion"].get<std::string>().find("bow") != std::string::npos;
      EXPECT_NEAR(fps, bow ? bow_fps : 120.0, 1e-3) << match.dump();
    }
  }
  EXPECT_GT(with_matches, 0) << printed;
  ASSERT_TRUE(state.is_object()) << printed;
  ASSERT_FALSE(state["figures"].empty()) << state.dump();
  const nlohmann::json& fig = state["figures"][0];
  EXPECT_EQ(fig["heading"], "session ue-take");
  EXPECT_EQ(fig.value("alert", false), true) << fig.dump();
  EXPECT_NE(fig["lines"].dump().find("l_wrist"), std::string::npos)
      << fig.dump();
  EXPECT_TRUE(fig["frames"].empty());  // its rig maps to no skeleton
}

}  // namespace
}  // namespace kinematch
