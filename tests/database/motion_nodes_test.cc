#include "database/motion_nodes.h"

#include <gtest/gtest.h>

namespace efase::database {
namespace {

align::Alignment Phones(std::initializer_list<std::tuple<const char*, double, double>> list) {
  align::Alignment a;
  for (const auto& [label, start, end] : list) a.phones.push_back({label, start, end, 0});
  return a;
}

ChopInput Input(int64_t frames) {
  ChopInput in;
  in.take = "s001_happy";
  in.sentence = "s001";
  in.emotion = "happy";
  in.rate_hz = 120;
  in.frames = frames;
  in.alignment_revision = 3;
  return in;
}

TEST(FramesOf, HalfOpenIntervalsOwnTheFrameInstantsInThem) {
  // 0.1 s · 120 Hz = 12 exactly in decimal, 11.999999999999998 in binary: still frame 12.
  EXPECT_EQ(FramesOf(0.0, 0.1, 120, 1000).first, 0);
  EXPECT_EQ(FramesOf(0.0, 0.1, 120, 1000).end, 12);
  EXPECT_EQ(FramesOf(0.1, 0.2, 120, 1000).first, 12);
  // Between frame instants: the next instant.
  EXPECT_EQ(FramesOf(0.101, 0.2, 120, 1000).first, 13);
  // Cut to the take.
  EXPECT_EQ(FramesOf(0.5, 2.0, 120, 100).end, 100);
  EXPECT_EQ(FramesOf(2.0, 3.0, 120, 100).first, 100);
  EXPECT_EQ(FramesOf(2.0, 3.0, 120, 100).end, 100);
}

TEST(FramesOf, ContiguousPhonesShareNoFrameAndMissNone) {
  // Boundaries at awkward times: every frame belongs to exactly one interval.
  const std::vector<double> cuts = {0, 0.0437, 0.0833333333, 0.12, 0.2011, 0.33333333333, 0.5};
  int64_t next = 0;
  for (size_t i = 0; i + 1 < cuts.size(); ++i) {
    const FrameRange r = FramesOf(cuts[i], cuts[i + 1], 120, 1000);
    EXPECT_EQ(r.first, next) << i;
    for (int64_t f = r.first; f < r.end; ++f) {
      EXPECT_GE(f / 120.0, cuts[i] - 1e-6);
      EXPECT_LT(f / 120.0, cuts[i + 1] - 1e-6 + 1e-12);
    }
    next = r.end;
  }
  EXPECT_EQ(next, 60);
}

TEST(ChopTake, Nominal) {
  const auto a = Phones({{"pau", 0, 0.1},
                         {"hh", 0.1, 0.2},
                         {"ax", 0.2, 0.25},
                         {"l", 0.25, 0.4},
                         {"pau", 0.4, 0.6},
                         {"ow", 0.6, 0.8},
                         {"pau", 0.8, 1.0}});
  ChopSummary summary;
  auto nodes = ChopTake(Input(120), a, &summary);
  ASSERT_TRUE(nodes.ok()) << nodes.message();
  ASSERT_EQ(nodes->size(), 4u);
  EXPECT_EQ(summary.phones, 7);
  EXPECT_EQ(summary.pauses, 3);
  EXPECT_EQ(summary.sub_sentences, 2);
  EXPECT_EQ(summary.without_frames, 0);
  const auto& n = *nodes;
  EXPECT_EQ(n[0].phone, "hh");
  EXPECT_EQ(n[0].prev_phone, "pau");
  EXPECT_EQ(n[0].next_phone, "ax");
  EXPECT_EQ(n[0].first_frame, 12);
  EXPECT_EQ(n[0].frames, 12);
  EXPECT_EQ(n[1].first_frame, 24);
  EXPECT_EQ(n[1].frames, 6);
  EXPECT_EQ(n[2].phone, "l");
  EXPECT_EQ(n[2].next_phone, "pau");
  EXPECT_EQ(n[3].phone, "ow");
  EXPECT_EQ(n[3].prev_phone, "pau");
  EXPECT_EQ(n[3].sub_sentence, 1);
  EXPECT_EQ(n[3].position, 0);
  EXPECT_EQ(n[2].sub_sentence, 0);
  EXPECT_EQ(n[2].position, 2);
  for (const auto& node : n) {
    EXPECT_EQ(node.take, "s001_happy");
    EXPECT_EQ(node.sentence, "s001");
    EXPECT_EQ(node.emotion, "happy");
    EXPECT_EQ(node.alignment_revision, 3);
  }
}

TEST(LinkNodes, APauseSplitsTheSentence) {
  const auto a = Phones({{"hh", 0, 0.1}, {"ax", 0.1, 0.2}, {"pau", 0.2, 0.3}, {"l", 0.3, 0.4}});
  auto nodes = ChopTake(Input(60), a).value();
  for (size_t i = 0; i < nodes.size(); ++i) nodes[i].id = 100 + static_cast<int64_t>(i);
  LinkNodes(nodes);
  EXPECT_EQ(nodes[0].pred, 0);
  EXPECT_EQ(nodes[0].succ, 101);
  EXPECT_EQ(nodes[1].pred, 100);
  EXPECT_EQ(nodes[1].succ, 0);  // the pause breaks the link
  EXPECT_EQ(nodes[2].pred, 0);
  EXPECT_EQ(nodes[2].succ, 0);
}

TEST(ChopTake, APhoneShorterThanAFrameGivesNoNodeAndKeepsTheLink) {
  // "t" lasts 5 ms, between the instants of frames 12 and 13.
  const auto a = Phones({{"s", 0, 0.101}, {"t", 0.101, 0.106}, {"aa", 0.106, 0.3}});
  ChopSummary summary;
  auto nodes = ChopTake(Input(60), a, &summary).value();
  ASSERT_EQ(nodes.size(), 2u);
  EXPECT_EQ(summary.without_frames, 1);
  EXPECT_EQ(nodes[0].first_frame + nodes[0].frames, nodes[1].first_frame);
  EXPECT_EQ(nodes[0].next_phone, "t");
  EXPECT_EQ(nodes[1].prev_phone, "t");
  nodes[0].id = 1;
  nodes[1].id = 2;
  LinkNodes(nodes);
  EXPECT_EQ(nodes[0].succ, 2);
}

TEST(ChopTake, PhonesPastTheTakeAreCut) {
  const auto a = Phones({{"s", 0, 0.2}, {"aa", 0.2, 0.5}, {"t", 0.5, 0.7}});
  ChopSummary summary;
  auto nodes = ChopTake(Input(48), a, &summary).value();  // 0.4 s of frames
  ASSERT_EQ(nodes.size(), 2u);
  EXPECT_EQ(nodes[1].first_frame + nodes[1].frames, 48);
  EXPECT_EQ(summary.without_frames, 1);
}

TEST(ChopTake, RelativeTimeRunsOverThePhone) {
  const auto a = Phones({{"s", 0.05, 0.15}});
  auto nodes = ChopTake(Input(60), a).value();
  ASSERT_EQ(nodes.size(), 1u);
  const MotionNode& n = nodes[0];
  EXPECT_EQ(n.first_frame, 6);  // 0.05 s
  EXPECT_EQ(n.frames, 12);
  EXPECT_NEAR(RelativeTime(n, 0, 120), 0.0, 1e-9);
  EXPECT_NEAR(RelativeTime(n, 6, 120), 0.5, 1e-9);
  EXPECT_NEAR(RelativeTime(n, 11, 120), 11.0 / 12.0, 1e-9);
}

TEST(ChopTake, RejectsOverlappingPhones) {
  const auto a = Phones({{"s", 0, 0.2}, {"aa", 0.15, 0.3}});
  auto nodes = ChopTake(Input(60), a);
  ASSERT_FALSE(nodes.ok());
  EXPECT_EQ(nodes.message(),
            "take \"s001_happy\": alignment phone 2 \"aa\" (0.150000–0.300000 s) is overlapping "
            "the one before");
}

TEST(ChopTake, RejectsABadRate) {
  auto in = Input(60);
  in.rate_hz = 0;
  EXPECT_EQ(ChopTake(in, Phones({{"s", 0, 0.2}})).message(),
            "take \"s001_happy\": frame rate 0.000000 Hz is not positive");
}

TEST(ChopTake, AnAlignmentOfSilenceGivesNoNode) {
  ChopSummary summary;
  auto nodes = ChopTake(Input(60), Phones({{"pau", 0, 0.5}}), &summary).value();
  EXPECT_TRUE(nodes.empty());
  EXPECT_EQ(summary.sub_sentences, 0);
}

}  // namespace
}  // namespace efase::database
