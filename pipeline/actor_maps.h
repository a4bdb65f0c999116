#pragma once

// Phoneme-Isomaps of one actor. The rebuild stores one map per phone over every take; in a
// database of several actors that map falls apart into each actor's island (their faces are
// where the frames differ most). An actor's map is built on demand, the way the rebuild embeds
// a map afresh, from that actor's captured nodes of the phone alone; it is not stored.

#include <string>

#include "base/status.h"

#include "pipeline/rebuild.h"
#include "store/store.h"

namespace efase::pipeline {

// The map of `phone` over `actor`'s captured, not deleted nodes (drawn nodes, which belong to no
// actor, stay on the stored map). Its version is the model's generation, so that it changes
// with every rebuild. Errors: no model yet, no node of the actor's for the phone, too few frames
// for an Isomap, the store's.
Result<store::PhonemeMap> ActorMap(store::Store& store,
                                   const std::string& phone,
                                   const std::string& actor,
                                   const RebuildOptions& options = {});

}  // namespace efase::pipeline
