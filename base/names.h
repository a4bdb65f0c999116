#pragma once

// Fixed vocabularies as enum classes, with the names they have in the store, in JSON and on the
// command line: one table per vocabulary, read both ways.
//
//   constexpr Named<Colour> kColours[] = {{Colour::kRed, "red"}, {Colour::kBlue, "blue"}};
//   NameIn(kColours, Colour::kRed)            -> "red"
//   ParseIn(kColours, "green", "colour")      -> error: unknown colour "green" (known: red, blue)

#include <cstddef>
#include <string>
#include <string_view>

#include "base/status.h"
#include "base/text.h"

namespace efase {

template <typename E>
struct Named {
  E value;
  std::string_view name;
};

// The name of `value`. Every value of the enum is in its table; one that is not is a bug, named
// "?" rather than crashing a report.
template <typename E, size_t N>
constexpr std::string_view NameIn(const Named<E> (&names)[N], E value) {
  for (const Named<E>& n : names) {
    if (n.value == value) return n.name;
  }
  return "?";
}

// The value called `text`. Error: `unknown <what> "<text>" (known: a, b, c)`.
template <typename E, size_t N>
Result<E> ParseIn(const Named<E> (&names)[N], std::string_view text, std::string_view what) {
  std::string known;
  for (const Named<E>& n : names) {
    if (n.name == text) return n.value;
    if (!known.empty()) known += ", ";
    known += n.name;
  }
  return Status::Error("unknown " + std::string(what) + " \"" + Printable(text, 60) +
                       "\" (known: " + known + ")");
}

}  // namespace efase
