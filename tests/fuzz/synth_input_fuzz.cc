// libFuzzer target for what synthesis reads from users: constraint files ("phone_index node_id"
// lines), cost weights ("name=value,..."), and a phone file with emotion modifiers turned into
// the search's input. Any bytes give a result or one error line; a result keeps its invariants.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "align/emotion_modifiers.h"
#include "align/formats.h"
#include "synth/costs.h"
#include "synth/input.h"

namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "synth_input_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

bool OneLine(const std::string& message) { return message.find('\n') == std::string::npos; }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efase;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);

  auto constraints = synth::ParseConstraints(bytes, "fuzz.constraints");
  if (!constraints.ok()) {
    Require(OneLine(constraints.message()), "a constraint error is one line");
  } else {
    for (const auto& [index, node] : constraints.value()) {
      Require(index >= 0 && node >= 1, "constraint indices from 0, node ids from 1");
    }
  }

  synth::CostOptions weights;
  const Status w = synth::ParseCostWeights(bytes, weights);
  Require(w.ok() ? weights.Check().ok() : OneLine(w.message()), "weights valid or one line");

  // The same bytes as a phone file and as emotion modifiers.
  auto read = align::ReadAlignment(bytes, "fuzz.lab");
  if (!read.ok() || !read->problems.empty()) return 0;
  synth::SynthesisInput input;
  input.phones = read->alignment.phones;
  std::vector<align::Problem> problems;
  input.emotions = align::ParseEmotionModifiers(bytes, problems);
  if (!problems.empty()) input.emotions.clear();
  auto plan = synth::ToPlanInput(input);
  if (!plan.ok()) {
    Require(OneLine(plan.message()), "an input error is one line");
    return 0;
  }
  size_t spoken = 0;
  for (const auto& p : input.phones) spoken += p.label != "pau";
  Require(plan->utterances.size() == spoken, "one utterance per phone that is not a pause");
  for (size_t u = 0; u < plan->utterances.size(); ++u) {
    Require(plan->utterances[u].end_s > plan->utterances[u].start_s, "positive durations");
    Require(input.phones[plan->indices[u]].label == plan->utterances[u].phone, "indices");
  }
  return 0;
}
