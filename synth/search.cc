#include "synth/search.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <thread>

#include "align/phone_features.h"
#include "base/check.h"
#include "base/frame_buffer.h"
#include "base/text.h"
#include "synth/search_steps.h"

namespace efase::synth {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

struct Segment {
  int first = 0;
  int end = 0;  // exclusive
};

std::vector<Segment> Segments(const Plan& plan) {
  std::vector<Segment> segments;
  const int steps = static_cast<int>(plan.steps.size());
  for (int t = 0; t < steps; ++t) {
    if (t == 0 || plan.steps[t].starts_segment) segments.push_back({t, t});
    segments.back().end = t + 1;
  }
  return segments;
}

// The observation and emotion cost of candidate j of a step, with its constraint unless
// `free`.
inline float Unary(const PlanStep& s, int j, bool free) {
  if (!free && s.constrained >= 0 && j != s.constrained) return kInf;
  return s.observation[j] + s.emotion[j];
}

void FillUnary(const PlanStep& s, bool free, std::vector<float>& out) {
  out.resize(s.observation.size());
  for (size_t j = 0; j < out.size(); ++j) out[j] = Unary(s, static_cast<int>(j), free);
}

// best[j] = min(best[j], prev[i] + m[i][j]) over rows i (arg[j]: the row of the minimum), two
// rows at a time so that best and arg are loaded and stored once per pair. Rows of infinite
// cost are skipped (constrained-away candidates). Written plainly for the compiler to vectorize;
// instantiated for the machine's widest vectors below.
template <bool kArg>
__attribute__((always_inline)) inline void MinPlusRows(
    const float* prev, int rows, const float* m, int cols, float* best, int32_t* arg) {
  int i = 0;
  while (i < rows) {
    if (prev[i] == kInf) {
      ++i;
      continue;
    }
    int k = i + 1;
    while (k < rows && prev[k] == kInf) ++k;
    const float va = prev[i];
    const float* ra = m + static_cast<size_t>(i) * cols;
    if (k >= rows) {
      for (int j = 0; j < cols; ++j) {
        const float x = va + ra[j];
        const bool lower = x < best[j];
        best[j] = lower ? x : best[j];
        if constexpr (kArg) arg[j] = lower ? i : arg[j];
      }
      break;
    }
    const float vb = prev[k];
    const float* rb = m + static_cast<size_t>(k) * cols;
    for (int j = 0; j < cols; ++j) {
      const float xa = va + ra[j];
      const float xb = vb + rb[j];
      const bool b_lower = xb < xa;
      const float x = b_lower ? xb : xa;
      const bool lower = x < best[j];
      best[j] = lower ? x : best[j];
      if constexpr (kArg) arg[j] = lower ? (b_lower ? k : i) : arg[j];
    }
    i = k + 1;
  }
}

#if defined(__x86_64__)
template <bool kArg>
__attribute__((target("avx2"))) void MinPlusRowsAvx2(
    const float* prev, int rows, const float* m, int cols, float* best, int32_t* arg) {
  MinPlusRows<kArg>(prev, rows, m, cols, best, arg);
}
bool HasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}
#endif

// next[j] = min_i (prev[i] + m[i][j]) + unary[j], arg[j] its i (when arg is not null).
void MinPlus(const std::vector<float>& prev,
             const float* m,
             const std::vector<float>& unary,
             std::vector<float>& next,
             int32_t* arg) {
  const int rows = static_cast<int>(prev.size());
  const int cols = static_cast<int>(unary.size());
  next.assign(cols, kInf);
  float* best = next.data();
#if defined(__x86_64__)
  if (HasAvx2()) {
    if (arg != nullptr) {
      MinPlusRowsAvx2<true>(prev.data(), rows, m, cols, best, arg);
    } else {
      MinPlusRowsAvx2<false>(prev.data(), rows, m, cols, best, arg);
    }
  } else
#endif
      if (arg != nullptr) {
    MinPlusRows<true>(prev.data(), rows, m, cols, best, arg);
  } else {
    MinPlusRows<false>(prev.data(), rows, m, cols, best, arg);
  }
  for (int j = 0; j < cols; ++j) best[j] += unary[j];
}

// out[i] = min_j (m[i][j] + next[j]): one step of the backward pass.
__attribute__((always_inline)) inline void MinPlusBackRows(
    const float* m, int rows, const float* next, int cols, float* out) {
  // Eight running minima per row (a reduction the compiler vectorizes without reordering).
  constexpr int kLanes = 8;
  const int body = cols / kLanes * kLanes;
  for (int i = 0; i < rows; ++i) {
    const float* row = m + static_cast<size_t>(i) * cols;
    float lane[kLanes];
    for (int l = 0; l < kLanes; ++l) lane[l] = kInf;
    for (int j = 0; j < body; j += kLanes) {
      for (int l = 0; l < kLanes; ++l) lane[l] = std::min(lane[l], row[j + l] + next[j + l]);
    }
    float best = kInf;
    for (int j = body; j < cols; ++j) best = std::min(best, row[j] + next[j]);
    for (int l = 0; l < kLanes; ++l) best = std::min(best, lane[l]);
    out[i] = best;
  }
}

#if defined(__x86_64__)
__attribute__((target("avx2"))) void MinPlusBackRowsAvx2(
    const float* m, int rows, const float* next, int cols, float* out) {
  MinPlusBackRows(m, rows, next, cols, out);
}
#endif

void MinPlusBack(const float* m,
                 int rows,
                 const std::vector<float>& next,
                 std::vector<float>& out) {
  const int cols = static_cast<int>(next.size());
  out.resize(rows);
#if defined(__x86_64__)
  if (HasAvx2()) {
    MinPlusBackRowsAvx2(m, rows, next.data(), cols, out.data());
    return;
  }
#endif
  MinPlusBackRows(m, rows, next.data(), cols, out.data());
}

int ArgMin(const std::vector<float>& v) {
  return static_cast<int>(std::min_element(v.begin(), v.end()) - v.begin());
}

// The best cost of a segment (forward pass only).
double SegmentOptimum(const Plan& plan, const TransitionCache& cache, const Segment& seg) {
  std::vector<float> phi, next, unary;
  FillUnary(plan.steps[seg.first], false, phi);
  for (int t = seg.first + 1; t < seg.end; ++t) {
    FillUnary(plan.steps[t], false, unary);
    MinPlus(phi, cache.Get(plan.set(t - 1), plan.set(t)), unary, next, nullptr);
    phi.swap(next);
  }
  return *std::min_element(phi.begin(), phi.end());
}

std::string PairKey(const CandidateSet& from, const CandidateSet& to) {
  return from.key + "|" + to.key;
}

}  // namespace

void steps::DenseIncoming(const std::vector<float>& prev,
                          const float* m,
                          int cols,
                          std::vector<float>& in,
                          int32_t* arg) {
  MinPlus(prev, m, std::vector<float>(cols, 0.0f), in, arg);
}

void steps::DenseOutgoing(const float* m,
                          int rows,
                          const std::vector<float>& w,
                          std::vector<float>& out) {
  MinPlusBack(m, rows, w, out);
}

int64_t Plan::candidates() const {
  int64_t n = 0;
  for (const PlanStep& s : steps) n += static_cast<int64_t>(sets[s.set].slots.size());
  return n;
}

namespace {

// The candidates of `phone`: its nodes, or, when the library has none, those of the other phones
// of its viseme class (with a warning for the plan). Error: neither has a node.
Result<CandidateSet> CandidatesOf(const NodeLibrary& library,
                                  const std::string& phone,
                                  int index,
                                  std::vector<std::string>& warnings) {
  CandidateSet set;
  set.slots = library.Candidates(phone);
  set.key = phone;
  if (!set.slots.empty()) return set;
  const std::string_view viseme = align::VisemeClass(phone);
  std::vector<std::string> used;
  for (const std::string& other : align::VisemePhones(viseme)) {
    const std::vector<int>& slots = library.Candidates(other);
    if (other == phone || slots.empty()) continue;
    set.slots.insert(set.slots.end(), slots.begin(), slots.end());
    used.push_back("/" + other + "/");
  }
  if (set.slots.empty()) {
    std::string msg = "phone " + std::to_string(index) + " /" + phone +
                      "/: the motion database has no node of it";
    if (!viseme.empty()) msg += " nor of its viseme class \"" + std::string(viseme) + "\"";
    return Status::Error(msg);
  }
  std::sort(set.slots.begin(), set.slots.end());
  set.key = "~" + phone;
  set.substitute = true;
  warnings.push_back("phone /" + phone + "/: the motion database has no node of it; nodes of " +
                     Join(used, ", ") + " (viseme class " + std::string(viseme) + ") stand in");
  return set;
}

// Pins the plan's steps to the nodes the input constrains them to.
Status ApplyConstraints(Plan& plan, const PlanInput& input) {
  const NodeLibrary& library = *plan.library;
  std::map<int, int> step_of;
  for (size_t t = 0; t < plan.steps.size(); ++t) step_of[plan.steps[t].index] = static_cast<int>(t);
  for (const auto& [index, id] : input.constraints) {
    const std::string where = "constraint on phone " + std::to_string(index);
    if (index < 0 || index >= input.input_phones) {
      return Status::Error(where + ": the input has " + std::to_string(input.input_phones) +
                           " phones (0 to " + std::to_string(input.input_phones - 1) + ")");
    }
    auto s = step_of.find(index);
    if (s == step_of.end()) {
      return Status::Error(where +
                           ": it is a pause, and a pause has no motion nodes (a non-speech node "
                           "can be placed there)");
    }
    PlanStep& step = plan.steps[s->second];
    const int slot = library.SlotOf(id);
    if (slot < 0) {
      return Status::Error(where + ": node " + std::to_string(id) +
                           " is not in the motion database");
    }
    const LibraryNode& node = library.node(slot);
    if (node.node.deleted) {
      return Status::Error(where + ": node " + std::to_string(id) + " is deleted");
    }
    if (!node.candidate) {
      return Status::Error(where + ": node " + std::to_string(id) + " (sentence \"" +
                           node.node.sentence + "\") is left out of this search");
    }
    const std::vector<int>& slots = plan.sets[step.set].slots;
    auto it = std::lower_bound(slots.begin(), slots.end(), slot);
    if (it == slots.end() || *it != slot) {
      return Status::Error(where + ": node " + std::to_string(id) + " is /" + node.node.phone +
                           "/, but phone " + std::to_string(index) + " is /" +
                           step.utterance.phone + "/");
    }
    step.constrained = static_cast<int>(it - slots.begin());
  }
  return Status::Ok();
}

}  // namespace

Result<Plan> MakePlan(std::shared_ptr<const NodeLibrary> library,
                      const PlanInput& input,
                      const CostOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  if (library->candidates() == 0) {
    return Status::Error(
        "the motion database has no motion nodes (ingest takes with their alignments and run "
        "`efase db rebuild`)");
  }
  if (input.utterances.empty()) return Status::Error("the input has no phone to synthesize");
  Plan plan;
  plan.library = library;
  std::map<std::string, int> set_of;
  for (size_t u = 0; u < input.utterances.size(); ++u) {
    const Utterance& utt = input.utterances[u];
    PlanStep step;
    step.index = input.indices[u];
    step.utterance = utt;
    step.starts_segment = input.after_pause[u];
    auto known = set_of.find(utt.phone);
    if (known == set_of.end()) known = set_of.find("~" + utt.phone);
    if (known != set_of.end()) {
      step.set = known->second;
    } else {
      Result<CandidateSet> set = CandidatesOf(*library, utt.phone, step.index, plan.warnings);
      if (!set.ok()) return set.status();
      step.set = static_cast<int>(plan.sets.size());
      set_of[set->key] = step.set;
      plan.sets.push_back(std::move(*set));
    }
    plan.steps.push_back(std::move(step));
  }
  plan.steps[0].starts_segment = true;
  ComputeStepCosts(plan, options);
  EFASE_RETURN_IF_ERROR(ApplyConstraints(plan, input));
  return plan;
}

void ComputeStepCosts(Plan& plan, const CostOptions& options) {
  const NodeLibrary& lib = *plan.library;
  for (PlanStep& step : plan.steps) {
    const CandidateSet& set = plan.sets[step.set];
    step.observation.resize(set.slots.size());
    step.emotion.resize(set.slots.size());
    const int prev = PhoneIndex(step.utterance.prev);
    const int next = PhoneIndex(step.utterance.next);
    for (size_t j = 0; j < set.slots.size(); ++j) {
      const LibraryNode& ln = lib.node(set.slots[j]);
      const MotionNode& n = ln.node;
      step.observation[j] = static_cast<float>(ObservationCost(
          step.utterance, prev, next, n, ln.prev_phone, ln.next_phone, set.substitute, options));
      step.emotion[j] = static_cast<float>(EmotionPenalty(step.utterance, n, options));
    }
  }
}

// Matrices live in large blocks of huge-page memory, handed out in order and reused after a
// Clear, so that a cold search does not pay a page fault per 4 KiB of matrix.
struct TransitionCache::Slab {
  explicit Slab(size_t n)
      : data(static_cast<float*>(internal::AllocateSamples(n * sizeof(float)))), floats(n) {}
  ~Slab() { internal::FreeSamples(data); }
  float* data;
  size_t floats;
  size_t used = 0;
};

namespace {
constexpr size_t kSlabFloats = size_t{16} << 20;  // 64 MiB
constexpr size_t kAlign = 16;                     // floats: 64 bytes
}  // namespace

TransitionCache::TransitionCache(std::shared_ptr<const NodeLibrary> library,
                                 const CostOptions& options,
                                 size_t budget_bytes)
    : library_(std::move(library)), options_(options), budget_(budget_bytes) {}

TransitionCache::~TransitionCache() = default;

void TransitionCache::SetOptions(const CostOptions& options) {
  if (!options.SameTransitions(options_)) Clear();
  options_ = options;
}

void TransitionCache::SetLibrary(std::shared_ptr<const NodeLibrary> library) {
  Clear();
  library_ = std::move(library);
}

void TransitionCache::Clear() {
  index_.clear();
  for (auto& slab : slabs_) slab->used = 0;
  slab_in_use_ = 0;
  used_ = 0;
}

float* TransitionCache::Allocate(size_t floats) {
  const size_t rounded = (floats + kAlign - 1) / kAlign * kAlign;
  while (slab_in_use_ < slabs_.size()) {
    Slab& s = *slabs_[slab_in_use_];
    if (s.floats - s.used >= rounded) {
      float* p = s.data + s.used;
      s.used += rounded;
      used_ += rounded * sizeof(float);
      return p;
    }
    ++slab_in_use_;
  }
  slabs_.push_back(std::make_unique<Slab>(std::max(kSlabFloats, rounded)));
  slab_in_use_ = slabs_.size() - 1;
  return Allocate(floats);
}

int TransitionCache::Prepare(const Plan& plan, int threads) {
  struct Job {
    const CandidateSet* from;
    const CandidateSet* to;
    float* out;
  };
  auto missing = [&] {
    std::vector<std::pair<const CandidateSet*, const CandidateSet*>> pairs;
    std::set<std::string> seen;
    size_t bytes = 0;
    for (size_t t = 1; t < plan.steps.size(); ++t) {
      if (plan.steps[t].starts_segment) continue;
      const CandidateSet& a = plan.set(static_cast<int>(t) - 1);
      const CandidateSet& b = plan.set(static_cast<int>(t));
      const std::string key = PairKey(a, b);
      if (index_.count(key) || !seen.insert(key).second) continue;
      pairs.push_back({&a, &b});
      bytes += a.slots.size() * b.slots.size() * sizeof(float);
    }
    return std::make_pair(pairs, bytes);
  };
  auto [pairs, bytes] = missing();
  if (pairs.empty()) return 0;
  if (used_ + bytes > budget_) {
    Clear();
    std::tie(pairs, bytes) = missing();
  }
  std::vector<Job> jobs;
  for (const auto& [a, b] : pairs) {
    float* out = Allocate(a->slots.size() * b->slots.size());
    jobs.push_back({a, b, out});
    index_[PairKey(*a, *b)] = out;
  }
  // Largest first, so the threads finish together.
  std::sort(jobs.begin(), jobs.end(), [](const Job& x, const Job& y) {
    return x.from->slots.size() * x.to->slots.size() > y.from->slots.size() * y.to->slots.size();
  });
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min<int>(threads, static_cast<int>(jobs.size()));
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t k; (k = next.fetch_add(1)) < jobs.size();) {
      TransitionMatrix(*library_, jobs[k].from->slots, jobs[k].to->slots, options_, jobs[k].out);
    }
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  return static_cast<int>(jobs.size());
}

const float* TransitionCache::Get(const CandidateSet& from, const CandidateSet& to) const {
  auto it = index_.find(PairKey(from, to));
  EFASE_CHECK(it != index_.end()) << "no transition matrix " << PairKey(from, to)
                                  << " (Prepare the plan first)";
  return it->second;
}

PathCost CostOf(const Plan& plan, const std::vector<int>& choice, const CostOptions& options) {
  PathCost c;
  const NodeLibrary& lib = *plan.library;
  for (size_t t = 0; t < plan.steps.size(); ++t) {
    const PlanStep& s = plan.steps[t];
    c.observation += s.observation[choice[t]];
    c.emotion += s.emotion[choice[t]];
    if (t == 0 || s.starts_segment) continue;
    const int a = plan.set(static_cast<int>(t) - 1).slots[choice[t - 1]];
    const int b = plan.set(static_cast<int>(t)).slots[choice[t]];
    c.smoothing += options.smoothing * DirectSmoothingCost(lib, a, b, options);
    c.position_velocity += PositionVelocityCost(lib, a, b, options);
  }
  c.transition = c.smoothing + c.position_velocity;
  c.total = c.transition + c.observation + c.emotion;
  return c;
}

Path SearchBest(const Plan& plan, const TransitionCache& cache, const CostOptions& options) {
  Path path;
  path.choice.assign(plan.steps.size(), 0);
  std::vector<float> phi, next, unary;
  std::vector<std::vector<int32_t>> arg(plan.steps.size());
  for (const Segment& seg : Segments(plan)) {
    FillUnary(plan.steps[seg.first], false, phi);
    for (int t = seg.first + 1; t < seg.end; ++t) {
      FillUnary(plan.steps[t], false, unary);
      arg[t].assign(unary.size(), 0);
      MinPlus(phi, cache.Get(plan.set(t - 1), plan.set(t)), unary, next, arg[t].data());
      phi.swap(next);
    }
    int j = ArgMin(phi);
    for (int t = seg.end - 1; t >= seg.first; --t) {
      path.choice[t] = j;
      if (t > seg.first) j = arg[t][j];
    }
  }
  path.cost = CostOf(plan, path.choice, options);
  return path;
}

Path SearchGreedy(const Plan& plan, const TransitionCache& cache, const CostOptions& options) {
  Path path;
  path.choice.assign(plan.steps.size(), 0);
  std::vector<float> unary;
  for (size_t t = 0; t < plan.steps.size(); ++t) {
    FillUnary(plan.steps[t], false, unary);
    if (t > 0 && !plan.steps[t].starts_segment) {
      const float* row =
          cache.Get(plan.set(static_cast<int>(t) - 1), plan.set(static_cast<int>(t))) +
          static_cast<size_t>(path.choice[t - 1]) * unary.size();
      for (size_t j = 0; j < unary.size(); ++j) unary[j] += row[j];
    }
    path.choice[t] = ArgMin(unary);
  }
  path.cost = CostOf(plan, path.choice, options);
  return path;
}

Path ChooseRandom(const Plan& plan, uint64_t seed, const CostOptions& options) {
  Path path;
  std::mt19937_64 rng(seed);
  for (size_t t = 0; t < plan.steps.size(); ++t) {
    const PlanStep& s = plan.steps[t];
    if (s.constrained >= 0) {
      path.choice.push_back(s.constrained);
    } else {
      std::uniform_int_distribution<int> pick(0, static_cast<int>(s.observation.size()) - 1);
      path.choice.push_back(pick(rng));
    }
  }
  path.cost = CostOf(plan, path.choice, options);
  return path;
}

std::vector<double> MinMarginals(const Plan& plan, const TransitionCache& cache, int step) {
  EFASE_CHECK(step >= 0 && step < static_cast<int>(plan.steps.size())) << "step " << step;
  double others = 0;
  Segment mine;
  for (const Segment& seg : Segments(plan)) {
    if (step >= seg.first && step < seg.end) {
      mine = seg;
    } else {
      others += SegmentOptimum(plan, cache, seg);
    }
  }
  // Forward to the step (its own constraint ignored) ...
  std::vector<float> phi, next, unary;
  FillUnary(plan.steps[mine.first], mine.first == step, phi);
  for (int t = mine.first + 1; t <= step; ++t) {
    FillUnary(plan.steps[t], t == step, unary);
    MinPlus(phi, cache.Get(plan.set(t - 1), plan.set(t)), unary, next, nullptr);
    phi.swap(next);
  }
  // ... and backward from the segment's end: beta[i] = best cost after the step's node i.
  std::vector<float> beta(plan.set(mine.end - 1).slots.size(), 0.0f), back;
  for (int t = mine.end - 1; t > step; --t) {
    FillUnary(plan.steps[t], false, unary);
    for (size_t j = 0; j < unary.size(); ++j) unary[j] += beta[j];
    MinPlusBack(cache.Get(plan.set(t - 1), plan.set(t)),
                static_cast<int>(plan.set(t - 1).slots.size()),
                unary,
                back);
    beta.swap(back);
  }
  std::vector<double> out(phi.size());
  for (size_t j = 0; j < phi.size(); ++j) out[j] = double(phi[j]) + beta[j] + others;
  return out;
}

}  // namespace efase::synth
