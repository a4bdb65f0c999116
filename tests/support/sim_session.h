#pragma once

#include <cstdint>
#include <filesystem>

namespace efase::testing {

// A simulated session (sim::GenerateSession with default faults, all four emotions, and the
// stage's alignment, so that its takes' motion nodes do not depend on the aligner) of
// `sentences` sentences and `seed`, generated once per build tree (and again after the simulator
// or a library it writes with is rebuilt, which drops the kept ones: tests/CMakeLists.txt) and
// shared by every test that asks for the same one (test processes may run in parallel: it is
// generated beside its place and renamed into it). Returns the folder holding session.json;
// fails the test on an error.
std::filesystem::path CachedSession(int sentences, uint64_t seed);

}  // namespace efase::testing
