#include "base/text.h"

#include <bit>
#include <clocale>
#include <cmath>
#include <cstdint>
#include <limits>
#include <locale>

#include <gtest/gtest.h>

namespace efase {
namespace {

TEST(ParseDouble, Nominal) {
  EXPECT_EQ(ParseDouble("1.5"), 1.5);
  EXPECT_EQ(ParseDouble("-2e3"), -2000.0);
  EXPECT_EQ(ParseDouble("+0.25"), 0.25);
  EXPECT_EQ(ParseDouble("1.2345E-02"), 0.012345);
  EXPECT_TRUE(std::isnan(*ParseDouble("NaN")));
  EXPECT_TRUE(std::isnan(*ParseDouble("nan")));
  EXPECT_TRUE(std::isinf(*ParseDouble("-inf")));
}

TEST(ParseDouble, OutOfRangeGivesInfinityOrZero) {
  EXPECT_EQ(ParseDouble("1e999"), std::numeric_limits<double>::infinity());
  EXPECT_EQ(ParseDouble("-1e999"), -std::numeric_limits<double>::infinity());
  EXPECT_EQ(ParseDouble("1e-999"), 0.0);
  EXPECT_TRUE(std::signbit(*ParseDouble("-1e-999")));
  EXPECT_EQ(ParseDouble("1e99999"), std::numeric_limits<double>::infinity());
  EXPECT_EQ(ParseDouble("1e-99999"), 0.0);
}

TEST(ParseFloat, RoundsOnceStraightToFloat) {
  EXPECT_EQ(ParseFloat("1.5"), 1.5f);
  EXPECT_EQ(std::bit_cast<uint32_t>(*ParseFloat("7.038531e-26")), 0x15AE43FDu);
  EXPECT_EQ(ParseFloat("1e40"), std::numeric_limits<float>::infinity());
  EXPECT_EQ(ParseFloat("-3.4028236e38"), -std::numeric_limits<float>::infinity());
  EXPECT_EQ(ParseFloat("3.4028234e38"), std::numeric_limits<float>::max());
  EXPECT_EQ(ParseFloat("1e-50"), 0.0f);
  EXPECT_EQ(ParseFloat("1e-40"), 1e-40f);  // subnormal
  EXPECT_FALSE(ParseFloat("1.5f"));
}

TEST(ParseDouble, RejectsPartialAndEmptyFields) {
  EXPECT_FALSE(ParseDouble(""));
  EXPECT_FALSE(ParseDouble("1.5x"));
  EXPECT_FALSE(ParseDouble("1,5"));
  EXPECT_FALSE(ParseDouble(" 1.5"));
  EXPECT_FALSE(ParseDouble("++1"));
  EXPECT_FALSE(ParseDouble("abc"));
}

// A numpunct with a comma decimal point and dot grouping, as a German locale has.
struct CommaDecimal : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

TEST(ParseDouble, IgnoresACommaDecimalLocale) {
  const std::locale saved =
      std::locale::global(std::locale(std::locale::classic(), new CommaDecimal));
  // A C-library comma locale too, where one is installed.
  const std::string saved_c = std::setlocale(LC_NUMERIC, nullptr);
  for (const char* name : {"de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8"}) {
    if (std::setlocale(LC_NUMERIC, name) != nullptr) break;
  }
  EXPECT_EQ(ParseDouble("1.5"), 1.5);
  EXPECT_EQ(ParseDouble("-1234.5e1"), -12345.0);
  EXPECT_FALSE(ParseDouble("1,5"));
  std::setlocale(LC_NUMERIC, saved_c.c_str());
  std::locale::global(saved);
}

TEST(ParseInt, Nominal) {
  EXPECT_EQ(ParseInt("42"), 42);
  EXPECT_EQ(ParseInt("-7"), -7);
  EXPECT_EQ(ParseInt("+7"), 7);
  EXPECT_FALSE(ParseInt("4.0"));
  EXPECT_FALSE(ParseInt(""));
  EXPECT_FALSE(ParseInt("99999999999999999999999"));
}

TEST(Trim, RemovesSpacesTabsAndLineEnds) {
  EXPECT_EQ(Trim("  a b \t\r\n"), "a b");
  EXPECT_EQ(Trim(" \t "), "");
  EXPECT_EQ(Trim("x"), "x");
}

TEST(SplitFields, KeepsEmptyFields) {
  const std::vector<std::string_view> f = SplitFields("a\t\tb\t", '\t');
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0], "a");
  EXPECT_EQ(f[1], "");
  EXPECT_EQ(f[2], "b");
  EXPECT_EQ(f[3], "");
}

TEST(SplitWhitespace, DropsRuns) {
  const std::vector<std::string_view> f = SplitWhitespace("  a \t b  c ");
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[2], "c");
}

TEST(Printable, EscapesControlBytesAndCuts) {
  EXPECT_EQ(Printable("a\x01z"), "a\\x01z");
  EXPECT_EQ(Printable(std::string(50, 'q'), 5), "qqqqq...");
  EXPECT_TRUE(IsPrintableAscii("Frame# Time"));
  EXPECT_FALSE(IsPrintableAscii("caf\xc3\xa9"));
}

TEST(ValidUtf8, AcceptsWellFormedTextAndRefusesTheRest) {
  EXPECT_TRUE(ValidUtf8(""));
  EXPECT_TRUE(ValidUtf8("plain ASCII"));
  EXPECT_TRUE(ValidUtf8("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80"));  // é € 😀
  EXPECT_TRUE(ValidUtf8("\xf4\x8f\xbf\xbf"));                           // U+10FFFF
  EXPECT_FALSE(ValidUtf8("\xff"));
  EXPECT_FALSE(ValidUtf8("\x80"));              // a continuation byte alone
  EXPECT_FALSE(ValidUtf8("\xc0\xaf"));          // an overlong '/'
  EXPECT_FALSE(ValidUtf8("\xe0\x80\xaf"));      // the same, three bytes
  EXPECT_FALSE(ValidUtf8("\xed\xa0\x80"));      // a surrogate
  EXPECT_FALSE(ValidUtf8("\xf4\x90\x80\x80"));  // past U+10FFFF
  EXPECT_FALSE(ValidUtf8("\xe2\x82"));          // cut short
  EXPECT_FALSE(ValidUtf8("ok\xe2\x82"));
  EXPECT_EQ(Utf8Length("caf\xc3\xa9 \xe2\x82\xac"), 6u);
}

TEST(EncodeBase64, Rfc4648Vectors) {
  EXPECT_EQ(EncodeBase64(""), "");
  EXPECT_EQ(EncodeBase64("f"), "Zg==");
  EXPECT_EQ(EncodeBase64("fo"), "Zm8=");
  EXPECT_EQ(EncodeBase64("foo"), "Zm9v");
  EXPECT_EQ(EncodeBase64("foob"), "Zm9vYg==");
  EXPECT_EQ(EncodeBase64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(EncodeBase64("foobar"), "Zm9vYmFy");
  const std::string bytes("\x00\xff\xfe\x10", 4);
  std::vector<uint8_t> back;
  ASSERT_TRUE(DecodeBase64(EncodeBase64(bytes), &back));
  EXPECT_EQ(std::string(back.begin(), back.end()), bytes);
}

}  // namespace
}  // namespace efase
