// tests/core/motion_test.cc: the input bounds of core/motion.h and the
// escaping of outside text (core/escape.h).
#include "core/motion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "core/escape.h"

namespace kinematch {
namespace {

TEST(InputBounds, SourceFpsRangeIsClosedAndRejectsNan) {
  EXPECT_TRUE(SourceFpsInRange(1.0));
  EXPECT_TRUE(SourceFpsInRange(1000.0));
  EXPECT_TRUE(SourceFpsInRange(120.0));
  EXPECT_FALSE(SourceFpsInRange(0.999999));
  EXPECT_FALSE(SourceFpsInRange(1000.000001));
  EXPECT_FALSE(SourceFpsInRange(1e-6));
  EXPECT_FALSE(SourceFpsInRange(std::nan("")));
  EXPECT_FALSE(SourceFpsInRange(std::numeric_limits<double>::infinity()));
}

TEST(InputBounds, FindBadPositionFindsTheFirstOutOfRangeOrNonFinite) {
  std::vector<float> p(30, 1.0f);
  EXPECT_EQ(FindBadPosition(p.data(), p.size()), -1);
  p[29] = kMaxPositionMetres;  // the bound itself is fine
  EXPECT_EQ(FindBadPosition(p.data(), p.size()), -1);
  p[20] = -3e38f;
  p[25] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(FindBadPosition(p.data(), p.size()), 20);
  p[20] = 1;
  EXPECT_EQ(FindBadPosition(p.data(), p.size()), 25);
  EXPECT_EQ(ClampToFloat(1e300), std::numeric_limits<float>::infinity());
  EXPECT_EQ(ClampToFloat(-1e300), -std::numeric_limits<float>::infinity());
  EXPECT_EQ(ClampToFloat(0.5), 0.5f);
}

TEST(InputBounds, CheckMotionPositionsNamesFrameAndJoint) {
  Motion m;
  m.skeleton.names = {"root", "knee"};
  m.skeleton.parents = {-1, 0};
  m.num_frames = 3;
  m.positions.assign(3 * 2 * 3, 0.5f);
  EXPECT_TRUE(CheckMotionPositions(m).ok());
  m.positions[(2 * 2 + 1) * 3 + 1] = 2e4f;  // frame 3, joint 1, y
  Status s = CheckMotionPositions(m);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("frame 3, joint 1: coordinate 20000 m is too far"),
            std::string::npos)
      << s.message();
  EXPECT_NE(s.message().find("[joint knee]"), std::string::npos);
}

// Oracle: every single byte, classified by hand from the rules.
TEST(EscapeText, EverySingleByteIsKeptOnlyWhenPrintableAscii) {
  for (int b = 0; b < 256; ++b) {
    const std::string in(1, static_cast<char>(b));
    const std::string out = EscapeText(in);
    if (b >= 0x20 && b < 0x7f) {
      EXPECT_EQ(out, in) << b;
    } else {
      char want[8];
      std::snprintf(want, sizeof(want), "\\x%02x", b);
      EXPECT_EQ(out, want) << b;
    }
  }
}

TEST(EscapeText, KeepsUtf8AndEscapesWhatATerminalActsOn) {
  EXPECT_EQ(EscapeText("Gel\xc3\xa4nde \xe6\xad\xa9 \xf0\x9f\x8f\x83"),
            "Gel\xc3\xa4nde \xe6\xad\xa9 \xf0\x9f\x8f\x83");
  // C1 CSI (U+009B), RLO (U+202E), LINE SEPARATOR (U+2028).
  EXPECT_EQ(EscapeText("a\xc2\x9b"
                       "b"),
            "a\\xc2\\x9bb");
  EXPECT_EQ(EscapeText("\xe2\x80\xae"), "\\xe2\\x80\\xae");
  EXPECT_EQ(EscapeText("\xe2\x80\xa8"), "\\xe2\\x80\\xa8");
  // Ill-formed: overlong '/', a surrogate, a stray continuation, truncated.
  EXPECT_EQ(EscapeText("\xc0\xaf"), "\\xc0\\xaf");
  EXPECT_EQ(EscapeText("\xed\xa0\x80"), "\\xed\\xa0\\x80");
  EXPECT_EQ(EscapeText("\x80"), "\\x80");
  EXPECT_EQ(EscapeText("\xe6\xad"), "\\xe6\\xad");
  // NUL does not cut, ESC and newline are escaped.
  EXPECT_EQ(EscapeText(std::string("a\0b\x1b[1m\n", 8)),
            "a\\x00b\\x1b[1m\\x0a");
}

TEST(EscapeText, CapsTheInputWithoutCuttingASequenceAndIsIdempotent) {
  const std::string long_text(1000, 'q');
  EXPECT_EQ(EscapeText(long_text), std::string(64, 'q') + "...");
  EXPECT_EQ(EscapeText(long_text, 10), std::string(10, 'q') + "...");
  EXPECT_EQ(EscapeText(std::string(64, 'q')), std::string(64, 'q'));
  // A 2-byte letter straddling the cap is left out whole.
  EXPECT_EQ(EscapeText("abc\xc3\xa4"
                       "d",
                       4),
            "abc...");
  const std::string messy = std::string("x\n\x1b\xff\0\xc3\xa4y", 8);
  const std::string once = EscapeText(messy);
  EXPECT_EQ(EscapeText(once, 1000), once);
  EXPECT_EQ(QuoteText("a\tb"), "'a\\x09b'");
}

}  // namespace
}  // namespace kinematch
