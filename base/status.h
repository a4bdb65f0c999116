#pragma once

#include <optional>
#include <string>
#include <utility>
#include <variant>

#include "base/check.h"

namespace efase {

// The outcome of an operation on external input (a file, a packet, a request). An error carries
// one line for a person: what failed, where (file, line or byte offset), expected versus found.
// Our own bugs do not come through here: they go through EFASE_CHECK.
class [[nodiscard]] Status {
 public:
  Status() = default;
  static Status Ok() { return Status(); }
  static Status Error(std::string message) { return Status(std::move(message)); }

  bool ok() const { return !message_.has_value(); }
  // The error message; empty when ok().
  const std::string& message() const {
    static const std::string kEmpty;
    return message_ ? *message_ : kEmpty;
  }
  // Returns this error with `context` in front ("walk.trc: " + message).
  Status WithContext(const std::string& context) const {
    return ok() ? *this : Status(context + ": " + *message_);
  }

 private:
  explicit Status(std::string message) : message_(std::move(message)) {}
  std::optional<std::string> message_;
};

// A value or the Status explaining why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : data_(std::move(value)) {}        // NOLINT(google-explicit-constructor)
  Result(Status status) : data_(std::move(status)) {  // NOLINT(google-explicit-constructor)
    EFASE_CHECK(!std::get<Status>(data_).ok()) << "a Result needs a value or an error";
  }

  bool ok() const { return std::holds_alternative<T>(data_); }
  Status status() const { return ok() ? Status::Ok() : std::get<Status>(data_); }
  const std::string& message() const {
    static const std::string kEmpty;
    return ok() ? kEmpty : std::get<Status>(data_).message();
  }

  T& value() & {
    EFASE_CHECK(ok()) << "value() of a failed Result: " << message();
    return std::get<T>(data_);
  }
  const T& value() const& {
    EFASE_CHECK(ok()) << "value() of a failed Result: " << message();
    return std::get<T>(data_);
  }
  T&& value() && {
    EFASE_CHECK(ok()) << "value() of a failed Result: " << message();
    return std::get<T>(std::move(data_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status> data_;
};

}  // namespace efase

// Returns the Status of `expr` from the enclosing function when it is an error.
#define EFASE_RETURN_IF_ERROR(expr)         \
  do {                                      \
    ::efase::Status efase_status_ = (expr); \
    if (!efase_status_.ok()) {              \
      return efase_status_;                 \
    }                                       \
  } while (false)
