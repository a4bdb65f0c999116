#include "align/alignment.h"

#include <gtest/gtest.h>

#include "align/phone_set.h"

#include "tests/support/matchers.h"

namespace efase::align {
namespace {

Alignment Phones(std::vector<Interval> phones) {
  Alignment a;
  a.phones = std::move(phones);
  return a;
}

bool AnyMentions(const std::vector<Problem>& problems, const std::string& text) {
  for (const Problem& p : problems) {
    if (p.message.find(text) != std::string::npos) return true;
  }
  return false;
}

TEST(PhoneSet, Nominal) {
  EXPECT_TRUE(IsFestivalPhone("pau"));
  EXPECT_TRUE(IsFestivalPhone("ay"));
  EXPECT_TRUE(IsFestivalPhone("zh"));
  EXPECT_FALSE(IsFestivalPhone("AY"));
  EXPECT_FALSE(IsFestivalPhone("sil"));
  // The simulator's 40 phones are all in the set.
  for (const char* phone :
       {"pau", "aa", "ae", "ah", "ao", "aw", "ax", "ay", "eh", "er", "ey", "ih", "iy", "ow",
        "oy",  "uh", "uw", "p",  "b",  "m",  "f",  "v",  "th", "dh", "t",  "d",  "n",  "l",
        "s",   "z",  "sh", "zh", "ch", "jh", "k",  "g",  "ng", "hh", "r",  "w",  "y"}) {
    EXPECT_TRUE(IsFestivalPhone(phone)) << phone;
  }
  EXPECT_GE(FestivalPhones().size(), 45u);
}

TEST(MapPhone, Nominal) {
  EXPECT_EQ(MapPhone("ay").value(), "ay");
  EXPECT_EQ(MapPhone("pau").value(), "pau");
  EXPECT_EQ(MapPhone("axr").value(), "axr");
}

TEST(MapPhone, ArpabetWithStress) {
  EXPECT_EQ(MapPhone("AH0").value(), "ah");
  EXPECT_EQ(MapPhone("ER1").value(), "er");
  EXPECT_EQ(MapPhone("ey2").value(), "ey");
  EXPECT_EQ(MapPhone("HH").value(), "hh");
  EXPECT_EQ(MapPhone("ZH").value(), "zh");
}

TEST(MapPhone, Silence) {
  for (const char* label : {"", "sil", "SIL", "sp", "spn", "<sil>", "h#", "PAU"}) {
    EXPECT_EQ(MapPhone(label).value(), "pau") << label;
  }
}

TEST(MapPhone, RejectsUnknownLabel) {
  const Result<std::string> mapped = MapPhone("xq");
  ASSERT_FALSE(mapped.ok());
  EXPECT_THAT(mapped.message(), HasSubstr("'xq'")) << mapped.message();
  EXPECT_FALSE(MapPhone("AH3").ok());
  EXPECT_FALSE(MapPhone("pau1").ok());
}

TEST(FormatProblems, Nominal) {
  EXPECT_EQ(FormatProblems("a.lab", {{12, "bad"}, {0, "worse"}}),
            "a.lab: line 12: bad\na.lab: worse");
  EXPECT_EQ(FormatProblems("", {{3, "bad"}}), "line 3: bad");
}

TEST(Validate, Nominal) {
  const Alignment a = Phones({{"pau", 0, 0.2, 1}, {"ay", 0.2, 0.38, 2}, {"pau", 0.38, 0.7, 3}});
  Alignment fixed;
  EXPECT_TRUE(Validate(a, {}, &fixed).empty());
  EXPECT_EQ(fixed.phones.size(), 3u);
  ValidateOptions options;
  options.duration_s = 0.7;
  EXPECT_TRUE(Validate(a, options).empty());
}

TEST(Validate, GapBecomesSilenceInFixed) {
  const Alignment a = Phones({{"ay", 0.1, 0.3, 1}, {"m", 0.5, 0.6, 2}});
  Alignment fixed;
  EXPECT_TRUE(Validate(a, {}, &fixed).empty());
  ASSERT_EQ(fixed.phones.size(), 4u);
  EXPECT_EQ(fixed.phones[0].label, "pau");
  EXPECT_DOUBLE_EQ(fixed.phones[0].start, 0);
  EXPECT_DOUBLE_EQ(fixed.phones[0].end, 0.1);
  EXPECT_EQ(fixed.phones[2].label, "pau");
  EXPECT_DOUBLE_EQ(fixed.phones[2].start, 0.3);
  EXPECT_DOUBLE_EQ(fixed.phones[2].end, 0.5);
  EXPECT_EQ(fixed.phones[3].label, "m");
}

TEST(Validate, ReportsOverlapWithLine) {
  const Alignment a = Phones({{"ay", 0, 0.3, 4}, {"m", 0.2, 0.6, 5}});
  const std::vector<Problem> problems = Validate(a);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 5);
  EXPECT_THAT(problems[0].message, HasSubstr("overlap")) << problems[0].message;
}

TEST(Validate, ReportsNonPositiveDuration) {
  const std::vector<Problem> problems = Validate(Phones({{"ay", 0.5, 0.4, 7}}));
  ASSERT_FALSE(problems.empty());
  EXPECT_EQ(problems[0].line, 7);
  EXPECT_TRUE(AnyMentions(problems, "duration must be positive"));
  EXPECT_FALSE(Validate(Phones({{"ay", 0.5, 0.5, 1}})).empty());
}

TEST(Validate, ReportsEndBeyondDuration) {
  ValidateOptions options;
  options.duration_s = 1.0;
  const Alignment within = Phones({{"ay", 0, 1.005, 1}});
  EXPECT_TRUE(Validate(within, options).empty());  // within one 120 Hz frame
  const std::vector<Problem> problems = Validate(Phones({{"ay", 0, 1.2, 3}}), options);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 3);
  EXPECT_TRUE(AnyMentions(problems, "after the take's end"));
}

TEST(Validate, ReportsTimesBeyondAnyTake) {
  // 1.2e119 s cannot be written as HTK's 64-bit count of 100 ns: refused, not wrapped around.
  const std::vector<Problem> problems = Validate(Phones({{"ae", 0, 1.2e119, 2}}));
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 2);
  EXPECT_TRUE(AnyMentions(problems, "times must lie within 1e+06 s")) << problems[0].message;
  EXPECT_TRUE(Validate(Phones({{"ae", 0, 9.9e5, 1}})).empty());
}

TEST(Validate, ShortestIntervalAndRoundedBoundaries) {
  // Under 10 µs: refused, with what it lasts.
  const std::vector<Problem> problems =
      Validate(Phones({{"pau", 0, 0.2, 1}, {"ay", 0.2, 0.200005, 2}, {"m", 0.200005, 0.4, 3}}));
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 2);
  EXPECT_TRUE(AnyMentions(problems, "less than 1e-05 s")) << problems[0].message;
  // A gap under 10 µs and an overlap within 1 µs are rounding: one boundary once fixed.
  Alignment fixed;
  EXPECT_TRUE(
      Validate(Phones({{"ay", 0, 0.2, 1}, {"m", 0.200004, 0.3, 2}, {"t", 0.2999995, 0.4, 3}}),
               {},
               &fixed)
          .empty());
  ASSERT_EQ(fixed.phones.size(), 3u);
  EXPECT_EQ(fixed.phones[1].start, fixed.phones[0].end);
  EXPECT_EQ(fixed.phones[2].start, fixed.phones[1].end);
  // A gap of 20 µs is silence.
  EXPECT_TRUE(Validate(Phones({{"ay", 0, 0.2, 1}, {"m", 0.20002, 0.3, 2}}), {}, &fixed).empty());
  ASSERT_EQ(fixed.phones.size(), 3u);
  EXPECT_EQ(fixed.phones[1].label, "pau");
  // An overlap of just over 1 µs is one.
  EXPECT_TRUE(
      AnyMentions(Validate(Phones({{"ay", 0, 0.220001, 1}, {"m", 0.22, 0.3, 2}})), "overlap"));
}

TEST(Validate, ReportsUnknownPhone) {
  const std::vector<Problem> problems = Validate(Phones({{"ay", 0, 0.2, 1}, {"AY1", 0.2, 0.4, 2}}));
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 2);
  EXPECT_TRUE(AnyMentions(problems, "'AY1'"));
  EXPECT_TRUE(AnyMentions(problems, "unknown phone"));
}

TEST(Validate, ReportsOnlySilence) {
  EXPECT_TRUE(AnyMentions(Validate(Phones({{"pau", 0, 1, 1}})), "only silence"));
  EXPECT_TRUE(AnyMentions(Validate(Alignment{}), "no phones"));
}

TEST(Validate, ReportsOverlappingWords) {
  Alignment a = Phones({{"ay", 0, 1, 1}});
  a.words = {{"I", 0, 0.5, 2}, {"am", 0.4, 1, 3}};
  const std::vector<Problem> problems = Validate(a);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 3);
  EXPECT_TRUE(AnyMentions(problems, "word 2 'am'"));
}

}  // namespace
}  // namespace efase::align
