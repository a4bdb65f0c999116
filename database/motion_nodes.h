#pragma once

// Motion nodes (paper section 3): a take's clean frames chopped at its alignment's phone
// boundaries. Each node is one phone utterance with its triphone context, emotion, frame range
// and its predecessor and successor in the sentence; silence (/pau/) yields no node and splits
// the sentence into sub-sentences, across which nodes are not linked.
//
// Boundary rounding. Frame i of a take is the instant i / rate seconds (the data conventions'
// clock). A phone interval [start, end) owns the frames whose instants fall in it:
//   first = ceil(start · rate), end = ceil(end · rate)   (exclusive),
// where an instant within 1 µs of a boundary counts as on it (so 0.1 s · 120 Hz is frame 12,
// not 13). Intervals are half-open, so every frame belongs to exactly one phone of a contiguous
// alignment. A phone shorter than one frame period can own no frame: it yields no node, and the
// nodes on either side stay linked (their frames are contiguous); its label is still their
// context. Frames past the take's end are cut off.
//
// Relative time of a node's frame (the paper's "relative time property"): where its instant
// lies in the phone's interval, (i / rate − start) / (end − start), in [0, 1).

#include <cstdint>
#include <string>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::database {

// Where a node's frames come from.
enum class NodeOrigin {
  kCapture,  // a range of a take's clean frames
  kDrawn,    // created on a phoneme-Isomap from a drawn trajectory; frames of its own
};
std::string_view NodeOriginName(NodeOrigin origin);  // "capture", "drawn"

struct MotionNode {
  int64_t id = 0;  // unique in a database, never reused; 0 before it is stored
  NodeOrigin origin = NodeOrigin::kCapture;
  std::string take;         // the take it was chopped from; empty for a drawn node
  std::string sentence;     // the take's sentence id
  std::string phone;        // Festival phone, never "pau" (but a synthesis library's pauses)
  std::string prev_phone;   // the phone before it in the alignment ("pau" at the start)
  std::string next_phone;   // the phone after it ("pau" at the end)
  std::string emotion;      // "neutral", "happy", "angry", "sad"; empty when the take has none
  int64_t first_frame = 0;  // kCapture: first frame in the take; kDrawn: 0
  int64_t frames = 0;       // ≥ 1
  double start_s = 0;       // the phone's interval in the take (kDrawn: 0 … duration)
  double end_s = 0;
  int sub_sentence = 0;            // which pau-delimited part of the take (0, 1, ...)
  int position = 0;                // index of the node in its sub-sentence
  int64_t pred = 0;                // the node before it in its sub-sentence; 0 when first
  int64_t succ = 0;                // the node after it; 0 when last
  bool deleted = false;            // excluded from synthesis and maps (a contaminated node)
  int64_t alignment_revision = 0;  // the revision it was chopped from (0 for drawn)
};

// The frames of a phone interval at `rate_hz`, [first, end), by the rounding rule above, cut to
// [0, frames).
struct FrameRange {
  int64_t first = 0;
  int64_t end = 0;
};
FrameRange FramesOf(double start_s, double end_s, double rate_hz, int64_t frames);

// The relative time of the node's j-th frame, by the rule above.
double RelativeTime(const MotionNode& node, int64_t j, double rate_hz);

// What chopping a take gave beside its nodes.
struct ChopSummary {
  int phones = 0;          // phone intervals in the alignment, pau included
  int pauses = 0;          // pau intervals (no node)
  int sub_sentences = 0;   // parts with at least one node
  int without_frames = 0;  // phones that own no frame (shorter than a frame, or past the end)
};

struct ChopInput {
  std::string take;
  std::string sentence;
  std::string emotion;
  double rate_hz = 0;  // > 0
  int64_t frames = 0;  // the take's clean frames
  int64_t alignment_revision = 0;
};

// Chops a take by its alignment (phones in time order, as Validate accepts them). Nodes come in
// time order with id 0; `pred` and `succ` are left 0 and the links are given by sub_sentence and
// position (LinkNodes sets ids once they are known). Errors: a rate that is not positive, phones
// out of order or overlapping.
Result<std::vector<MotionNode>> ChopTake(const ChopInput& input,
                                         const align::Alignment& alignment,
                                         ChopSummary* summary = nullptr);

// Sets pred and succ of nodes chopped from one take (ids already set), from their sub_sentence
// and position.
void LinkNodes(std::vector<MotionNode>& nodes);

}  // namespace efase::database
