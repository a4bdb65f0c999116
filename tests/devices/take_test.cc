#include "devices/take.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"

namespace efase::devices {
namespace {

TEST(Take, Nominal) {
  const Take take = MakeTake(4, 10, 2);
  EXPECT_EQ(take.markers(), 4);
  EXPECT_EQ(take.frames(), 10);
  EXPECT_EQ(take.frame(2), take.xyz.data() + 2 * 12);
  EXPECT_EQ(take.analog.num_samples(), 40);
  EXPECT_TRUE(Validate(take).ok());
  EXPECT_EQ(take.layout.Find("M3"), 2);
  EXPECT_FALSE(take.layout.Find("nope"));
  EXPECT_EQ(take.layout.role(0), MarkerRole::kUnknown);
}

TEST(Take, ConvertsMetresToMillimetres) {
  Take take = MakeTake(2, 3, 0);
  take.units = "m";
  const float before = take.xyz[1];
  ASSERT_TRUE(ConvertToMillimetres(take).ok());
  EXPECT_EQ(take.units, "mm");
  EXPECT_FLOAT_EQ(take.xyz[1], before * 1000);
  EXPECT_TRUE(std::isnan(take.xyz[3 * 3]));  // missing stays missing
}

TEST(Take, RejectsUnknownUnit) {
  Take take = MakeTake(1, 1, 0);
  take.units = "furlong";
  const Status s = ConvertToMillimetres(take);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("furlong"));
}

TEST(Take, ValidateRejectsRaggedSamples) {
  Take take = MakeTake(3, 2, 0);
  take.xyz.push_back(1);
  EXPECT_THAT(Validate(take).message(), HasSubstr("not a multiple of 3 x 3 markers"));
}

TEST(Take, ValidateRejectsRepeatedNames) {
  Take take = MakeTake(3, 2, 0);
  take.layout.names[2] = "M1";
  EXPECT_TRUE(CheckShape(take).ok());  // files may repeat labels
  EXPECT_THAT(Validate(take).message(), HasSubstr("'M1' repeats"));
}

TEST(Take, ValidateRejectsAnalogOfTheWrongLength) {
  Take take = MakeTake(1, 5, 2);
  take.analog.samples.resize(take.analog.samples.size() - 2);
  EXPECT_THAT(Validate(take).message(), HasSubstr("expected 20")) << Validate(take).message();
}

TEST(Take, ValidateRejectsRolesOfTheWrongLength) {
  Take take = MakeTake(3, 1, 0);
  take.layout.roles = {MarkerRole::kRigid};
  EXPECT_FALSE(Validate(take).ok());
}

TEST(Emotion, ParsesTheFourNames) {
  for (Emotion e : {Emotion::kNeutral, Emotion::kHappy, Emotion::kAngry, Emotion::kSad}) {
    Result<Emotion> parsed = ParseEmotion(EmotionName(e));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, e);
  }
  EXPECT_THAT(ParseEmotion("Happy").message(), HasSubstr("unknown emotion 'Happy'"));
}

}  // namespace
}  // namespace efase::devices
