#include "synth/synthesizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <tuple>

#include "align/phone_set.h"
#include "base/clock.h"

namespace efase::synth {
namespace {

// `input` with every pause constrained to a non-speech node (a smile placed between two lines)
// turned into an interval of that node's label, so that it is searched, and held, like a phone.
SynthesisInput WithNonSpeech(const SynthesisInput& input, const NodeLibrary& library) {
  SynthesisInput out = input;
  for (const auto& [index, id] : input.constraints) {
    if (index < 0 || index >= static_cast<int>(out.phones.size())) continue;
    align::Interval& p = out.phones[static_cast<size_t>(index)];
    const int slot = library.SlotOf(id);
    if (p.label == "pau" && slot >= 0 && align::IsNonSpeechLabel(library.node(slot).node.phone)) {
      p.label = library.node(slot).node.phone;
    }
  }
  return out;
}

double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

// The library the costs measure: `given`, or given with the costs' marker weights, and why not
// when they cannot apply. Weighted libraries are kept while in use, so that synthesizers of one
// library with the same weights (an evaluation's methods, a page's requests) share one.
std::pair<std::shared_ptr<const NodeLibrary>, std::string> CostLibrary(
    std::shared_ptr<const NodeLibrary> given, const CostOptions& costs) {
  if (!costs.HasMarkerWeights()) return {given, ""};
  const std::vector<double> weights = costs.MarkerWeights(given->layout());
  if (std::all_of(weights.begin(), weights.end(), [](double w) { return w == 1.0; })) {
    return {given,
            "marker weights: no marker of the database is in a weighted region (lips ULO*, ULI*, "
            "LLO*, LLI*, LC*; jaw CHIN*, JAW*, ML*; cheeks CHK*, NL*; brows BR*): every marker "
            "counts alike"};
  }
  struct Kept {
    std::weak_ptr<const NodeLibrary> given, weighted;
    std::vector<double> weights;
  };
  static std::mutex mutex;
  static std::vector<Kept> kept;
  std::lock_guard<std::mutex> lock(mutex);
  std::erase_if(kept, [](const Kept& k) { return k.weighted.expired() || k.given.expired(); });
  for (const Kept& k : kept) {
    if (k.given.lock() == given && k.weights == weights) return {k.weighted.lock(), ""};
  }
  Result<std::shared_ptr<const NodeLibrary>> weighted = NodeLibrary::Weighted(given, weights);
  if (!weighted.ok()) return {given, weighted.message() + ": every marker counts alike"};
  kept.push_back({given, *weighted, weights});
  return {*weighted, ""};
}

}  // namespace

Synthesizer::Synthesizer(std::shared_ptr<const NodeLibrary> library,
                         const SynthesisOptions& options)
    : given_(library), options_(options), cache_(given_, options.costs) {
  std::tie(library_, weights_warning_) = CostLibrary(given_, options.costs);
  if (library_ != given_) cache_.SetLibrary(library_);
}

void Synthesizer::SetOptions(const SynthesisOptions& options) {
  // The kept passes hold transition costs; the other costs are in each search's plan.
  if (!options.costs.SameTransitions(options_.costs) || options.threads != options_.threads ||
      options.dense_pairs != options_.dense_pairs) {
    passes_.reset();
  }
  const bool reweigh = !options.costs.SameMarkerWeights(options_.costs);
  options_ = options;
  if (reweigh) {
    std::tie(library_, weights_warning_) = CostLibrary(given_, options.costs);
    cache_.SetLibrary(library_);
  }
  cache_.SetOptions(options.costs);
}

bool Synthesizer::SearchesPauses() const {
  return options_.pause_nodes && !library_->Candidates("pau").empty();
}

SearchPasses& Synthesizer::PassesFor(const Plan& plan, int* matrices) {
  int64_t pairs = 0;
  for (size_t t = 1; t < plan.steps.size(); ++t) {
    if (plan.steps[t].starts_segment) continue;
    pairs += static_cast<int64_t>(plan.set(static_cast<int>(t) - 1).slots.size()) *
             static_cast<int64_t>(plan.set(static_cast<int>(t)).slots.size());
  }
  const bool dense = pairs <= options_.dense_pairs;
  const auto start = std::chrono::steady_clock::now();
  *matrices = dense ? cache_.Prepare(plan, options_.threads) : 0;
  matrices_ms_ = MillisecondsSince(start);
  if (passes_ == nullptr || passes_->dense() != dense || !passes_->SameCandidates(plan)) {
    passes_ = std::make_shared<SearchPasses>(
        plan, options_.costs, dense ? &cache_ : nullptr, options_.threads);
  }
  return *passes_;
}

int Synthesizer::PrepareEmotions(const SynthesisInput& input, const std::function<bool()>& go_on) {
  const std::shared_ptr<SearchPasses> passes = passes_;
  if (passes == nullptr || passes->dense() || input.phones.empty()) return 0;
  std::vector<Plan> plans;
  for (const char* emotion : {"neutral", "happy", "angry", "sad"}) {
    SynthesisInput in = WithNonSpeech(input, *library_);
    in.emotions = {{emotion, 0, input.phones.back().end}};
    Result<PlanInput> plan_input = ToPlanInput(in, SearchesPauses());
    if (!plan_input.ok()) return 0;
    Result<Plan> plan = MakePlan(library_, plan_input.value(), options_.costs);
    if (!plan.ok() || !passes->SameCandidates(*plan)) return 0;
    plans.push_back(std::move(plan).value());
  }
  // Every emotion's forward pass first (each answers a search in that emotion), then the
  // backward ones.
  int steps = 0;
  const auto go = [&] { return go_on() && passes_ == passes; };
  for (const bool backward : {false, true}) {
    for (const Plan& plan : plans) {
      const bool done = passes->Prepare(plan, go, backward);
      steps += passes->steps_prepared();
      if (!done) return steps;
    }
  }
  return steps;
}

Result<std::pair<Plan, Path>> Synthesizer::Search(const SynthesisInput& input,
                                                  SynthesisTimings* timings) {
  const auto start = std::chrono::steady_clock::now();
  Result<PlanInput> plan_input = ToPlanInput(input, SearchesPauses());
  if (!plan_input.ok()) return plan_input.status();
  Result<Plan> plan = MakePlan(library_, plan_input.value(), options_.costs);
  if (!plan.ok()) return plan.status();
  const auto planned = std::chrono::steady_clock::now();
  int computed = 0;
  Path path;
  std::string search;
  int steps_computed = 0;
  switch (options_.method) {
    case SearchMethod::kBest: {
      SearchPasses& passes = PassesFor(plan.value(), &computed);
      path = passes.Best(plan.value());
      search = passes.dense() ? "dense" : "pruned";
      steps_computed = passes.steps_computed();
      break;
    }
    case SearchMethod::kGreedy:
      computed = cache_.Prepare(plan.value(), options_.threads);
      matrices_ms_ = MillisecondsSince(planned);
      path = SearchGreedy(plan.value(), cache_, options_.costs);
      break;
    case SearchMethod::kRandom:
      path = ChooseRandom(plan.value(), options_.seed, options_.costs);
      break;
  }
  if (timings != nullptr) {
    timings->plan_ms = std::chrono::duration<double, std::milli>(planned - start).count();
    timings->matrices_ms = computed > 0 ? matrices_ms_ : 0.0;
    timings->matrices_computed = computed;
    timings->search = search;
    timings->steps_computed = steps_computed;
    timings->search_ms = MillisecondsSince(planned);
  }
  return std::make_pair(std::move(plan).value(), std::move(path));
}

Result<Synthesis> Synthesizer::Synthesize(const SynthesisInput& given) {
  const auto start = std::chrono::steady_clock::now();
  const SynthesisInput input = WithNonSpeech(given, *library_);
  Synthesis out;
  Result<std::pair<Plan, Path>> searched = Search(input, &out.timings);
  if (!searched.ok()) return searched.status();
  const Plan& plan = searched.value().first;
  const Path& path = searched.value().second;
  const auto concat_start = std::chrono::steady_clock::now();
  out.cost = path.cost;
  out.candidates = plan.candidates();
  out.warnings = plan.warnings;
  if (!weights_warning_.empty()) out.warnings.push_back(weights_warning_);
  out.rate_hz = options_.concat.rate_hz > 0 ? options_.concat.rate_hz : library_->rate_hz();

  Result<std::vector<std::string>> emotions = PhoneEmotions(input);
  if (!emotions.ok()) return emotions.status();
  std::vector<Piece> pieces;
  size_t t = 0;
  for (size_t i = 0; i < input.phones.size(); ++i) {
    const align::Interval& p = input.phones[i];
    ChosenNode c;
    c.index = static_cast<int>(i);
    c.phone = p.label;
    c.start_s = p.start;
    c.end_s = p.end;
    c.target_emotion = emotions.value()[i];
    Piece piece{p.start, p.end, -1, c.target_emotion};
    if (t < plan.steps.size() && plan.steps[t].index == c.index) {
      const PlanStep& s = plan.steps[t];
      const int slot = plan.set(static_cast<int>(t)).slots[path.choice[t]];
      const MotionNode& n = library_->node(slot).node;
      c.node = n.id;
      c.node_phone = n.phone;
      c.emotion = n.emotion;
      c.take = n.take;
      c.first_frame = n.first_frame;
      c.frames = n.frames;
      c.constrained = s.constrained >= 0;
      c.observation = s.observation[path.choice[t]];
      c.emotion_cost = s.emotion[path.choice[t]];
      if (t > 0 && !s.starts_segment) {
        const int prev = plan.set(static_cast<int>(t) - 1).slots[path.choice[t - 1]];
        c.transition = TransitionCost(*library_, prev, slot, options_.costs);
      }
      piece.slot = slot;
      ++t;
    }
    out.path.push_back(std::move(c));
    pieces.push_back(piece);
  }
  ConcatOptions concat = options_.concat;
  concat.rate_hz = out.rate_hz;
  out.coefficients = Concatenate(*library_, pieces, concat);
  out.take = ToTake(*library_, out.coefficients, out.rate_hz);
  out.take.meta.text = input.text;
  if (!input.emotions.empty() &&
      std::all_of(input.emotions.begin(), input.emotions.end(), [&](const align::Interval& e) {
        return e.label == input.emotions[0].label;
      })) {
    Result<devices::Emotion> e = devices::ParseEmotion(input.emotions[0].label);
    if (e.ok()) out.take.meta.emotion = e.value();
  }
  out.take.meta.id = "synthesized";
  out.timings.concat_ms = MillisecondsSince(concat_start);
  out.timings.total_ms = MillisecondsSince(start);
  out.timings.peak_rss_mb = PeakResidentMegabytes();
  return out;
}

Result<Recommendations> Synthesizer::Recommend(const SynthesisInput& input,
                                               int index,
                                               double relative_time) {
  SynthesisTimings timings;
  Result<std::pair<Plan, Path>> searched = Search(WithNonSpeech(input, *library_), &timings);
  if (!searched.ok()) return searched.status();
  const Plan& plan = searched.value().first;
  const Path& path = searched.value().second;
  int step = -1;
  for (size_t t = 0; t < plan.steps.size(); ++t) {
    if (plan.steps[t].index == index) step = static_cast<int>(t);
  }
  if (step < 0) {
    return Status::Error("phone " + std::to_string(index) +
                         " is not a phone of the input that has motion nodes (a pause, or out "
                         "of range)");
  }
  const double r = std::clamp(relative_time, 0.0, 1.0);
  int matrices = 0;
  const std::vector<double> costs = PassesFor(plan, &matrices).MinMarginals(plan, step);
  const PlanStep& s = plan.steps[step];
  const CandidateSet& set = plan.set(step);
  Recommendations out;
  out.index = index;
  out.phone = s.utterance.phone;
  out.relative_time = r;
  out.best_cost = *std::min_element(costs.begin(), costs.end());
  for (size_t j = 0; j < set.slots.size(); ++j) {
    const MotionNode& n = library_->node(set.slots[j]).node;
    Recommendation rec;
    rec.node = n.id;
    rec.cost = costs[j];
    rec.context_correct = n.prev_phone == s.utterance.prev && n.next_phone == s.utterance.next;
    double best = 2.0;
    for (int64_t f = 0; f < n.frames; ++f) {
      const double d = std::abs(database::RelativeTime(n, f, library_->rate_hz()) - r);
      if (d < best) {
        best = d;
        rec.time_correct_frame = static_cast<int>(f);
      }
    }
    rec.emotion = n.emotion;
    rec.chosen = static_cast<int>(j) == path.choice[step];
    out.nodes.push_back(std::move(rec));
  }
  std::stable_sort(
      out.nodes.begin(), out.nodes.end(), [](const Recommendation& a, const Recommendation& b) {
        return a.cost < b.cost;
      });
  return out;
}

}  // namespace efase::synth
