// Emotion-modifier files, the paper's Table 1 (right).

#include "align/emotion_modifiers.h"

#include <gtest/gtest.h>

#include "tests/support/matchers.h"

namespace efase::align {
namespace {

TEST(EmotionModifiers, ReadsThePapersForm) {
  std::vector<Problem> problems;
  const std::vector<Interval> spans = ParseEmotionModifiers(
      "; emotions\n0.8 neutral\r\n1.6 Happy\n\n2.45 angry\n3.0 sad", problems);
  ASSERT_TRUE(problems.empty()) << FormatProblems("x", problems);
  ASSERT_EQ(spans.size(), 4u);
  EXPECT_EQ(spans[0].label, "neutral");
  EXPECT_EQ(spans[0].start, 0);
  EXPECT_EQ(spans[0].end, 0.8);
  EXPECT_EQ(spans[1].label, "happy");
  EXPECT_EQ(spans[1].start, 0.8);
  EXPECT_EQ(spans[1].line, 3);
  EXPECT_EQ(spans[3].end, 3.0);
  std::vector<Problem> again;
  const std::vector<Interval> back = ParseEmotionModifiers(WriteEmotionModifiers(spans), again);
  ASSERT_TRUE(again.empty());
  ASSERT_EQ(back.size(), spans.size());
  for (size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].label, spans[i].label);
    EXPECT_NEAR(back[i].end, spans[i].end, 1e-9);
  }
}

TEST(EmotionModifiers, ProblemsNameTheLine) {
  auto first_problem = [](std::string_view text) {
    std::vector<Problem> problems;
    ParseEmotionModifiers(text, problems);
    EXPECT_FALSE(problems.empty()) << text;
    return problems.empty() ? Problem{} : problems[0];
  };
  Problem p = first_problem("1.0 happy\n0.5 sad\n");
  EXPECT_EQ(p.line, 2);
  EXPECT_THAT(p.message, HasSubstr("does not come after")) << p.message;
  p = first_problem("1.0 happy\n2.0 bored\n");
  EXPECT_EQ(p.line, 2);
  EXPECT_THAT(p.message, HasSubstr("bored"));
  p = first_problem("x happy\n");
  EXPECT_EQ(p.line, 1);
  p = first_problem("1.0 happy extra\n");
  EXPECT_THAT(p.message, HasSubstr("3 fields"));
  p = first_problem("\n; nothing\n");
  EXPECT_THAT(p.message, HasSubstr("no emotion"));
  p = first_problem("0 happy\n");
  EXPECT_EQ(p.line, 1);  // an interval must have a length
}

}  // namespace
}  // namespace efase::align
