#pragma once

// Phoneme-Isomaps of one actor. The rebuild stores one map per phone over every take; in a
// database of several actors that map falls apart into each actor's island (their faces are
// where the frames differ most). An actor's map is built on demand, the way the rebuild embeds
// a map afresh, from that actor's captured nodes of the phone alone; it is not stored.

#include <string>
#include <vector>

#include "base/status.h"
#include "database/isomap.h"

#include "pipeline/rebuild.h"
#include "store/store.h"

namespace efase::pipeline {

// The map of `phone` over `actor`'s captured, not deleted nodes (drawn nodes, which belong to no
// actor, stay on the stored map). Its version is the model's generation, so that it changes
// with every rebuild. Errors: no model yet, no node of the actor's for the phone, too few frames
// for an Isomap, the store's.
//
// Made again (after a rebuild or a node edit), a map keeps its users' orientation: `previous`,
// the map it replaces, with `previous_keys` (FrameKey of each of its points), places the points
// it shares where they were, as the rebuild updates a stored map.
Result<store::PhonemeMap> ActorMap(store::Store& store,
                                   const std::string& phone,
                                   const std::string& actor,
                                   const RebuildOptions& options = {},
                                   const store::PhonemeMap* previous = nullptr,
                                   const std::vector<uint64_t>& previous_keys = {});

// A frame's identity across maps made at different times: frame `frame` of take `take`.
uint64_t FrameKey(const std::string& take, int32_t frame);

// Frames to embed as one map, added in the rebuild's order (by take, then frame).
struct MapFrames {
  explicit MapFrames(int dims) : dims(dims) {}
  // Frame `frame` (in its take) of `node`, whose coefficients are `row` (dims floats, alive
  // until the map is embedded). A frame with a missing value is left out.
  void Add(const database::MotionNode& node, int64_t frame, const float* row);

  int dims;
  std::vector<uint64_t> keys;  // per point: FrameKey of its take and frame
  std::vector<int64_t> nodes;
  std::vector<int32_t> frames;
  std::vector<int> emotions;  // database::EmotionIndex
  std::vector<const float*> rows;
};

// The map of `frames` as the rebuild embeds one afresh (Isomap, triangulation, picture), for the
// maps that are made on demand (an actor's, the pauses'), with `version`. Errors: too few frames
// for an Isomap with the options' neighbours (the message says "has no phoneme-Isomap").
Result<store::PhonemeMap> EmbedFrames(const std::string& phone,
                                      const MapFrames& frames,
                                      int64_t basis_version,
                                      int64_t version,
                                      const RebuildOptions& options = {},
                                      const store::PhonemeMap* previous = nullptr,
                                      const std::vector<uint64_t>& previous_keys = {});

}  // namespace efase::pipeline
