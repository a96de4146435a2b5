// tests/tools/plot_pareto_test.cc: `kinematch plot pareto` on hand-written
// bench query rows whose Pareto frontier is worked out by hand: the table
// marks exactly those rows, the SVG draws one frontier per series through
// them and one point per row, and bad input is an error naming the line.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;
using ::kinematch::testing::WriteAll;

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos;
       at = text.find(what, at + what.size())) {
    ++n;
  }
  return n;
}

// The table row of `setting` (series ki+gs), or "".
std::string Row(const std::string& table, const std::string& series,
                const std::string& setting) {
  const std::string key = "| " + series + " | " + setting + " |";
  const size_t at = table.find(key);
  if (at == std::string::npos) return "";
  return table.substr(at, table.find('\n', at) - at);
}

TEST(PlotPareto, MarksTheHandComputedFrontier) {
  const std::string dir = TempDir();
  const std::string in = dir + "/rows.jsonl", out = dir + "/pareto.svg";
  // ki+gs: a (0.80, 2 ms) and b (0.90, 4 ms) and e (0.95, 10 ms) are on the
  // frontier; c (0.85, 5 ms) and d (0.90, 6 ms) are beaten by b on both.
  // ki: one row, its own frontier. The build row has no recall: skipped.
  WriteAll(in,
           "{\"table\":\"build\",\"db_frames\":100}\n"
           "{\"method\":\"ki+gs\",\"setting\":\"a\",\"recall10_eps1\":0.80,"
           "\"median_ms\":2}\n"
           "{\"method\":\"ki+gs\",\"setting\":\"c\",\"recall10_eps1\":0.85,"
           "\"median_ms\":5}\n"
           "\n"
           "{\"method\":\"ki+gs\",\"setting\":\"b\",\"recall10_eps1\":0.90,"
           "\"median_ms\":4}\n"
           "{\"method\":\"ki+gs\",\"setting\":\"d\",\"recall10_eps1\":0.90,"
           "\"median_ms\":6}\n"
           "{\"method\":\"ki+gs\",\"setting\":\"e\",\"recall10_eps1\":0.95,"
           "\"median_ms\":10}\n"
           "{\"method\":\"ki\",\"setting\":\"k\",\"recall10_eps1\":0.70,"
           "\"median_ms\":1}\n");
  const RunResult r = Kinematch({"plot", "pareto", in, "--out", out});
  ASSERT_EQ(r.code, 0) << Describe(r);
  for (const char* s : {"a", "b", "e"}) {
    EXPECT_NE(Row(r.out, "ki+gs", s).find("| yes |"), std::string::npos)
        << s << "\n"
        << r.out;
  }
  for (const char* s : {"c", "d"}) {
    const std::string row = Row(r.out, "ki+gs", s);
    ASSERT_FALSE(row.empty()) << s << "\n" << r.out;
    EXPECT_EQ(row.find("yes"), std::string::npos) << row;
  }
  EXPECT_NE(Row(r.out, "ki", "k").find("| yes |"), std::string::npos);
  // queries/s = 1000 / ms.
  EXPECT_NE(Row(r.out, "ki+gs", "b").find("| 250.0 |"), std::string::npos);
  EXPECT_NE(r.err.find("skipped 1 row"), std::string::npos) << r.err;
  const std::string svg = ReadAll(out);
  EXPECT_EQ(Count(svg, "class=\"frontier\""), 2);  // one polyline per series
  EXPECT_EQ(Count(svg, "class=\"point frontier\""), 4);
  EXPECT_EQ(Count(svg, "class=\"point\""), 2);
  EXPECT_EQ(svg.rfind("</svg>"), svg.size() - 7) << svg.substr(0, 200);

  // --where keeps one series; --recall picks another field.
  const RunResult w =
      Kinematch({"plot", "pareto", in, "--out", out, "--where", "method=ki"});
  ASSERT_EQ(w.code, 0) << Describe(w);
  EXPECT_TRUE(Row(w.out, "ki+gs", "a").empty()) << w.out;
  EXPECT_NE(Row(w.out, "ki", "k").find("| yes |"), std::string::npos);
}

TEST(PlotPareto, BadInputNamesTheProblem) {
  const std::string dir = TempDir();
  const std::string in = dir + "/bad.jsonl", out = dir + "/bad.svg";
  WriteAll(in,
           "{\"method\":\"x\",\"recall10_eps1\":0.9,\"median_ms\":1}\n{oops\n");
  RunResult r = Kinematch({"plot", "pareto", in, "--out", out});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_NE(r.err.find("bad.jsonl:2: malformed JSON line"), std::string::npos)
      << r.err;
  WriteAll(in, "{\"method\":\"x\",\"median_ms\":1}\n");
  r = Kinematch({"plot", "pareto", in, "--out", out});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_NE(r.err.find("no row (of 1) has numeric \"recall10_eps1\""),
            std::string::npos)
      << r.err;
  r = Kinematch({"plot", "pareto", dir + "/missing.jsonl", "--out", out});
  EXPECT_EQ(r.code, 1) << Describe(r);
  EXPECT_NE(r.err.find("missing.jsonl: cannot open"), std::string::npos)
      << r.err;
  r = Kinematch({"plot", "pareto", in});
  EXPECT_EQ(r.code, 2) << Describe(r);
}

}  // namespace
}  // namespace kinematch
