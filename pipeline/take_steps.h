#pragma once

// Private to efase_pipeline: the steps of bringing one take into the store, shared by the
// importer's jobs (importer.cc: sessions, folders, files and recordings): reading a motion file,
// its tags, the database layout and head model, cleaning a take into its record, the stage's
// alignment, and aligning its speech at ingest.

#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "align/auto_align.h"
#include "align/pronounce.h"
#include "base/status.h"
#include "devices/take.h"
#include "ingest/clean.h"

#include "pipeline/importer.h"
#include "store/store.h"

namespace efase::pipeline::internal {

// Frames kept from the check pass to choose the layout and the head model: enough for both,
// from every take (so every emotion's expressions are in), without holding a session in memory.
inline constexpr int64_t kModelFrames = 8000;

// Every `stride`-th frame of all takes seen, in the first take's layout (a marker a take lacks
// is missing there); when it holds 2 × kModelFrames, every other frame goes and the stride
// doubles, so it stays an even sample of everything added.
class FrameSample {
 public:
  void Add(const devices::Take& take) {
    if (sample_.layout.names.empty()) {
      sample_.layout = take.layout;
      sample_.meta.rate_hz = take.meta.rate_hz;
      sample_.meta.actor = take.meta.actor;
    }
    const int m = sample_.layout.size();
    std::vector<int> where(static_cast<size_t>(m), -1);
    for (int i = 0; i < m; ++i) {
      const std::optional<int> at = take.layout.Find(sample_.layout.names[static_cast<size_t>(i)]);
      if (at) where[static_cast<size_t>(i)] = *at;
    }
    for (int64_t f = 0; f < take.frames(); ++f, ++seen_) {
      if (seen_ % stride_ != 0) continue;
      const float* row = take.frame(f);
      for (int i = 0; i < m; ++i) {
        const int at = where[static_cast<size_t>(i)];
        for (int k = 0; k < 3; ++k) {
          sample_.xyz.push_back(at < 0 ? std::numeric_limits<float>::quiet_NaN() : row[3 * at + k]);
        }
      }
      if (sample_.frames() >= 2 * kModelFrames) Halve();
    }
  }
  const devices::Take& take() const { return sample_; }

 private:
  void Halve() {
    const size_t per = static_cast<size_t>(sample_.markers()) * 3;
    const int64_t n = sample_.frames();
    for (int64_t f = 0; 2 * f < n; ++f) {
      std::copy_n(sample_.xyz.begin() + static_cast<std::ptrdiff_t>(2 * f * per),
                  per,
                  sample_.xyz.begin() + static_cast<std::ptrdiff_t>(f * per));
    }
    sample_.xyz.resize(static_cast<size_t>((n + 1) / 2) * per);
    stride_ *= 2;
  }

  devices::Take sample_;
  int64_t stride_ = 1;
  int64_t seen_ = 0;
};

double Now();

// A file's size and modification time, to notice a file rewritten while it is ingested.
std::pair<uintmax_t, std::filesystem::file_time_type> Stamp(const std::string& path);

// Reads a motion file into millimetres and checks what the store and cleaning rely on.
Result<devices::Take> ReadTake(const std::string& path);

// Tags from the item over what the file says.
void ApplyTags(const ImportItem& item, const ImportOptions& o, devices::Take& take);

// The database layout and head model: the stored ones, or chosen now from `sample` and `counter`
// (in memory: SaveModel stores them once every take is known to fit). A database left with one
// of the two (a process stopped between the two writes) gets the other.
Status ChooseModel(store::Store& store,
                   const std::vector<const devices::Take*>& sample,
                   const ingest::MarkerCounter& counter,
                   const ImportOptions& o,
                   ImportReport& report,
                   bool& save);

Status SaveModel(store::Store& store, const ImportReport& report);

// Checks that a take with markers `take` can be cleaned into `layout` with `model`.
Status CheckAgainstModel(const devices::MarkerLayout& take,
                         const devices::MarkerLayout& layout,
                         const ingest::HeadModel& model);

// The stage's alignment file of a take, read and validated against the take's duration: JSON
// text for the first revision, or why not.
void StageAlignment(const std::vector<uint8_t>& bytes,
                    const std::string& path,
                    const store::TakeRecord& take,
                    std::string& json,
                    std::string& note);

// A non-speech take's first revision (ImportItem::nonspeech): one interval "ns_<kind>" over
// the whole take, as JSON, with its description and a line for the take's log.
void NonSpeechAlignment(const std::string& kind,
                        const store::TakeRecord& take,
                        std::string& json,
                        std::string& description,
                        std::string& note);

// Cleans a take and makes its record.
Result<store::TakeRecord> MakeRecord(devices::Take take,
                                     const std::string& hash,
                                     const ImportReport& model,
                                     const ImportOptions& o,
                                     ingest::CleanScratch& scratch,
                                     ingest::CleanStats& stats);

// A take the aligner aligns at ingest: it has speech and no alignment file, and words.
bool NeedsAutoAlignment(const ImportItem& item, const ImportOptions& o);

// The pronunciations of the takes to align (none for a take without text), all from one
// Festival process; a take Festival cannot pronounce is ingested without an alignment, and so is
// every take when Festival cannot run (the report says so).
struct AutoAligning {
  std::vector<std::optional<Result<align::Pronunciation>>> pronunciations;
  align::AutoAlignOptions options;  // with the corrections the database's linguists taught
};

// The aligner's options for takes ingested into `store`: boundary corrections learned from the
// takes a person corrected there already (a later day of the same actor, say), when there are
// enough; the report says which.
align::AutoAlignOptions IngestAlignerOptions(store::Store& store, ImportReport& report);

AutoAligning PronounceForIngest(const std::vector<std::string>& texts,
                                const ImportOptions& o,
                                ImportReport& report);

// Aligns the take's speech (its audio attachment) to `pronunciation`: the alignment, its author
// and description for revision 1, and a line for the take's log; or only that line, saying why
// not.
void AlignForIngest(const Result<align::Pronunciation>& pronunciation,
                    const align::AutoAlignOptions& options,
                    const store::TakeRecord& take,
                    std::string& json,
                    std::string& author,
                    std::string& description,
                    std::string& note);

}  // namespace efase::pipeline::internal
