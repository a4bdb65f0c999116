// efase ingest, record, recordings, takes, export, pose: the capture technician's commands on
// the motion database's store.

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include <nlohmann/json.hpp>
#include <poll.h>
#include <unistd.h>

#include "app/commands.h"
#include "base/text.h"
#include "devices/head_pose.h"
#include "devices/motion_file.h"
#include "ingest/recorder.h"

#include "pipeline/folder_ingest.h"
#include "pipeline/importer.h"
#include "pipeline/pictures.h"
#include "pipeline/rebuild.h"
#include "pipeline/reports.h"
#include "store/store.h"
#include "store/store_recording_sink.h"

namespace efase::app {
namespace {

using pipeline::ImportOutcome;
using store::Store;

std::unique_ptr<Store> OpenStore(const std::string& path) {
  if (path.empty()) throw UsageError{"--db: give the database file"};
  return OrFail(Store::Open(path));
}

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// Tags given on the command line.
struct TagArgs {
  std::string id, sentence, text, emotion, actor, session;

  devices::TakeMetadata Metadata() const {
    devices::TakeMetadata m;
    m.id = id;
    m.sentence_id = sentence;
    m.text = text;
    m.actor = actor;
    m.session = session;
    if (!emotion.empty()) {
      Result<devices::Emotion> e = devices::ParseEmotion(emotion);
      if (!e.ok()) throw UsageError{"--emotion: " + e.message()};
      m.emotion = *e;
    }
    return m;
  }
  void Add(CLI::App& cmd) {
    cmd.add_option("--id", id);
    cmd.add_option("--sentence", sentence);
    cmd.add_option("--text", text);
    cmd.add_option("--emotion", emotion);
    cmd.add_option("--actor", actor);
    cmd.add_option("--session", session);
  }
};

nlohmann::json StatsJson(const ingest::CleanStats& s) {
  return {{"frames", s.frames},
          {"swaps_repaired", s.swaps_repaired},
          {"spike_samples", s.spike_samples},
          {"spline_samples", s.spline_samples},
          {"neighbour_samples", s.neighbour_samples},
          {"excluded_samples", s.excluded_samples},
          {"pose_interpolated", s.pose_interpolated},
          {"rigid_outliers", s.rigid_outliers},
          {"pose_rms_mm", s.pose_rms_mm}};
}

const char* WhatName(ImportOutcome::What w) {
  switch (w) {
    case ImportOutcome::What::kIngested:
      return "ingested";
    case ImportOutcome::What::kSkipped:
      return "skipped";
    case ImportOutcome::What::kFailed:
      return "failed";
  }
  return "?";
}

void PrintModel(const pipeline::ImportReport& r) {
  if (!r.created_layout) return;
  std::string dropped;
  int kept = 0;
  for (const ingest::MarkerStats& m : r.markers) {
    if (m.kept) {
      ++kept;
      continue;
    }
    dropped += (dropped.empty() ? "" : ", ") + m.name + " " + Fixed(m.gaps_per_s, 2) + "/s " +
               Fixed(100 * m.missing_fraction, 1) + " %";
  }
  std::cout << "database layout: kept " << kept << " of " << r.markers.size() << " markers"
            << (dropped.empty() ? ""
                                : " (dropped, occluded too often: gaps per second, share of "
                                  "frames missing: " +
                                      dropped + ")")
            << "\n";
  std::string rigid;
  for (size_t i = 0; i < r.head_model.rigid.size(); ++i) {
    rigid +=
        (i ? ", " : "") + r.head_model.rigid[i] + " " + Fixed(r.head_model.spread_mm[i], 2) + " mm";
  }
  std::cout << "head model: rigid markers " << rigid << "; origin " << r.head_model.origin
            << "; reference shape from " << r.head_model.frames_used << " frames\n";
}

struct IngestArgs {
  std::string db, audio, alignment, origin, watch;
  std::vector<std::string> paths;
  TagArgs tags;
  double max_missing = 0.05;
  double max_gaps = 0.1;
  double settle = 1.0;
  double seconds = 0;
  bool flat = false;
  bool rebuild = false;
  bool json = false;
};

int RunWatch(const IngestArgs& a);

// `efase ingest --json`.
nlohmann::json IngestJson(const pipeline::ImportReport& report) {
  nlohmann::json takes = nlohmann::json::array();
  for (const ImportOutcome& o : report.takes) {
    nlohmann::json t = {{"id", o.id}, {"path", o.path}, {"result", WhatName(o.what)}};
    if (!o.message.empty()) t["message"] = o.message;
    if (o.what == ImportOutcome::What::kIngested) t["clean"] = StatsJson(o.stats);
    if (!o.alignment.empty()) t["alignment"] = o.alignment;
    if (!o.notes.empty()) t["notes"] = o.notes;
    takes.push_back(t);
  }
  nlohmann::json out = {{"ingested", report.ingested},
                        {"skipped", report.skipped},
                        {"failed", report.failed},
                        {"frames", report.frames},
                        {"layout", report.layout.names},
                        {"rigid", report.head_model.rigid},
                        {"origin", report.head_model.origin},
                        {"created_layout", report.created_layout},
                        {"auto_aligned", report.auto_aligned},
                        {"not_auto_aligned", report.not_auto_aligned},
                        {"alignment_corrections", report.alignment_corrections},
                        {"timings",
                         {{"check_s", report.check_s},
                          {"read_s", report.read_s},
                          {"clean_s", report.clean_s},
                          {"align_s", report.align_s},
                          {"write_s", report.write_s},
                          {"total_s", report.total_s}}},
                        {"takes", takes}};
  return out;
}

// What `efase ingest` prints at the end: the model, the counts and timings, the cleaning.
void PrintIngest(const pipeline::ImportReport& report, const std::string& db) {
  PrintModel(report);
  ingest::CleanStats sum;
  for (const ImportOutcome& o : report.takes) {
    sum.swaps_repaired += o.stats.swaps_repaired;
    sum.spike_samples += o.stats.spike_samples;
    sum.spline_samples += o.stats.spline_samples;
    sum.neighbour_samples += o.stats.neighbour_samples;
    sum.excluded_samples += o.stats.excluded_samples;
    sum.pose_interpolated += o.stats.pose_interpolated;
  }
  const double fps = report.clean_s > 0 ? static_cast<double>(report.frames) / report.clean_s : 0;
  std::cout << "ingested " << report.ingested << " takes (" << report.frames << " frames), skipped "
            << report.skipped << ", failed " << report.failed << " into "
            << store::Store::Redacted(db) << " in " << Fixed(report.total_s, 2) << " s (check "
            << Fixed(report.check_s, 2) << " s, read " << Fixed(report.read_s, 2) << " s, clean "
            << Fixed(report.clean_s, 2) << " s = " << Fixed(fps, 0) << " frames/s, write "
            << Fixed(report.write_s, 2) << " s)\n"
            << "cleaning: " << sum.swaps_repaired << " label swaps repaired, " << sum.spike_samples
            << " spike samples removed, " << sum.spline_samples << " samples filled by spline, "
            << sum.neighbour_samples << " from neighbours, " << sum.excluded_samples
            << " left missing, " << sum.pose_interpolated << " head poses interpolated\n";
  if (report.auto_aligned + report.not_auto_aligned > 0) {
    std::cout << "alignment: " << report.auto_aligned
              << " takes aligned automatically from their speech and text ("
              << Fixed(report.align_s, 2) << " s)";
    if (report.not_auto_aligned > 0)
      std::cout << ", " << report.not_auto_aligned << " could not be";
    if (!report.alignment_corrections.empty()) std::cout << "; " << report.alignment_corrections;
    std::cout << "\n";
  }
}

int RunIngest(const IngestArgs& a) {
  if (!a.watch.empty()) return RunWatch(a);
  if (a.paths.empty())
    throw UsageError{"nothing to ingest: give a session.json, a folder or files"};
  const TagArgs& tags = a.tags;
  std::unique_ptr<Store> store = OpenStore(a.db);
  const std::vector<pipeline::ImportItem> items =
      OrFail(pipeline::ItemsFromPaths(a.paths, tags.Metadata(), a.audio, a.alignment));
  pipeline::ImportOptions options;
  options.head.origin = a.origin;
  options.markers.max_missing_fraction = a.max_missing;
  options.markers.max_gaps_per_s = a.max_gaps;
  options.actor = tags.actor;
  options.session = tags.session;
  const bool tty = isatty(2) != 0;
  int last_shown = -1;
  const pipeline::ImportReport report = OrFail(pipeline::ImportTakes(
      *store, items, options, [&](int done, int total, const ImportOutcome& o) {
        for (const std::string& note : o.notes) {
          std::cerr << (tty ? "\r\033[K" : "") << "efase: " << o.path << ": note: " << note << "\n";
        }
        if (o.what == ImportOutcome::What::kSkipped) {
          std::cerr << (tty ? "\r\033[K" : "") << "efase: " << o.path << ": " << o.message << "\n";
        } else if (o.what == ImportOutcome::What::kFailed) {
          std::cerr << (tty ? "\r\033[K" : "") << "efase: " << o.path << ": " << o.message << "\n";
        } else if (o.alignment.rfind("not aligned", 0) == 0) {
          std::cerr << (tty ? "\r\033[K" : "") << "efase: " << o.path << ": " << o.alignment
                    << "\n";
        }
        const int step = std::max(1, total / 20);
        if (tty || done == total || done / step != last_shown) {
          last_shown = done / step;
          std::cerr << (tty ? "\r\033[K" : "") << "efase: ingest: " << done << "/" << total
                    << " takes (" << o.id << ")" << (tty && done < total ? "" : "\n") << std::flush;
        }
      }));
  if (a.json) {
    std::cout << IngestJson(report).dump(2) << "\n";
  } else {
    PrintIngest(report, a.db);
  }
  return report.failed > 0 ? 2 : 0;
}

std::atomic<bool> g_stop{false};
extern "C" void OnStopSignal(int) { g_stop = true; }

std::string Clock(double seconds) {
  const long long s = static_cast<long long>(seconds);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", s / 3600, s / 60 % 60, s % 60);
  return buf;
}

// What came with a take: "audio, alignment, text, tags" (those present, in that order).
std::string CompanionKinds(const std::vector<std::string>& companions) {
  bool audio = false, alignment = false, text = false, tags = false;
  for (const std::string& c : companions) {
    const std::string lower = Lower(std::filesystem::path(c).filename().string());
    if (lower.ends_with(".wav")) {
      audio = true;
    } else if (lower.ends_with(".tags.json")) {
      tags = true;
    } else if (lower.ends_with(".txt")) {
      text = true;
    } else {
      alignment = true;
    }
  }
  std::string kinds;
  for (const auto& [present, kind] : {std::pair{audio, "audio"},
                                      std::pair{alignment, "alignment"},
                                      std::pair{text, "text"},
                                      std::pair{tags, "tags"}}) {
    if (present) kinds += (kinds.empty() ? "" : ", ") + std::string(kind);
  }
  return kinds;
}

pipeline::FolderIngestOptions WatchOptions(const IngestArgs& a) {
  pipeline::FolderIngestOptions options;
  options.folder.dir = a.watch;
  options.folder.recursive = !a.flat;
  options.folder.settle_s = a.settle;
  options.import.head.origin = a.origin;
  options.import.markers.max_missing_fraction = a.max_missing;
  options.import.markers.max_gaps_per_s = a.max_gaps;
  options.import.actor = a.tags.actor;
  options.import.session = a.tags.session;
  options.tags = a.tags.Metadata();
  return options;
}

// One line on `out` for what the watcher did with a file, and its entry of the JSON report;
// a failed file's path (relative to the folder) goes to `failed`.
nlohmann::json ReportWatchEvent(const pipeline::FolderIngestEvent& e,
                                const std::string& folder,
                                std::ostream& out,
                                std::vector<std::string>& failed) {
  const ImportOutcome& o = e.outcome;
  const std::string relative = std::filesystem::path(o.path).lexically_relative(folder).string();
  const std::string with = CompanionKinds(e.companions);
  if (o.what == ImportOutcome::What::kIngested) {
    out << "take " << o.id << " ingested from " << relative << (with.empty() ? "" : " with " + with)
        << ": " << o.stats.frames << " frames, " << o.stats.swaps_repaired << " swaps repaired, "
        << o.stats.spline_samples + o.stats.neighbour_samples << " samples filled ("
        << Fixed(e.seconds, 2) << " s)" << (o.alignment.empty() ? "" : "; " + o.alignment)
        << std::endl;
    for (const std::string& note : o.notes) out << "  note: " << note << std::endl;
  } else if (o.what == ImportOutcome::What::kSkipped) {
    out << relative << ": skipped: " << o.message << std::endl;
  } else {
    failed.push_back(relative);
    // The message names the file already; the line starts with it.
    std::string why = o.message;
    if (why.rfind(o.path + ": ", 0) == 0) why.erase(0, o.path.size() + 2);
    out << relative << ": failed, left in place: " << why << std::endl;
  }
  nlohmann::json j = {{"path", o.path},
                      {"id", o.id},
                      {"result", WhatName(o.what)},
                      {"companions", e.companions},
                      {"seconds", e.seconds}};
  if (!o.message.empty()) j["message"] = o.message;
  if (o.what == ImportOutcome::What::kIngested) j["clean"] = StatsJson(o.stats);
  if (!o.notes.empty()) j["notes"] = o.notes;
  return j;
}

// Brings the motion database up to date after new takes, saying so on `out`; true when it did.
bool RebuildAfterWatch(Store& store, std::ostream& out) {
  Result<pipeline::RebuildReport> r = pipeline::Rebuild(store, {});
  if (!r.ok()) {
    out << "rebuild failed: " << r.message() << std::endl;
    return false;
  }
  out << "motion database rebuilt (" << (r->full ? "full" : "incremental") << ", "
      << Fixed(r->seconds, 2) << " s): " << r->takes << " takes, " << r->nodes << " nodes, "
      << r->maps << " phoneme maps" << std::endl;
  return true;
}

// The line a watch ends with.
std::string WatchSummary(const devices::WatchStatus& w,
                         const pipeline::FolderIngestCounts& c,
                         const std::vector<std::string>& failed,
                         double seconds,
                         std::optional<int> rebuilds) {
  std::string summary = "watched " + w.dir + " for " + Clock(seconds) + ": " +
                        std::to_string(c.ingested) + " takes ingested, " +
                        std::to_string(c.skipped) + " skipped (content already there), " +
                        std::to_string(c.failed) + " failed";
  if (!failed.empty()) {
    summary += " (left in place:";
    for (size_t i = 0; i < failed.size() && i < 5; ++i) summary += " " + failed[i];
    summary += failed.size() > 5 ? " ...)" : ")";
  }
  summary += "; " + std::to_string(c.done_before) + " files done before left alone";
  if (c.failed_before > 0) summary += " (" + std::to_string(c.failed_before) + " had failed)";
  summary += "; " + std::to_string(w.pending) + " still being written";
  if (rebuilds) summary += "; " + std::to_string(*rebuilds) + " rebuilds";
  return summary;
}

int RunWatch(const IngestArgs& a) {
  if (!a.paths.empty()) throw UsageError{"--watch: give the folder alone, no other paths"};
  if (!a.audio.empty() || !a.alignment.empty() || !a.tags.id.empty()) {
    throw UsageError{
        "--watch: --id, --audio and --alignment name one take; put <stem>.wav, "
        "<stem>.lab and <stem>.tags.json beside each take instead"};
  }
  if (!(a.seconds >= 0)) throw UsageError{"--seconds: must be >= 0"};
  std::unique_ptr<Store> store = OpenStore(a.db);
  std::unique_ptr<pipeline::FolderIngest> watch =
      OrFail(pipeline::FolderIngest::Start(*store, WatchOptions(a)));
  std::signal(SIGINT, OnStopSignal);
  std::signal(SIGTERM, OnStopSignal);
  const bool tty = isatty(2) != 0;
  std::cerr << "efase: ingest: watching " << watch->folder()
            << (a.flat ? "" : " and its subfolders") << " into " << store::Store::Redacted(a.db)
            << " (a file is taken " << Fixed(a.settle, 1) << " s after its last write); "
            << (a.seconds > 0 ? "stops after " + Fixed(a.seconds, 0) + " s" : "Ctrl-C stops")
            << "\n";
  const auto start = std::chrono::steady_clock::now();
  const auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  nlohmann::json events = nlohmann::json::array();
  std::vector<std::string> failed;
  bool stale = false;  // takes were ingested since the last rebuild
  int rebuilds = 0;
  std::string error;
  // With --json, stdout holds the one document at the end; what happens goes to stderr.
  std::ostream& out = a.json ? std::cerr : std::cout;
  while (!g_stop && (a.seconds <= 0 || elapsed() < a.seconds)) {
    const double wait = a.seconds > 0 ? std::min(0.25, std::max(0.0, a.seconds - elapsed())) : 0.25;
    Result<std::optional<pipeline::FolderIngestEvent>> next = watch->Next(wait);
    if (!next.ok()) {
      error = next.message();
      break;
    }
    if (tty) std::cerr << "\r\033[K";
    if (next->has_value()) {
      if ((**next).outcome.what == ImportOutcome::What::kIngested) stale = true;
      events.push_back(ReportWatchEvent(**next, watch->folder(), out, failed));
    } else if (a.rebuild && stale) {
      // Quiet for a moment after new takes: bring the motion database up to date.
      stale = false;
      if (RebuildAfterWatch(*store, out)) ++rebuilds;
    }
    if (tty) {
      const pipeline::FolderIngestCounts c = watch->counts();
      const devices::WatchStatus w = watch->watch_status();
      std::cerr << "efase: ingest: watching " << Clock(elapsed()) << ": " << c.ingested
                << " ingested, " << c.failed << " failed, " << w.pending << " being written"
                << std::flush;
    }
  }
  if (tty) std::cerr << "\r\033[K";
  const pipeline::FolderIngestCounts c = watch->counts();
  const devices::WatchStatus w = watch->watch_status();
  watch.reset();  // the folder is marked as no longer watched
  const std::string summary = WatchSummary(
      w, c, failed, elapsed(), a.rebuild ? std::optional<int>(rebuilds) : std::nullopt);
  if (a.json) {
    std::cout << nlohmann::json({{"folder", w.dir},
                                 {"seconds", elapsed()},
                                 {"ingested", c.ingested},
                                 {"skipped", c.skipped},
                                 {"failed", c.failed},
                                 {"done_before", c.done_before},
                                 {"failed_before", c.failed_before},
                                 {"pending", w.pending},
                                 {"rebuilds", rebuilds},
                                 {"error", error},
                                 {"files", events}})
                     .dump(2)
              << "\n";
  }
  std::cerr << "efase: ingest: " << summary << "\n";
  if (!error.empty()) throw UsageError{error};
  return c.failed > 0 ? 2 : 0;
}

std::string StateName(store::TakeState s) { return std::string(store::TakeStateName(s)); }

int RunTakes(const std::string& db, bool json) {
  std::unique_ptr<Store> store = OpenStore(db);
  const std::vector<store::TakeSummary> takes = OrFail(store->ListTakes());
  if (json) {
    std::cout << OrFail(pipeline::TakesJson(*store)).dump(2) << "\n";
    return 0;
  }
  std::printf("%-20s %-8s %-8s %7s %7s %-6s %8s  %s\n",
              "take",
              "sentence",
              "emotion",
              "frames",
              "seconds",
              "state",
              "edited",
              "attached");
  int64_t frames = 0;
  for (const store::TakeSummary& t : takes) {
    std::string attached;
    for (store::AttachmentKind a : t.attachments) {
      attached += (attached.empty() ? "" : ",") + std::string(store::AttachmentKindName(a));
    }
    std::printf("%-20s %-8s %-8s %7lld %7.2f %-6s %8lld  %s\n",
                t.meta.id.c_str(),
                t.meta.sentence_id.c_str(),
                t.meta.emotion ? std::string(devices::EmotionName(*t.meta.emotion)).c_str() : "-",
                static_cast<long long>(t.frames),
                t.meta.rate_hz > 0 ? static_cast<double>(t.frames) / t.meta.rate_hz : 0.0,
                StateName(t.state).c_str(),
                static_cast<long long>(t.edited_samples),
                attached.c_str());
    frames += t.frames;
  }
  std::printf("%zu takes, %lld frames\n", takes.size(), static_cast<long long>(frames));
  return 0;
}

int RunExport(const std::string& db,
              const std::string& id,
              const std::string& stage,
              const std::string& out) {
  if (stage != "raw" && stage != "clean") throw UsageError{"--stage: raw or clean, not " + stage};
  std::unique_ptr<Store> store = OpenStore(db);
  if (std::filesystem::path(out).extension() == ".png") {
    WarnIfPlotsHaveNoText("export");
    OrFail(pipeline::PlotCleaning(*store, id, out));
    std::cerr << "efase: export: a picture of how take " << id << " was cleaned written to " << out
              << "\n";
    return 0;
  }
  const devices::Take take = OrFail(pipeline::ExportTake(*store, id, stage == "clean"));
  OrFail(devices::WriteMotionFile(out, take));
  std::cerr << "efase: export: take " << id << " (" << stage << ", " << take.markers()
            << " markers, " << take.frames() << " frames) written to " << out << "\n";
  return 0;
}

int RunPose(const std::string& db,
            const std::string& id,
            const std::string& out,
            const std::string& png) {
  std::unique_ptr<Store> store = OpenStore(db);
  store::LoadParts parts;
  parts.raw = parts.clean = parts.attachments = false;
  const store::TakeRecord take = OrFail(store->LoadTake(id, parts));
  if (take.poses.empty()) throw UsageError{"take \"" + id + "\" has no head poses (not cleaned)"};
  OrFail(devices::WritePoseCsv(out, take.poses));
  if (!png.empty()) {
    WarnIfPlotsHaveNoText("pose");
    OrFail(pipeline::PlotPose(take.poses, take.edits, take.meta.rate_hz, id, png));
  }
  std::cerr << "efase: pose: " << take.poses.size() << " head poses of take " << id
            << " written to " << out << "\n";
  return 0;
}

// Whether Enter was pressed on a terminal.
bool EnterPressed() {
  if (isatty(0) == 0) return false;
  pollfd p{0, POLLIN, 0};
  if (poll(&p, 1, 0) <= 0) return false;
  char buf[256];
  return read(0, buf, sizeof buf) > 0;
}

void PrintOutcome(const ImportOutcome& o) {
  if (o.what == ImportOutcome::What::kIngested) {
    std::cout << "take " << o.id << " cleaned and added: " << o.stats.frames << " frames, "
              << o.stats.swaps_repaired << " swaps repaired, "
              << o.stats.spline_samples + o.stats.neighbour_samples << " samples filled, "
              << o.stats.excluded_samples << " left missing\n";
  } else {
    std::cout << "take " << o.id << ": " << o.message << "\n";
  }
}

struct RecordArgs {
  std::string db, source, notes;
  TagArgs tags;
  double seconds = 0;
};

// Waits while recording until --seconds, Enter, Ctrl-C, an error or the end of a replayed file,
// printing the take's progress every second.
void RecordUntilStopped(const RecordArgs& a,
                        const std::string& take,
                        const ingest::Recorder& recorder,
                        const devices::MarkerSource& source) {
  const bool tty = isatty(2) != 0;
  const auto start = std::chrono::steady_clock::now();
  auto next_report = start + std::chrono::seconds(1);
  while (!g_stop) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = std::chrono::steady_clock::now();
    if (a.seconds > 0 && now - start >= std::chrono::duration<double>(a.seconds)) break;
    if (EnterPressed()) break;
    if (!recorder.status().last_error.empty()) break;  // Stop reports it
    if (source.status().ended) {                       // a file or a capture played to its end
      std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the recorder drains it
      break;
    }
    if (now >= next_report) {
      const ingest::RecorderStatus st = recorder.status();
      const devices::SourceStatus ss = source.status();
      std::cerr << (tty ? "\r\033[K" : "") << "efase: record: " << take << ": "
                << Fixed(st.seconds, 1) << " s, " << st.frames << " frames (" << st.gaps
                << " gaps, " << st.gap_frames << " frames missing), " << Fixed(ss.rate_hz, 1)
                << " Hz, " << (ss.connected ? "connected" : "disconnected") << (tty ? "" : "\n")
                << std::flush;
      next_report += std::chrono::seconds(1);
    }
  }
  if (tty) std::cerr << "\n";
}

int RunRecord(const RecordArgs& a) {
  std::unique_ptr<Store> store = OpenStore(a.db);
  devices::TakeMetadata meta = a.tags.Metadata();
  if (meta.id.empty()) throw UsageError{"--id: a recorded take needs an id"};
  if (OrFail(store->HasTake(meta.id))) {
    throw UsageError{"take \"" + meta.id + "\" is already in the database"};
  }
  const devices::MarkerSourceOptions so = OrFail(devices::SourceOptionsFor(a.source));
  std::unique_ptr<devices::MarkerSource> source = OrFail(devices::CreateMarkerSource(so));
  // A file or a capture knows its markers before it plays: the recording is opened first, so
  // that the recorder (whose first read starts playback) takes every frame from the first.
  std::optional<int64_t> opened;
  if (!source->layout().names.empty() && source->status().nominal_rate_hz > 0) {
    meta.rate_hz = source->status().nominal_rate_hz;
    opened = OrFail(store->BeginRecording(meta, source->layout()));
  }
  // A recording opened first and never started is marked stopped, however this function ends.
  struct StopUnstarted {
    Store& store;
    std::optional<int64_t> id;
    ~StopUnstarted() {
      if (id) (void)store.SetRecordingState(*id, store::RecordingState::kStopped);
    }
  } stop_unstarted{*store, opened};
  std::unique_ptr<ingest::Recorder> recorder = OrFail(ingest::Recorder::Create(*source));
  if (!recorder->WaitForLayout(10)) {
    throw UsageError{a.source + ": no marker stream came within 10 s"};
  }
  meta.rate_hz = recorder->rate_hz();
  const int64_t id = opened ? *opened : OrFail(store->BeginRecording(meta, recorder->layout()));
  store::StoreRecordingSink sink(store.get(), id);
  // Stops the recorder before the sink goes, however this function ends.
  struct StopRecorder {
    ingest::Recorder& recorder;
    ~StopRecorder() {
      if (recorder.status().recording) (void)recorder.Stop();
    }
  } stop_recorder{*recorder};
  std::signal(SIGINT, OnStopSignal);
  std::signal(SIGTERM, OnStopSignal);
  OrFail(recorder->Start(sink));
  stop_unstarted.id.reset();
  std::cerr << "efase: record: recording " << meta.id << " (recording " << id << ", "
            << recorder->layout().size() << " markers at " << meta.rate_hz << " Hz) from "
            << a.source << "; "
            << (a.seconds > 0 ? "stops after " + Fixed(a.seconds, 1) + " s"
                              : std::string(isatty(0) ? "Enter or Ctrl-C stops" : "Ctrl-C stops"))
            << "\n";
  RecordUntilStopped(a, meta.id, *recorder, *source);
  Result<ingest::RecorderStatus> done = recorder->Stop();
  if (!done.ok()) {
    (void)store->SetRecordingState(id, store::RecordingState::kStopped);
    throw UsageError{"record: " + done.message() +
                     " (frames up to the failure are kept in recording " + std::to_string(id) +
                     ")"};
  }
  OrFail(store->SetRecordingState(id, store::RecordingState::kStopped));
  std::cerr << "efase: record: stopped " << meta.id << ": " << Fixed(done->seconds, 2) << " s, "
            << done->frames << " frames, " << done->gaps << " gaps (" << done->gap_frames
            << " frames missing)\n";
  const ImportOutcome outcome = OrFail(pipeline::ImportRecording(*store, id, {}));
  if (!a.notes.empty() && outcome.what == ImportOutcome::What::kIngested) {
    OrFail(store->AppendLog(outcome.id, {"", "notes", a.notes}));
  }
  PrintOutcome(outcome);
  return 0;
}

int RunRecordings(const std::string& db, int64_t ingest_id, bool json) {
  std::unique_ptr<Store> store = OpenStore(db);
  if (ingest_id > 0) {
    const ImportOutcome outcome = OrFail(pipeline::ImportRecording(*store, ingest_id, {}));
    PrintOutcome(outcome);
    return 0;
  }
  const std::vector<store::RecordingSummary> list = OrFail(store->ListRecordings());
  if (json) {
    nlohmann::json out = nlohmann::json::array();
    for (const store::RecordingSummary& r : list) out.push_back(pipeline::RecordingJson(r));
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("%-6s %-20s %-10s %8s %5s  %s\n", "id", "take", "state", "frames", "gaps", "started");
  for (const store::RecordingSummary& r : list) {
    std::printf("%-6lld %-20s %-10s %8lld %5lld  %s\n",
                static_cast<long long>(r.id),
                r.meta.id.c_str(),
                std::string(store::RecordingStateName(r.state)).c_str(),
                static_cast<long long>(r.frames),
                static_cast<long long>(r.gaps),
                r.started.c_str());
  }
  return 0;
}

}  // namespace

namespace {

CommandSpec IngestCommand() {
  return {
      "ingest",
      "bring takes into the database: read, clean, remove head motion, store",
      "usage: efase ingest --db DB PATH... [--emotion E --sentence ID --text T --id ID]\n"
      "                    [--audio WAV --alignment LAB] [--actor A --session S] [--json]\n"
      "                    [--max-gaps PER_S] [--max-missing FRACTION] [--origin MARKER]\n"
      "  PATH: a session.json, a folder of takes (.c3d/.trc with .wav/.lab beside), or single\n"
      "  C3D/TRC files (tagged with the options). Every file is read and checked first; any\n"
      "  problem stops the ingest before anything is written. Each take is then cleaned\n"
      "  (label swaps, spikes, gaps, head motion) and stored in one transaction. Content\n"
      "  already in the database is skipped. The first ingest chooses the database layout\n"
      "  (markers occluded more than --max-gaps times a second, default 0.1, or missing in\n"
      "  more than --max-missing of the frames, default 0.05, are dropped) and the head\n"
      "  model (the rigid markers; --origin names the one at the head frame's origin,\n"
      "  default the steadiest); later ingests keep them.\n"
      "  Exit 2 when a take failed (the others are stored).\n"
      "\n"
      "       efase ingest --db DB --watch DIR [--settle S] [--flat] [--rebuild] [--seconds N]\n"
      "                    [--sentence ID --text T --emotion E --actor A --session S] [--json]\n"
      "  Watches DIR (and its subfolders, unless --flat) where capture software writes its\n"
      "  takes, and ingests each .c3d/.trc once it is complete: closed after writing, or\n"
      "  renamed into the folder, and unchanged for S seconds (default 1). <stem>.wav,\n"
      "  <stem>.lab or <stem>.TextGrid and <stem>.tags.json ({id, sentence, text, emotion,\n"
      "  actor, session}) beside a take come with it. Temporary names (.tmp, .part, ~, dot\n"
      "  files) wait for their rename. A file that fails is reported and left in place; the\n"
      "  database's ledger keeps what was done with each file, so a restart does not ingest\n"
      "  one twice. --rebuild brings the motion database up to date whenever new takes have\n"
      "  come and the folder is quiet. Runs until Ctrl-C (or N seconds); exit 2 when a take\n"
      "  failed. JSON at the end: {folder, ingested, skipped, failed, done_before, pending,\n"
      "  files: [{path, id, result, companions, message, clean}]}.\n",
      [](CLI::App& cmd) -> std::function<int()> {
        auto a = std::make_shared<IngestArgs>();
        cmd.add_option("--db", a->db)->required();
        cmd.add_option("paths", a->paths);
        cmd.add_option("--watch", a->watch);
        cmd.add_option("--settle", a->settle);
        cmd.add_option("--seconds", a->seconds);
        cmd.add_flag("--flat", a->flat);
        cmd.add_flag("--rebuild", a->rebuild);
        a->tags.Add(cmd);
        cmd.add_option("--audio", a->audio);
        cmd.add_option("--alignment", a->alignment);
        cmd.add_option("--origin", a->origin);
        cmd.add_option("--max-missing", a->max_missing);
        cmd.add_option("--max-gaps", a->max_gaps);
        cmd.add_flag("--json", a->json);
        return [=] { return RunIngest(*a); };
      }};
}

CommandSpec RecordCommand() {
  return {"record",
          "record a take from a live marker stream into the database",
          "usage: efase record --db DB --source ADDR --id ID [--sentence S --text T --emotion E]\n"
          "                    [--notes TEXT] [--actor A --session S] [--seconds N]\n"
          "  ADDR: tcp://HOST:PORT (a stage's marker stream, e.g. efase sim stream),\n"
          "  natnet://HOST[:PORT] (OptiTrack Motive), replay:FILE.pcapng (a capture of a NatNet\n"
          "  stream played at its recorded times) or a C3D/TRC\n"
          "  file replayed in real time. Records until N seconds have passed, Enter (on a\n"
          "  terminal) or Ctrl-C. Frames are appended to the database every quarter second, so a\n"
          "  crash or a lost connection loses at most that; frames that did not come are kept as\n"
          "  marked gaps. Then the take is cleaned and added like an ingested one.\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto a = std::make_shared<RecordArgs>();
            cmd.add_option("--db", a->db)->required();
            cmd.add_option("--source", a->source)->required();
            cmd.add_option("--notes", a->notes);
            cmd.add_option("--seconds", a->seconds);
            a->tags.Add(cmd);
            return [=] { return RunRecord(*a); };
          }};
}

CommandSpec RecordingsCommand() {
  return {
      "recordings",
      "list live recordings (also interrupted ones) and turn one into a take",
      "usage: efase recordings --db DB [--json]\n"
      "       efase recordings --db DB --ingest ID   # clean and add an interrupted recording\n",
      [](CLI::App& cmd) -> std::function<int()> {
        auto db = std::make_shared<std::string>();
        auto id = std::make_shared<int64_t>(0);
        auto json = std::make_shared<bool>(false);
        cmd.add_option("--db", *db)->required();
        cmd.add_option("--ingest", *id);
        cmd.add_flag("--json", *json);
        return [=] { return RunRecordings(*db, *id, *json); };
      }};
}

CommandSpec TakesCommand() {
  return {"takes",
          "list the takes in the database",
          "usage: efase takes --db DB [--json]\n"
          "  JSON: [{id, sentence, text, emotion, actor, session, rate, frames, markers,\n"
          "  state, edited_samples, attachments, source, content_hash,\n"
          "  alignment_revision (0: none), nodes_stale, created}]\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto db = std::make_shared<std::string>();
            auto json = std::make_shared<bool>(false);
            cmd.add_option("--db", *db)->required();
            cmd.add_flag("--json", *json);
            return [=] { return RunTakes(*db, *json); };
          }};
}

CommandSpec ExportCommand() {
  return {"export",
          "write a stored take's raw or clean markers to a file",
          "usage: efase export --db DB --take ID --stage raw|clean --out FILE\n"
          "  FILE by extension: .c3d .trc .csv; clean: the database layout, head motion\n"
          "  removed, millimetres. FILE.png: a picture of how the take was cleaned (the\n"
          "  markers cleaning changed most: raw light, clean dark; fills, swap repairs and\n"
          "  spikes shaded)\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto db = std::make_shared<std::string>();
            auto id = std::make_shared<std::string>();
            auto stage = std::make_shared<std::string>("clean");
            auto out = std::make_shared<std::string>();
            cmd.add_option("--db", *db)->required();
            cmd.add_option("--take", *id)->required();
            cmd.add_option("--stage", *stage);
            cmd.add_option("--out", *out)->required();
            return [=] { return RunExport(*db, *id, *stage, *out); };
          }};
}

CommandSpec PoseCommand() {
  return {"pose",
          "write a stored take's head pose per frame as CSV",
          "usage: efase pose --db DB --take ID --out FILE.csv [--png FILE.png]\n"
          "  columns: frame, qw, qx, qy, qz, tx, ty, tz (world_from_head: a clean marker x\n"
          "  is at R(q) x + t in the capture volume, mm); --png: a picture of the head's\n"
          "  rotation (degrees) and translation (mm) over time\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto db = std::make_shared<std::string>();
            auto id = std::make_shared<std::string>();
            auto out = std::make_shared<std::string>();
            auto png = std::make_shared<std::string>();
            cmd.add_option("--db", *db)->required();
            cmd.add_option("--take", *id)->required();
            cmd.add_option("--out", *out)->required();
            cmd.add_option("--png", *png);
            return [=] { return RunPose(*db, *id, *out, *png); };
          }};
}

}  // namespace

std::vector<CommandSpec> StoreCommands() {
  return {IngestCommand(),
          RecordCommand(),
          RecordingsCommand(),
          TakesCommand(),
          ExportCommand(),
          PoseCommand()};
}

}  // namespace efase::app
