#pragma once

// The animator's API of the stage server: the phoneme-Isomaps (paper sections 4–5) and their
// nodes, and synthesis with its recommendations (section 6). Errors are {"error": message}
// with the HTTP status listed; P is a phone of Festival's set, ID a number.
//
//   GET  /api/db/maps                        [{phone, version, points, method, accuracies}]
//   GET  /api/db/maps/P[?actor=A]            the map: view, points (x, y, node, frame), nodes;
//                                            with actor, that actor's own; P "pau": the pause
//                                            nodes' (made on demand, like an actor's)
//   GET  /api/db/maps/P/image.png[?width=W]  the density picture (W 64-2048; default the
//                                            width of the map's stored view)
//   GET  /api/db/maps/P/pick?x=&y=           the frame at that map point: float32 markers × 3,
//                                            with X-Efase-Nodes, -Frames-In (the vertices'),
//                                            -Weights, -X, -Y (where it landed), -Snapped
//   POST /api/db/maps/P/draw                 {trajectory: [[x, y], ...], duration_s, emotion,
//                                            prev_phone, next_phone, author, note} → 201 {node}
//   GET  /api/db/nodes/ID                    one node
//   GET  /api/db/nodes/ID/frames             its frames (float32, as /api/takes/ID/frames)
//   GET  /api/db/nodes/ID/audio              its stretch of the take's speech (WAV)
//   POST /api/db/nodes/ID/delete             {author, note}: out of synthesis and the maps
//   POST /api/db/nodes/ID/restore            {author, note}: the undo of a delete
//   GET  /api/db/edits                       every node edit, oldest first
//
//   POST /api/synth                          {text, emotion [, recording] | phonemes | take |
//                                            from, emotions, constraints, weights}: the report,
//                                            with id, URLs; recording: a WAV's bytes (base64)
//                                            of the text spoken, aligned and kept as the speech
//                                            (422 when the aligner refuses it);
//                                            with ?frames=1 the report and the frames in one
//                                            binary answer (u32 length, JSON, float32 frames)
//   GET  /api/synth/N/frames, /audio         a kept result's markers and speech
//   GET  /api/synth/N/export?format=c3d|trc|csv   the markers as a motion file
//   POST /api/synth/N/recommend              {index, relative_time}: the utterance's candidates
//                                            with cost and place on its map
//
// A node edit (delete, restore, draw) publishes a "nodes" event and queues an incremental
// rebuild (or names one queued and not started), after which the maps show it; the answer
// carries the job's id.

#include <memory>
#include <string>

#include "base/status.h"
#include "preview/events.h"
#include "preview/jobs.h"

namespace efase::preview::http {
class Router;
}  // namespace efase::preview::http

namespace efase::preview {

class MapCache;
class MapEntry;
class SynthSession;

// What the handlers use; everything outlives the server's routes.
struct AnimatorContext {
  std::string db;
  EventHub* hub = nullptr;
  Jobs* jobs = nullptr;
  MapCache* maps = nullptr;
  SynthSession* synthesis = nullptr;
};

// The map of `phone` for `actor` ("" the stored one): a stored phone's, an actor's own made on
// demand, or for "pau" the pause nodes' of that actor's library. Errors: no such map (its
// message says "has no phoneme-Isomap"), a bad actor (`status`, when given, says 400), the
// store's.
Result<std::shared_ptr<MapEntry>> MapFor(const AnimatorContext& c,
                                         const std::string& phone,
                                         const std::string& actor,
                                         int* status = nullptr);

// Register the routes above on `http`; call before any catch-all route.
void AddMapRoutes(http::Router& http, const AnimatorContext& context);
void AddSynthRoutes(http::Router& http, const AnimatorContext& context);

}  // namespace efase::preview
