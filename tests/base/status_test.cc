#include "base/status.h"

#include <gtest/gtest.h>

#include "tests/support/matchers.h"

namespace efase {
namespace {

Result<int> Half(int v) {
  if (v % 2 != 0) return Status::Error(std::to_string(v) + " is odd");
  return v / 2;
}

Status HalfTwice(int v, int& out) {
  Result<int> a = Half(v);
  EFASE_RETURN_IF_ERROR(a.status());
  Result<int> b = Half(*a);
  EFASE_RETURN_IF_ERROR(b.status());
  out = *b;
  return Status::Ok();
}

TEST(Status, Nominal) {
  EXPECT_TRUE(Status::Ok().ok());
  const Status e = Status::Error("bad");
  EXPECT_FALSE(e.ok());
  EXPECT_EQ(e.message(), "bad");
  EXPECT_EQ(e.WithContext("f.trc").message(), "f.trc: bad");
  EXPECT_TRUE(Status::Ok().WithContext("f.trc").ok());
}

TEST(Result, CarriesAValueOrAnError) {
  int out = 0;
  EXPECT_TRUE(HalfTwice(8, out).ok());
  EXPECT_EQ(out, 2);
  const Status s = HalfTwice(6, out);
  EXPECT_EQ(s.message(), "3 is odd");
}

TEST(Result, ValueOfAnErrorIsAnInternalError) {
  Result<int> r = Half(3);
  EXPECT_THROW(r.value(), InternalError);
}

TEST(Check, ThrowsWithFileAndLine) {
  try {
    EFASE_CHECK(1 + 1 == 3) << "arithmetic " << 42;
    FAIL() << "no throw";
  } catch (const InternalError& e) {
    const std::string what = e.what();
    EXPECT_THAT(what, HasSubstr("status_test.cc:")) << what;
    EXPECT_THAT(what, HasSubstr("1 + 1 == 3")) << what;
    EXPECT_THAT(what, HasSubstr("arithmetic 42")) << what;
  }
}

}  // namespace
}  // namespace efase
