#include "align/corrections.h"

#include <cmath>
#include <initializer_list>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"

namespace efase::align {
namespace {

// "hello" between two silences, with its word tier.
Alignment Hello() {
  Alignment a;
  a.phones = {{"pau", 0.0, 0.1, 1},
              {"hh", 0.1, 0.2, 2},
              {"ah", 0.2, 0.35, 3},
              {"l", 0.35, 0.45, 4},
              {"ow", 0.45, 0.6, 5},
              {"pau", 0.6, 0.8, 6}};
  a.words = {{"", 0.0, 0.1, 0}, {"hello", 0.1, 0.6, 0}, {"", 0.6, 0.8, 0}};
  return a;
}

bool SameIntervals(const std::vector<Interval>& a, const std::vector<Interval>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].label != b[i].label || a[i].start != b[i].start || a[i].end != b[i].end ||
        a[i].line != b[i].line) {
      return false;
    }
  }
  return true;
}

bool Same(const Alignment& a, const Alignment& b) {
  return SameIntervals(a.phones, b.phones) && SameIntervals(a.words, b.words);
}

// Asserts the edit failed with a message containing every one of `parts`, on one line.
void ExpectValid(const Result<Alignment>& result) {
  ASSERT_TRUE(result.ok()) << result.message();
  EXPECT_TRUE(Validate(*result).empty()) << FormatProblems("", Validate(*result));
}

TEST(MoveBoundary, Nominal) {
  const Alignment input = Hello();
  const Result<Alignment> moved = MoveBoundary(input, 3, 0.4);
  ExpectValid(moved);
  EXPECT_DOUBLE_EQ(moved->phones[2].end, 0.4);
  EXPECT_DOUBLE_EQ(moved->phones[3].start, 0.4);
  EXPECT_EQ(moved->phones.size(), 6u);
  EXPECT_TRUE(SameIntervals(moved->words, input.words));  // no word boundary at 0.35
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(MoveBoundary, MovesWordBoundaryAtSameTime) {
  const Alignment input = Hello();
  const Result<Alignment> moved = MoveBoundary(input, 1, 0.12);
  ExpectValid(moved);
  EXPECT_DOUBLE_EQ(moved->phones[0].end, 0.12);
  EXPECT_DOUBLE_EQ(moved->phones[1].start, 0.12);
  EXPECT_DOUBLE_EQ(moved->words[0].end, 0.12);
  EXPECT_DOUBLE_EQ(moved->words[1].start, 0.12);
  EXPECT_DOUBLE_EQ(moved->words[1].end, 0.6);
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(MoveBoundary, MovesWordBoundaryWithinTolerance) {
  Alignment input = Hello();
  input.words[1].end = 0.6 + 1e-10;
  input.words[2].start = 0.6 + 1e-10;
  const Result<Alignment> moved = MoveBoundary(input, 5, 0.65);
  ExpectValid(moved);
  EXPECT_DOUBLE_EQ(moved->words[1].end, 0.65);
  EXPECT_DOUBLE_EQ(moved->words[2].start, 0.65);
}

TEST(MoveBoundary, RejectsPassingNextBoundary) {
  const Alignment input = Hello();
  ExpectError(MoveBoundary(input, 3, 0.45),
              {"MoveBoundary", "boundary 3", "0.35 s", "0.45 s", "next", "phones[3] 'l'"});
  ExpectError(MoveBoundary(input, 3, 0.5), {"next", "phones[3] 'l'", "ends at 0.45 s"});
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(MoveBoundary, RejectsPassingPreviousBoundary) {
  const Alignment input = Hello();
  ExpectError(MoveBoundary(input, 3, 0.2),
              {"MoveBoundary", "boundary 3", "previous", "phones[2] 'ah'", "starts at 0.2 s"});
  ExpectError(MoveBoundary(input, 1, -0.1), {"previous", "phones[0] 'pau'"});
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(MoveBoundary, RejectsIndexOutOfRange) {
  const Alignment input = Hello();
  ExpectError(MoveBoundary(input, 0, 0.05), {"MoveBoundary", "index 0 out of range", "1..5"});
  ExpectError(MoveBoundary(input, 6, 0.7), {"index 6 out of range"});
}

TEST(MoveBoundary, RejectsNonFiniteTime) {
  ExpectError(MoveBoundary(Hello(), 2, std::nan("")), {"boundary 2", "finite"});
}

TEST(MoveBoundary, RejectsCollapsingAWord) {
  Alignment input = Hello();
  input.words = {{"hel", 0.1, 0.35, 0}, {"x", 0.35, 0.36, 0}};
  // The word boundary at 0.35 moves with the phone boundary, past the word's end at 0.36.
  ExpectError(MoveBoundary(input, 3, 0.38),
              {"MoveBoundary", "not be a valid alignment", "word 2 'x'", "duration"});
  ExpectValid(MoveBoundary(input, 3, 0.355));
}

TEST(Relabel, Nominal) {
  const Alignment input = Hello();
  const Result<Alignment> relabelled = Relabel(input, 2, "eh");
  ExpectValid(relabelled);
  EXPECT_EQ(relabelled->phones[2].label, "eh");
  EXPECT_DOUBLE_EQ(relabelled->phones[2].start, 0.2);
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Relabel, AcceptsArpabet) {
  const Result<Alignment> relabelled = Relabel(Hello(), 2, "AH0");
  ExpectValid(relabelled);
  EXPECT_EQ(relabelled->phones[2].label, "ah");
  EXPECT_EQ(Relabel(Hello(), 0, "sil")->phones[0].label, "pau");
}

TEST(Relabel, RejectsUnknownPhone) {
  const Alignment input = Hello();
  ExpectError(Relabel(input, 2, "xq"), {"Relabel", "'xq'"});
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Relabel, RejectsIndexOutOfRange) {
  ExpectError(Relabel(Hello(), 6, "ah"), {"Relabel", "index 6 out of range", "0..5"});
  ExpectError(Relabel(Alignment{}, 0, "ah"), {"Relabel", "no phones"});
}

TEST(Relabel, RejectsOnlySilence) {
  Alignment input;
  input.phones = {{"pau", 0, 0.1, 0}, {"ah", 0.1, 0.2, 0}};
  ExpectError(Relabel(input, 1, "sil"), {"Relabel", "phones[1] 'ah'", "silence"});
}

TEST(Split, Nominal) {
  const Alignment input = Hello();
  const Result<Alignment> split = Split(input, 4, 0.5, "ow", "W");
  ExpectValid(split);
  ASSERT_EQ(split->phones.size(), 7u);
  EXPECT_EQ(split->phones[4].label, "ow");
  EXPECT_DOUBLE_EQ(split->phones[4].start, 0.45);
  EXPECT_DOUBLE_EQ(split->phones[4].end, 0.5);
  EXPECT_EQ(split->phones[5].label, "w");
  EXPECT_DOUBLE_EQ(split->phones[5].start, 0.5);
  EXPECT_DOUBLE_EQ(split->phones[5].end, 0.6);
  EXPECT_EQ(split->phones[6].label, "pau");
  EXPECT_TRUE(SameIntervals(split->words, input.words));
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Split, RejectsTimeNotStrictlyInside) {
  const Alignment input = Hello();
  ExpectError(Split(input, 4, 0.45, "ow", "w"),
              {"Split", "phones[4] 'ow'", "0.45 s..0.6 s", "strictly inside"});
  ExpectError(Split(input, 4, 0.6, "ow", "w"), {"Split", "strictly inside"});
  ExpectError(Split(input, 4, 0.7, "ow", "w"), {"Split", "at 0.7 s"});
  ExpectError(Split(input, 4, std::nan(""), "ow", "w"), {"Split", "strictly inside"});
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Split, RejectsUnknownPhone) {
  ExpectError(Split(Hello(), 4, 0.5, "qq", "w"), {"Split", "'qq'"});
  ExpectError(Split(Hello(), 4, 0.5, "ow", "zz"), {"Split", "'zz'"});
}

TEST(Split, RejectsIndexOutOfRange) {
  ExpectError(Split(Hello(), 6, 0.5, "ow", "w"), {"Split", "index 6 out of range"});
}

TEST(Split, RejectsOnlySilence) {
  Alignment input;
  input.phones = {{"pau", 0, 0.1, 0}, {"ah", 0.1, 0.2, 0}};
  ExpectError(Split(input, 1, 0.15, "pau", "sil"), {"Split", "phones[1] 'ah'", "silence"});
}

TEST(Merge, Nominal) {
  const Alignment input = Hello();
  const Result<Alignment> merged = Merge(input, 2);
  ExpectValid(merged);
  ASSERT_EQ(merged->phones.size(), 5u);
  EXPECT_EQ(merged->phones[2].label, "ah");
  EXPECT_DOUBLE_EQ(merged->phones[2].start, 0.2);
  EXPECT_DOUBLE_EQ(merged->phones[2].end, 0.45);
  EXPECT_EQ(merged->phones[3].label, "ow");
  EXPECT_TRUE(SameIntervals(merged->words, input.words));
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Merge, WithLabel) {
  const Result<Alignment> merged = Merge(Hello(), 2, "AO1");
  ExpectValid(merged);
  EXPECT_EQ(merged->phones[2].label, "ao");
  EXPECT_DOUBLE_EQ(merged->phones[2].end, 0.45);
}

TEST(Merge, RejectsIndexOutOfRange) {
  ExpectError(Merge(Hello(), 5), {"Merge", "index 5 out of range", "0..4"});
  Alignment one;
  one.phones = {{"ah", 0, 0.1, 0}};
  ExpectError(Merge(one, 0), {"Merge", "at least 2 phones", "found 1"});
}

TEST(Merge, RejectsUnknownPhone) {
  const Alignment input = Hello();
  ExpectError(Merge(input, 2, "xx"), {"Merge", "'xx'"});
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Merge, RejectsOnlySilence) {
  Alignment input;
  input.phones = {{"pau", 0, 0.1, 0}, {"ah", 0.1, 0.2, 0}};
  ExpectError(Merge(input, 0), {"Merge", "phones[0] 'pau'", "phones[1] 'ah'", "silence"});
  const Result<Alignment> merged = Merge(input, 0, "ah");
  ExpectValid(merged);
  EXPECT_EQ(merged->phones.size(), 1u);
}

TEST(Insert, Nominal) {
  const Alignment input = Hello();
  const Result<Alignment> inserted = Insert(input, 0.7, "HH");
  ExpectValid(inserted);
  ASSERT_EQ(inserted->phones.size(), 7u);
  EXPECT_EQ(inserted->phones[5].label, "pau");
  EXPECT_DOUBLE_EQ(inserted->phones[5].end, 0.7);
  EXPECT_EQ(inserted->phones[6].label, "hh");
  EXPECT_DOUBLE_EQ(inserted->phones[6].start, 0.7);
  EXPECT_DOUBLE_EQ(inserted->phones[6].end, 0.8);
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Insert, RejectsExistingBoundary) {
  ExpectError(Insert(Hello(), 0.35, "t"), {"Insert", "at 0.35 s", "already a boundary"});
  ExpectError(Insert(Hello(), 0.0, "t"), {"Insert", "already a boundary", "phones[0]"});
}

TEST(Insert, RejectsOutsidePhones) {
  ExpectError(Insert(Hello(), 0.9, "t"), {"Insert", "at 0.9 s", "not inside any phone"});
  ExpectError(Insert(Hello(), -0.5, "t"), {"Insert", "not inside any phone"});
}

TEST(Insert, RejectsUnknownPhone) {
  const Alignment input = Hello();
  ExpectError(Insert(input, 0.5, "qx"), {"Insert", "'qx'"});
  EXPECT_EQ(Insert(input, 0.5, "qx").message().find("Split"), std::string::npos);
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Delete, Nominal) {
  const Alignment input = Hello();
  const Result<Alignment> deleted = Delete(input, 3);
  ExpectValid(deleted);
  ASSERT_EQ(deleted->phones.size(), 5u);
  EXPECT_EQ(deleted->phones[2].label, "ah");
  EXPECT_DOUBLE_EQ(deleted->phones[2].end, 0.45);
  EXPECT_EQ(deleted->phones[3].label, "ow");
  EXPECT_DOUBLE_EQ(deleted->phones[3].start, 0.45);
  EXPECT_TRUE(SameIntervals(deleted->words, input.words));
  EXPECT_TRUE(Same(input, Hello()));
}

TEST(Delete, FirstGivesTimeToNext) {
  const Result<Alignment> deleted = Delete(Hello(), 0);
  ExpectValid(deleted);
  ASSERT_EQ(deleted->phones.size(), 5u);
  EXPECT_EQ(deleted->phones[0].label, "hh");
  EXPECT_DOUBLE_EQ(deleted->phones[0].start, 0.0);
  EXPECT_DOUBLE_EQ(deleted->phones[0].end, 0.2);
}

TEST(Delete, LastGivesTimeToPrevious) {
  const Result<Alignment> deleted = Delete(Hello(), 5);
  ExpectValid(deleted);
  EXPECT_EQ(deleted->phones.back().label, "ow");
  EXPECT_DOUBLE_EQ(deleted->phones.back().end, 0.8);
}

TEST(Delete, RejectsOnlyPhone) {
  Alignment one;
  one.phones = {{"ah", 0, 0.1, 0}};
  ExpectError(Delete(one, 0), {"Delete", "phones[0] 'ah'", "only phone"});
}

TEST(Delete, RejectsLeavingOnlySilence) {
  Alignment input;
  input.phones = {{"pau", 0, 0.1, 0}, {"ah", 0.1, 0.2, 0}, {"pau", 0.2, 0.3, 0}};
  ExpectError(Delete(input, 1), {"Delete", "phones[1] 'ah'", "silence"});
  ExpectValid(Delete(input, 0));
}

TEST(Delete, RejectsIndexOutOfRange) {
  ExpectError(Delete(Hello(), 6), {"Delete", "index 6 out of range", "0..5"});
  ExpectError(Delete(Alignment{}, 0), {"Delete", "no phones"});
}

TEST(Corrections, SplitThenMergeRestoresOriginal) {
  const Alignment input = Hello();
  const Result<Alignment> split = Split(input, 2, 0.3, "ah", "ax");
  ExpectValid(split);
  const Result<Alignment> merged = Merge(*split, 2);
  ExpectValid(merged);
  EXPECT_TRUE(Same(*merged, input));
}

TEST(Corrections, InsertThenDeleteRestoresOriginal) {
  const Alignment input = Hello();
  const Result<Alignment> inserted = Insert(input, 0.5, "w");
  ExpectValid(inserted);
  const Result<Alignment> deleted = Delete(*inserted, 5);
  ExpectValid(deleted);
  EXPECT_TRUE(Same(*deleted, input));
}

TEST(Corrections, MoveThereAndBack) {
  const Alignment input = Hello();
  const Result<Alignment> moved = MoveBoundary(input, 5, 0.7);
  ExpectValid(moved);
  EXPECT_DOUBLE_EQ(moved->words[1].end, 0.7);
  const Result<Alignment> back = MoveBoundary(*moved, 5, 0.6);
  ExpectValid(back);
  EXPECT_TRUE(Same(*back, input));
}

TEST(Corrections, ChainOfEdits) {
  const Alignment input = Hello();
  Result<Alignment> a = Relabel(input, 2, "EH1");
  ExpectValid(a);
  a = Insert(*a, 0.15, "ax");
  ExpectValid(a);
  a = MoveBoundary(*a, 2, 0.13);
  ExpectValid(a);
  a = Delete(*a, 0);
  ExpectValid(a);
  ASSERT_EQ(a->phones.size(), 6u);
  EXPECT_EQ(a->phones[0].label, "hh");
  EXPECT_DOUBLE_EQ(a->phones[0].start, 0.0);
  EXPECT_DOUBLE_EQ(a->phones[0].end, 0.13);
  EXPECT_EQ(a->phones[1].label, "ax");
  EXPECT_DOUBLE_EQ(a->phones[1].start, 0.13);
  EXPECT_EQ(a->phones[2].label, "eh");
  EXPECT_TRUE(Same(input, Hello()));
}

}  // namespace
}  // namespace efase::align
