// End-to-end tests of `kinematch plot` (intervals, match, curves): the binary
// is run on real data, its SVG is parsed by a minimal XML reader (balanced
// tags, attributes, entities) and its content checked against the library:
// one green block per kinetic interval AnalyzeMotion finds, one row per
// match with the labels `kinematch query` ranks, one polyline per series.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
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

const char kWalk[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_walk_normal_001.bvh";
const char kHop[] = "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc";
const char kKickQuery[] = "hdm05/train/6/HDM_dg_kickLFront1Reps_013_120.amc";

// ---------------------------------------------------------------------------
// A minimal XML reader: elements with attributes, balanced tags, entities.

struct Element {
  std::string name;
  std::map<std::string, std::string> attrs;
  int parent = -1;
};

struct XmlDoc {
  std::vector<Element> elements;  // document order; [0] is the root
  std::string error;

  std::vector<const Element*> Find(const std::string& name,
                                   const std::string& cls = "") const {
    std::vector<const Element*> out;
    for (const Element& e : elements) {
      if (e.name != name) continue;
      auto it = e.attrs.find("class");
      if (!cls.empty() && (it == e.attrs.end() || it->second != cls)) continue;
      out.push_back(&e);
    }
    return out;
  }
};

bool CheckEntities(const std::string& text, std::string* error) {
  for (size_t i = text.find('&'); i != std::string::npos;
       i = text.find('&', i + 1)) {
    const size_t semi = text.find(';', i);
    if (semi == std::string::npos || semi - i > 8 || semi == i + 1) {
      *error = "bad entity at " + std::to_string(i);
      return false;
    }
    for (size_t k = i + 1; k < semi; ++k) {
      if (!std::isalnum(static_cast<unsigned char>(text[k])) &&
          text[k] != '#') {
        *error = "bad entity at " + std::to_string(i);
        return false;
      }
    }
  }
  return true;
}

XmlDoc ParseXml(const std::string& s) {
  XmlDoc doc;
  std::vector<int> stack;
  size_t i = 0;
  bool closed_root = false;
  auto fail = [&](const std::string& what) {
    doc.error = what + " at byte " + std::to_string(i);
    return doc;
  };
  while (i < s.size()) {
    const size_t lt = s.find('<', i);
    const std::string text = s.substr(i, lt == std::string::npos ? lt : lt - i);
    if (!CheckEntities(text, &doc.error)) return doc;
    if (stack.empty() &&
        text.find_first_not_of(" \t\r\n") != std::string::npos) {
      return fail("text outside the root");
    }
    if (lt == std::string::npos) break;
    i = lt;
    if (s.compare(i, 5, "<?xml") == 0) {
      const size_t e = s.find("?>", i);
      if (e == std::string::npos || i != 0) return fail("bad XML declaration");
      i = e + 2;
      continue;
    }
    if (s.compare(i, 4, "<!--") == 0) {
      const size_t e = s.find("-->", i);
      if (e == std::string::npos) return fail("unterminated comment");
      i = e + 3;
      continue;
    }
    const size_t gt = s.find('>', i);
    if (gt == std::string::npos) return fail("unterminated tag");
    std::string tag = s.substr(i + 1, gt - i - 1);
    i = gt + 1;
    if (!tag.empty() && tag[0] == '/') {
      const std::string name = tag.substr(1);
      if (stack.empty() || doc.elements[stack.back()].name != name) {
        return fail("unbalanced </" + name + ">");
      }
      stack.pop_back();
      if (stack.empty()) closed_root = true;
      continue;
    }
    const bool self_closing = !tag.empty() && tag.back() == '/';
    if (self_closing) tag.pop_back();
    if (closed_root) return fail("second root element");
    Element e;
    size_t k = 0;
    while (k < tag.size() &&
           !std::isspace(static_cast<unsigned char>(tag[k]))) {
      e.name += tag[k++];
    }
    if (e.name.empty()) return fail("empty tag name");
    while (true) {
      while (k < tag.size() && std::isspace(static_cast<unsigned char>(tag[k])))
        ++k;
      if (k >= tag.size()) break;
      const size_t eq = tag.find('=', k);
      if (eq == std::string::npos || eq + 1 >= tag.size() ||
          tag[eq + 1] != '"') {
        return fail("bad attribute in <" + e.name + ">");
      }
      const std::string key = tag.substr(k, eq - k);
      const size_t close = tag.find('"', eq + 2);
      if (close == std::string::npos) return fail("unterminated attribute");
      const std::string value = tag.substr(eq + 2, close - eq - 2);
      if (value.find('<') != std::string::npos ||
          !CheckEntities(value, &doc.error)) {
        return fail("bad attribute value");
      }
      if (e.attrs.count(key)) return fail("duplicate attribute " + key);
      e.attrs[key] = value;
      k = close + 1;
    }
    e.parent = stack.empty() ? -1 : stack.back();
    doc.elements.push_back(e);
    if (!self_closing)
      stack.push_back(static_cast<int>(doc.elements.size()) - 1);
    if (self_closing && stack.empty()) closed_root = true;
  }
  if (!stack.empty())
    return fail("unclosed <" + doc.elements[stack.back()].name + ">");
  if (doc.elements.empty()) return fail("no element");
  return doc;
}

// Parses the SVG at `path` and checks the root; returns the document.
XmlDoc ReadSvg(const std::string& path) {
  const std::string text = ReadAll(path);
  XmlDoc doc = ParseXml(text);
  EXPECT_EQ(doc.error, "") << path;
  if (!doc.error.empty()) return doc;
  const Element& root = doc.elements[0];
  EXPECT_EQ(root.name, "svg");
  EXPECT_EQ(root.attrs.count("xmlns"), 1u);
  EXPECT_GT(std::atof(root.attrs.count("width") ? root.attrs.at("width").c_str()
                                                : "0"),
            100);
  EXPECT_GT(
      std::atof(root.attrs.count("height") ? root.attrs.at("height").c_str()
                                           : "0"),
      100);
  EXPECT_EQ(root.attrs.count("viewBox"), 1u);
  if (root.attrs.count("viewBox") == 0) return doc;
  EXPECT_EQ(root.attrs.at("viewBox"),
            "0 0 " + root.attrs.at("width") + " " + root.attrs.at("height"));
  return doc;
}

StatusOr<BodyMotion> LoadBodyMotion(const std::string& path) {
  LoadOptions lo;
  lo.amc_fps = 120;
  StatusOr<Motion> m = LoadMotionFile(path, lo);
  if (!m.ok()) return m.status();
  StatusOr<std::vector<int>> map = MapToBody(m->skeleton);
  if (!map.ok()) return map.status();
  return ExtractBody(*m, *map);
}

// ---------------------------------------------------------------------------
// plot intervals

TEST(PlotIntervals, OneGreenBlockPerKineticIntervalAndOneBandPerSegment) {
  struct Case {
    const char* file;
    std::vector<std::string> flags;
    FeatureSet set;
    double tau;
    int max_frames;
  };
  const std::vector<Case> cases = {
      {kWalk,
       {},
       FeatureSet::kF15,
       DatabaseOptions().ki.tau,
       static_cast<int>(std::lround(DatabaseOptions().interval_max_seconds *
                                    DatabaseOptions().normalize.fps))},
      {kKickQuery,
       {"--feature-set", "F30", "--tau", "0.005", "--ki-max-frames", "0"},
       FeatureSet::kF30,
       0.005,
       0},
  };
  int n = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.file);
    const std::string out =
        TempDir() + "/intervals" + std::to_string(++n) + ".svg";
    std::vector<std::string> args = {"plot", "intervals", DataPath(c.file),
                                     "--out", out};
    args.insert(args.end(), c.flags.begin(), c.flags.end());
    const RunResult r = Kinematch(args);
    ASSERT_EQ(r.code, 0) << Describe(r);
    const XmlDoc doc = ReadSvg(out);
    ASSERT_EQ(doc.error, "");

    StatusOr<BodyMotion> body = LoadBodyMotion(DataPath(c.file));
    ASSERT_TRUE(body.ok()) << body.status().ToString();
    DatabaseOptions options;
    options.normalize.feature_set = c.set;
    options.ki.tau = c.tau;
    options.interval_max_seconds = c.max_frames / options.normalize.fps;
    const AnalyzedMotion am = AnalyzeMotion(*body, options);
    ASSERT_GT(am.num_intervals(), 3);
    EXPECT_EQ(static_cast<int>(doc.Find("rect", "ki").size()),
              am.num_intervals());
    EXPECT_EQ(doc.Find("rect", "gs").size(), am.segments.size());
    EXPECT_CONTAINS(r.err,
                    std::to_string(am.num_intervals()) + " kinetic intervals");
    // Six stick figures by default, a feature matrix, labels.
    EXPECT_EQ(doc.Find("g", "pose").size(), 6u);
    EXPECT_EQ(doc.Find("g", "feature-matrix").size(), 1u);
    EXPECT_FALSE(doc.Find("text").empty());
    EXPECT_LT(ReadAll(out).size(), 600u * 1024);
  }
}

TEST(PlotIntervals, NoPosesAndBadInputs) {
  const std::string out = TempDir() + "/noposes.svg";
  RunResult r = Kinematch({"plot", "intervals", DataPath(kHop), "--out", out,
                           "--poses", "0", "--feature-set", "all"});
  ASSERT_EQ(r.code, 0) << Describe(r);
  EXPECT_TRUE(ReadSvg(out).Find("g", "pose").empty());

  const std::string missing = TempDir() + "/no-such.bvh";
  r = Kinematch({"plot", "intervals", missing, "--out", out});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, missing);
  r = Kinematch({"plot", "intervals", DataPath(kHop)});  // no --out
  EXPECT_EQ(r.code, 2) << Describe(r);
  EXPECT_CONTAINS(r.err, "--out");
  r = Kinematch({"plot", "intervals", DataPath(kHop), "--out", out,
                 "--feature-set", "F99"});
  EXPECT_EQ(r.code, 2) << Describe(r);
  r = Kinematch({"plot", "intervals", DataPath(kHop), "--out", out, "--view",
                 "Front"});  // the names are exact: "front"
  EXPECT_EQ(r.code, 2) << Describe(r);
  EXPECT_CONTAINS(r.err, "--view must be side, front or oblique");
  r = Kinematch({"plot", "intervals", DataPath(kHop), "--out",
                 TempDir() + "/no/such/dir/x.svg"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, "cannot write");
}

// ---------------------------------------------------------------------------
// plot match

TEST(PlotMatch, RowsFollowTheQueryRanking) {
  // A small index: the dev split's HDM05 clips.
  const std::string csv = TempDir() + "/small.csv";
  {
    std::ifstream dev(DataPath("splits/dev.csv"));
    std::ofstream out(csv);
    std::string line;
    std::getline(dev, line);
    out << "path\n";
    while (std::getline(dev, line)) {
      if (line.rfind("hdm05/", 0) == 0)
        out << line.substr(0, line.find(',')) << "\n";
    }
  }
  const std::string index = TempDir() + "/small.kmi";
  const RunResult b = Kinematch({"build", "--quiet", "--threads", "2", "--out",
                                 index, "--root", DataDir(), csv});
  ASSERT_EQ(b.code, 0) << Describe(b);

  const RunResult q = Kinematch({"query", "--index", index, "--json", "--top",
                                 "3", DataPath(kKickQuery)});
  ASSERT_EQ(q.code, 0) << Describe(q);
  // The "motion" and "label" strings of each hit line.
  auto field = [](const std::string& line, const std::string& key) {
    const std::string tag = "\"" + key + "\":\"";
    const size_t k = line.find(tag);
    if (k == std::string::npos) return std::string("?");
    const size_t b = k + tag.size();
    return line.substr(b, line.find('"', b) - b);
  };
  std::vector<std::string> motions, labels;
  {
    std::istringstream in(q.out);
    for (std::string line; std::getline(in, line);) {
      motions.push_back(field(line, "motion"));
      labels.push_back(field(line, "label"));
    }
  }
  ASSERT_EQ(motions.size(), 3u);

  for (bool features_only : {false, true}) {
    SCOPED_TRACE(features_only ? "features only" : "full bodies");
    const std::string out =
        TempDir() + "/match" + std::to_string(features_only) + ".svg";
    std::vector<std::string> args = {"plot",
                                     "match",
                                     "--index",
                                     index,
                                     "--top",
                                     "3",
                                     DataPath(kKickQuery),
                                     "--out",
                                     out,
                                     "--root",
                                     DataDir()};
    if (features_only) args.push_back("--features-only");
    const RunResult r = Kinematch(args);
    ASSERT_EQ(r.code, 0) << Describe(r);
    const XmlDoc doc = ReadSvg(out);
    ASSERT_EQ(doc.error, "");
    ASSERT_EQ(doc.Find("g", "query-row").size(), 1u);
    const std::vector<const Element*> rows = doc.Find("g", "match-row");
    ASSERT_EQ(rows.size(), 3u);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(rows[i]->attrs.at("data-rank"), std::to_string(i + 1));
      EXPECT_EQ(rows[i]->attrs.at("data-motion"), motions[i]);
      EXPECT_EQ(rows[i]->attrs.at("data-label"), labels[i]);
    }
    EXPECT_CONTAINS(r.err, features_only ? "0 drawn as full bodies"
                                         : "3 drawn as full bodies");
    EXPECT_EQ(
        ReadAll(out).find("drawn from index features") != std::string::npos,
        features_only);
  }

  // Bad inputs.
  RunResult r = Kinematch(
      {"plot", "match", DataPath(kKickQuery), "--out", TempDir() + "/x.svg"});
  EXPECT_EQ(r.code, 2) << Describe(r);
  EXPECT_CONTAINS(r.err, "--index");
  const std::string missing = TempDir() + "/missing.kmi";
  r = Kinematch({"plot", "match", "--index", missing, DataPath(kKickQuery),
                 "--out", TempDir() + "/x.svg"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, missing);
}

// ---------------------------------------------------------------------------
// plot curves

std::vector<std::pair<std::string, int>> SeriesPoints(const XmlDoc& doc) {
  std::vector<std::pair<std::string, int>> out;
  for (const Element* e : doc.Find("polyline", "series")) {
    std::istringstream in(e->attrs.at("points"));
    int n = 0;
    for (std::string p; in >> p;) ++n;
    out.emplace_back(e->attrs.at("data-series"), n);
  }
  return out;
}

TEST(PlotCurves, OnePolylinePerSeriesWithItsPoints) {
  const std::string in = TempDir() + "/bench.jsonl";
  WriteAll(in,
           "{\"workload\":\"query\",\"method\":\"two-level\",\"db_frames\":"
           "1000,\"median_ms\":0.5}\n"
           "{\"workload\":\"query\",\"method\":\"exhaustive\",\"db_frames\":"
           "1000,\"median_ms\":2}\n"
           "\n"
           "{\"workload\":\"query\",\"method\":\"two-level\",\"db_frames\":"
           "100000,\"median_ms\":1.5,"
           " \"ok\":true, \"extra\":{\"a\":[1,2]}, \"note\":null}\n"
           "{\"method\":\"exhaustive\",\"db_frames\":10000,\"median_ms\":20,"
           "\"workload\":\"query\"}\n"
           "{\"workload\":\"query\",\"method\":\"two-level\",\"db_frames\":"
           "10000,\"median_ms\":0.9}\n"
           "{\"workload\":\"build\",\"method\":\"two-level\",\"db_frames\":"
           "10000,\"seconds\":3}\n");
  const std::string out = TempDir() + "/curves.svg";
  RunResult r =
      Kinematch({"plot", "curves", in, "--out", out, "--logx", "--logy",
                 "--title", "Query time <by> size & method"});
  ASSERT_EQ(r.code, 0) << Describe(r);
  XmlDoc doc = ReadSvg(out);
  ASSERT_EQ(doc.error, "");
  const auto series = SeriesPoints(doc);
  ASSERT_EQ(series.size(), 2u);
  EXPECT_EQ(series[0], std::make_pair(std::string("two-level"), 3));
  EXPECT_EQ(series[1], std::make_pair(std::string("exhaustive"), 2));
  EXPECT_CONTAINS(ReadAll(out), "Query time &lt;by&gt; size &amp; method");
  EXPECT_CONTAINS(r.err, "skipped 1 line");  // the build line has no median_ms

  // Other fields, a combined series, a filter, linear axes.
  r = Kinematch({"plot", "curves", in, "--out", out, "--y", "seconds",
                 "--series", "workload,method", "--where", "workload=build"});
  ASSERT_EQ(r.code, 0) << Describe(r);
  doc = ReadSvg(out);
  const auto one = SeriesPoints(doc);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0], std::make_pair(std::string("build / two-level"), 1));
}

TEST(PlotCurves, MalformedLineIsExitOneNamingTheLine) {
  const std::string in = TempDir() + "/bad.jsonl";
  WriteAll(in,
           "{\"method\":\"a\",\"db_frames\":1,\"median_ms\":1}\n"
           "{\"method\":\"a\",\"db_frames\":2,\"median_ms\":2}\n"
           "{\"method\":\"a\",\"db_frames\":3,\"median_ms\":}\n");
  const RunResult r =
      Kinematch({"plot", "curves", in, "--out", TempDir() + "/bad.svg"});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_CONTAINS(r.err, in + ":3:");
  EXPECT_CONTAINS(r.err, "median_ms");
  EXPECT_FALSE(std::filesystem::exists(TempDir() + "/bad.svg"));

  const std::string none = TempDir() + "/none.jsonl";
  WriteAll(none, "{\"method\":\"a\",\"x\":1}\n");
  const RunResult r2 =
      Kinematch({"plot", "curves", none, "--out", TempDir() + "/none.svg"});
  EXPECT_EQ(r2.code, 1) << Describe(r2);
  EXPECT_CONTAINS(r2.err, "median_ms");
}

TEST(Plot, UsageAndHelp) {
  EXPECT_EQ(Kinematch({"plot"}).code, 2);
  EXPECT_EQ(Kinematch({"plot", "pie"}).code, 2);
  const RunResult help = Kinematch({"plot", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_CONTAINS(help.out, "intervals");
  EXPECT_CONTAINS(help.out, "curves");
  for (const char* figure : {"intervals", "match", "curves"}) {
    const RunResult r = Kinematch({"plot", figure, "--help"});
    EXPECT_EQ(r.code, 0) << figure;
    EXPECT_CONTAINS(r.out, "--out");
  }
  EXPECT_EQ(
      Kinematch({"plot", "curves", "a.jsonl", "--out", "x.svg", "--bogus"})
          .code,
      2);
}

}  // namespace
}  // namespace kinematch
