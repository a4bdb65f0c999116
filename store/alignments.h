#pragma once

// A take's phoneme alignment in the store: files imported as new revisions (validated against
// the take's duration first), revisions read back as alignments and exported.

#include <cstdint>
#include <string>

#include "align/formats.h"
#include "base/status.h"

#include "store/store.h"

namespace efase::store {

// Reads `path` (any alignment format, or `format` when given), validates it against the take's
// duration, and saves it as the take's next revision on top of its latest. Errors: no such take,
// a file that is not an alignment, problems in it (the first with its line, and how many more):
// nothing is stored then. Returns the new revision.
Result<int64_t> ImportAlignmentFile(Store& store,
                                    const std::string& take,
                                    const std::string& path,
                                    const std::string& author,
                                    const align::ReadOptions& options = {});

// Revision `revision` of the take's alignment (0: the latest). Errors: no such take or
// revision, a take without any.
Result<align::Alignment> LoadAlignmentRevision(AlignmentStore& store,
                                               const std::string& take,
                                               int64_t revision = 0);

}  // namespace efase::store
