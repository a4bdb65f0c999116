#pragma once

// The JSON views of the motion database that the command line (`--json`) and the stage server
// give: the take list, the live recordings, the database statistics, the motion nodes. One
// definition of each, so both speak the same fields (docs/cli.md).

#include <string>

#include <nlohmann/json_fwd.hpp>

#include "base/status.h"

#include "store/store.h"

namespace efase::pipeline {

// One take of ListTakes: id, sentence, text, emotion (null when untagged), actor, session, rate,
// frames, markers, state, edited_samples, attachments, source, content_hash,
// alignment_revision, nodes_stale, created.
nlohmann::json TakeJson(const store::TakeSummary& take);
Result<nlohmann::json> TakesJson(store::Store& store);

// One recording of ListRecordings: id, take, state, frames, gaps, rate, started.
nlohmann::json RecordingJson(const store::RecordingSummary& recording);
Result<nlohmann::json> RecordingsJson(store::RecordingStore& store);

// `efase db stats --json`: takes, frames, nodes, nodes_deleted, nodes_drawn, phonemes, maps, pca,
// clusters, emotion_separation, generation, last_rebuild.
Result<nlohmann::json> StatsJson(store::Store& store);

// One motion node: id, origin, take, sentence, phoneme, prev, next, prev_phoneme, next_phoneme,
// emotion, first_frame, frames, start, end, sub_sentence, position, deleted, alignment_revision.
nlohmann::json NodeJson(const database::MotionNode& node);
// Every node, or those of one phone.
Result<nlohmann::json> NodesJson(store::ModelStore& store, const std::string& phone = "");

}  // namespace efase::pipeline
