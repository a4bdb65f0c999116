// How much of the dense transition matrices an exact search needs, for the paper's Table 2
// phrases on a given database (a measurement for making synthesis scale, not a timing).
//
// The transition cost is a squared distance, TC(a, b) = |X(a) − Y(b)|² (synth/costs.cc:
// X = [√s·sig(a), √p·predicted(a), √v·v_last(a)], Y = [√s·sig(pre(b)), √p·first(b),
// √v·v_first(b)]), plus a constant for a node without a captured predecessor. Each step of the
// dynamic programming, ψ(b) = min_a φ(a) + TC(a, b), is computed here exactly from the dense
// matrix while counting what a pruned version would touch:
//   scanned: sources taken in increasing φ until φ(a) ≥ the best found (every TC is ≥ 0);
//   exact:   of those, the ones that a triangle bound against P pivot sources,
//            TC ≥ max_p (|X(a) − p| − |Y(b) − p|)², does not already rule out.
// Both as shares of the dense pairs Σ N_t−1 · N_t; the optimum found is printed beside the
// search's, which it must equal for a phrase without pauses.
//   build/tests/bench/synth_prune_probe DB [PIVOTS]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numeric>
#include <vector>

#include "align/speech.h"
#include "synth/search.h"
#include "synth/synthesizer.h"

#include "store/store.h"

namespace {

using namespace efase;

struct Counts {
  int64_t pairs = 0, scanned = 0, exact = 0;
};

// The X or Y vector of a slot (`target`: Y), at the cost options' weights.
std::vector<float> Features(const synth::NodeLibrary& lib,
                            int slot,
                            bool target,
                            const synth::CostOptions& o) {
  const int s = lib.signature_size(), k = lib.dims();
  std::vector<float> v(s + 2 * k, 0.0f);
  const int pre = lib.node(slot).predecessor;
  const float* sig = target ? (pre >= 0 ? lib.signature(pre) : nullptr) : lib.signature(slot);
  const float* junction = target ? lib.first(slot) : lib.predicted(slot);
  const float* velocity = target ? lib.first_velocity(slot) : lib.last_velocity(slot);
  for (int i = 0; i < s && sig; ++i) v[i] = static_cast<float>(std::sqrt(o.smoothing)) * sig[i];
  for (int i = 0; i < k; ++i) v[s + i] = static_cast<float>(std::sqrt(o.position)) * junction[i];
  for (int i = 0; i < k; ++i) {
    v[s + k + i] = static_cast<float>(std::sqrt(o.velocity)) * velocity[i];
  }
  return v;
}

float Distance(const std::vector<float>& u, const std::vector<float>& v) {
  double d = 0;
  for (size_t i = 0; i < u.size(); ++i) d += (double(u[i]) - v[i]) * (double(u[i]) - v[i]);
  return static_cast<float>(std::sqrt(d));
}

// One step: φ of the sources, the dense matrix m, the targets' unary costs; returns ψ + unary.
std::vector<float> Step(const synth::NodeLibrary& lib,
                        const std::vector<int>& from,
                        const std::vector<int>& to,
                        const std::vector<float>& phi,
                        const float* m,
                        const std::vector<float>& unary,
                        int pivots,
                        const synth::CostOptions& o,
                        Counts& counts) {
  const size_t rows = phi.size(), cols = unary.size();
  std::vector<int> order(rows);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return phi[a] < phi[b]; });
  std::vector<std::vector<float>> pivot(pivots);
  for (int q = 0; q < pivots; ++q) pivot[q] = Features(lib, from[(q * 7919) % rows], false, o);
  std::vector<float> dx(rows * pivots);
  for (size_t a = 0; a < rows; ++a) {
    const std::vector<float> x = Features(lib, from[a], false, o);
    for (int q = 0; q < pivots; ++q) dx[a * pivots + q] = Distance(x, pivot[q]);
  }
  std::vector<float> out(cols), ey(pivots);
  for (size_t b = 0; b < cols; ++b) {
    const std::vector<float> y = Features(lib, to[b], true, o);
    const bool bounded = lib.node(to[b]).predecessor >= 0;
    for (int q = 0; q < pivots; ++q) ey[q] = Distance(y, pivot[q]);
    float best = INFINITY;
    for (const int a : order) {
      if (phi[a] >= best) break;
      ++counts.scanned;
      if (bounded) {
        float lb = 0;
        for (int q = 0; q < pivots; ++q) lb = std::max(lb, std::abs(dx[a * pivots + q] - ey[q]));
        if (phi[a] + lb * lb * 0.999f >= best) continue;
      }
      ++counts.exact;
      best = std::min(best, phi[a] + m[a * cols + b]);
    }
    out[b] = best + unary[b];
  }
  counts.pairs += static_cast<int64_t>(rows * cols);
  return out;
}

void Probe(const std::shared_ptr<const synth::NodeLibrary>& library,
           const char* text,
           const char* emotion,
           int pivots) {
  Result<align::Speech> speech = align::Speak(text, "/tmp/synth_prune_probe.wav");
  if (!speech.ok()) {
    std::fprintf(stderr, "%s\n", speech.message().c_str());
    return;
  }
  synth::SynthesisInput in;
  in.text = text;
  in.phones = speech->phones;
  in.emotions = {{emotion, 0, in.phones.back().end}};
  synth::Synthesizer synthesizer(library);
  auto [plan, path] = synthesizer.Search(in, nullptr).value();
  const synth::CostOptions options;
  synth::TransitionCache cache(library, options);
  cache.Prepare(plan);
  Counts counts;
  std::vector<float> phi;
  for (size_t t = 0; t < plan.steps.size(); ++t) {
    const synth::PlanStep& s = plan.steps[t];
    std::vector<float> unary(s.observation.size());
    for (size_t j = 0; j < unary.size(); ++j) unary[j] = s.observation[j] + s.emotion[j];
    if (t == 0 || s.starts_segment) {
      phi = unary;
      continue;
    }
    const int at = static_cast<int>(t);
    phi = Step(*library,
               plan.set(at - 1).slots,
               plan.set(at).slots,
               phi,
               cache.Get(plan.set(at - 1), plan.set(at)),
               unary,
               pivots,
               options,
               counts);
  }
  std::printf(
      "%-30.30s %-8s pairs %10lld scanned %5.2f%% exact %5.2f%% (P=%d); last segment "
      "%.4f, path %.4f\n",
      text,
      emotion,
      static_cast<long long>(counts.pairs),
      100.0 * counts.scanned / counts.pairs,
      100.0 * counts.exact / counts.pairs,
      pivots,
      *std::min_element(phi.begin(), phi.end()),
      path.cost.total);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: synth_prune_probe DB [PIVOTS]\n");
    return 2;
  }
  const int pivots = argc > 2 ? std::max(1, std::atoi(argv[2])) : 8;
  auto store = store::Store::Open(argv[1]);
  if (!store.ok()) {
    std::fprintf(stderr, "%s\n", store.message().c_str());
    return 1;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto library = synth::NodeLibrary::Load(**store);
  if (!library.ok()) {
    std::fprintf(stderr, "%s\n", library.message().c_str());
    return 1;
  }
  std::printf(
      "library: %d nodes, loaded in %.0f ms\n",
      (*library)->size(),
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  for (const char* text : {"I know you meant it",
                           "And so you just abandoned them?",
                           "Please go on, because Jeff's father has no idea",
                           "It is a fact that long words are difficult to articulate unless you "
                           "concentrate"}) {
    for (const char* emotion : {"neutral", "angry"}) Probe(*library, text, emotion, pivots);
  }
  return 0;
}
