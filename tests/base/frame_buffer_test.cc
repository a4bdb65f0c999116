#include "base/frame_buffer.h"

#include <cstdint>

#include <gtest/gtest.h>

namespace efase {
namespace {

TEST(FloatBuffer, Nominal) {
  FloatBuffer small(10, 1.5f);
  EXPECT_EQ(small.size(), 10u);
  EXPECT_EQ(small[9], 1.5f);
  small.push_back(2.0f);
  EXPECT_EQ(small.back(), 2.0f);
}

TEST(FloatBuffer, LargeBlocksAreHugePageAligned) {
  FloatBuffer large(size_t{3} << 20);  // 12 MiB
  EXPECT_EQ(reinterpret_cast<uintptr_t>(large.data()) % (size_t{2} << 20), 0u);
  EXPECT_EQ(large.front(), 0.0f);  // value-initialized, as std::vector is
  EXPECT_EQ(large.back(), 0.0f);
  large.back() = 3.0f;
  const FloatBuffer copy = large;
  EXPECT_EQ(copy.back(), 3.0f);
}

TEST(FloatBuffer, EmptyAndMovedBuffersAreFine) {
  FloatBuffer a;
  a.reserve(0);
  FloatBuffer b(size_t{2} << 20, 4.0f);
  a = std::move(b);
  EXPECT_EQ(a.size(), size_t{2} << 20);
  EXPECT_EQ(a[12345], 4.0f);
}

}  // namespace
}  // namespace efase
