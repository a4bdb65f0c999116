#include "store/alignments.h"

#include <filesystem>

namespace efase::store {

Result<int64_t> ImportAlignmentFile(Store& store,
                                    const std::string& take,
                                    const std::string& path,
                                    const std::string& author,
                                    const align::ReadOptions& options) {
  Result<std::vector<TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  const TakeSummary* summary = nullptr;
  for (const TakeSummary& t : *takes) {
    if (t.meta.id == take) summary = &t;
  }
  if (summary == nullptr) return Status::Error("no take \"" + take + "\" in the database");
  Result<align::ReadResult> read = align::ReadAlignmentFile(path, options);
  if (!read.ok()) return read.status();
  std::vector<align::Problem> problems = read->problems;
  if (problems.empty() && summary->meta.rate_hz > 0) {
    align::ValidateOptions v;
    v.duration_s = static_cast<double>(summary->frames) / summary->meta.rate_hz;
    v.tolerance_s = 1.0 / summary->meta.rate_hz;
    problems = align::Validate(read->alignment, v);
  }
  if (!problems.empty()) {
    const align::Problem& p = problems[0];
    return Status::Error(
        path + (p.line > 0 ? ":" + std::to_string(p.line) : "") + ": " + p.message +
        (problems.size() > 1 ? " (and " + std::to_string(problems.size() - 1) + " more problems)"
                             : "") +
        "; nothing was stored");
  }
  Result<std::optional<AlignmentRevision>> latest = store.LoadAlignment(take);
  if (!latest.ok()) return latest.status();
  const int64_t base = latest->has_value() ? (*latest)->revision : 0;
  // A file's times are a person's (or another tool's), whatever an earlier export said the
  // aligner's search found.
  for (align::Interval& p : read->alignment.phones) p.frames_start.reset();
  const std::string text = align::WriteAlignment(read->alignment, align::AlignFormat::kJson);
  return store.SaveAlignment(take,
                             base,
                             author,
                             "imported from " + std::filesystem::path(path).filename().string() +
                                 " (" + std::string(align::AlignFormatName(read->format)) + ")",
                             text);
}

Result<align::Alignment> LoadAlignmentRevision(AlignmentStore& store,
                                               const std::string& take,
                                               int64_t revision) {
  Result<std::optional<AlignmentRevision>> r = store.LoadAlignment(take, revision);
  if (!r.ok()) return r.status();
  if (!r->has_value()) return Status::Error("take \"" + take + "\" has no alignment yet");
  Result<align::ReadResult> read = align::ReadAlignment((*r)->alignment, take + ".json");
  if (!read.ok())
    return read.status().WithContext("take \"" + take + "\" revision " +
                                     std::to_string((*r)->revision));
  return read->alignment;
}

}  // namespace efase::store
