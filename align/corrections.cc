#include "align/corrections.h"

#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "align/phone_set.h"
#include "base/text.h"

namespace efase::align {
namespace {

std::string Seconds(double t) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.6g s", t);
  return buffer;
}

// "phones[3] 'ay' (0.5 s..0.62 s)", for messages that must say which interval.
std::string Describe(const std::vector<Interval>& phones, size_t index) {
  const Interval& it = phones[index];
  return "phones[" + std::to_string(index) + "] '" + Printable(it.label) + "' (" +
         Seconds(it.start) + ".." + Seconds(it.end) + ")";
}

Status Error(const char* operation, const std::string& message) {
  return Status::Error(std::string(operation) + ": " + message);
}

Status CheckIndex(const char* operation, const Alignment& a, size_t index, size_t lo, size_t hi) {
  if (lo <= hi && index >= lo && index <= hi) return Status::Ok();
  std::string range = lo <= hi ? std::to_string(lo) + ".." + std::to_string(hi) : "none";
  return Error(operation,
               "index " + std::to_string(index) + " out of range (valid: " + range + ", " +
                   std::to_string(a.phones.size()) + " phones)");
}

Result<std::string> Map(const char* operation, std::string_view phone) {
  Result<std::string> mapped = MapPhone(phone);
  if (!mapped.ok()) return Error(operation, mapped.message());
  return mapped;
}

// The edited alignment when it passes Validate, an error listing its problems on one line
// otherwise.
Result<Alignment> Finish(const char* operation, Alignment edited) {
  const std::vector<Problem> problems = Validate(edited);
  if (problems.empty()) return edited;
  std::string message;
  for (const Problem& p : problems) {
    if (!message.empty()) message += "; ";
    message += p.message;
  }
  return Error(operation, "the result would not be a valid alignment: " + message);
}

bool SameTime(double a, double b) { return std::abs(a - b) <= kWordBoundaryMatchS; }

bool HasSpeechWithout(const Alignment& a, size_t index) {
  for (size_t i = 0; i < a.phones.size(); ++i) {
    if (i != index && a.phones[i].label != "pau") return true;
  }
  return false;
}

// Split, with errors prefixed by `kOp` (Split or Insert).
Result<Alignment> SplitAt(const char* kOp,
                          const Alignment& alignment,
                          size_t index,
                          double time_s,
                          std::string_view left_phone,
                          std::string_view right_phone) {
  const size_t n = alignment.phones.size();
  if (n == 0) return Error(kOp, "no phones");
  EFASE_RETURN_IF_ERROR(CheckIndex(kOp, alignment, index, 0, n - 1));
  const Interval& original = alignment.phones[index];
  if (!(time_s > original.start && time_s < original.end)) {
    return Error(kOp,
                 Describe(alignment.phones, index) + " at " + Seconds(time_s) +
                     ": the time must be strictly inside the phone");
  }
  Result<std::string> left = Map(kOp, left_phone);
  if (!left.ok()) return left.status();
  Result<std::string> right = Map(kOp, right_phone);
  if (!right.ok()) return right.status();
  if (*left == "pau" && *right == "pau" && !HasSpeechWithout(alignment, index)) {
    return Error(kOp,
                 Describe(alignment.phones, index) + " at " + Seconds(time_s) +
                     " into 'pau' and 'pau' would leave no phone other than silence");
  }
  Alignment edited = alignment;
  Interval first = original;
  first.label = std::move(left).value();
  first.end = time_s;
  Interval second = original;
  second.label = std::move(right).value();
  second.start = time_s;
  edited.phones[index] = std::move(first);
  edited.phones.insert(edited.phones.begin() + static_cast<std::ptrdiff_t>(index) + 1,
                       std::move(second));
  return Finish(kOp, std::move(edited));
}

}  // namespace

Result<Alignment> MoveBoundary(const Alignment& alignment, size_t index, double new_time_s) {
  constexpr const char* kOp = "MoveBoundary";
  const size_t n = alignment.phones.size();
  EFASE_RETURN_IF_ERROR(CheckIndex(kOp, alignment, index, 1, n > 0 ? n - 1 : 0));
  const Interval& left = alignment.phones[index - 1];
  const Interval& right = alignment.phones[index];
  const std::string what = "boundary " + std::to_string(index) + " at " + Seconds(right.start) +
                           " to " + Seconds(new_time_s) + ": ";
  if (!std::isfinite(new_time_s)) return Error(kOp, what + "the time must be a finite number");
  if (new_time_s <= left.start) {
    return Error(kOp,
                 what + "passes the previous boundary (" + Describe(alignment.phones, index - 1) +
                     " starts at " + Seconds(left.start) + ")");
  }
  if (new_time_s >= right.end) {
    return Error(kOp,
                 what + "passes the next boundary (" + Describe(alignment.phones, index) +
                     " ends at " + Seconds(right.end) + ")");
  }
  Alignment edited = alignment;
  const double old_end = left.end;
  const double old_start = right.start;
  edited.phones[index - 1].end = new_time_s;
  edited.phones[index].start = new_time_s;
  for (Interval& word : edited.words) {
    if (SameTime(word.start, old_start) || SameTime(word.start, old_end)) word.start = new_time_s;
    if (SameTime(word.end, old_start) || SameTime(word.end, old_end)) word.end = new_time_s;
  }
  return Finish(kOp, std::move(edited));
}

Result<Alignment> Relabel(const Alignment& alignment, size_t index, std::string_view phone) {
  constexpr const char* kOp = "Relabel";
  const size_t n = alignment.phones.size();
  if (n == 0) return Error(kOp, "no phones");
  EFASE_RETURN_IF_ERROR(CheckIndex(kOp, alignment, index, 0, n - 1));
  Result<std::string> mapped = Map(kOp, phone);
  if (!mapped.ok()) return mapped.status();
  if (*mapped == "pau" && !HasSpeechWithout(alignment, index)) {
    return Error(
        kOp,
        Describe(alignment.phones, index) + " to 'pau' would leave no phone other than silence");
  }
  Alignment edited = alignment;
  edited.phones[index].label = std::move(mapped).value();
  return Finish(kOp, std::move(edited));
}

Result<Alignment> Split(const Alignment& alignment,
                        size_t index,
                        double time_s,
                        std::string_view left_phone,
                        std::string_view right_phone) {
  return SplitAt("Split", alignment, index, time_s, left_phone, right_phone);
}

Result<Alignment> Merge(const Alignment& alignment,
                        size_t index,
                        std::optional<std::string_view> phone) {
  constexpr const char* kOp = "Merge";
  const size_t n = alignment.phones.size();
  if (n < 2) return Error(kOp, "needs at least 2 phones, found " + std::to_string(n));
  EFASE_RETURN_IF_ERROR(CheckIndex(kOp, alignment, index, 0, n - 2));
  std::string label = alignment.phones[index].label;
  if (phone.has_value()) {
    Result<std::string> mapped = Map(kOp, *phone);
    if (!mapped.ok()) return mapped.status();
    label = std::move(mapped).value();
  }
  Alignment edited = alignment;
  edited.phones[index].label = label;
  edited.phones[index].end = alignment.phones[index + 1].end;
  edited.phones.erase(edited.phones.begin() + static_cast<std::ptrdiff_t>(index) + 1);
  if (label == "pau" && !HasSpeechWithout(edited, index)) {
    return Error(kOp,
                 Describe(alignment.phones, index) + " with " +
                     Describe(alignment.phones, index + 1) +
                     " as 'pau' would leave no phone other than silence");
  }
  return Finish(kOp, std::move(edited));
}

Result<Alignment> Insert(const Alignment& alignment, double time_s, std::string_view phone) {
  constexpr const char* kOp = "Insert";
  for (size_t i = 0; i < alignment.phones.size(); ++i) {
    const Interval& it = alignment.phones[i];
    if (time_s > it.start && time_s < it.end) {
      return SplitAt(kOp, alignment, i, time_s, it.label, phone);
    }
    if (time_s == it.start || time_s == it.end) {
      return Error(kOp,
                   "at " + Seconds(time_s) + ": already a boundary of " +
                       Describe(alignment.phones, i) + "; use Relabel or Split");
    }
  }
  return Error(kOp, "at " + Seconds(time_s) + ": not inside any phone");
}

Result<Alignment> Delete(const Alignment& alignment, size_t index) {
  constexpr const char* kOp = "Delete";
  const size_t n = alignment.phones.size();
  if (n == 0) return Error(kOp, "no phones");
  EFASE_RETURN_IF_ERROR(CheckIndex(kOp, alignment, index, 0, n - 1));
  if (n == 1) {
    return Error(kOp, Describe(alignment.phones, index) + " is the only phone");
  }
  if (!HasSpeechWithout(alignment, index)) {
    return Error(kOp,
                 Describe(alignment.phones, index) + " would leave no phone other than silence");
  }
  Alignment edited = alignment;
  if (index == 0) {
    edited.phones[1].start = alignment.phones[0].start;
  } else {
    edited.phones[index - 1].end = alignment.phones[index].end;
  }
  edited.phones.erase(edited.phones.begin() + static_cast<std::ptrdiff_t>(index));
  return Finish(kOp, std::move(edited));
}

}  // namespace efase::align
