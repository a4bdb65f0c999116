#pragma once

// The motion database's rebuild as a background job of the stage server.

#include <cstdint>
#include <string>

#include "preview/jobs.h"

namespace efase::preview {

// Queues a rebuild of the database at `db` (full, or incremental) on `jobs` as a job of kind
// "rebuild" described by `what`; returns its id. The job opens its own store, reports the
// rebuild's progress, publishes the rebuild's report as a "model" event when it succeeds and
// fails with the rebuild's error otherwise. With `reuse_queued`, a rebuild already queued and
// not started (it will see every change made before this call) is returned instead.
int64_t SubmitRebuild(Jobs& jobs,
                      const std::string& db,
                      bool full,
                      const std::string& what,
                      bool reuse_queued = false);

}  // namespace efase::preview
