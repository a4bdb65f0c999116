#pragma once

// A motion database of a small simulated session, ingested once per test binary, and copies of
// it for each test.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/rebuild.h"
#include "store/store.h"
#include "tests/support/store_fixtures.h"

namespace efase::pipeline {

// The ingested session: every take of CachedSession(sentences, seed) but those in `leave_out`
// (take ids), with the stage's alignments, in a fresh database file in `dir`. The first call for
// a given set ingests; later ones copy the file.
std::string IngestedCopy(const std::filesystem::path& dir,
                         const std::vector<std::string>& leave_out = {});

// The folder of the session the copies come from (session.json, takes/, truth/).
std::filesystem::path ModelSession();

// Ingests the one take `id` of the session into `store`; fails the test on an error.
void IngestOne(store::Store& store, const std::string& id);

// Rebuilds and fails the test on an error.
RebuildReport RebuildOrDie(store::Store& store, const RebuildOptions& options = {});

// The model of two stores is the same: nodes, PCA sums, basis (to the rebuild's tolerance) and
// maps (to `map_tolerance` of their spread after a similarity fit).
void ExpectSameModel(store::Store& a, store::Store& b, double map_tolerance);

// A fresh temporary folder for one test.
std::filesystem::path TestDir();

}  // namespace efase::pipeline
