#include "align/boundary_accuracy.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "align/auto_align.h"
#include "align/phone_set.h"

namespace efase::align {
namespace {

// A label as the acoustic model's phone ("AH", "SIL"), or itself when it maps to none.
std::string Canonical(const std::string& label) {
  Result<std::string> festival = MapPhone(label);
  const std::vector<std::string> model = ModelPhonesFor(festival.ok() ? *festival : label);
  return model.empty() ? label : model.front();
}

// Pairs (i in a, j in b) of matched labels along a least-cost edit path (substitutions,
// insertions and deletions cost 1; equal labels 0).
std::vector<std::pair<int, int>> Match(const std::vector<std::string>& a,
                                       const std::vector<std::string>& b) {
  const size_t n = a.size(), m = b.size();
  std::vector<std::vector<int>> cost(n + 1, std::vector<int>(m + 1, 0));
  for (size_t i = 0; i <= n; ++i) cost[i][0] = static_cast<int>(i);
  for (size_t j = 0; j <= m; ++j) cost[0][j] = static_cast<int>(j);
  for (size_t i = 1; i <= n; ++i) {
    for (size_t j = 1; j <= m; ++j) {
      cost[i][j] = std::min({cost[i - 1][j] + 1,
                             cost[i][j - 1] + 1,
                             cost[i - 1][j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    }
  }
  std::vector<std::pair<int, int>> pairs;
  for (size_t i = n, j = m; i > 0 && j > 0;) {
    if (a[i - 1] == b[j - 1] && cost[i][j] == cost[i - 1][j - 1]) {
      pairs.emplace_back(static_cast<int>(i - 1), static_cast<int>(j - 1));
      --i, --j;
    } else if (cost[i][j] == cost[i - 1][j - 1] + 1) {
      --i, --j;
    } else if (cost[i][j] == cost[i - 1][j] + 1) {
      --i;
    } else {
      --j;
    }
  }
  std::reverse(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace

void CompareBoundaries(const std::vector<Interval>& reference,
                       const std::vector<Interval>& found,
                       BoundaryErrors& errors) {
  std::vector<std::string> a, b;
  for (const Interval& i : reference) a.push_back(Canonical(i.label));
  for (const Interval& i : found) b.push_back(Canonical(i.label));
  errors.reference_boundaries += std::max(0, static_cast<int>(reference.size()) - 1);
  const std::vector<std::pair<int, int>> pairs = Match(a, b);
  for (size_t k = 1; k < pairs.size(); ++k) {
    const auto [i0, j0] = pairs[k - 1];
    const auto [i1, j1] = pairs[k];
    if (i1 != i0 + 1 || j1 != j0 + 1) continue;  // something between them in one sequence
    const double error_ms = 1000 * std::fabs(reference[i1].start - found[j1].start);
    const bool silence = a[i0] == "SIL" || a[i1] == "SIL";
    (silence ? errors.next_to_silence_ms : errors.between_phones_ms).push_back(error_ms);
    errors.matched.push_back({a[i0], a[i1], reference[i1].start, found[j1].start});
  }
}

AccuracySummary Summarize(const std::vector<double>& errors_ms) {
  AccuracySummary s;
  s.boundaries = static_cast<int>(errors_ms.size());
  if (errors_ms.empty()) return s;
  for (double e : errors_ms) {
    s.within_10 += e <= 10 ? 1 : 0;
    s.within_20 += e <= 20 ? 1 : 0;
    s.within_25 += e <= 25 ? 1 : 0;
    s.within_50 += e <= 50 ? 1 : 0;
    s.mean_ms += e;
  }
  const double n = static_cast<double>(errors_ms.size());
  s.within_10 /= n, s.within_20 /= n, s.within_25 /= n, s.within_50 /= n, s.mean_ms /= n;
  return s;
}

std::string FormatSummary(const AccuracySummary& s) {
  char buf[200];
  std::snprintf(buf,
                sizeof buf,
                "%5d boundaries: %5.1f %% <= 10 ms, %5.1f %% <= 20 ms, %5.1f %% <= 25 ms, "
                "%5.1f %% <= 50 ms, mean %5.1f ms",
                s.boundaries,
                100 * s.within_10,
                100 * s.within_20,
                100 * s.within_25,
                100 * s.within_50,
                s.mean_ms);
  return buf;
}

}  // namespace efase::align
