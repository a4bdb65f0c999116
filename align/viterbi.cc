#include "align/viterbi.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace efase::align {
namespace {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();
constexpr int kStates = AcousticModel::kStates;

// One model phone of one slot in one context: which slot came before it (−1: the start) and
// which comes after (slots.size(): the end).
struct Unit {
  int slot = 0;
  int phone = 0;
  int prev_slot = -1;
  int next_slot = 0;
  PhoneHmm hmm;
};

// The slots that may come just before slot `i` (−1 for the start): the previous one, and past
// it while the slots skipped are optional.
std::vector<int> PrevSlots(const std::vector<PhoneSlot>& slots, int i) {
  std::vector<int> out;
  for (int j = i - 1;; --j) {
    out.push_back(j);
    if (j < 0 || !slots[j].optional) break;
  }
  return out;
}

std::vector<int> NextSlots(const std::vector<PhoneSlot>& slots, int i) {
  std::vector<int> out;
  const int n = static_cast<int>(slots.size());
  for (int j = i + 1;; ++j) {
    out.push_back(j);
    if (j >= n || !slots[j].optional) break;
  }
  return out;
}

std::vector<Unit> MakeUnits(const AcousticModel& model, const std::vector<PhoneSlot>& slots) {
  std::vector<Unit> units;
  const int n = static_cast<int>(slots.size());
  auto context = [&](int j) { return j < 0 || j >= n ? model.silence() : slots[j].phones.front(); };
  for (int i = 0; i < n; ++i) {
    for (int phone : slots[i].phones) {
      for (int prev : PrevSlots(slots, i)) {
        for (int next : NextSlots(slots, i)) {
          Unit u{i, phone, prev, next, {}};
          u.hmm = model.Hmm(phone, context(prev), context(next), slots[i].position);
          units.push_back(u);
        }
      }
    }
  }
  return units;
}

// A state's ways in: (state, log transition) pairs; the self-loop is kept apart.
struct StateLinks {
  int column = 0;  // the senone's column in the scores
  float self = kNegInf;
  std::vector<std::pair<int, float>> in;
  bool entry = false;    // may be the first frame's state
  float exit = kNegInf;  // log probability of leaving the network from here (last slot)
};

std::vector<StateLinks> Link(const AcousticModel& model,
                             const std::vector<Unit>& units,
                             const SenoneScores& scores,
                             int n_slots) {
  std::unordered_map<int, int> column;
  for (size_t j = 0; j < scores.senones.size(); ++j)
    column[scores.senones[j]] = static_cast<int>(j);
  std::vector<StateLinks> states(units.size() * kStates);
  std::vector<std::vector<int>> of_slot(n_slots);  // the units of each slot
  for (size_t u = 0; u < units.size(); ++u) of_slot[units[u].slot].push_back(static_cast<int>(u));
  for (size_t u = 0; u < units.size(); ++u) {
    const Unit& unit = units[u];
    const int t = unit.hmm.tmat;
    for (int s = 0; s < kStates; ++s) {
      StateLinks& st = states[u * kStates + s];
      st.column = column.at(unit.hmm.senones[s]);
      st.self = model.LogTransition(t, s, s);
      for (int from = std::max(0, s - 2); from < s; ++from) {
        const float p = model.LogTransition(t, from, s);
        if (p > kNegInf) st.in.emplace_back(static_cast<int>(u * kStates + from), p);
      }
    }
    if (unit.next_slot >= n_slots) {
      for (int from = 1; from < kStates; ++from) {
        states[u * kStates + from].exit = model.LogTransition(t, from, kStates);
      }
    }
    StateLinks& first = states[u * kStates];
    first.entry = unit.prev_slot < 0;
    // Ways in from the units of the slot before, through their exits.
    if (unit.prev_slot < 0) continue;
    for (const int v : of_slot[unit.prev_slot]) {
      const Unit& before = units[v];
      if (before.next_slot != unit.slot) continue;
      for (int from = 1; from < kStates; ++from) {
        const float p = model.LogTransition(before.hmm.tmat, from, kStates);
        if (p > kNegInf) first.in.emplace_back(static_cast<int>(v * kStates + from), p);
      }
    }
  }
  return states;
}

}  // namespace

std::vector<int> NetworkSenones(const AcousticModel& model, const std::vector<PhoneSlot>& slots) {
  std::vector<int> out;
  for (const Unit& u : MakeUnits(model, slots)) {
    out.insert(out.end(), u.hmm.senones.begin(), u.hmm.senones.end());
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

Result<ViterbiPath> ForcedAlign(const AcousticModel& model,
                                const std::vector<PhoneSlot>& slots,
                                const SenoneScores& scores,
                                const ViterbiLimits& limits) {
  if (slots.empty()) return Status::Error("nothing to align");
  if (scores.frames == 0) return Status::Error("the audio is too short for the text (no frames)");
  const int n_slots = static_cast<int>(slots.size());
  const std::vector<Unit> units = MakeUnits(model, slots);
  const std::vector<StateLinks> states = Link(model, units, scores, n_slots);
  const int n = static_cast<int>(states.size());
  const int frames = scores.frames;
  if (static_cast<int64_t>(frames) * n > limits.max_cells) {
    return Status::Error("too long to align at once (" + std::to_string(frames) + " frames x " +
                         std::to_string(n) + " states)");
  }
  for (const StateLinks& s : states) EFASE_CHECK(s.in.size() < 255) << "too many ways into a state";

  std::vector<float> prev(n, kNegInf), cur(n, kNegInf);
  std::vector<uint8_t> back(static_cast<size_t>(frames) * n, 0);  // 0 self, k: in[k − 1]
  for (int s = 0; s < n; ++s) {
    if (states[s].entry) prev[s] = scores.at(0, states[s].column);
  }
  for (int t = 1; t < frames; ++t) {
    const float* emit = scores.values.data() + static_cast<size_t>(t) * scores.senones.size();
    uint8_t* way = back.data() + static_cast<size_t>(t) * n;
    for (int s = 0; s < n; ++s) {
      const StateLinks& st = states[s];
      float best = prev[s] + st.self;
      uint8_t code = 0;
      for (size_t k = 0; k < st.in.size(); ++k) {
        const float v = prev[st.in[k].first] + st.in[k].second;
        if (v > best) {
          best = v;
          code = static_cast<uint8_t>(k + 1);
        }
      }
      cur[s] = best == kNegInf ? kNegInf : best + emit[st.column];
      way[s] = code;
    }
    std::swap(prev, cur);
  }
  int last = -1;
  float best = kNegInf;
  for (int s = 0; s < n; ++s) {
    const float v = prev[s] + states[s].exit;
    if (v > best) {
      best = v;
      last = s;
    }
  }
  if (last < 0) {
    return Status::Error("the audio is too short for the text (" + std::to_string(frames) +
                         " frames of 10 ms for " + std::to_string(n_slots) + " phones)");
  }

  ViterbiPath path;
  path.score = best;
  path.slots.resize(n_slots);
  for (AlignedSlot& slot : path.slots) slot.present = false;
  for (int t = frames - 1, s = last; t >= 0; --t) {
    const Unit& unit = units[s / kStates];
    AlignedSlot& slot = path.slots[unit.slot];
    if (!slot.present) {
      slot.present = true;
      slot.phone = unit.phone;
      slot.end_frame = t + 1;
    }
    slot.first_frame = t;
    slot.acoustic += scores.at(t, states[s].column);
    if (t > 0) {
      const uint8_t code = back[static_cast<size_t>(t) * n + s];
      if (code > 0) s = states[s].in[code - 1].first;
    }
  }
  return path;
}

std::vector<int> BaseSenones(const AcousticModel& model) {
  std::vector<int> out;
  for (int p = 0; p < model.phone_count(); ++p) {
    const PhoneHmm hmm = model.BaseHmm(p);
    out.insert(out.end(), hmm.senones.begin(), hmm.senones.end());
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

std::vector<double> PhoneLoop(const AcousticModel& model,
                              const SenoneScores& scores,
                              double insertion_penalty) {
  const int phones = model.phone_count();
  const int n = phones * kStates;
  const int frames = scores.frames;
  if (frames == 0) return {0.0};
  std::unordered_map<int, int> column;
  for (size_t j = 0; j < scores.senones.size(); ++j)
    column[scores.senones[j]] = static_cast<int>(j);
  std::vector<int> col(n), tmat(phones);
  for (int p = 0; p < phones; ++p) {
    const PhoneHmm hmm = model.BaseHmm(p);
    tmat[p] = hmm.tmat;
    for (int s = 0; s < kStates; ++s) col[p * kStates + s] = column.at(hmm.senones[s]);
  }
  const float enter = static_cast<float>(insertion_penalty - std::log(phones));
  std::vector<float> prev(n, kNegInf), cur(n);
  std::vector<int16_t> back(static_cast<size_t>(frames) * n, -1);  // previous state
  for (int p = 0; p < phones; ++p) prev[p * kStates] = scores.at(0, col[p * kStates]) + enter;
  for (int t = 1; t < frames; ++t) {
    // The best way out of any phone at the previous frame.
    float exit_best = kNegInf;
    int exit_state = 0;
    for (int p = 0; p < phones; ++p) {
      for (int s = 1; s < kStates; ++s) {
        const float v = prev[p * kStates + s] + model.LogTransition(tmat[p], s, kStates);
        if (v > exit_best) {
          exit_best = v;
          exit_state = p * kStates + s;
        }
      }
    }
    int16_t* way = back.data() + static_cast<size_t>(t) * n;
    for (int p = 0; p < phones; ++p) {
      for (int s = 0; s < kStates; ++s) {
        const int i = p * kStates + s;
        float best = kNegInf;
        int from = -1;
        for (int f = std::max(0, s - 2); f <= s; ++f) {
          const float v = prev[p * kStates + f] + model.LogTransition(tmat[p], f, s);
          if (v > best) {
            best = v;
            from = p * kStates + f;
          }
        }
        if (s == 0 && exit_best + enter > best) {
          best = exit_best + enter;
          from = exit_state;
        }
        cur[i] = best == kNegInf ? kNegInf : best + scores.at(t, col[i]);
        way[i] = static_cast<int16_t>(from);
      }
    }
    std::swap(prev, cur);
  }
  int s = static_cast<int>(std::max_element(prev.begin(), prev.end()) - prev.begin());
  std::vector<double> cumulative(frames + 1, 0.0);
  std::vector<float> per_frame(frames);
  for (int t = frames - 1; t >= 0; --t) {
    per_frame[t] = scores.at(t, col[s]);
    if (t > 0) s = back[static_cast<size_t>(t) * n + s];
  }
  for (int t = 0; t < frames; ++t) cumulative[t + 1] = cumulative[t] + per_frame[t];
  return cumulative;
}

}  // namespace efase::align
