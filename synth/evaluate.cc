#include "synth/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "align/formats.h"
#include "base/plot.h"
#include "devices/motion_file.h"

#include "store/alignments.h"

namespace efase::synth {
namespace {

using nlohmann::json;

// A held-out take: what synthesis gets and what it is measured against.
struct HeldOut {
  std::string take, sentence, emotion, actor;
  std::vector<align::Interval> phones;
  std::vector<float> captured;  // frames × database markers × 3, mm, database head frame
  int64_t frames = 0;
  std::vector<bool> pause;  // per frame: inside a pause
};

// Marks the frames of `h` (at `rate` Hz) that lie inside its pauses.
void MarkPauses(HeldOut& h, double rate) {
  h.pause.assign(static_cast<size_t>(h.frames), false);
  for (const align::Interval& p : h.phones) {
    if (p.label != "pau") continue;
    const auto a = std::max<int64_t>(0, static_cast<int64_t>(std::ceil(p.start * rate)));
    const auto b = std::min<int64_t>(h.frames, static_cast<int64_t>(std::ceil(p.end * rate)));
    for (int64_t f = a; f < b; ++f) h.pause[static_cast<size_t>(f)] = true;
  }
}

// `other`'s frames on `h`'s timeline: each of h's phones takes the frames of the phone in the
// same place of `other`, stretched to its length (linear between frames). Empty unless both have
// as many phones with their pauses in the same places (an alignment may call one phone by a
// look-alike's name; it is still the same place in the line).
std::vector<float> OnTimeline(const HeldOut& h, const HeldOut& other, int markers, double rate) {
  if (h.phones.empty() || h.phones.size() != other.phones.size() || other.frames < 2) return {};
  for (size_t i = 0; i < h.phones.size(); ++i) {
    if ((h.phones[i].label == "pau") != (other.phones[i].label == "pau")) return {};
  }
  const size_t per_frame = static_cast<size_t>(markers) * 3;
  std::vector<float> out(static_cast<size_t>(h.frames) * per_frame);
  size_t i = 0;
  for (int64_t f = 0; f < h.frames; ++f) {
    const double t = static_cast<double>(f) / rate;
    while (i + 1 < h.phones.size() && t >= h.phones[i].end) ++i;
    const align::Interval& a = h.phones[i];
    const align::Interval& b = other.phones[i];
    const double u = a.end > a.start ? std::clamp((t - a.start) / (a.end - a.start), 0.0, 1.0) : 0;
    const double x = std::clamp(
        (b.start + u * (b.end - b.start)) * rate, 0.0, static_cast<double>(other.frames - 1));
    const auto f0 = std::min<int64_t>(static_cast<int64_t>(x), other.frames - 2);
    const double w = x - static_cast<double>(f0);
    const float* p = other.captured.data() + static_cast<size_t>(f0) * per_frame;
    float* q = out.data() + static_cast<size_t>(f) * per_frame;
    for (size_t k = 0; k < per_frame; ++k) {
      q[k] = static_cast<float>((1 - w) * p[k] + w * p[k + per_frame]);
    }
  }
  return out;
}

bool IsLip(const std::string& name) {
  return name.rfind("ULO", 0) == 0 || name.rfind("LLO", 0) == 0 || name.rfind("LC", 0) == 0;
}

// Every take of the session file (none without one), read once.
Result<std::vector<json>> SessionTakes(const std::string& session_path) {
  if (session_path.empty()) return std::vector<json>();
  std::ifstream in(session_path);
  if (!in) return Status::Error(session_path + ": cannot open");
  json session;
  try {
    session = json::parse(in);
  } catch (const json::exception& e) {
    return Status::Error(session_path + ": not JSON (" + std::string(e.what()) + ")");
  }
  if (!session.contains("takes") || !session["takes"].is_array()) {
    return Status::Error(session_path + ": no \"takes\" list");
  }
  return std::vector<json>(session["takes"].begin(), session["takes"].end());
}

std::string EmotionOf(const devices::TakeMetadata& meta) {
  return meta.emotion ? std::string(devices::EmotionName(*meta.emotion)) : "neutral";
}

// The rigid motion (R, t) that best maps `from` onto `to` (points × 3, rows), Kabsch.
void RigidFit(const Eigen::MatrixX3d& from,
              const Eigen::MatrixX3d& to,
              Eigen::Matrix3d& r,
              Eigen::RowVector3d& t) {
  const Eigen::RowVector3d a = from.colwise().mean();
  const Eigen::RowVector3d b = to.colwise().mean();
  const Eigen::Matrix3d h = (from.rowwise() - a).transpose() * (to.rowwise() - b);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d(2, 2) = -1;
  r = svd.matrixV() * d * svd.matrixU().transpose();
  t = b - a * r.transpose();
}

Result<HeldOut> FromSession(const json& entry,
                            const std::string& session_path,
                            const NodeLibrary& library) {
  HeldOut h;
  h.take = entry.value("id", "");
  h.sentence = entry.value("sentence", "");
  h.emotion = entry.value("emotion", "neutral");
  h.actor = entry.value("actor", "");
  const std::filesystem::path dir = std::filesystem::path(session_path).parent_path();
  const json truth = entry.value("truth", json::object());
  const std::string lab = truth.value("lab", entry.value("lab", ""));
  const std::string c3d = truth.value("c3d", "");
  if (lab.empty() || c3d.empty()) {
    return Status::Error(session_path + ": take \"" + h.take +
                         "\" has no truth.c3d and alignment to measure against");
  }
  Result<align::ReadResult> read = align::ReadAlignmentFile((dir / lab).string());
  if (!read.ok()) return read.status();
  h.phones = read.value().alignment.phones;
  Result<devices::Take> take = devices::ReadMotionFile((dir / c3d).string());
  if (!take.ok()) return take.status();
  EFASE_RETURN_IF_ERROR(devices::ConvertToMillimetres(take.value()));
  const devices::MarkerLayout& layout = library.layout();
  const int m = layout.size();
  h.frames = take.value().frames();
  h.captured.assign(static_cast<size_t>(h.frames) * m * 3, 0.0f);
  std::vector<int> source(m);
  for (int k = 0; k < m; ++k) {
    std::optional<int> s = take.value().layout.Find(layout.names[k]);
    if (!s) return Status::Error((dir / c3d).string() + ": no marker " + layout.names[k]);
    source[k] = *s;
  }
  // Into the database's head frame: the mean shape fitted rigidly onto the database's mean.
  Eigen::MatrixX3d mean_shape = Eigen::MatrixX3d::Zero(m, 3), db_mean(m, 3);
  std::vector<int> counts(m, 0);
  for (int64_t f = 0; f < h.frames; ++f) {
    const float* p = take.value().frame(f);
    for (int k = 0; k < m; ++k) {
      const float* q = p + 3 * source[k];
      if (!std::isfinite(q[0])) continue;
      mean_shape.row(k) += Eigen::RowVector3d(q[0], q[1], q[2]);
      ++counts[k];
    }
  }
  for (int k = 0; k < m; ++k) {
    mean_shape.row(k) /= std::max(counts[k], 1);
    db_mean.row(k) = library.basis().mean.segment<3>(3 * k).transpose();
  }
  Eigen::Matrix3d r;
  Eigen::RowVector3d t;
  RigidFit(mean_shape, db_mean, r, t);
  for (int64_t f = 0; f < h.frames; ++f) {
    const float* p = take.value().frame(f);
    for (int k = 0; k < m; ++k) {
      const float* q = p + 3 * source[k];
      const Eigen::RowVector3d x = Eigen::RowVector3d(q[0], q[1], q[2]) * r.transpose() + t;
      for (int c = 0; c < 3; ++c)
        h.captured[(static_cast<size_t>(f) * m + k) * 3 + c] = static_cast<float>(x[c]);
    }
  }
  return h;
}

Result<HeldOut> FromStore(store::Store& store, const store::TakeSummary& summary) {
  HeldOut h;
  h.take = summary.meta.id;
  h.sentence = summary.meta.sentence_id;
  h.emotion = EmotionOf(summary.meta);
  h.actor = summary.meta.actor;
  Result<align::Alignment> alignment = store::LoadAlignmentRevision(store, h.take, 0);
  if (!alignment.ok()) return alignment.status();
  h.phones = alignment.value().phones;
  store::LoadParts parts;
  parts.raw = false;
  parts.poses = false;
  parts.attachments = false;
  Result<store::TakeRecord> record = store.LoadTake(h.take, parts);
  if (!record.ok()) return record.status();
  if (record.value().state != store::TakeState::kClean) {
    return Status::Error("take \"" + h.take + "\" is not cleaned yet");
  }
  h.captured.assign(record.value().clean.begin(), record.value().clean.end());
  h.frames = summary.frames;
  return h;
}

double Correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = std::min(a.size(), b.size());
  if (n < 2) return 0;
  double ma = 0, mb = 0;
  for (size_t i = 0; i < n; ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= n;
  mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

// Correlation of two 3-D trajectories (flattened x, y, z per sample) about their own means, per
// coordinate, pooled.
double TrajectoryCorrelation(const std::vector<double>& a, const std::vector<double>& b) {
  double sab = 0, saa = 0, sbb = 0;
  const size_t n = a.size() / 3;
  if (n == 0) return 0.0;
  for (int c = 0; c < 3; ++c) {
    double ma = 0, mb = 0;
    for (size_t i = 0; i < n; ++i) {
      ma += a[3 * i + c];
      mb += b[3 * i + c];
    }
    ma /= n;
    mb /= n;
    for (size_t i = 0; i < n; ++i) {
      sab += (a[3 * i + c] - ma) * (b[3 * i + c] - mb);
      saa += (a[3 * i + c] - ma) * (a[3 * i + c] - ma);
      sbb += (b[3 * i + c] - mb) * (b[3 * i + c] - mb);
    }
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

// Squared-error sums, kept so that means over takes weigh every frame alike. The counts are of
// samples, fractional where several captures' sums were averaged into one take's (Scale).
struct Sums {
  std::vector<double> squared;                   // per marker
  std::vector<double> count;                     // per marker
  double speech_squared = 0, pause_squared = 0;  // over all markers
  double speech_count = 0, pause_count = 0;

  void Scale(double f) {
    for (double& x : squared) x *= f;
    for (double& x : count) x *= f;
    speech_squared *= f;
    pause_squared *= f;
    speech_count *= f;
    pause_count *= f;
  }
};

MethodScore Score(const std::string& method,
                  const std::vector<float>& synthesized,
                  int64_t synth_frames,
                  const HeldOut& h,
                  int markers,
                  const std::vector<bool>& lip,
                  int lip_marker,
                  int cheek_marker,
                  Sums& sums) {
  MethodScore s;
  s.method = method;
  const int64_t frames = std::min(synth_frames, h.frames);
  s.marker_rmse_mm.assign(markers, 0.0);
  s.marker_correlation.assign(markers, 0.0);
  sums.squared.assign(markers, 0.0);
  sums.count.assign(markers, 0);
  double all = 0, lips = 0, all_n = 0, lips_n = 0;
  std::vector<double> lip_syn, lip_cap, cheek_syn, cheek_cap;
  for (int k = 0; k < markers; ++k) {
    std::vector<double> a, b;  // 3-D trajectories about their means, flattened
    for (int64_t f = 0; f < frames; ++f) {
      const float* p = &synthesized[(static_cast<size_t>(f) * markers + k) * 3];
      const float* q = &h.captured[(static_cast<size_t>(f) * markers + k) * 3];
      if (!std::isfinite(q[0]) || !std::isfinite(p[0])) continue;
      double d2 = 0;
      for (int c = 0; c < 3; ++c) d2 += (double(p[c]) - q[c]) * (double(p[c]) - q[c]);
      sums.squared[k] += d2;
      ++sums.count[k];
      if (static_cast<size_t>(f) < h.pause.size() && h.pause[static_cast<size_t>(f)]) {
        sums.pause_squared += d2;
        ++sums.pause_count;
      } else {
        sums.speech_squared += d2;
        ++sums.speech_count;
      }
      for (int c = 0; c < 3; ++c) {
        a.push_back(p[c]);
        b.push_back(q[c]);
      }
      if (k == lip_marker) {
        lip_syn.push_back(p[1]);
        lip_cap.push_back(q[1]);
      }
      if (k == cheek_marker) {
        cheek_syn.push_back(p[1]);
        cheek_cap.push_back(q[1]);
      }
    }
    s.marker_correlation[k] = TrajectoryCorrelation(a, b);
    s.marker_rmse_mm[k] = sums.count[k] > 0 ? std::sqrt(sums.squared[k] / sums.count[k]) : 0.0;
    all += sums.squared[k];
    all_n += sums.count[k];
    if (lip[k]) {
      lips += sums.squared[k];
      lips_n += sums.count[k];
    }
  }
  s.rmse_mm = all_n > 0 ? std::sqrt(all / all_n) : 0.0;
  s.lip_rmse_mm = lips_n > 0 ? std::sqrt(lips / lips_n) : 0.0;
  s.speech_rmse_mm = sums.speech_count > 0 ? std::sqrt(sums.speech_squared / sums.speech_count) : 0;
  s.pause_rmse_mm = sums.pause_count > 0 ? std::sqrt(sums.pause_squared / sums.pause_count) : 0;
  s.lip_vertical_correlation = Correlation(lip_syn, lip_cap);
  s.cheek_vertical_correlation = Correlation(cheek_syn, cheek_cap);
  return s;
}

// The vertical (y) trajectories of the cheek and lip markers, captured against the search's.
Status PlotTake(const std::string& path,
                const HeldOut& h,
                const std::vector<float>& synthesized,
                int64_t synth_frames,
                const std::vector<std::string>& names,
                int cheek,
                int lip,
                double rate) {
  const int markers = static_cast<int>(names.size());
  Plot plot;
  plot.width = 1200;
  plot.sample_rate = rate;
  plot.title = "take " + h.take + (h.emotion.empty() ? "" : " (" + h.emotion + ")") + ": " +
               names[static_cast<size_t>(cheek)] + " and " + names[static_cast<size_t>(lip)] +
               " y, captured vs synthesized (dp)";
  plot.marks_name = "phone starts";
  const int64_t frames = std::min(synth_frames, h.frames);
  for (int k : {cheek, lip}) {
    const std::string& name = names[static_cast<size_t>(k)];
    PlotBand band;
    band.label = name + " y";
    band.unit = "mm";
    PlotTrace captured{{}, {90, 90, 90}, "captured " + name + " y"};
    PlotTrace synth{{}, {200, 40, 40}, "synthesized (dp) " + name + " y"};
    for (int64_t f = 0; f < frames; ++f) {
      captured.values.push_back(h.captured[(static_cast<size_t>(f) * markers + k) * 3 + 1]);
      synth.values.push_back(synthesized[(static_cast<size_t>(f) * markers + k) * 3 + 1]);
    }
    band.traces = {captured, synth};
    band.min_range = 2.0;
    plot.bands.push_back(std::move(band));
  }
  for (const align::Interval& p : h.phones) {
    if (p.label == "pau") {
      plot.spans.push_back({p.start * rate, p.end * rate, {235, 235, 235}, "pause"});
    } else {
      plot.marks.push_back(p.start * rate);
    }
  }
  return WritePlot(path, plot);
}

json ScoreJson(const MethodScore& s) {
  return {{"rmse_mm", s.rmse_mm},
          {"speech_rmse_mm", s.speech_rmse_mm},
          {"pause_rmse_mm", s.pause_rmse_mm},
          {"floor_ratio", s.floor_ratio},
          {"lip_rmse_mm", s.lip_rmse_mm},
          {"lip_vertical_correlation", s.lip_vertical_correlation},
          {"cheek_vertical_correlation", s.cheek_vertical_correlation},
          {"cost", s.cost}};
}

// The methods compared: the paper's search, the search with pause nodes, the search without the
// position-velocity cost, a greedy and a random choice of nodes.
struct Method {
  std::string name;
  SynthesisOptions options;
};

std::vector<Method> Methods(const SynthesisOptions& synthesis) {
  std::vector<Method> methods;
  methods.push_back({"dp", synthesis});
  SynthesisOptions pauses = synthesis;
  pauses.pause_nodes = true;
  methods.push_back({"dp_pauses", pauses});
  SynthesisOptions no_pvc = synthesis;
  no_pvc.costs.position = 0;
  no_pvc.costs.velocity = 0;
  methods.push_back({"dp_no_pvc", no_pvc});
  SynthesisOptions greedy = synthesis;
  greedy.method = SearchMethod::kGreedy;
  methods.push_back({"greedy", greedy});
  SynthesisOptions random = synthesis;
  random.method = SearchMethod::kRandom;
  methods.push_back({"random", random});
  return methods;
}

// The held-out takes: the sentences they speak (which the library leaves out) and, for those not
// in the store, their session entries.
struct HeldOutTakes {
  std::map<std::string, store::TakeSummary> in_store;
  std::vector<json> entries;  // per take; null for the store's
  std::set<std::string> sentences;
  std::set<std::string> actors;     // the held-out takes'
  std::vector<json> session_takes;  // every take of the session, when there is one
};

Result<HeldOutTakes> FindHeldOut(store::Store& store, const EvalOptions& options) {
  Result<std::vector<store::TakeSummary>> summaries = store.ListTakes();
  if (!summaries.ok()) return summaries.status();
  HeldOutTakes held;
  for (const store::TakeSummary& s : summaries.value()) held.in_store[s.meta.id] = s;
  Result<std::vector<json>> session = SessionTakes(options.session_path);
  if (!session.ok()) return session.status();
  held.session_takes = std::move(session).value();
  held.entries.resize(options.takes.size());
  for (size_t i = 0; i < options.takes.size(); ++i) {
    const std::string& id = options.takes[i];
    auto s = held.in_store.find(id);
    if (s != held.in_store.end()) {
      held.sentences.insert(s->second.meta.sentence_id);
      held.actors.insert(s->second.meta.actor);
      continue;
    }
    auto entry = std::find_if(held.session_takes.begin(),
                              held.session_takes.end(),
                              [&](const json& t) { return t.value("id", "") == id; });
    if (entry == held.session_takes.end()) {
      return Status::Error("take \"" + id + "\" is neither in the database nor in the session");
    }
    held.entries[i] = *entry;
    held.sentences.insert(entry->value("sentence", ""));
    held.actors.insert(entry->value("actor", ""));
  }
  return held;
}

// The other captures of `h`'s line (the same sentence, emotion and actor), from where `h` came:
// the database's cleaned takes, or the session's.
std::vector<HeldOut> OtherCaptures(store::Store& store,
                                   const HeldOutTakes& held,
                                   const HeldOut& h,
                                   bool from_store,
                                   const std::string& session_path,
                                   const NodeLibrary& library) {
  std::vector<HeldOut> out;
  if (h.sentence.empty()) return out;
  if (from_store) {
    for (const auto& [id, summary] : held.in_store) {
      if (id == h.take || summary.meta.sentence_id != h.sentence ||
          EmotionOf(summary.meta) != h.emotion || summary.meta.actor != h.actor) {
        continue;
      }
      Result<HeldOut> other = FromStore(store, summary);
      if (other.ok()) out.push_back(std::move(*other));  // one not cleaned yet is no capture
    }
    return out;
  }
  for (const json& e : held.session_takes) {
    if (e.value("id", "") == h.take || e.value("sentence", "") != h.sentence ||
        e.value("emotion", "neutral") != h.emotion || e.value("actor", "") != h.actor) {
      continue;
    }
    Result<HeldOut> other = FromSession(e, session_path, library);
    if (other.ok()) out.push_back(std::move(*other));  // one without its truth is no capture
  }
  return out;
}

void AddSums(Sums& into, const Sums& s) {
  if (into.squared.empty()) {
    into = s;
    return;
  }
  for (size_t k = 0; k < s.squared.size(); ++k) {
    into.squared[k] += s.squared[k];
    into.count[k] += s.count[k];
  }
  into.speech_squared += s.speech_squared;
  into.speech_count += s.speech_count;
  into.pause_squared += s.pause_squared;
  into.pause_count += s.pause_count;
}

// The markers a score needs: the lips', and the two whose vertical motion is correlated.
struct ScoredMarkers {
  std::vector<bool> lip;
  int lip_marker = 0;
  int cheek = 0;
};

// One held-out take against every method and the motionless average face (`average`, one
// frame); each method's sums go to `totals`.
Result<TakeEval> EvaluateTake(const HeldOut& h,
                              const std::vector<Method>& methods,
                              std::vector<std::unique_ptr<Synthesizer>>& synthesizers,
                              const std::vector<float>& average,
                              const ScoredMarkers& scored,
                              const NodeLibrary& library,
                              const std::string& plot_dir,
                              std::vector<std::vector<Sums>>& totals) {
  const int markers = library.layout().size();
  TakeEval te;
  te.take = h.take;
  te.sentence = h.sentence;
  te.emotion = h.emotion;
  te.frames = h.frames;
  SynthesisInput input;
  input.phones = h.phones;
  input.emotions = {{h.emotion, 0, h.phones.empty() ? 0.0 : h.phones.back().end}};
  std::vector<float> dp_markers;
  int64_t dp_frames = 0;
  for (size_t m = 0; m < methods.size(); ++m) {
    Result<Synthesis> s = synthesizers[m]->Synthesize(input);
    if (!s.ok()) return s.status().WithContext("take \"" + h.take + "\"");
    Sums sums;
    MethodScore score = Score(methods[m].name,
                              {s.value().take.xyz.begin(), s.value().take.xyz.end()},
                              s.value().take.frames(),
                              h,
                              markers,
                              scored.lip,
                              scored.lip_marker,
                              scored.cheek,
                              sums);
    score.cost = s.value().cost.total;
    te.methods.push_back(std::move(score));
    totals[m].push_back(std::move(sums));
    if (m == 0) {
      dp_markers.assign(s.value().take.xyz.begin(), s.value().take.xyz.end());
      dp_frames = s.value().take.frames();
    }
  }
  std::vector<float> still;
  for (int64_t f = 0; f < h.frames; ++f) still.insert(still.end(), average.begin(), average.end());
  Sums sums;
  te.methods.push_back(Score("average_face",
                             still,
                             h.frames,
                             h,
                             markers,
                             scored.lip,
                             scored.lip_marker,
                             scored.cheek,
                             sums));
  totals[methods.size()].push_back(std::move(sums));
  if (!plot_dir.empty()) {
    std::filesystem::create_directories(plot_dir);
    te.plot = (std::filesystem::path(plot_dir) / (h.take + ".png")).string();
    EFASE_RETURN_IF_ERROR(PlotTake(te.plot,
                                   h,
                                   dp_markers,
                                   dp_frames,
                                   library.layout().names,
                                   scored.cheek,
                                   scored.lip_marker,
                                   library.rate_hz()));
  }
  return te;
}

// The RMS errors of the frames of all of `sums` together: over everything, the lips, speech and
// pauses, and per marker, into `out`.
void PoolErrors(const std::vector<const Sums*>& sums,
                const std::vector<bool>& lip,
                MethodScore& out) {
  const int markers = static_cast<int>(lip.size());
  out.marker_rmse_mm.assign(markers, 0.0);
  double all = 0, lips = 0, speech = 0, pause = 0;
  double all_n = 0, lips_n = 0, speech_n = 0, pause_n = 0;
  for (const Sums* s : sums) {
    speech += s->speech_squared;
    speech_n += s->speech_count;
    pause += s->pause_squared;
    pause_n += s->pause_count;
  }
  for (int k = 0; k < markers; ++k) {
    double sq = 0, n = 0;
    for (const Sums* s : sums) {
      sq += s->squared[k];
      n += s->count[k];
    }
    out.marker_rmse_mm[k] = n > 0 ? std::sqrt(sq / n) : 0.0;
    all += sq;
    all_n += n;
    if (lip[k]) {
      lips += sq;
      lips_n += n;
    }
  }
  auto rms = [](double sq, double n) { return n > 0 ? std::sqrt(sq / n) : 0.0; };
  out.rmse_mm = rms(all, all_n);
  out.lip_rmse_mm = rms(lips, lips_n);
  out.speech_rmse_mm = rms(speech, speech_n);
  out.pause_rmse_mm = rms(pause, pause_n);
}

std::vector<const Sums*> Pointers(const std::vector<Sums>& sums) {
  std::vector<const Sums*> out;
  for (const Sums& s : sums) out.push_back(&s);
  return out;
}

// The repetition floor of `h`: its other captures on its timeline, scored together (correlations
// averaged over them); none when no capture has its phones. The pooled sums, averaged over the
// captures, go to `sums`, the number of captures used to `used`.
std::optional<MethodScore> Floor(const HeldOut& h,
                                 const std::vector<HeldOut>& others,
                                 const ScoredMarkers& scored,
                                 const NodeLibrary& library,
                                 Sums& sums,
                                 int& used) {
  const int markers = library.layout().size();
  MethodScore floor;
  floor.method = "floor";
  floor.marker_correlation.assign(markers, 0.0);
  std::vector<MethodScore> each;
  for (const HeldOut& other : others) {
    const std::vector<float> warped = OnTimeline(h, other, markers, library.rate_hz());
    if (warped.empty()) continue;
    Sums s;
    each.push_back(Score(
        "floor", warped, h.frames, h, markers, scored.lip, scored.lip_marker, scored.cheek, s));
    AddSums(sums, s);
  }
  used = static_cast<int>(each.size());
  if (each.empty()) return std::nullopt;
  PoolErrors({&sums}, scored.lip, floor);
  // One take's frames count once in a mean over takes, however many captures measured them.
  sums.Scale(1.0 / used);
  for (const MethodScore& e : each) {
    floor.lip_vertical_correlation += e.lip_vertical_correlation / used;
    floor.cheek_vertical_correlation += e.cheek_vertical_correlation / used;
    for (int k = 0; k < markers; ++k) floor.marker_correlation[k] += e.marker_correlation[k] / used;
  }
  return floor;
}

// Method `m` over all takes: RMSE over every frame of every take, correlations and costs averaged
// over takes.
MethodScore MeanScore(size_t m,
                      const std::vector<Sums>& totals,
                      const std::vector<TakeEval>& takes,
                      const std::vector<bool>& lip) {
  const int markers = static_cast<int>(lip.size());
  MethodScore mean;
  mean.method = takes[0].methods[m].method;
  mean.marker_correlation.assign(markers, 0.0);
  PoolErrors(Pointers(totals), lip, mean);
  for (const TakeEval& te : takes) {
    const MethodScore& s = te.methods[m];
    const double n = static_cast<double>(takes.size());
    mean.lip_vertical_correlation += s.lip_vertical_correlation / n;
    mean.cheek_vertical_correlation += s.cheek_vertical_correlation / n;
    mean.cost += s.cost / n;
    for (int k = 0; k < markers; ++k) mean.marker_correlation[k] += s.marker_correlation[k] / n;
  }
  return mean;
}

// Over the takes that have a repetition floor: the floor pooled, and each method's error over the
// same takes as a multiple of it.
void MeanFloor(const std::vector<std::vector<Sums>>& totals,
               const std::vector<Sums>& floor_sums,
               const std::vector<bool>& lip,
               EvalReport& report) {
  std::vector<const Sums*> floors;
  std::vector<size_t> takes;
  MethodScore floor;
  floor.method = "floor";
  for (size_t i = 0; i < report.takes.size(); ++i) {
    const std::optional<MethodScore>& f = report.takes[i].floor;
    if (!f) continue;
    floors.push_back(&floor_sums[i]);
    takes.push_back(i);
  }
  if (takes.empty()) return;
  PoolErrors(floors, lip, floor);
  for (const size_t i : takes) {
    const double n = static_cast<double>(takes.size());
    floor.lip_vertical_correlation += report.takes[i].floor->lip_vertical_correlation / n;
    floor.cheek_vertical_correlation += report.takes[i].floor->cheek_vertical_correlation / n;
  }
  for (size_t m = 0; m < totals.size(); ++m) {
    std::vector<const Sums*> same;
    for (const size_t i : takes) same.push_back(&totals[m][i]);
    MethodScore over_same;
    PoolErrors(same, lip, over_same);
    if (floor.rmse_mm > 0) report.mean[m].floor_ratio = over_same.rmse_mm / floor.rmse_mm;
  }
  report.floor = floor;
  report.floor_takes = static_cast<int>(takes.size());
}

// The library `options` ask for, without the held-out sentences: the held-out takes' actor by
// default where the database has several, the target's own nodes cut to `own_share` of its
// sentences.
Result<ActorLibrary> EvalLibrary(store::Store& store,
                                 const EvalOptions& options,
                                 const HeldOutTakes& held,
                                 EvalReport& report) {
  if (!(options.own_share > 0 && options.own_share <= 1)) {
    return Status::Error("the share of the actor's own data must be in (0, 1]");
  }
  Result<std::vector<std::string>> actors = ModelActors(store);
  if (!actors.ok()) return actors.status();
  ActorChoice choice = options.actors;
  if (choice.actor.empty() && actors->size() > 1) {
    if (held.actors.size() != 1) {
      return Status::Error("the held-out takes are of several actors: evaluate one at a time");
    }
    choice.actor = *held.actors.begin();
  }
  // The target's spoken sentences (of takes in the model that have a text: not a smile or a
  // sigh) besides the held-out ones; those past the share are left out.
  Result<store::ModelState> model = store.LoadModel();
  if (!model.ok()) return model.status();
  std::set<std::string> in_model;
  for (const store::ModelTake& t : model->takes) in_model.insert(t.take);
  std::set<std::string> own;
  for (const auto& [id, summary] : held.in_store) {
    const bool target = choice.actor.empty() || summary.meta.actor == choice.actor;
    if (target && in_model.count(id) && !summary.meta.text.empty() &&
        !held.sentences.count(summary.meta.sentence_id)) {
      own.insert(summary.meta.sentence_id);
    }
  }
  const auto keep = std::max<size_t>(
      1, static_cast<size_t>(std::ceil(options.own_share * static_cast<double>(own.size()))));
  report.own_sentences_total = static_cast<int>(own.size());
  report.own_sentences = static_cast<int>(std::min(keep, own.size()));
  size_t i = 0;
  for (const std::string& sentence : own) {
    if (i++ >= keep) choice.exclude_own.push_back(sentence);
  }
  LibraryOptions lib_options;
  lib_options.exclude_sentences.assign(held.sentences.begin(), held.sentences.end());
  Result<ActorLibrary> loaded = LoadActorLibrary(store, choice, lib_options);
  if (!loaded.ok()) return loaded.status();
  report.excluded_sentences = lib_options.exclude_sentences;
  report.actor = loaded->actor;
  report.others = loaded->others;
  report.own = choice.own;
  report.own_nodes = choice.own ? loaded->own_candidates : 0;
  report.library_nodes = loaded->library->candidates();
  return loaded;
}

// The motionless average face: the database's mean frame, or with several actors the mean of
// the target's own frames.
std::vector<float> AverageFace(const ActorLibrary& loaded) {
  const NodeLibrary& lib = *loaded.library;
  const PcaBasis& basis = lib.basis();
  std::vector<double> c(static_cast<size_t>(basis.dims()), 0.0);
  if (loaded.actors.size() > 1 && loaded.own_library != nullptr) {
    const NodeLibrary& own = *loaded.own_library;
    int64_t frames = 0;
    for (int s = 0; s < own.size(); ++s) {
      const LibraryNode& n = own.node(s);
      if (!n.candidate) continue;
      for (int64_t f = 0; f < n.node.frames; ++f) {
        for (int d = 0; d < basis.dims(); ++d) c[d] += n.coefficients[f * basis.dims() + d];
      }
      frames += n.node.frames;
    }
    for (double& v : c) v /= static_cast<double>(std::max<int64_t>(frames, 1));
  }
  const std::vector<float> mean(c.begin(), c.end());
  std::vector<float> average;
  database::Reconstruct(basis, mean.data(), 1, average);
  return average;
}

}  // namespace

Result<EvalReport> Evaluate(store::Store& store, const EvalOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (options.takes.empty()) return Status::Error("--takes: give the held-out takes");
  // The sentences to leave out, first: the library is read once without them.
  Result<HeldOutTakes> held = FindHeldOut(store, options);
  if (!held.ok()) return held.status();
  EvalReport report;
  Result<ActorLibrary> loaded = EvalLibrary(store, options, *held, report);
  if (!loaded.ok()) return loaded.status();
  const std::shared_ptr<const NodeLibrary> library = loaded->library;
  const devices::MarkerLayout& layout = library->layout();
  const int markers = layout.size();
  report.markers = layout.names;
  ScoredMarkers scored;
  scored.lip.resize(markers);
  for (int k = 0; k < markers; ++k) {
    scored.lip[k] = IsLip(layout.names[k]);
    if (scored.lip[k]) report.lip_markers.push_back(layout.names[k]);
  }
  const std::optional<int> cheek = layout.Find(options.cheek_marker);
  const std::optional<int> lip_marker = layout.Find(options.lip_marker);
  if (!cheek || !lip_marker) {
    return Status::Error("the database has no marker " +
                         (!cheek ? options.cheek_marker : options.lip_marker));
  }
  scored.cheek = *cheek;
  scored.lip_marker = *lip_marker;

  const std::vector<Method> methods = Methods(options.synthesis);
  std::vector<std::unique_ptr<Synthesizer>> synthesizers;
  for (const Method& m : methods) {
    synthesizers.push_back(std::make_unique<Synthesizer>(library, m.options));
  }
  const std::vector<float> average = AverageFace(*loaded);

  std::vector<std::vector<Sums>> totals(methods.size() + 1);
  std::vector<Sums> floor_sums(options.takes.size());
  for (size_t i = 0; i < options.takes.size(); ++i) {
    const std::string& id = options.takes[i];
    const bool in_store = held->in_store.count(id) > 0;
    Result<HeldOut> take = in_store ? FromStore(store, held->in_store[id])
                                    : FromSession(held->entries[i], options.session_path, *library);
    if (!take.ok()) return take.status();
    MarkPauses(*take, library->rate_hz());
    Result<TakeEval> te = EvaluateTake(
        *take, methods, synthesizers, average, scored, *library, options.plot_dir, totals);
    if (!te.ok()) return te.status();
    const std::vector<HeldOut> others =
        OtherCaptures(store, *held, *take, in_store, options.session_path, *library);
    te->floor = Floor(*take, others, scored, *library, floor_sums[i], te->floor_captures);
    for (MethodScore& m : te->methods) {
      if (te->floor && te->floor->rmse_mm > 0) m.floor_ratio = m.rmse_mm / te->floor->rmse_mm;
    }
    report.takes.push_back(std::move(*te));
  }
  for (size_t m = 0; m < totals.size(); ++m) {
    report.mean.push_back(MeanScore(m, totals[m], report.takes, scored.lip));
  }
  MeanFloor(totals, floor_sums, scored.lip, report);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

std::string EvalJson(const EvalReport& r) {
  json takes = json::array();
  for (const TakeEval& t : r.takes) {
    json methods = json::object();
    for (const MethodScore& s : t.methods) methods[s.method] = ScoreJson(s);
    takes.push_back({{"take", t.take},
                     {"sentence", t.sentence},
                     {"emotion", t.emotion},
                     {"frames", t.frames},
                     {"plot", t.plot.empty() ? json(nullptr) : json(t.plot)},
                     {"methods", methods},
                     {"floor", t.floor ? ScoreJson(*t.floor) : json(nullptr)},
                     {"floor_captures", t.floor_captures}});
  }
  json mean = json::object();
  for (const MethodScore& s : r.mean) mean[s.method] = ScoreJson(s);
  json per_marker = json::array();
  for (size_t k = 0; k < r.markers.size(); ++k) {
    json rmse = json::object(), corr = json::object();
    for (const MethodScore& s : r.mean) {
      rmse[s.method] = s.marker_rmse_mm[k];
      corr[s.method] = s.marker_correlation[k];
    }
    per_marker.push_back({{"marker", r.markers[k]}, {"rmse_mm", rmse}, {"correlation", corr}});
  }
  return json{{"markers", r.markers},
              {"lip_markers", r.lip_markers},
              {"excluded_sentences", r.excluded_sentences},
              {"library_nodes", r.library_nodes},
              {"library",
               {{"actor", r.actor},
                {"others", r.others},
                {"own", r.own},
                {"own_nodes", r.own_nodes},
                {"own_sentences", r.own_sentences},
                {"own_sentences_total", r.own_sentences_total}}},
              {"takes", takes},
              {"mean", mean},
              {"floor", r.floor ? ScoreJson(*r.floor) : json(nullptr)},
              {"floor_takes", r.floor_takes},
              {"per_marker", per_marker},
              {"seconds", r.seconds}}
      .dump();
}

}  // namespace efase::synth
