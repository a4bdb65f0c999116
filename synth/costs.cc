#include "synth/costs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <unordered_map>

#include <Eigen/Core>

#include "align/phone_features.h"
#include "align/phone_set.h"
#include "base/text.h"

namespace efase::synth {
namespace {

double SquaredDistance(const float* a, const float* b, int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) {
    const double d = double(a[i]) - b[i];
    s += d * d;
  }
  return s;
}

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace

Status CostOptions::Check() const {
  const std::pair<const char*, double> weights[] = {{"smoothing", smoothing},
                                                    {"no_predecessor_cost", no_predecessor_cost},
                                                    {"position", position},
                                                    {"velocity", velocity},
                                                    {"context", context},
                                                    {"duration", duration},
                                                    {"substitute", substitute},
                                                    {"emotion", emotion},
                                                    {"pause_place", pause_place},
                                                    {"lips", lips},
                                                    {"jaw", jaw},
                                                    {"cheeks", cheeks},
                                                    {"brows", brows}};
  for (const auto& [name, w] : weights) {
    if (!std::isfinite(w) || w < 0) {
      char buf[160];
      std::snprintf(
          buf, sizeof buf, "cost weight %s = %g: must be finite and not negative", name, w);
      return Status::Error(buf);
    }
  }
  return Status::Ok();
}

bool CostOptions::SameTransitions(const CostOptions& other) const {
  return smoothing == other.smoothing && no_predecessor_cost == other.no_predecessor_cost &&
         position == other.position && velocity == other.velocity && SameMarkerWeights(other);
}

bool CostOptions::HasMarkerWeights() const {
  return lips != 1.0 || jaw != 1.0 || cheeks != 1.0 || brows != 1.0;
}

bool CostOptions::SameMarkerWeights(const CostOptions& other) const {
  return lips == other.lips && jaw == other.jaw && cheeks == other.cheeks && brows == other.brows;
}

std::vector<double> CostOptions::MarkerWeights(const devices::MarkerLayout& layout) const {
  const std::pair<const char*, double> regions[] = {{"ULO", lips},
                                                    {"ULI", lips},
                                                    {"LLO", lips},
                                                    {"LLI", lips},
                                                    {"LC", lips},
                                                    {"CHIN", jaw},
                                                    {"JAW", jaw},
                                                    {"ML", jaw},
                                                    {"CHK", cheeks},
                                                    {"NL", cheeks},
                                                    {"BR", brows}};
  std::vector<double> out;
  for (const std::string& name : layout.names) {
    double w = 1.0;
    for (const auto& [prefix, weight] : regions) {
      if (name.rfind(prefix, 0) == 0) w = weight;
    }
    out.push_back(w);
  }
  return out;
}

Status ParseCostWeights(std::string_view spec, CostOptions& options) {
  CostOptions o = options;
  const std::pair<const char*, double*> fields[] = {{"smoothing", &o.smoothing},
                                                    {"no_predecessor_cost", &o.no_predecessor_cost},
                                                    {"position", &o.position},
                                                    {"velocity", &o.velocity},
                                                    {"context", &o.context},
                                                    {"duration", &o.duration},
                                                    {"substitute", &o.substitute},
                                                    {"emotion", &o.emotion},
                                                    {"pause_place", &o.pause_place},
                                                    {"lips", &o.lips},
                                                    {"jaw", &o.jaw},
                                                    {"cheeks", &o.cheeks},
                                                    {"brows", &o.brows}};
  for (std::string_view item : SplitFields(spec, ',')) {
    item = Trim(item);
    if (item.empty()) continue;
    const size_t eq = item.find('=');
    const std::string_view name = Trim(item.substr(0, eq));
    const std::optional<double> value =
        eq == std::string_view::npos ? std::nullopt : ParseDouble(Trim(item.substr(eq + 1)));
    double* field = nullptr;
    for (const auto& [n, f] : fields) {
      if (name == n) field = f;
    }
    if (field == nullptr) {
      return Status::Error("cost weight \"" + Printable(name) +
                           "\": expected smoothing, no_predecessor_cost, position, velocity, "
                           "context, duration, substitute, emotion, pause_place, lips, jaw, "
                           "cheeks or brows");
    }
    if (!value) return Status::Error("cost weight " + std::string(name) + ": expected =NUMBER");
    *field = *value;
  }
  EFASE_RETURN_IF_ERROR(o.Check());
  options = o;
  return Status::Ok();
}

double DirectSmoothingCost(const NodeLibrary& library, int from, int to, const CostOptions& o) {
  const int pre = library.node(to).predecessor;
  if (pre < 0) return o.no_predecessor_cost;
  if (pre == from) return 0;
  return SquaredDistance(library.signature(from), library.signature(pre), library.signature_size());
}

double PositionVelocityCost(const NodeLibrary& library, int from, int to, const CostOptions& o) {
  const int k = library.dims();
  return o.position * SquaredDistance(library.first(to), library.predicted(from), k) +
         o.velocity * SquaredDistance(library.first_velocity(to), library.last_velocity(from), k);
}

double TransitionCost(const NodeLibrary& library, int from, int to, const CostOptions& o) {
  return o.smoothing * DirectSmoothingCost(library, from, to, o) +
         PositionVelocityCost(library, from, to, o);
}

int PhoneIndex(std::string_view phone) {
  static const std::unordered_map<std::string_view, int> index = [] {
    std::unordered_map<std::string_view, int> m;
    const std::vector<std::string>& phones = align::FestivalPhones();
    for (size_t i = 0; i < phones.size(); ++i) m.emplace(phones[i], static_cast<int>(i));
    return m;
  }();
  auto it = index.find(phone);
  return it == index.end() ? -1 : it->second;
}

double PhoneSimilarity(int a, int b) {
  static const std::vector<std::vector<float>> table = [] {
    const std::vector<std::string>& phones = align::FestivalPhones();
    std::vector<std::vector<float>> t(phones.size(), std::vector<float>(phones.size()));
    for (size_t i = 0; i < phones.size(); ++i) {
      for (size_t j = 0; j < phones.size(); ++j)
        t[i][j] = static_cast<float>(align::PhoneSimilarity(phones[i], phones[j]));
    }
    return t;
  }();
  if (a < 0 || b < 0) return 0;
  return table[a][b];
}

double ObservationCost(const Utterance& u,
                       const MotionNode& node,
                       bool substitute,
                       const CostOptions& o) {
  return ObservationCost(u,
                         PhoneIndex(u.prev),
                         PhoneIndex(u.next),
                         node,
                         PhoneIndex(node.prev_phone),
                         PhoneIndex(node.next_phone),
                         substitute,
                         o);
}

double ObservationCost(const Utterance& u,
                       int u_prev,
                       int u_next,
                       const MotionNode& node,
                       int node_prev,
                       int node_next,
                       bool substitute,
                       const CostOptions& o) {
  double cost = substitute ? o.substitute : 0.0;
  const double target = u.end_s - u.start_s;
  const double have = node.end_s - node.start_s;
  const double r = target > 0 && have > 0 ? std::log(target / have) : 0.0;
  if (node.phone == "pau") {
    // A pause's place in the sentence: at its start (nothing before), its end (nothing after),
    // or between words. A breath before the next phrase is not how a sentence ends.
    static const int kPause = PhoneIndex("pau");
    const int place_u = (u_prev == kPause ? 1 : 0) + (u_next == kPause ? 2 : 0);
    const int place_node = (node_prev == kPause ? 1 : 0) + (node_next == kPause ? 2 : 0);
    if (place_u != place_node) cost += o.pause_place;
    // Stretched or squeezed past twice or half its length, a pause moves unlike one.
    if (std::fabs(r) > std::log(2.0)) cost += o.pause_place;
  }
  cost += o.context *
          ((1.0 - PhoneSimilarity(u_prev, node_prev)) + (1.0 - PhoneSimilarity(u_next, node_next)));
  return cost + o.duration * r * r;
}

double EmotionPenalty(const Utterance& u, const MotionNode& node, const CostOptions& o) {
  return node.emotion == u.emotion ? 0.0 : o.emotion;
}

void TransitionMatrix(const NodeLibrary& library,
                      const std::vector<int>& from,
                      const std::vector<int>& to,
                      const CostOptions& o,
                      float* out) {
  const int s = library.signature_size();
  const int k = library.dims();
  const int width = s + 2 * k;
  const int rows = static_cast<int>(from.size());
  const int cols = static_cast<int>(to.size());
  if (rows == 0 || cols == 0) return;
  const float ws = static_cast<float>(std::sqrt(o.smoothing));
  const float wp = static_cast<float>(std::sqrt(o.position));
  const float wv = static_cast<float>(std::sqrt(o.velocity));
  // Left rows: [ws·sig(a), wp·predicted(a), wv·v_last(a)]; right rows: [ws·sig(pre(b)) or 0,
  // wp·first(b), wv·v_first(b)].
  RowMatrix left(rows, width), right(cols, width);
  Eigen::VectorXf left_all(rows), left_junction(rows);
  for (int r = 0; r < rows; ++r) {
    const int a = from[r];
    float* row = left.row(r).data();
    for (int i = 0; i < s; ++i) row[i] = ws * library.signature(a)[i];
    for (int i = 0; i < k; ++i) row[s + i] = wp * library.predicted(a)[i];
    for (int i = 0; i < k; ++i) row[s + k + i] = wv * library.last_velocity(a)[i];
    left_all[r] = left.row(r).squaredNorm();
    left_junction[r] = left.row(r).tail(2 * k).squaredNorm();
  }
  const float no_pre = static_cast<float>(o.smoothing * o.no_predecessor_cost);
  // Per column: 1 when the node has a captured predecessor (its smoothing part counts), else 0
  // and the constant smoothing cost instead.
  std::vector<float> has_pre(cols), column(cols);
  for (int c = 0; c < cols; ++c) {
    const int b = to[c];
    const int pre = library.node(b).predecessor;
    has_pre[c] = pre >= 0 ? 1.0f : 0.0f;
    float* row = right.row(c).data();
    for (int i = 0; i < s; ++i) row[i] = pre >= 0 ? ws * library.signature(pre)[i] : 0.0f;
    for (int i = 0; i < k; ++i) row[s + i] = wp * library.first(b)[i];
    for (int i = 0; i < k; ++i) row[s + k + i] = wv * library.first_velocity(b)[i];
    column[c] = right.row(c).squaredNorm() + (pre >= 0 ? 0.0f : no_pre);
  }
  Eigen::Map<RowMatrix> m(out, rows, cols);
  m.noalias() = left * right.transpose();
  for (int r = 0; r < rows; ++r) {
    float* row = out + static_cast<size_t>(r) * cols;
    const float junction = left_junction[r];
    const float smoothing = left_all[r] - left_junction[r];
    for (int c = 0; c < cols; ++c) {
      const float v = junction + has_pre[c] * smoothing + column[c] - 2.0f * row[c];
      row[c] = std::max(v, 0.0f);
    }
  }
  // Where `from` holds a node's captured predecessor the smoothing cost is exactly zero.
  for (int c = 0; c < cols; ++c) {
    const int pre = library.node(to[c]).predecessor;
    if (pre < 0) continue;
    auto it = std::lower_bound(from.begin(), from.end(), pre);
    if (it != from.end() && *it == pre) {
      const int r = static_cast<int>(it - from.begin());
      out[static_cast<size_t>(r) * cols + c] =
          static_cast<float>(PositionVelocityCost(library, pre, to[c], o));
    }
  }
}

}  // namespace efase::synth
