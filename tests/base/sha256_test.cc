#include "base/sha256.h"

#include <algorithm>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase {
namespace {

std::string Hex(const std::string& text) { return Sha256Hex(text.data(), text.size()); }

// FIPS 180-4 examples (NIST CSRC "SHA256.pdf" and the SHAVS short messages).
TEST(Sha256, NistVectors) {
  EXPECT_EQ(Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, NullPointerWithZeroSize) {
  EXPECT_EQ(Sha256Hex(nullptr, 0),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

// Lengths around the padding boundary (55, 56, 63, 64, 65 bytes) must agree between one-shot and
// pieces; 55 and 56 bytes differ in whether the length fits the last block.
TEST(Sha256, ChunkedUpdateEqualsOneShot) {
  std::string data;
  for (int i = 0; i < 1000; ++i) data.push_back(static_cast<char>((i * 131 + 7) % 256));
  for (size_t length : {0, 1, 55, 56, 63, 64, 65, 127, 128, 129, 1000}) {
    const std::string part = data.substr(0, length);
    const std::string expected = Hex(part);
    for (size_t split : {1, 3, 7, 13, 63, 64, 65, 333}) {
      Sha256 hash;
      for (size_t at = 0; at < part.size(); at += split) {
        hash.Update(part.data() + at, std::min(split, part.size() - at));
      }
      EXPECT_EQ(hash.HexDigest(), expected) << "length " << length << ", pieces of " << split;
    }
  }
}

TEST(Sha256, HexDigestStartsOver) {
  Sha256 hash;
  hash.Update("abc", 3);
  EXPECT_EQ(hash.HexDigest(), Hex("abc"));
  hash.Update("abc", 3);
  EXPECT_EQ(hash.HexDigest(), Hex("abc"));
  EXPECT_EQ(hash.HexDigest(), Hex(""));
}

TEST(Sha256, OfFile) {
  // Larger than the 1 MiB read buffer, and not a multiple of it.
  std::string content;
  for (int i = 0; i < (1 << 20) + 12345; ++i) content.push_back(static_cast<char>(i * 7 % 251));
  const std::string path = (testing::CreateTestDir() / "data.bin").string();
  std::ofstream(path, std::ios::binary) << content;
  const Result<std::string> hash = Sha256OfFile(path);
  ASSERT_TRUE(hash.ok()) << hash.message();
  EXPECT_EQ(*hash, Hex(content));

  const std::string empty_path = (testing::CreateTestDir() / "empty.bin").string();
  std::ofstream(empty_path, std::ios::binary).flush();
  EXPECT_EQ(*Sha256OfFile(empty_path), Hex(""));
}

TEST(Sha256, MissingFile) {
  const std::string path = (testing::CreateTestDir() / "absent.wav").string();
  const Result<std::string> hash = Sha256OfFile(path);
  ASSERT_FALSE(hash.ok());
  EXPECT_THAT(hash.message(), HasSubstr(path)) << hash.message();
}

TEST(Sha256, DirectoryIsAnError) {
  const std::string path = testing::CreateTestDir().string();
  const Result<std::string> hash = Sha256OfFile(path);
  ASSERT_FALSE(hash.ok());
  EXPECT_THAT(hash.message(), HasSubstr(path)) << hash.message();
}

}  // namespace
}  // namespace efase
