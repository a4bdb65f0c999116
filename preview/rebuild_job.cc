#include "preview/rebuild_job.h"

#include "pipeline/rebuild.h"
#include "store/store.h"

namespace efase::preview {

int64_t SubmitRebuild(
    Jobs& jobs, const std::string& db, bool full, const std::string& what, bool reuse_queued) {
  auto run = [db, full](JobContext& c) -> Result<std::string> {
    auto store = store::Store::Open(db);
    if (!store.ok()) return store.status();
    pipeline::RebuildOptions options;
    options.full = full;
    // A rebuild someone else started (another preview, the command line) finishes first.
    options.wait_for_other = true;
    auto report =
        pipeline::Rebuild(*store.value(), options, [&](const pipeline::RebuildProgress& p) {
          c.progress({p.stage, p.done, p.total, p.item});
        });
    if (!report.ok()) return report.status();
    c.hub->Publish("model", report->ToJson());
    return std::string(full ? "full" : "incremental") +
           " rebuild: " + std::to_string(report->nodes) + " nodes, " +
           std::to_string(report->maps) + " maps";
  };
  return reuse_queued ? jobs.SubmitUnlessQueued("rebuild", what, run)
                      : jobs.Submit("rebuild", what, run);
}

}  // namespace efase::preview
