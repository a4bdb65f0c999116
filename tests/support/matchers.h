#pragma once

// What the suites check of messages, in one place: an error (a Status or a Result) whose message
// is one line and says certain things, and text that contains something.
//
//   EXPECT_THAT(ReadTrc(path), FailsWith("line 7", "expected 3 columns"));
//   EXPECT_THAT(out, HasSubstr("ingested 4 takes"));

#include <initializer_list>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace efase {

using ::testing::HasSubstr;

namespace testing_internal {

MATCHER_P(FailsWithAll,
          parts,
          std::string(negation ? "does not fail" : "fails") +
              " with a one-line message containing " + ::testing::PrintToString(parts)) {
  if (arg.ok()) {
    *result_listener << "which succeeded";
    return false;
  }
  const std::string message(arg.message());
  *result_listener << "whose message is \"" << message << "\"";
  if (message.find('\n') != std::string::npos) return false;
  for (const std::string& part : parts) {
    if (message.find(part) == std::string::npos) return false;
  }
  return true;
}

}  // namespace testing_internal

// Matches a Status or a Result<T> that is an error with a one-line message containing every one
// of `parts` (in any order).
template <typename... Parts>
auto FailsWith(const Parts&... parts) {
  return testing_internal::FailsWithAll(std::vector<std::string>{std::string(parts)...});
}

// The same as a statement.
template <typename R>
void ExpectError(const R& result, std::initializer_list<std::string> parts) {
  EXPECT_THAT(result, testing_internal::FailsWithAll(std::vector<std::string>(parts)));
}
template <typename R>
void ExpectError(const R& result, const std::string& part) {
  EXPECT_THAT(result, FailsWith(part));
}

}  // namespace efase
