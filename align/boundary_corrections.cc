#include "align/boundary_corrections.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "align/auto_align.h"
#include "align/boundary_accuracy.h"

namespace efase::align {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t n = v.size();
  std::nth_element(v.begin(), v.begin() + n / 2, v.end());
  const double upper = v[n / 2];
  if (n % 2 == 1) return upper;
  return (upper + *std::max_element(v.begin(), v.begin() + n / 2)) / 2;
}

// The three terms' keys of a boundary.
std::array<std::string, 3> Keys(const std::string& left, const std::string& right) {
  return {
      "pair:" + BoundaryClass(left) + "-" + BoundaryClass(right), "left:" + left, "right:" + right};
}

bool NextToPause(const std::string& left, const std::string& right) {
  return BoundaryClass(left) == "silence" || BoundaryClass(right) == "silence";
}

constexpr char kDescription[] = "boundary corrections learned from";

std::string ModelPhone(const std::string& festival_label) {
  const std::vector<std::string> phones = ModelPhonesFor(festival_label);
  return phones.empty() ? festival_label : phones.front();
}

}  // namespace

std::string BoundaryClass(const std::string& p) {
  static const std::map<std::string, std::string> kClass = [] {
    std::map<std::string, std::string> m;
    for (const char* v : {"AA",
                          "AE",
                          "AH",
                          "AO",
                          "AW",
                          "AY",
                          "EH",
                          "ER",
                          "EY",
                          "IH",
                          "IY",
                          "OW",
                          "OY",
                          "UH",
                          "UW"}) {
      m[v] = "vowel";
    }
    for (const char* v : {"M", "N", "NG"}) m[v] = "nasal";
    for (const char* v : {"P", "T", "K", "B", "D", "G"}) m[v] = "stop";
    for (const char* v : {"F", "V", "TH", "DH", "S", "Z", "SH", "ZH", "HH"}) m[v] = "fricative";
    for (const char* v : {"CH", "JH"}) m[v] = "affricate";
    for (const char* v : {"L", "R", "W", "Y"}) m[v] = "approximant";
    for (const char* v : {"SIL", "+NSN+", "+SPN+"}) m[v] = "silence";
    return m;
  }();
  const auto it = kClass.find(p);
  return it == kClass.end() ? "" : it->second;
}

Status CorrectionOptions::Check() const {
  if (!(shrink >= 0)) return Status::Error("CorrectionOptions.shrink must be >= 0");
  if (rounds < 1) return Status::Error("CorrectionOptions.rounds must be >= 1");
  if (!(max_offset_s > 0)) return Status::Error("CorrectionOptions.max_offset_s must be > 0");
  if (!(max_example_s > 0)) return Status::Error("CorrectionOptions.max_example_s must be > 0");
  if (!(min_phone_s > 0)) return Status::Error("CorrectionOptions.min_phone_s must be > 0");
  if (min_pause_examples < 1) {
    return Status::Error("CorrectionOptions.min_pause_examples must be >= 1");
  }
  return Status::Ok();
}

void BoundaryCorrections::AddExamples(const std::vector<Interval>& automatic,
                                      const std::vector<Interval>& corrected,
                                      std::vector<BoundaryExample>& out) {
  // The aligner's own boundaries: where its search put them, before anything moved them.
  std::vector<Interval> frames = automatic;
  const bool kept_frames = KeptSearchStarts(automatic);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!frames[i].frames_start) continue;
    frames[i].start = *frames[i].frames_start;
    if (i > 0) frames[i - 1].end = frames[i].start;
  }
  BoundaryErrors errors;
  CompareBoundaries(corrected, frames, errors);
  for (const MatchedBoundary& m : errors.matched) {
    if (NextToPause(m.left, m.right) && !kept_frames) continue;
    out.push_back({m.left, m.right, m.found_s, m.reference_s});
  }
}

Result<BoundaryCorrections> BoundaryCorrections::Learn(const std::vector<BoundaryExample>& examples,
                                                       int takes,
                                                       const CorrectionOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  BoundaryCorrections out;
  out.options_ = options;
  out.takes_ = takes;
  auto teaches = [&](const BoundaryExample& e) {
    const double d = e.corrected_s - e.automatic_s;
    return std::isfinite(d) && std::fabs(d) <= options.max_example_s &&
           !BoundaryClass(e.left).empty() && !BoundaryClass(e.right).empty();
  };
  int pauses = 0;
  for (const BoundaryExample& e : examples) pauses += teaches(e) && NextToPause(e.left, e.right);
  if (pauses >= options.min_pause_examples) out.pause_examples_ = pauses;
  std::vector<std::array<std::string, 3>> keys;
  std::vector<double> residual;
  for (const BoundaryExample& e : examples) {
    if (!teaches(e) || (NextToPause(e.left, e.right) && out.pause_examples_ == 0)) continue;
    keys.push_back(Keys(e.left, e.right));
    residual.push_back(e.corrected_s - e.automatic_s);
  }
  out.examples_ = static_cast<int>(residual.size());
  std::map<std::string, double> offset;
  for (int round = 0; round < options.rounds; ++round) {
    for (int term = 0; term < 3; ++term) {
      std::map<std::string, std::vector<size_t>> groups;
      for (size_t i = 0; i < keys.size(); ++i) groups[keys[i][term]].push_back(i);
      // Backfitting: the term set anew from what the other terms leave, shrunk as a whole.
      for (const auto& [key, members] : groups) {
        double& term_offset = offset[key];
        std::vector<double> partial;
        for (size_t i : members) partial.push_back(residual[i] + term_offset);
        const double n = static_cast<double>(partial.size());
        const double value = Median(partial) * n / (n + options.shrink);
        for (size_t i : members) residual[i] += term_offset - value;
        term_offset = value;
      }
    }
  }
  for (const auto& [key, value] : offset) out.terms_.push_back({key, value});
  return out;
}

double BoundaryCorrections::TermOffset(const std::string& key) const {
  const auto it =
      std::lower_bound(terms_.begin(), terms_.end(), key, [](const Term& t, const std::string& k) {
        return t.key < k;
      });
  return it != terms_.end() && it->key == key ? it->offset : 0;
}

double BoundaryCorrections::Offset(const std::string& left, const std::string& right) const {
  if (terms_.empty() || BoundaryClass(left).empty() || BoundaryClass(right).empty()) return 0;
  double sum = 0;
  for (const std::string& key : Keys(left, right)) sum += TermOffset(key);
  return std::clamp(sum, -options_.max_offset_s, options_.max_offset_s);
}

void BoundaryCorrections::Apply(Alignment& alignment) const {
  std::vector<Interval>& phones = alignment.phones;
  const size_t n = phones.size();
  if (terms_.empty() || n < 2) return;
  const double begin = phones.front().start, end = phones.back().end;
  // Wanted boundary times b[1..n-1], then made to keep every phone min_phone_s long (or as long
  // as it was, when it was shorter).
  std::vector<double> old(n + 1), b(n + 1), min(n);
  for (size_t i = 0; i < n; ++i) old[i] = phones[i].start;
  old[n] = end;
  for (size_t i = 0; i < n; ++i) min[i] = std::min(options_.min_phone_s, old[i + 1] - old[i]);
  b[0] = begin;
  b[n] = end;
  for (size_t i = 1; i < n; ++i) {
    b[i] = old[i] + Offset(ModelPhone(phones[i - 1].label), ModelPhone(phones[i].label));
  }
  // Forward: room for the phone before; backward: room for the one after; a boundary never
  // passes its neighbours' old times, so the order of phones is kept.
  for (size_t i = 1; i < n; ++i)
    b[i] = std::max({b[i], b[i - 1] + min[i - 1], old[i - 1] + min[i - 1]});
  for (size_t i = n - 1; i >= 1; --i) {
    b[i] = std::min({b[i], b[i + 1] - min[i], old[i + 1] - min[i]});
  }
  std::map<double, double> moved;
  for (size_t i = 1; i < n; ++i) moved[old[i]] = b[i];
  for (size_t i = 0; i < n; ++i) {
    phones[i].start = b[i];
    phones[i].end = b[i + 1];
  }
  auto move = [&](double& t) {
    auto it = moved.lower_bound(t - 1e-9);
    if (it != moved.end() && std::fabs(it->first - t) <= 1e-9) t = it->second;
  };
  for (Interval& w : alignment.words) {
    move(w.start);
    move(w.end);
  }
}

bool BoundaryCorrections::Described(const std::string& text) {
  return text.find(kDescription) != std::string::npos;
}

bool KeptSearchStarts(const std::vector<Interval>& automatic) {
  return std::any_of(automatic.begin(), automatic.end(), [](const Interval& i) {
    return i.frames_start.has_value();
  });
}

std::string BoundaryCorrections::Describe() const {
  char buf[160];
  std::snprintf(buf,
                sizeof buf,
                "%s %d boundaries of %d take%s a person corrected",
                kDescription,
                examples_,
                takes_,
                takes_ == 1 ? "" : "s");
  return buf;
}

}  // namespace efase::align
