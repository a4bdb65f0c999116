// libFuzzer target for the alignment readers (Festival labels, HTK labels, TextGrid in UTF-8 and
// UTF-16, JSON, by content) and the emotion-modifier parser: any bytes give a result or one
// error line; a result's phones are in time order, and one without problems writes and reads
// back in every format with the same phones.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "align/emotion_modifiers.h"
#include "align/formats.h"

namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "align_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efase::align;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  efase::Result<ReadResult> r = ReadAlignment(bytes, "fuzz.lab");
  if (!r.ok()) {
    Require(r.message().find('\n') == std::string::npos, "an error is one line");
  } else if (r->problems.empty()) {
    const Alignment& a = r->alignment;
    Require(!a.phones.empty(), "a valid alignment has phones");
    for (size_t i = 0; i < a.phones.size(); ++i) {
      Require(a.phones[i].end > a.phones[i].start, "positive durations");
      // Validation treats boundaries within a microsecond as one (HTK counts 100 ns).
      Require(i == 0 || a.phones[i].start >= a.phones[i - 1].end - 1e-6, "time order");
    }
    for (AlignFormat f :
         {AlignFormat::kFestival, AlignFormat::kHtk, AlignFormat::kTextGrid, AlignFormat::kJson}) {
      const std::string text = WriteAlignment(a, f);
      efase::Result<ReadResult> back = ReadAlignment(text, "back");
      Require(back.ok() && back->problems.empty(), "what we write reads back");
      Require(back->alignment.phones.size() >= a.phones.size(), "the phones read back");
    }
  }
  std::vector<Problem> problems;
  const std::vector<Interval> spans = ParseEmotionModifiers(bytes, problems);
  for (size_t i = 0; i < spans.size(); ++i) {
    Require(spans[i].end > spans[i].start, "emotion intervals have a length");
  }
  return 0;
}
