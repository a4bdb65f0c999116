#pragma once

// The simulated session and the motion databases that the efase synth and efase eval tests
// share: a 6-sentence session (24 takes, four emotions per sentence), a database of all of it and
// one without its sixth sentence, each ingested and rebuilt once per test process by the real
// binary; the tests only read them.

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/app/cli_support.h"

namespace efase::testing {

void WriteFile(const std::filesystem::path& path, const std::string& text);

// The session's folder, its session.json, one take's entry, the takes of one sentence (in
// session order).
std::filesystem::path SynthSessionDir();
const nlohmann::json& SynthSessionFile();
const nlohmann::json& SynthSessionTake(const std::string& id);
std::vector<std::string> TakesOf(const std::string& sentence);
std::string Joined(const std::vector<std::string>& ids);

// The database of all 24 takes; the database of the first five sentences (without s006).
const std::filesystem::path& SynthDatabase();
const std::filesystem::path& FiveSentenceDatabase();

}  // namespace efase::testing
