#pragma once

// A simulated session made with given options, ingested and rebuilt into a database, for the
// synthesis tests that need a session of their own (several actors, repetitions, non-speech).

#include <filesystem>
#include <string>

#include "sim/session.h"

namespace efase::synth::testing {

// Generates `options` (its out_dir is set here) into a folder `name` of this process under the
// temporary directory (removed when the process exits), ingests session.json into db.sqlite
// beside it and rebuilds; fails the test on an error. Returns the folder.
std::filesystem::path IngestedSession(sim::SessionOptions options, const std::string& name);

}  // namespace efase::synth::testing
