#include "synth/passes.h"

#include <algorithm>
#include <limits>
#include <thread>

#include "base/check.h"
#include "synth/search_steps.h"

namespace efase::synth {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// The costs of step t: what a pass through it depends on.
SearchPasses::Key DigestOf(const PlanStep& s, int t) {
  SearchPasses::Key k;
  k.Add(static_cast<uint64_t>(t));
  k.AddBytes(s.observation.data(), s.observation.size() * sizeof(float));
  k.AddBytes(s.emotion.data(), s.emotion.size() * sizeof(float));
  k.Add(static_cast<uint64_t>(static_cast<int64_t>(s.constrained)));
  return k;
}

SearchPasses::Key Chain(SearchPasses::Key k, const SearchPasses::Key& step) {
  k.Add(step.a);
  k.Add(step.b);
  return k;
}

}  // namespace

SearchPasses::SearchPasses(const Plan& plan,
                           const CostOptions& options,
                           const TransitionCache* dense,
                           int threads,
                           size_t budget_bytes)
    : plan_(plan), options_(options), dense_(dense), threads_(threads), budget_(budget_bytes) {
  if (threads_ <= 0) threads_ = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int steps = static_cast<int>(plan_.steps.size());
  zeros_.resize(steps);
  for (int t = 0; t < steps; ++t) {
    if (t == 0 || plan_.steps[t].starts_segment) segments_.push_back({t, t});
    segments_.back().end = t + 1;
  }
  for (const Segment& seg : segments_) {
    zeros_[seg.first].assign(plan_.set(seg.first).slots.size(), 0.0f);
    zeros_[seg.end - 1].assign(plan_.set(seg.end - 1).slots.size(), 0.0f);
  }
}

bool SearchPasses::SameCandidates(const Plan& plan) const {
  if (plan.library != plan_.library || plan.steps.size() != plan_.steps.size()) return false;
  for (size_t t = 0; t < plan.steps.size(); ++t) {
    const int i = static_cast<int>(t);
    if (plan.steps[t].starts_segment != plan_.steps[t].starts_segment ||
        plan.set(i).key != plan_.set(i).key || plan.set(i).slots != plan_.set(i).slots) {
      return false;
    }
  }
  return true;
}

void SearchPasses::KeysOf(const std::vector<PlanStep>& steps,
                          std::vector<Key>& digest,
                          std::vector<Key>& prefix,
                          std::vector<Key>& suffix) const {
  const int n = static_cast<int>(steps.size());
  digest.resize(n);
  for (int t = 0; t < n; ++t) digest[t] = DigestOf(steps[t], t);
  prefix.assign(n, {});
  suffix.assign(n, {});
  for (const Segment& seg : segments_) {
    for (int t = seg.first + 1; t < seg.end; ++t) prefix[t] = Chain(prefix[t - 1], digest[t - 1]);
    for (int t = seg.end - 2; t >= seg.first; --t) suffix[t] = Chain(suffix[t + 1], digest[t + 1]);
  }
}

void SearchPasses::Update(const Plan& plan) {
  EFASE_CHECK(SameCandidates(plan)) << "a plan with other candidates";
  std::vector<Key> digest;
  KeysOf(plan.steps, digest, prefix_, suffix_);
  changed_.assign(segments_.size(), -1);
  for (size_t i = 0; i < segments_.size() && !digest_.empty(); ++i) {
    for (int t = segments_[i].first; t < segments_[i].end; ++t) {
      if (digest[t] == digest_[t]) continue;
      changed_[i] = t;
      break;
    }
  }
  digest_ = std::move(digest);
  plan_.steps = plan.steps;
  computed_ = 0;
  ++clock_;
}

const SearchPasses::Entry* SearchPasses::Find(const View& v, bool forward, int t) {
  Table& table = forward ? forward_ : backward_;
  auto it = table.find(forward ? (*v.prefix)[t] : (*v.suffix)[t]);
  if (it == table.end()) return nullptr;
  it->second.used = clock_;
  return &it->second;
}

const std::vector<float>& SearchPasses::G(const View& v, int t) {
  return First(t) ? zeros_[t] : Find(v, true, t)->values;
}

const std::vector<float>& SearchPasses::Beta(const View& v, int t) {
  return Last(t) ? zeros_[t] : Find(v, false, t)->values;
}

std::pair<int, int> SearchPasses::Reach(const View& v, const Segment& seg) {
  int f = seg.first, b = seg.end - 1;
  while (f + 1 < seg.end && Find(v, true, f + 1) != nullptr) ++f;
  while (b - 1 >= seg.first && Find(v, false, b - 1) != nullptr) --b;
  return {f, b};
}

void SearchPasses::Unary(const View& v, int step, bool free, std::vector<float>& out) const {
  const PlanStep& s = (*v.steps)[step];
  out.resize(s.observation.size());
  for (size_t j = 0; j < out.size(); ++j) {
    const bool away = !free && s.constrained >= 0 && static_cast<int>(j) != s.constrained;
    out[j] = away ? kInf : s.observation[j] + s.emotion[j];
  }
}

void SearchPasses::Forward(const View& v, int from, int to) {
  std::vector<float> prev;
  for (int t = from + 1; t <= to; ++t) {
    Unary(v, t - 1, false, prev);
    const std::vector<float>& g = G(v, t - 1);
    for (size_t a = 0; a < prev.size(); ++a) prev[a] += g[a];
    Entry e;
    const std::vector<int>& to_slots = plan_.set(t).slots;
    e.arg.assign(to_slots.size(), 0);
    if (dense_ != nullptr) {
      steps::DenseIncoming(prev,
                           dense_->Get(plan_.set(t - 1), plan_.set(t)),
                           static_cast<int>(to_slots.size()),
                           e.values,
                           e.arg.data());
    } else {
      steps::PrunedIncoming(*plan_.library,
                            plan_.set(t - 1).slots,
                            prev,
                            to_slots,
                            options_,
                            e.values,
                            e.arg.data(),
                            threads_,
                            nullptr);
    }
    e.used = clock_;
    Entry& slot = forward_[(*v.prefix)[t]];
    bytes_ += (e.values.size() + e.arg.size()) * sizeof(float);
    bytes_ -= (slot.values.size() + slot.arg.size()) * sizeof(float);
    slot = std::move(e);
    ++computed_;
  }
}

void SearchPasses::Backward(const View& v, int from, int to) {
  std::vector<float> w;
  for (int t = from; t > to; --t) {
    Unary(v, t, false, w);
    const std::vector<float>& beta = Beta(v, t);
    for (size_t b = 0; b < w.size(); ++b) w[b] += beta[b];
    Entry e;
    const std::vector<int>& from_slots = plan_.set(t - 1).slots;
    if (dense_ != nullptr) {
      steps::DenseOutgoing(dense_->Get(plan_.set(t - 1), plan_.set(t)),
                           static_cast<int>(from_slots.size()),
                           w,
                           e.values);
    } else {
      steps::PrunedOutgoing(
          *plan_.library, from_slots, plan_.set(t).slots, w, options_, e.values, threads_, nullptr);
    }
    e.used = clock_;
    Entry& slot = backward_[(*v.suffix)[t - 1]];
    bytes_ += e.values.size() * sizeof(float);
    bytes_ -= slot.values.size() * sizeof(float);
    slot = std::move(e);
    ++computed_;
  }
}

int SearchPasses::Meet(const Segment& seg) {
  const View v = Current();
  const auto [f, b] = Reach(v, seg);
  if (f >= b) return f;
  const int changed = changed_[&seg - segments_.data()];
  const int meet = changed >= 0 ? std::clamp(changed, f, b) : b;
  Forward(v, f, meet);
  Backward(v, b, meet);
  return meet;
}

std::pair<int, double> SearchPasses::BestAt(int step) {
  const View v = Current();
  std::vector<float> u;
  Unary(v, step, false, u);
  const std::vector<float>& g = G(v, step);
  const std::vector<float>& beta = Beta(v, step);
  int best_j = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t j = 0; j < u.size(); ++j) {
    const double value = double(g[j]) + u[j] + beta[j];
    if (value < best) {
      best = value;
      best_j = static_cast<int>(j);
    }
  }
  return {best_j, best};
}

bool SearchPasses::Prepare(const Plan& plan, const std::function<bool()>& go_on, bool backward) {
  EFASE_CHECK(SameCandidates(plan)) << "a plan with other candidates";
  std::vector<Key> digest, prefix, suffix;
  KeysOf(plan.steps, digest, prefix, suffix);
  const View v{&plan.steps, &prefix, &suffix};
  prepared_ = 0;
  // At most twice the steps of both passes: should the calls go_on lets run keep dropping
  // what this computed (a budget too small for both), it gives up rather than go round.
  const int most = 4 * static_cast<int>(plan.steps.size());
  for (const Segment& seg : segments_) {
    // How far the passes reach is asked again after go_on: the calls it lets run may have
    // computed some of them, or dropped some to keep the budget.
    while (Reach(v, seg).first + 1 < seg.end) {
      if (prepared_ >= most || !go_on()) return false;
      const int f = Reach(v, seg).first;
      if (f + 1 >= seg.end) break;
      Forward(v, f, f + 1);
      ++prepared_;
    }
    while (backward && Reach(v, seg).second > seg.first) {
      if (prepared_ >= most || !go_on()) return false;
      const int b = Reach(v, seg).second;
      if (b <= seg.first) break;
      Backward(v, b, b - 1);
      ++prepared_;
    }
  }
  return true;
}

Path SearchPasses::Best(const Plan& plan) {
  Update(plan);
  const View v = Current();
  Path path;
  path.choice.assign(plan_.steps.size(), 0);
  std::vector<float> w;
  for (const Segment& seg : segments_) {
    const int c = Meet(seg);
    path.choice[c] = BestAt(c).first;
    for (int t = c; t > seg.first; --t) path.choice[t - 1] = Find(v, true, t)->arg[path.choice[t]];
    for (int t = c + 1; t < seg.end; ++t) {
      Unary(v, t, false, w);
      const std::vector<float>& beta = Beta(v, t);
      for (size_t b = 0; b < w.size(); ++b) w[b] += beta[b];
      const int a = path.choice[t - 1];
      if (dense_ != nullptr) {
        const float* row = dense_->Get(plan_.set(t - 1), plan_.set(t)) + size_t(a) * w.size();
        int best = 0;
        for (size_t b = 1; b < w.size(); ++b) {
          if (row[b] + w[b] < row[best] + w[best]) best = static_cast<int>(b);
        }
        path.choice[t] = best;
      } else {
        path.choice[t] = steps::BestNext(
            *plan_.library, plan_.set(t - 1).slots[a], plan_.set(t).slots, w, options_);
      }
    }
  }
  Evict();
  path.cost = CostOf(plan_, path.choice, options_);
  return path;
}

std::vector<double> SearchPasses::MinMarginals(const Plan& plan, int step) {
  EFASE_CHECK(step >= 0 && step < static_cast<int>(plan.steps.size())) << "step " << step;
  Update(plan);
  const View v = Current();
  double others = 0;
  const Segment* mine = nullptr;
  for (const Segment& seg : segments_) {
    if (step >= seg.first && step < seg.end) {
      mine = &seg;
    } else {
      others += BestAt(Meet(seg)).second;
    }
  }
  const auto [f, b] = Reach(v, *mine);
  if (f < step) Forward(v, f, step);
  if (b > step) Backward(v, b, step);
  std::vector<float> u;
  Unary(v, step, true, u);
  const std::vector<float>& g = G(v, step);
  const std::vector<float>& beta = Beta(v, step);
  std::vector<double> out(u.size());
  for (size_t j = 0; j < u.size(); ++j) out[j] = double(g[j]) + u[j] + beta[j] + others;
  Evict();
  return out;
}

void SearchPasses::Evict() {
  if (bytes_ <= budget_) return;
  // The least recently used first, down to three quarters of the budget; never what this
  // search used.
  struct Old {
    uint64_t used;
    bool forward;
    Key key;
  };
  std::vector<Old> old;
  for (const auto& [key, e] : forward_) {
    if (e.used < clock_) old.push_back({e.used, true, key});
  }
  for (const auto& [key, e] : backward_) {
    if (e.used < clock_) old.push_back({e.used, false, key});
  }
  std::sort(old.begin(), old.end(), [](const Old& x, const Old& y) { return x.used < y.used; });
  for (const Old& o : old) {
    if (bytes_ <= budget_ / 4 * 3) break;
    Table& table = o.forward ? forward_ : backward_;
    auto it = table.find(o.key);
    bytes_ -= (it->second.values.size() + it->second.arg.size()) * sizeof(float);
    table.erase(it);
  }
}

}  // namespace efase::synth
