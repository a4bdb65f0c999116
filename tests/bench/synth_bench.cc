// Synthesis speed on a motion database of the paper's size (225 sentences × 4 emotions, as
// scripts/bench-synth builds it), for the four phrases of the paper's Table 2:
//   cold         a new synthesizer for every iteration: no transition matrix computed yet
//                (the database is loaded once, outside the timing: BM_LoadDatabase times it);
//   emotions     synthesized again with an emotion not searched with before (matrices cached);
//   emotions prepared  the same after the synthesizer prepared the other emotions;
//   emotions again  back and forth among emotion assignments searched before;
//   constraint   synthesized again with a new motion-node constraint;
//   recommend    the min-marginal costs of every candidate of one utterance;
//   cold pruned  the search alone without the dense matrices (SearchBestPruned).
// The second argument of the first four: 0 the synthesizer as it is (dense matrices for a small
// plan, the pruned search with kept passes for a big one), 1 dense matrices for every plan.
// The database is EFASE_SYNTH_BENCH_DB (default build/bench-rebuild/stage.sqlite).

#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "align/speech.h"
#include "synth/synthesizer.h"

#include "store/store.h"

namespace {

using namespace efase;

const char* kPhrases[] = {
    "I know you meant it",
    "And so you just abandoned them?",
    "Please go on, because Jeff's father has no idea",
    "It is a fact that long words are difficult to articulate unless you concentrate",
};

struct Fixture {
  std::unique_ptr<store::Store> store;
  std::shared_ptr<const synth::NodeLibrary> library;
  std::vector<synth::SynthesisInput> inputs;
  std::string error;
};

std::string DatabasePath() {
  const char* env = std::getenv("EFASE_SYNTH_BENCH_DB");
  return env != nullptr ? env : "build/bench-rebuild/stage.sqlite";
}

Fixture& Get() {
  static Fixture f = [] {
    Fixture f;
    const std::string path = DatabasePath();
    if (!std::filesystem::exists(path)) {
      f.error = path + ": no database (run scripts/bench-synth, or set EFASE_SYNTH_BENCH_DB)";
      return f;
    }
    auto store = store::Store::Open(path);
    if (!store.ok()) {
      f.error = store.message();
      return f;
    }
    f.store = std::move(store).value();
    auto library = synth::NodeLibrary::Load(*f.store);
    if (!library.ok()) {
      f.error = library.message();
      return f;
    }
    f.library = library.value();
    const auto dir = std::filesystem::temp_directory_path() / "efase_synth_bench";
    std::filesystem::create_directories(dir);
    for (size_t i = 0; i < std::size(kPhrases); ++i) {
      auto speech = align::Speak(kPhrases[i], (dir / (std::to_string(i) + ".wav")).string());
      if (!speech.ok()) {
        f.error = speech.message();
        return f;
      }
      synth::SynthesisInput in;
      in.text = kPhrases[i];
      in.phones = speech.value().phones;
      in.emotions = {{"neutral", 0, in.phones.back().end}};
      f.inputs.push_back(std::move(in));
    }
    return f;
  }();
  return f;
}

bool Ready(benchmark::State& state) {
  if (!Get().error.empty()) {
    state.SkipWithError(Get().error.c_str());
    return false;
  }
  return true;
}

void Label(benchmark::State& state, const synth::Synthesis& s, const synth::SynthesisInput& in) {
  state.counters["phones"] = static_cast<double>(in.phones.size());
  state.counters["candidates"] = static_cast<double>(s.candidates);
  state.counters["steps_computed"] = s.timings.steps_computed;
  state.SetLabel(s.timings.search + ": " + in.text);
}

synth::SynthesisOptions Options(benchmark::State& state) {
  synth::SynthesisOptions o;
  if (state.range(1) == 1) o.dense_pairs = std::numeric_limits<int64_t>::max();
  return o;
}

void BM_Cold(benchmark::State& state) {
  if (!Ready(state)) return;
  const synth::SynthesisInput& in = Get().inputs[state.range(0)];
  synth::Synthesis s;
  for (auto _ : state) {
    synth::Synthesizer synthesizer(Get().library, Options(state));
    s = synthesizer.Synthesize(in).value();
    benchmark::DoNotOptimize(s.coefficients.data());
  }
  state.counters["matrices_ms"] = s.timings.matrices_ms;
  Label(state, s, in);
}

// Two emotions over the phrase, split at one of four places: the k-th of eight assignments.
void Emotions(synth::SynthesisInput& in, int k) {
  const double end = in.phones.back().end;
  const char* a = (k & 1) ? "angry" : "sad";
  const char* b = (k & 1) ? "happy" : "neutral";
  const double split = end * (0.3 + 0.1 * (k / 2 % 4));
  in.emotions = {{a, 0, split}, {b, split, end}};
}

// Emotions the synthesizer has not searched with before: a new synthesizer has searched the
// phrase as neutral (outside the timing), then the whole phrase gets another emotion. With
// `prepare`, the synthesizer has first prepared the phrase's other emotions (as the preview
// server does between requests after a search with the pruned search; outside the timing):
// the time a change of emotion takes when the animator makes it a moment later.
void NewEmotion(benchmark::State& state, bool prepare) {
  if (!Ready(state)) return;
  synth::SynthesisInput in = Get().inputs[state.range(0)];
  synth::Synthesis s;
  int k = 0;
  double prepared = 0;
  for (auto _ : state) {
    state.PauseTiming();
    auto synthesizer = std::make_unique<synth::Synthesizer>(Get().library, Options(state));
    in.emotions = {{"neutral", 0, in.phones.back().end}};
    synthesizer->Synthesize(in).value();
    if (prepare) prepared = synthesizer->PrepareEmotions(in, [] { return true; });
    const char* other[] = {"happy", "sad", "angry"};
    in.emotions = {{other[k++ % 3], 0, in.phones.back().end}};
    state.ResumeTiming();
    s = synthesizer->Synthesize(in).value();
    benchmark::DoNotOptimize(s.coefficients.data());
    state.PauseTiming();
    synthesizer.reset();
    state.ResumeTiming();
  }
  state.counters[prepare ? "steps_prepared" : "matrices_computed"] =
      prepare ? prepared : s.timings.matrices_computed;
  Label(state, s, in);
}

void BM_WarmEmotions(benchmark::State& state) { NewEmotion(state, false); }
void BM_WarmEmotionsPrepared(benchmark::State& state) { NewEmotion(state, true); }

// Going back and forth among emotion assignments tried before (eight: two pairs of emotions,
// split at four places, each searched once outside the timing).
void BM_WarmEmotionsAgain(benchmark::State& state) {
  if (!Ready(state)) return;
  synth::SynthesisInput in = Get().inputs[state.range(0)];
  synth::Synthesizer synthesizer(Get().library, Options(state));
  for (int k = 0; k < 8; ++k) {
    Emotions(in, k);
    synthesizer.Synthesize(in).value();
  }
  synth::Synthesis s;
  int k = 0;
  for (auto _ : state) {
    Emotions(in, k++ % 8);
    s = synthesizer.Synthesize(in).value();
    benchmark::DoNotOptimize(s.coefficients.data());
  }
  state.counters["matrices_computed"] = s.timings.matrices_computed;
  Label(state, s, in);
}

// A constraint on the middle utterance, another candidate node every iteration.
void BM_WarmConstraint(benchmark::State& state) {
  if (!Ready(state)) return;
  synth::SynthesisInput in = Get().inputs[state.range(0)];
  synth::Synthesizer synthesizer(Get().library, Options(state));
  synth::Synthesis s = synthesizer.Synthesize(in).value();
  int index = static_cast<int>(in.phones.size()) / 2;
  while (in.phones[index].label == "pau") ++index;
  const std::vector<int>& candidates = Get().library->Candidates(in.phones[index].label);
  size_t k = 0;
  for (auto _ : state) {
    in.constraints = {{index, Get().library->node(candidates[k++ % candidates.size()]).node.id}};
    s = synthesizer.Synthesize(in).value();
    benchmark::DoNotOptimize(s.coefficients.data());
  }
  state.counters["matrices_computed"] = s.timings.matrices_computed;
  Label(state, s, in);
}

void BM_Recommend(benchmark::State& state) {
  if (!Ready(state)) return;
  const synth::SynthesisInput& in = Get().inputs[state.range(0)];
  synth::Synthesizer synthesizer(Get().library, Options(state));
  synth::Synthesis s = synthesizer.Synthesize(in).value();
  int index = static_cast<int>(in.phones.size()) / 2;
  while (in.phones[index].label == "pau") ++index;
  for (auto _ : state) {
    auto r = synthesizer.Recommend(in, index, 0.5).value();
    benchmark::DoNotOptimize(r.nodes.data());
  }
  Label(state, s, in);
}

void BM_LoadDatabase(benchmark::State& state) {
  if (!Ready(state)) return;
  for (auto _ : state) {
    auto library = synth::NodeLibrary::Load(*Get().store).value();
    benchmark::DoNotOptimize(library.get());
    state.counters["nodes"] = library->size();
  }
}

// The search alone, cold, without the dense matrices (SearchBestPruned) beside the dynamic
// programming over them (BM_Cold's search): the plan is made once; the path must be the same.
void BM_ColdPruned(benchmark::State& state) {
  if (!Ready(state)) return;
  const synth::SynthesisInput& in = Get().inputs[state.range(0)];
  synth::Synthesizer synthesizer(Get().library);
  auto searched = synthesizer.Search(in, nullptr);
  if (!searched.ok()) {
    state.SkipWithError(searched.message().c_str());
    return;
  }
  const auto& [plan, best] = *searched;
  synth::PrunedStats stats;
  synth::Path pruned;
  for (auto _ : state) {
    stats = {};
    pruned = synth::SearchBestPruned(plan, synthesizer.options().costs, &stats);
    benchmark::DoNotOptimize(pruned.choice.data());
  }
  if (pruned.choice != best.choice) state.SkipWithError("the pruned search found another path");
  state.counters["candidates"] = static_cast<double>(plan.candidates());
  state.counters["scanned_pct"] = 100.0 * static_cast<double>(stats.scanned) / stats.pairs;
  state.counters["exact_pct"] = 100.0 * static_cast<double>(stats.exact) / stats.pairs;
  state.SetLabel(in.text);
}

BENCHMARK(BM_LoadDatabase)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_ColdPruned)->DenseRange(0, 3)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Cold)
    ->ArgsProduct({{0, 1, 2, 3}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
BENCHMARK(BM_WarmEmotions)->ArgsProduct({{0, 1, 2, 3}, {0, 1}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WarmEmotionsPrepared)->ArgsProduct({{0, 1, 2, 3}, {0}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WarmEmotionsAgain)->ArgsProduct({{0, 1, 2, 3}, {0, 1}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WarmConstraint)->ArgsProduct({{0, 1, 2, 3}, {0, 1}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Recommend)->ArgsProduct({{0, 1, 2, 3}, {0, 1}})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
