#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace efase {

// Thrown when an internal invariant is broken: a bug in efase, never a bad input.
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace internal {

// Collects the message of a failed EFASE_CHECK and throws it when the full expression ends.
class CheckFailure {
 public:
  CheckFailure(const char* file, int line, const char* condition) {
    stream_ << "[" << file << ":" << line << "] check failed: " << condition << ". ";
  }
  CheckFailure(const CheckFailure&) = delete;
  CheckFailure& operator=(const CheckFailure&) = delete;
  [[noreturn]] ~CheckFailure() noexcept(false) { throw InternalError(stream_.str()); }
  template <typename T>
  CheckFailure& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

 private:
  std::ostringstream stream_;
};

}  // namespace internal
}  // namespace efase

// EFASE_CHECK(cond) << "context";  throws efase::InternalError with [file:line] when cond fails.
#define EFASE_CHECK(condition) \
  if (condition) {             \
  } else                       \
    ::efase::internal::CheckFailure(__FILE__, __LINE__, #condition)
