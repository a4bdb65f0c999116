#include "align/phone_features.h"

#include <algorithm>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "align/phone_set.h"

namespace efase::align {
namespace {

TEST(PhoneFeatures, Nominal) {
  const std::optional<PhoneFeatures> p = FeaturesOf("p");
  ASSERT_TRUE(p.has_value());
  EXPECT_FALSE(p->is_vowel);
  EXPECT_EQ(p->place, Place::kBilabial);
  EXPECT_EQ(p->manner, Manner::kStop);
  EXPECT_FALSE(p->voiced);

  const std::optional<PhoneFeatures> uw = FeaturesOf("uw");
  ASSERT_TRUE(uw.has_value());
  EXPECT_TRUE(uw->is_vowel);
  EXPECT_EQ(uw->height, Height::kHigh);
  EXPECT_EQ(uw->backness, Backness::kBack);
  EXPECT_TRUE(uw->rounded);
  EXPECT_FALSE(uw->diphthong);
  EXPECT_EQ(uw->place, Place::kNone);

  EXPECT_TRUE(FeaturesOf("ay")->diphthong);
  EXPECT_TRUE(FeaturesOf("pau")->is_silence);
  EXPECT_EQ(FeaturesOf("w")->place, Place::kLabialVelar);
  EXPECT_EQ(PlaceName(Place::kLabialVelar), "labial_velar");
  EXPECT_EQ(MannerName(Manner::kAffricate), "affricate");
  EXPECT_EQ(HeightName(Height::kMid), "mid");
  EXPECT_EQ(BacknessName(Backness::kCentral), "central");
}

TEST(PhoneFeatures, EveryFestivalPhoneHasConsistentFeatures) {
  for (const std::string& phone : FestivalPhones()) {
    SCOPED_TRACE(phone);
    const std::optional<PhoneFeatures> f = FeaturesOf(phone);
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(f->is_silence, phone == "pau");
    if (f->is_silence) {
      EXPECT_FALSE(f->is_vowel);
      EXPECT_FALSE(f->voiced);
    } else if (f->is_vowel) {
      EXPECT_NE(f->height, Height::kNone);
      EXPECT_NE(f->backness, Backness::kNone);
      EXPECT_EQ(f->place, Place::kNone);
      EXPECT_EQ(f->manner, Manner::kNone);
      EXPECT_TRUE(f->voiced);
    } else {
      EXPECT_NE(f->place, Place::kNone);
      EXPECT_NE(f->manner, Manner::kNone);
      EXPECT_EQ(f->height, Height::kNone);
      EXPECT_EQ(f->backness, Backness::kNone);
      EXPECT_FALSE(f->diphthong);
    }
  }
}

TEST(PhoneFeatures, UnknownPhoneHasNone) {
  EXPECT_FALSE(FeaturesOf("").has_value());
  EXPECT_FALSE(FeaturesOf("AH0").has_value());
  EXPECT_FALSE(FeaturesOf("sil").has_value());
}

TEST(VisemeClass, Nominal) {
  EXPECT_EQ(VisemeClass("pau"), "silence");
  EXPECT_EQ(VisemeClass("m"), "bilabial");
  EXPECT_EQ(VisemeClass("v"), "labiodental");
  EXPECT_EQ(VisemeClass("th"), "dental");
  EXPECT_EQ(VisemeClass("s"), "alveolar");
  EXPECT_EQ(VisemeClass("jh"), "postalveolar");
  EXPECT_EQ(VisemeClass("hh"), "velar");
  EXPECT_EQ(VisemeClass("r"), "rhotic");
  EXPECT_EQ(VisemeClass("er"), "rhotic");
  EXPECT_EQ(VisemeClass("w"), "rounded");
  EXPECT_EQ(VisemeClass("y"), "spread");
  EXPECT_EQ(VisemeClass("ay"), "open");
  EXPECT_EQ(VisemeClass("ax"), "central");
}

TEST(VisemeClass, EveryFestivalPhoneIsInExactlyOneClass) {
  const std::vector<std::string>& classes = VisemeClasses();
  for (const std::string& phone : FestivalPhones()) {
    SCOPED_TRACE(phone);
    const std::string_view c = VisemeClass(phone);
    EXPECT_NE(std::find(classes.begin(), classes.end(), c), classes.end());
    int holders = 0;
    for (const std::string& name : classes) {
      const std::vector<std::string>& phones = VisemePhones(name);
      holders += static_cast<int>(std::count(phones.begin(), phones.end(), phone));
    }
    EXPECT_EQ(holders, 1);
  }
}

TEST(VisemeClass, UnknownPhoneHasNoClass) {
  EXPECT_EQ(VisemeClass(""), "");
  EXPECT_EQ(VisemeClass("xx"), "");
  EXPECT_EQ(VisemeClass("P"), "");
}

TEST(VisemePhones, PartitionTheSetInFestivalOrder) {
  const std::vector<std::string>& all = FestivalPhones();
  std::vector<std::string> joined;
  for (const std::string& name : VisemeClasses()) {
    SCOPED_TRACE(name);
    const std::vector<std::string>& phones = VisemePhones(name);
    EXPECT_FALSE(phones.empty());
    for (size_t i = 0; i < phones.size(); ++i) {
      EXPECT_EQ(VisemeClass(phones[i]), name);
      if (i > 0) {
        EXPECT_LT(std::find(all.begin(), all.end(), phones[i - 1]),
                  std::find(all.begin(), all.end(), phones[i]));
      }
    }
    joined.insert(joined.end(), phones.begin(), phones.end());
  }
  std::vector<std::string> sorted_all = all;
  std::sort(sorted_all.begin(), sorted_all.end());
  std::sort(joined.begin(), joined.end());
  EXPECT_EQ(joined, sorted_all);
  EXPECT_EQ(VisemePhones("bilabial"), (std::vector<std::string>{"b", "em", "m", "p"}));
}

TEST(VisemePhones, UnknownClassIsEmpty) {
  EXPECT_TRUE(VisemePhones("").empty());
  EXPECT_TRUE(VisemePhones("labial").empty());
}

TEST(PhoneSimilarity, SymmetricInRangeAndOneExactlyOnIdentity) {
  for (const std::string& a : FestivalPhones()) {
    for (const std::string& b : FestivalPhones()) {
      SCOPED_TRACE(a + " " + b);
      const double s = PhoneSimilarity(a, b);
      EXPECT_GE(s, 0);
      EXPECT_LE(s, 1);
      EXPECT_EQ(s, PhoneSimilarity(b, a));
      EXPECT_EQ(s == 1, a == b);
    }
  }
}

TEST(PhoneSimilarity, SameClassRanksAboveOtherClasses) {
  for (const std::string& a : FestivalPhones()) {
    for (const std::string& b : FestivalPhones()) {
      if (a == b || a == "pau" || b == "pau") continue;
      SCOPED_TRACE(a + " " + b);
      if (VisemeClass(a) == VisemeClass(b)) {
        EXPECT_GE(PhoneSimilarity(a, b), 0.7);
      } else {
        EXPECT_LT(PhoneSimilarity(a, b), 0.7);
      }
    }
  }
}

TEST(PhoneSimilarity, OrdersPhonesAsTheFaceDoes) {
  EXPECT_GT(PhoneSimilarity("p", "b"), PhoneSimilarity("p", "t"));
  EXPECT_GT(PhoneSimilarity("p", "t"), PhoneSimilarity("p", "aa"));
  EXPECT_GT(PhoneSimilarity("uw", "ow"), PhoneSimilarity("uw", "iy"));
  EXPECT_GE(PhoneSimilarity("m", "b"), 0.7);
  EXPECT_GT(PhoneSimilarity("p", "b"), PhoneSimilarity("p", "m"));
  EXPECT_GT(PhoneSimilarity("s", "sh"), PhoneSimilarity("s", "k"));
  EXPECT_GT(PhoneSimilarity("f", "th"), PhoneSimilarity("f", "k"));
  EXPECT_GT(PhoneSimilarity("aa", "ah"), PhoneSimilarity("aa", "iy"));
  EXPECT_GT(PhoneSimilarity("w", "uw"), PhoneSimilarity("w", "iy"));
  EXPECT_GT(PhoneSimilarity("y", "iy"), PhoneSimilarity("y", "uw"));
}

TEST(PhoneSimilarity, VowelAgainstConsonantIsLow) {
  for (const std::string& a : FestivalPhones()) {
    for (const std::string& b : FestivalPhones()) {
      const std::optional<PhoneFeatures> fa = FeaturesOf(a), fb = FeaturesOf(b);
      if (!fa->is_vowel || fb->is_vowel || fb->is_silence) continue;
      if (VisemeClass(a) == VisemeClass(b)) continue;  // w–uw, y–iy, r–er
      SCOPED_TRACE(a + " " + b);
      EXPECT_LE(PhoneSimilarity(a, b), 0.2);
    }
  }
}

TEST(PhoneSimilarity, SilenceMatchesOnlyItself) {
  EXPECT_EQ(PhoneSimilarity("pau", "pau"), 1);
  for (const std::string& phone : FestivalPhones()) {
    if (phone != "pau") {
      EXPECT_EQ(PhoneSimilarity("pau", phone), 0) << phone;
    }
  }
}

TEST(PhoneSimilarity, UnknownPhoneIsZero) {
  EXPECT_EQ(PhoneSimilarity("xx", "p"), 0);
  EXPECT_EQ(PhoneSimilarity("p", "P"), 0);
  EXPECT_EQ(PhoneSimilarity("xx", "xx"), 0);
  EXPECT_EQ(PhoneSimilarity("", ""), 0);
}

}  // namespace
}  // namespace efase::align
