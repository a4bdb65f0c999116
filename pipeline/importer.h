#pragma once

// Bringing takes into the store: from a simulated session's session.json, a folder of C3D/TRC
// files, single files with tags, or a recording. Each take is read, converted to millimetres,
// checked, cleaned (ingest/clean.h) and written in one transaction with its raw frames, audio and
// alignment. The first ingest into an empty database chooses the database layout (marker
// selection) and the head model (rigid markers and their reference shape) from all its takes;
// later ingests use the stored ones.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "ingest/clean.h"
#include "ingest/head_motion.h"
#include "ingest/markers.h"

#include "pipeline/import_items.h"
#include "store/store.h"

namespace efase::pipeline {

// How an ingest reads, cleans and aligns its takes.
struct ImportOptions {
  ingest::MarkerSelectionOptions markers;
  ingest::HeadModelOptions head;
  ingest::CleanOptions clean;
  std::string actor;    // recorded with every take that has none
  std::string session;  // likewise
  // A take with speech and a text but no alignment file gets revision 1 from the automatic
  // aligner (pipeline/auto_alignments.h), with its confidence in the take's log.
  bool auto_align = true;
};

// What happened to one item.
struct ImportOutcome {
  enum class What { kIngested, kSkipped, kFailed };
  What what = What::kIngested;
  std::string path;
  std::string id;
  std::string message;  // kSkipped/kFailed: why, one line
  ingest::CleanStats stats;
  // What became of its alignment when it was not the stage's file: "aligned automatically
  // (revision 1): ..." or "not aligned automatically: <why>"; empty otherwise.
  std::string alignment;
  // What reading the file tolerated or changed (a stale header field, fewer rows than declared,
  // repeated marker names made unique), one line each; also in the take's log ("read").
  std::vector<std::string> notes;
};

struct ImportReport {
  std::vector<ImportOutcome> takes;
  int ingested = 0, skipped = 0, failed = 0;
  int auto_aligned = 0;      // takes whose revision 1 is the automatic aligner's
  int not_auto_aligned = 0;  // takes with speech and no alignment file the aligner refused
  // The boundary corrections the aligner used (learned from takes a person corrected in the
  // database before this ingest: pipeline/auto_alignments.h), "" for none.
  std::string alignment_corrections;
  int64_t frames = 0;                        // frames ingested
  bool created_layout = false;               // this import chose the database layout and head model
  std::vector<ingest::MarkerStats> markers;  // when created_layout: every marker's missing share
  ingest::HeadModel head_model;
  devices::MarkerLayout layout;
  // Seconds: reading and checking every file, cleaning, aligning speech (Festival's
  // pronunciations and the aligner), writing, all of it.
  double check_s = 0, read_s = 0, clean_s = 0, align_s = 0, write_s = 0, total_s = 0;
};

// Progress: (items done, items in all, the last outcome).
using ImportProgress = std::function<void(int, int, const ImportOutcome&)>;

// Imports `items` into `store`. First every file is read and checked (readable, frames, a rate,
// the database layout's markers when there is one, tags): any problem is an error naming the
// file and nothing is written. Then each take is written in its own transaction; content already
// in the store (same SHA-256) is skipped with a message, an id already used by other content
// fails that take (reported, the others go on).
Result<ImportReport> ImportTakes(store::Store& store,
                                 const std::vector<ImportItem>& items,
                                 const ImportOptions& options,
                                 const ImportProgress& progress = {});

// Turns a stopped or interrupted recording into a clean take (its gaps stay missing or are
// filled as cleaning decides, and the log says where they were) and marks it "ingested".
// `attachments` (the stage's audio of the take, say) are stored with it.
Result<ImportOutcome> ImportRecording(store::Store& store,
                                      int64_t recording,
                                      const ImportOptions& options,
                                      std::vector<store::Attachment> attachments = {});

// A stored take as a marker take for export: `clean` selects the clean frames in the database
// layout, otherwise the raw ones in the capture layout. Errors: no clean frames.
Result<devices::Take> ExportTake(store::Store& store, const std::string& id, bool clean);

}  // namespace efase::pipeline
