#include "synth/search.h"

#include <cmath>
#include <functional>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "synth/input.h"
#include "synth/passes.h"
#include "synth/search_steps.h"

#include "tests/support/matchers.h"
#include "tests/synth/small_library.h"

namespace efase::synth {
namespace {

// An input of phones with 0.08 s each (pauses 0.1 s) and emotion intervals.
SynthesisInput Phrase(const std::vector<std::string>& phones,
                      std::vector<align::Interval> emotions = {}) {
  SynthesisInput in;
  double t = 0;
  for (const std::string& p : phones) {
    const double d = p == "pau" ? 0.1 : 0.06 + 0.01 * (in.phones.size() % 4);
    in.phones.push_back({p, t, t + d});
    t += d;
  }
  in.emotions = std::move(emotions);
  return in;
}

Plan PlanOf(std::shared_ptr<const NodeLibrary> lib,
            const SynthesisInput& in,
            const CostOptions& o = {}) {
  auto pi = ToPlanInput(in);
  EXPECT_TRUE(pi.ok()) << pi.message();
  auto plan = MakePlan(lib, pi.value(), o);
  EXPECT_TRUE(plan.ok()) << plan.message();
  return std::move(plan).value();
}

// Every path of the plan (constrained steps fixed, except `free_step`'s), by the scalar costs.
struct Enumerated {
  double best = std::numeric_limits<double>::infinity();
  std::vector<int> best_choice;
  std::vector<std::vector<double>> through;  // per step, per candidate: best path through it
};

Enumerated Enumerate(const Plan& plan, const CostOptions& o, int free_step = -1) {
  Enumerated e;
  const size_t steps = plan.steps.size();
  e.through.resize(steps);
  for (size_t t = 0; t < steps; ++t)
    e.through[t].assign(plan.set(t).slots.size(), std::numeric_limits<double>::infinity());
  std::vector<int> choice(steps, 0);
  std::function<void(size_t)> go = [&](size_t t) {
    if (t == steps) {
      const double c = CostOf(plan, choice, o).total;
      if (c < e.best) {
        e.best = c;
        e.best_choice = choice;
      }
      for (size_t s = 0; s < steps; ++s)
        e.through[s][choice[s]] = std::min(e.through[s][choice[s]], c);
      return;
    }
    const PlanStep& s = plan.steps[t];
    for (int j = 0; j < static_cast<int>(plan.set(t).slots.size()); ++j) {
      if (s.constrained >= 0 && j != s.constrained && static_cast<int>(t) != free_step) continue;
      choice[t] = j;
      go(t + 1);
    }
  };
  go(0);
  return e;
}

TEST(Search, MatchesBruteForceOnSmallDatabases) {
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    SmallLibrarySpec spec;
    spec.seed = seed;
    spec.dims = 1 + static_cast<int>(seed % 3);
    auto lib = SmallLibrary(spec);
    const SynthesisInput in = Phrase({"pau", "ay", "n", "ow", "m", "pau", "n", "ay", "m", "pau"},
                                     {{"happy", 0, 0.3}, {"sad", 0.3, 2.0}});
    CostOptions o;
    o.velocity = 0.3;
    const Plan plan = PlanOf(lib, in, o);
    ASSERT_EQ(plan.steps.size(), 7u);
    TransitionCache cache(lib, o);
    EXPECT_EQ(cache.Prepare(plan), 5);  // ay|n n|ow ow|m n|ay ay|m
    const Path best = SearchBest(plan, cache, o);
    const Enumerated all = Enumerate(plan, o);
    EXPECT_NEAR(best.cost.total, all.best, 1e-4 * (1 + all.best)) << "seed " << seed;
    EXPECT_NEAR(CostOf(plan, all.best_choice, o).total, best.cost.total, 1e-4 * (1 + all.best));
    const Path greedy = SearchGreedy(plan, cache, o);
    EXPECT_GE(greedy.cost.total, best.cost.total - 1e-6);
    for (size_t t = 0; t < plan.steps.size(); ++t) {
      const std::vector<double> m = MinMarginals(plan, cache, static_cast<int>(t));
      ASSERT_EQ(m.size(), all.through[t].size());
      for (size_t j = 0; j < m.size(); ++j)
        EXPECT_NEAR(m[j], all.through[t][j], 1e-4 * (1 + all.through[t][j])) << t << " " << j;
    }
  }
}

TEST(Search, PrunedSearchFindsTheSameOptimum) {
  // Many random libraries, larger than brute force can check, with pauses, emotions,
  // constraints and deleted nodes: the pruned search gives SearchBest's path and cost.
  int64_t pairs = 0, exact = 0;
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    SmallLibrarySpec spec;
    spec.seed = seed;
    spec.dims = 2 + static_cast<int>(seed % 5);
    spec.takes = 6 + static_cast<int>(seed % 7);
    spec.phones = {{"ay", 9}, {"n", 12}, {"ow", 7}, {"m", 10}, {"iy", 8}};
    // A few large enough for the steps to be shared among threads.
    if (seed > 36) spec.phones = {{"ay", 400}, {"n", 420}, {"ow", 380}, {"m", 410}, {"iy", 390}};
    if (seed % 3 == 0) spec.deleted = {2, 5, 11};
    auto lib = SmallLibrary(spec);
    const SynthesisInput in = Phrase(
        {"pau", "ay", "n", "ow", "m", "iy", "n", "pau", "m", "ay", "n", "iy", "ow", "m", "pau"},
        {{"happy", 0, 0.5}, {seed % 2 ? "sad" : "angry", 0.5, 3.0}});
    CostOptions o;
    o.velocity = 0.05 * static_cast<double>(seed % 4);
    o.no_predecessor_cost = 0.5 + 0.1 * static_cast<double>(seed % 5);
    Plan plan = PlanOf(lib, in, o);
    if (seed % 4 == 1)
      plan.steps[3].constrained = static_cast<int>(seed % plan.set(3).slots.size());
    TransitionCache cache(lib, o);
    cache.Prepare(plan);
    const Path best = SearchBest(plan, cache, o);
    PrunedStats stats;
    const Path pruned = SearchBestPruned(plan, o, &stats);
    EXPECT_EQ(pruned.choice, best.choice) << "seed " << seed;
    EXPECT_NEAR(pruned.cost.total, best.cost.total, 1e-5 * (1 + best.cost.total))
        << "seed " << seed;
    // The same without AVX2 (as on a machine that lacks it).
    steps::UseGenericKernels(true);
    PrunedStats generic_stats;
    EXPECT_EQ(SearchBestPruned(plan, o, &generic_stats).choice, best.choice) << "seed " << seed;
    steps::UseGenericKernels(false);
    EXPECT_EQ(generic_stats.exact, stats.exact) << "seed " << seed;
    pairs += stats.pairs;
    exact += stats.exact;
  }
  // It computes fewer pairs than the matrices hold (far fewer on a real database).
  EXPECT_LT(exact, pairs);
}

TEST(Search, KeptPassesFollowEveryEditExactly) {
  // An animator's session on random libraries: constraints set, moved and cleared, emotions
  // changed over part of the phrase, recommendations asked for. After every edit the kept
  // passes, dense and pruned, give the optimum and the min-marginals a search from scratch gives.
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    SmallLibrarySpec spec;
    spec.seed = seed;
    spec.dims = 2 + static_cast<int>(seed % 4);
    spec.takes = 6 + static_cast<int>(seed % 5);
    spec.phones = {{"ay", 9}, {"n", 12}, {"ow", 7}, {"m", 10}, {"iy", 8}};
    if (seed > 10) spec.phones = {{"ay", 300}, {"n", 320}, {"ow", 280}, {"m", 310}, {"iy", 290}};
    auto lib = SmallLibrary(spec);
    const SynthesisInput in = Phrase(
        {"pau", "ay", "n", "ow", "m", "iy", "n", "pau", "m", "ay", "n", "iy", "ow", "m", "pau"},
        {{"happy", 0, 3.0}});
    CostOptions o;
    o.velocity = 0.05 * static_cast<double>(seed % 3);
    Plan plan = PlanOf(lib, in, o);
    TransitionCache cache(lib, o);
    cache.Prepare(plan);
    // The third keeps almost nothing between searches (a budget of a few steps' passes).
    SearchPasses dense(plan, o, &cache), pruned(plan, o, nullptr), small(plan, o, nullptr, 1, 4096);
    std::mt19937 rng(static_cast<unsigned>(seed));
    const int steps = static_cast<int>(plan.steps.size());
    for (int edit = 0; edit < 16; ++edit) {
      const int t = static_cast<int>(rng() % steps);
      const char* emotions[] = {"neutral", "happy", "sad", "angry"};
      switch (rng() % 4) {
        case 0:
        case 1:  // a constraint set or moved
          plan.steps[t].constrained = static_cast<int>(rng() % plan.set(t).slots.size());
          break;
        case 2:  // cleared
          plan.steps[t].constrained = -1;
          break;
        case 3:  // an emotion over a few steps
          for (int k = t; k < std::min(steps, t + 1 + static_cast<int>(rng() % 4)); ++k) {
            plan.steps[k].utterance.emotion = emotions[rng() % 4];
          }
          ComputeStepCosts(plan, o);
          break;
      }
      const Path want = SearchBest(plan, cache, o);
      for (SearchPasses* passes : {&dense, &pruned, &small}) {
        const std::string what = std::string(passes->dense() ? "dense" : "pruned") + ", seed " +
                                 std::to_string(seed) + ", edit " + std::to_string(edit);
        const Path got = passes->Best(plan);
        EXPECT_EQ(got.choice, want.choice) << what;
        EXPECT_NEAR(got.cost.total, want.cost.total, 1e-5 * (1 + want.cost.total)) << what;
        const int r = static_cast<int>(rng() % steps);
        if (edit % 2 == 0) {
          const std::vector<double> m = passes->MinMarginals(plan, r);
          const std::vector<double> m_want = MinMarginals(plan, cache, r);
          ASSERT_EQ(m.size(), m_want.size()) << what;
          for (size_t j = 0; j < m.size(); ++j) {
            EXPECT_NEAR(m[j], m_want[j], 1e-4 * (1 + m_want[j])) << what << " step " << r;
          }
        }
      }
    }
  }
}

TEST(Search, KeptPassesAnswerAnEditAtOneStepWithoutSearching) {
  auto lib = SmallLibrary();
  const SynthesisInput in = Phrase({"pau", "ay", "n", "ow", "m", "n", "ay", "m", "pau"});
  CostOptions o;
  Plan plan = PlanOf(lib, in, o);
  SearchPasses passes(plan, o, nullptr);
  passes.Best(plan);
  EXPECT_EQ(passes.steps_computed(), static_cast<int>(plan.steps.size()) - 1);  // forward
  // The recommendations of step 2 need the backward pass from the end down to it ...
  passes.MinMarginals(plan, 2);
  EXPECT_EQ(passes.steps_computed(), static_cast<int>(plan.steps.size()) - 3);
  // ... and then every constraint at step 2 (and the recommendations again) is read off.
  for (int j = 0; j < static_cast<int>(plan.set(2).slots.size()); ++j) {
    plan.steps[2].constrained = j;
    EXPECT_EQ(passes.Best(plan).choice[2], j);
    EXPECT_EQ(passes.steps_computed(), 0);
    passes.MinMarginals(plan, 2);
    EXPECT_EQ(passes.steps_computed(), 0);
  }
  // A constraint elsewhere as well: the forward pass between the two steps only.
  plan.steps[4].constrained = 0;
  passes.Best(plan);
  EXPECT_EQ(passes.steps_computed(), 2);
  // Another emotion for the whole phrase is a new search; back again, and once more, none.
  const Plan before = plan;
  for (PlanStep& s : plan.steps) s.utterance.emotion = "sad";
  ComputeStepCosts(plan, o);
  const Path sad = passes.Best(plan);
  EXPECT_GT(passes.steps_computed(), 0);
  passes.Best(before);
  EXPECT_EQ(passes.steps_computed(), 0);
  EXPECT_EQ(passes.Best(plan).choice, sad.choice);
  EXPECT_EQ(passes.steps_computed(), 0);
}

TEST(Search, PreparingSurvivesOtherSearchesBetweenItsSteps) {
  // Between every two steps of a preparation another search runs (as requests do in the
  // preview server), with a budget so small that it drops what the preparation computed: the
  // preparation ends, and every answer is still the optimum.
  auto lib = SmallLibrary();
  const SynthesisInput in = Phrase({"pau", "ay", "n", "ow", "m", "n", "ay", "m", "pau"});
  CostOptions o;
  const Plan plan = PlanOf(lib, in, o);
  TransitionCache cache(lib, o);
  cache.Prepare(plan);
  for (const size_t budget : {size_t{64}, size_t{256} << 20}) {
    SearchPasses passes(plan, o, nullptr, 1, budget);
    passes.Best(plan);
    Plan sad = plan;
    for (PlanStep& s : sad.steps) s.utterance.emotion = "sad";
    ComputeStepCosts(sad, o);
    int calls = 0;
    const bool done = passes.Prepare(sad, [&] {
      Plan other = plan;
      other.steps[calls % other.steps.size()].constrained = 0;
      EXPECT_EQ(passes.Best(other).choice, SearchBest(other, cache, o).choice);
      return ++calls < 1000;
    });
    EXPECT_LT(calls, 1000) << "budget " << budget;
    if (budget > 1000) {
      EXPECT_TRUE(done);
    }
    EXPECT_EQ(passes.Best(sad).choice, SearchBest(sad, cache, o).choice) << "budget " << budget;
  }
}

TEST(Search, ConstraintsHoldAndMarginalsIgnoreTheirOwnStep) {
  auto lib = SmallLibrary();
  SynthesisInput in = Phrase({"pau", "ay", "n", "ow", "m", "n", "pau"});
  CostOptions o;
  const Plan free_plan = PlanOf(lib, in, o);
  TransitionCache cache(lib, o);
  cache.Prepare(free_plan);
  const Path free_path = SearchBest(free_plan, cache, o);
  // Constrain phone 3 (/ow/) to the node the free optimum did not take there.
  const CandidateSet& ow = free_plan.set(2);
  ASSERT_EQ(ow.slots.size(), 2u);
  const int other = 1 - free_path.choice[2];
  in.constraints[3] = lib->node(ow.slots[other]).node.id;
  const Plan plan = PlanOf(lib, in, o);
  EXPECT_EQ(cache.Prepare(plan), 0);  // the same matrices
  const Path path = SearchBest(plan, cache, o);
  EXPECT_EQ(path.choice[2], other);
  EXPECT_GE(path.cost.total, free_path.cost.total - 1e-6);
  const Enumerated all = Enumerate(plan, o);
  EXPECT_NEAR(path.cost.total, all.best, 1e-4 * (1 + all.best));
  EXPECT_EQ(ChooseRandom(plan, 3, o).choice[2], other);
  EXPECT_EQ(SearchGreedy(plan, cache, o).choice[2], other);
  // The constrained step's marginals are those of the free search at that step.
  const Enumerated loose = Enumerate(plan, o, 2);
  const std::vector<double> m = MinMarginals(plan, cache, 2);
  for (size_t j = 0; j < m.size(); ++j) EXPECT_NEAR(m[j], loose.through[2][j], 1e-4 * (1 + m[j]));
  EXPECT_NEAR(m[other], path.cost.total, 1e-4 * (1 + m[other]));
}

TEST(Search, CapturedSuccessionHasNoSmoothingCost) {
  auto lib = SmallLibrary();
  CostOptions o;
  for (int s = 0; s < lib->size(); ++s) {
    const int pre = lib->node(s).predecessor;
    if (pre < 0) {
      EXPECT_EQ(DirectSmoothingCost(*lib, 0, s, o), o.no_predecessor_cost);
      continue;
    }
    EXPECT_EQ(DirectSmoothingCost(*lib, pre, s, o), 0.0);
    for (int other = 0; other < lib->size(); ++other) {
      if (other != pre) {
        EXPECT_GT(DirectSmoothingCost(*lib, other, s, o), 0.0);
      }
    }
  }
}

TEST(Search, TransitionMatrixMatchesTheScalarCost) {
  SmallLibrarySpec spec;
  spec.phones = {{"ay", 9}, {"n", 11}};
  spec.takes = 4;
  spec.dims = 3;
  auto lib = SmallLibrary(spec);
  CostOptions o;
  o.smoothing = 0.7;
  o.position = 1.3;
  o.velocity = 0.4;
  o.no_predecessor_cost = 0.9;
  for (const auto& [a, b] : {std::pair{"ay", "n"}, {"n", "ay"}, {"n", "n"}}) {
    const std::vector<int>& from = lib->Candidates(a);
    const std::vector<int>& to = lib->Candidates(b);
    std::vector<float> m(from.size() * to.size());
    TransitionMatrix(*lib, from, to, o, m.data());
    for (size_t i = 0; i < from.size(); ++i) {
      for (size_t j = 0; j < to.size(); ++j) {
        const double want = TransitionCost(*lib, from[i], to[j], o);
        EXPECT_NEAR(m[i * to.size() + j], want, 1e-4 * (1 + want)) << a << b << i << j;
        if (lib->node(to[j]).predecessor == from[i]) {
          EXPECT_FLOAT_EQ(m[i * to.size() + j], PositionVelocityCost(*lib, from[i], to[j], o));
        }
      }
    }
  }
}

TEST(Search, BadPlansAreClearErrors) {
  SmallLibrarySpec spec;
  spec.deleted = {2};
  auto lib = SmallLibrary(spec);
  const CostOptions o;
  auto plan_error = [&](const SynthesisInput& in) {
    auto pi = ToPlanInput(in);
    if (!pi.ok()) return pi.message();
    auto plan = MakePlan(lib, pi.value(), o);
    return plan.ok() ? std::string() : plan.message();
  };
  SynthesisInput in = Phrase({"pau", "ay", "n", "pau"});
  in.constraints[7] = 1;
  EXPECT_EQ(plan_error(in), "constraint on phone 7: the input has 4 phones (0 to 3)");
  in.constraints = {{0, 1}};
  EXPECT_EQ(plan_error(in),
            "constraint on phone 0: it is a pause, and a pause has no motion nodes (a non-speech "
            "node can be placed there)");
  in.constraints = {{1, 9999}};
  EXPECT_EQ(plan_error(in), "constraint on phone 1: node 9999 is not in the motion database");
  in.constraints = {{1, 2}};
  EXPECT_EQ(plan_error(in), "constraint on phone 1: node 2 is deleted");
  const int n_slot = lib->Candidates("n")[0];
  in.constraints = {{1, lib->node(n_slot).node.id}};
  EXPECT_EQ(plan_error(in),
            "constraint on phone 1: node " + std::to_string(lib->node(n_slot).node.id) +
                " is /n/, but phone 1 is /ay/");
  // /p/ is missing but /m/ (its viseme class) is there: a substitute and a warning.
  in = Phrase({"pau", "p", "ay", "pau"});
  auto pi = ToPlanInput(in);
  ASSERT_TRUE(pi.ok());
  auto plan = MakePlan(lib, pi.value(), o);
  ASSERT_TRUE(plan.ok()) << plan.message();
  EXPECT_TRUE(plan->sets[plan->steps[0].set].substitute);
  ASSERT_EQ(plan->warnings.size(), 1u);
  EXPECT_THAT(plan->warnings[0], HasSubstr("/m/")) << plan->warnings[0];
  // /k/: nothing of its class (velar) at all.
  in = Phrase({"pau", "k", "ay", "pau"});
  EXPECT_EQ(plan_error(in),
            "phone 1 /k/: the motion database has no node of it nor of its "
            "viseme class \"velar\"");
  in = Phrase({"pau", "ay", "pau"}, {{"sad", 0, 0.1}});
  EXPECT_THAT(plan_error(in),
              HasSubstr("the emotion intervals end at 0.1 s, but the phrase speaks until"))
      << plan_error(in);
  in = Phrase({"pau", "pau"});
  EXPECT_EQ(plan_error(in), "the input has only pauses, no phone to speak");
  in = Phrase({"pau", "xx", "pau"});
  EXPECT_EQ(plan_error(in),
            "phone 1 /xx/: not a phone of Festival's US English set, nor a non-speech label "
            "(ns_smile, say)");
}

}  // namespace
}  // namespace efase::synth
