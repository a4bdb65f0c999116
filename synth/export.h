#pragma once

// What synthesis hands on: the markers as a motion file, and the report of docs/cli.md.

#include <string>

#include "base/status.h"
#include "synth/synthesizer.h"

namespace efase::synth {

// Writes the synthesized markers (the database's marker labels, mm, head frame) in the format
// of `path`'s extension: .c3d, .trc or .csv. Errors: an unknown extension, the file.
Status WriteSynthesis(const std::string& path, const Synthesis& synthesis);

// The report as one JSON document: path [{index, phone, node, emotion, start, end, take,
// first_frame, frames, target_emotion, node_phone, constrained}] (pauses have node null),
// cost {total, transition, smoothing, position_velocity, observation, emotion}, timings
// {load_ms, plan_ms, matrices_ms, search_ms, concat_ms, total_ms}, candidates, frames, rate,
// warnings, out (the file written; empty when none).
std::string SynthesisJson(const Synthesis& synthesis, const std::string& out_path);

}  // namespace efase::synth
