#pragma once

// The alignment editor's API of the stage server: a take's audio drawn as a waveform and a
// spectrogram, its alignment revisions, saving and restoring with a conflict check, and
// alignment files read and written. Errors are {"error": message} (HTTP status as listed);
// take ids match [A-Za-z0-9._~-]+ and an unknown take is a 404.
//
//   GET  /api/phones                              the phone set: {"phones", "silence"}
//   GET  /api/takes/ID/waveform                   min/max pyramid, float32 (audio_views.h)
//   GET  /api/takes/ID/spectrogram[?max_hz=&range_db=]   bytes, frames × bins (audio_views.h)
//   GET  /api/takes/ID/alignment                  the latest revision with its alignment
//   GET  /api/takes/ID/alignments                 {"take", "latest", "revisions": [...]}
//   GET  /api/takes/ID/alignments/N               revision N with its alignment
//   GET  /api/takes/ID/alignments/N/export[?format=textgrid|festival|htk|json]   the file
//   POST /api/takes/ID/alignment                  {"base", "author", "description", "alignment"}
//   POST /api/takes/ID/alignments/N/restore       {"base", "author"}
//   POST /api/takes/ID/align                      {"base"}: align again (the automatic aligner on
//                                                 the take's speech and text), saved as a save is;
//                                                 200 {"unchanged"} when it finds the same; 422
//                                                 when the aligner refuses the speech
//   GET  /api/review                              {"takes": [{take, revision, author, phone,
//                                                 start, confidence, mean_confidence, phones}]}:
//                                                 least confident phone first
//   POST /api/align/parse                         {"name", "text", "tier"}: a file's alignment
//   POST /api/align/write                         {"alignment", "format"}: the file's text
//
// A save or a restore answers 201 with the new revision, 400 for bad fields, 422 with the
// problems of an alignment that is not valid (nothing written), 409 with the latest revision
// when `base` is not the latest (nothing written); it publishes an "alignment" event and queues
// an incremental rebuild (or names one queued and not started, which will see the save).

#include <string>

#include "preview/events.h"
#include "preview/jobs.h"

namespace efase::preview::http {
class Router;
}  // namespace efase::preview::http

namespace efase::preview {

// What the editor's handlers use; the hub and the jobs outlive the server's routes.
struct EditorContext {
  std::string db;           // the motion database, opened by each request
  EventHub* hub = nullptr;  // "alignment" events
  Jobs* jobs = nullptr;     // rebuilds after a save
};

// Registers the routes above on `http`; call before any catch-all route. The waveform and
// spectrogram answers of the last few takes opened are kept in memory.
void AddEditorRoutes(http::Router& http, EditorContext context);

}  // namespace efase::preview
