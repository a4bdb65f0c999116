// A writer for the store's kill and concurrency tests: it writes to a store (a file or a server)
// and reports on stdout each write that returned, until it is done or killed.
//
//   store_crash_writer <db> takes <prefix> <frames> <markers> [<count>]
//     inserts takes "<prefix>_0000", "<prefix>_0001", ... (raw and clean; <count> of them, else
//     until killed), printing
//     "inserting <id>" as it calls InsertTake and "inserted <id>" once it returned OK.
//   store_crash_writer <db> recording <markers> <frames per append>
//     begins a recording, prints "recording <id>", then appends frames and now and then a gap,
//     printing "frames <end>" or "gap <first> <frames>" once each call returned OK.
//   store_crash_writer <db> alignments <take> <bytes>
//     inserts the take (raw, no frames) unless it is there, prints "latest <revision>", then
//     saves revisions of about <bytes> bytes on top of each other, printing "saving <revision>"
//     as it calls SaveAlignment and "saved <revision>" once it returned OK.
//   store_crash_writer <db> ingest <session.json> <id>,<id>,...
//     ingests those takes of the session one by one, printing "ingesting <id>" as it starts one and
//     "ingested <id>" or "skipped <id>" (the content was already there) once it returned.
//   store_crash_writer <db> revise <take> <count>
//     saves <count> revisions of the take's alignment (its latest text again, described
//     "revision <n>"), printing "saving <n>" and "saved <n>".
//   store_crash_writer <db> rebuild <count>
//     rebuilds <count> times, waiting for any other rebuild, printing "rebuilt" or "refused"
//     (the model changed meanwhile: a rebuild says so and writes nothing).
//
// Frame values and alignment texts come from tests/store/store_crash_values.h, so the test can
// check them.

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/importer.h"
#include "pipeline/rebuild.h"
#include "store/store.h"
#include "tests/store/store_crash_values.h"

namespace efase::store {
namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "store_crash_writer: %s\n", message.c_str());
  return 1;
}

void Say(const std::string& line) {
  std::fputs((line + "\n").c_str(), stdout);
  std::fflush(stdout);
}

int WriteTakes(
    Store& store, const std::string& prefix, int64_t frames, int markers, int count = 100000) {
  if (!store.Layout()->has_value()) {
    const Status status = store.SetLayout(CrashLayout(markers));
    if (!status.ok()) return Fail(status.message());
  }
  TakeRecord take;
  take.meta.rate_hz = 120;
  take.raw_layout = CrashLayout(markers);
  take.state = TakeState::kClean;
  take.raw.resize(static_cast<size_t>(frames) * markers * 3);
  take.clean.resize(take.raw.size());
  take.poses.resize(static_cast<size_t>(frames));
  for (int n = 0; n < count; ++n) {
    take.meta.id = CrashTakeId(prefix, n);
    take.content_hash = take.meta.id;
    FillCrashTake(n, take.raw);
    FillCrashTake(n + 1000000, take.clean);
    for (int64_t f = 0; f < frames; ++f) take.poses[f].t = {static_cast<double>(n), 0, 0};
    Say("inserting " + take.meta.id);
    const Status status = store.InsertTake(take);
    if (!status.ok()) return Fail(status.message());
    Say("inserted " + take.meta.id);
  }
  return 0;
}

int WriteRecording(Store& store, int markers, int64_t batch) {
  devices::TakeMetadata meta;
  meta.id = "crash_recording";
  meta.rate_hz = 120;
  const Result<int64_t> id = store.BeginRecording(meta, CrashLayout(markers));
  if (!id.ok()) return Fail(id.message());
  Say("recording " + std::to_string(*id));
  std::vector<float> xyz;
  int64_t end = 0;
  for (int n = 0; n < 1000000; ++n) {
    if (n % 5 == 4) {
      const int64_t gap = 1 + n % 3;
      const Status status = store.AppendRecordingGap(*id, {end, gap, "test gap"});
      if (!status.ok()) return Fail(status.message());
      Say("gap " + std::to_string(end) + " " + std::to_string(gap));
      end += gap;
      continue;
    }
    xyz.resize(static_cast<size_t>(batch) * markers * 3);
    for (size_t i = 0; i < xyz.size(); ++i) {
      xyz[i] = CrashRecordingValue(end * markers * 3 + static_cast<int64_t>(i));
    }
    const Status status = store.AppendRecordingFrames(*id, xyz.data(), batch);
    if (!status.ok()) return Fail(status.message());
    end += batch;
    Say("frames " + std::to_string(end));
  }
  return 0;
}

int WriteAlignments(Store& store, const std::string& take, size_t bytes) {
  const Result<bool> exists = store.HasTake(take);
  if (!exists.ok()) return Fail(exists.message());
  if (!*exists) {
    TakeRecord record;
    record.meta.id = take;
    record.meta.rate_hz = 120;
    const Status status = store.InsertTake(record);
    if (!status.ok()) return Fail(status.message());
  }
  const Result<std::optional<AlignmentRevision>> latest = store.LoadAlignment(take);
  if (!latest.ok()) return Fail(latest.message());
  int64_t base = latest->has_value() ? (*latest)->revision : 0;
  Say("latest " + std::to_string(base));
  for (int n = 0; n < 1000000; ++n) {
    const std::string text = CrashAlignmentText(base + 1, bytes);
    Say("saving " + std::to_string(base + 1));
    const Result<int64_t> saved =
        store.SaveAlignment(take, base, "crash", "revision " + std::to_string(base + 1), text);
    if (!saved.ok()) return Fail(saved.message());
    base = *saved;
    Say("saved " + std::to_string(base));
  }
  return 0;
}

int Ingest(Store& store, const std::string& session, const std::string& ids) {
  const Result<std::vector<pipeline::ImportItem>> items = pipeline::ItemsFromSession(session);
  if (!items.ok()) return Fail(items.message());
  for (size_t at = 0; at < ids.size();) {
    const size_t comma = std::min(ids.find(',', at), ids.size());
    const std::string id = ids.substr(at, comma - at);
    at = comma + 1;
    std::vector<pipeline::ImportItem> one;
    for (const pipeline::ImportItem& item : *items) {
      if (item.tags.id == id) one.push_back(item);
    }
    if (one.size() != 1) return Fail("no take " + id + " in " + session);
    Say("ingesting " + id);
    const Result<pipeline::ImportReport> report = pipeline::ImportTakes(store, one, {});
    if (!report.ok()) return Fail(report.message());
    if (report->failed > 0) return Fail(report->takes[0].message);
    Say((report->ingested == 1 ? "ingested " : "skipped ") + id);
  }
  return 0;
}

int Revise(Store& store, const std::string& take, int count) {
  const Result<std::optional<AlignmentRevision>> latest = store.LoadAlignment(take);
  if (!latest.ok()) return Fail(latest.message());
  if (!latest->has_value()) return Fail("take " + take + " has no alignment");
  int64_t base = (*latest)->revision;
  for (int n = 0; n < count; ++n) {
    Say("saving " + std::to_string(base + 1));
    const Result<int64_t> saved = store.SaveAlignment(
        take, base, "linguist", "revision " + std::to_string(base + 1), (*latest)->alignment);
    if (!saved.ok()) return Fail(saved.message());
    base = *saved;
    Say("saved " + std::to_string(base));
  }
  return 0;
}

int RebuildTimes(Store& store, int count) {
  pipeline::RebuildOptions options;
  options.wait_for_other = true;
  for (int n = 0; n < count; ++n) {
    const Result<pipeline::RebuildReport> report = pipeline::Rebuild(store, options);
    if (report.ok()) {
      Say("rebuilt");
    } else if (report.message().find("changed during the rebuild") != std::string::npos) {
      Say("refused");
    } else {
      return Fail(report.message());
    }
  }
  return 0;
}

int Main(int argc, char** argv) {
  if (argc < 3) {
    return Fail(
        "usage: store_crash_writer <db> takes|recording|alignments|ingest|revise|rebuild ...");
  }
  Result<std::unique_ptr<Store>> store = Store::Open(argv[1]);
  if (!store.ok()) return Fail(store.message());
  const std::string mode = argv[2];
  if (mode == "takes" && (argc == 6 || argc == 7)) {
    return WriteTakes(**store,
                      argv[3],
                      std::atoll(argv[4]),
                      std::atoi(argv[5]),
                      argc == 7 ? std::atoi(argv[6]) : 100000);
  }
  if (mode == "recording" && argc == 5) {
    return WriteRecording(**store, std::atoi(argv[3]), std::atoll(argv[4]));
  }
  if (mode == "alignments" && argc == 5) {
    return WriteAlignments(**store, argv[3], static_cast<size_t>(std::atoll(argv[4])));
  }
  if (mode == "ingest" && argc == 5) return Ingest(**store, argv[3], argv[4]);
  if (mode == "revise" && argc == 5) return Revise(**store, argv[3], std::atoi(argv[4]));
  if (mode == "rebuild" && argc == 4) return RebuildTimes(**store, std::atoi(argv[3]));
  return Fail("bad arguments");
}

}  // namespace
}  // namespace efase::store

int main(int argc, char** argv) {
  try {
    return efase::store::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "store_crash_writer: %s\n", e.what());
    return 1;
  }
}
