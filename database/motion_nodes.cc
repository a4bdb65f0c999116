#include "database/motion_nodes.h"

#include <algorithm>
#include <cmath>

namespace efase::database {
namespace {

// An instant within this of a frame boundary counts as on it.
constexpr double kBoundaryToleranceS = 1e-6;

int64_t FirstFrameAtOrAfter(double time_s, double rate_hz) {
  return static_cast<int64_t>(std::ceil((time_s - kBoundaryToleranceS) * rate_hz));
}

}  // namespace

std::string_view NodeOriginName(NodeOrigin origin) {
  return origin == NodeOrigin::kCapture ? "capture" : "drawn";
}

FrameRange FramesOf(double start_s, double end_s, double rate_hz, int64_t frames) {
  FrameRange range;
  range.first = std::clamp<int64_t>(FirstFrameAtOrAfter(start_s, rate_hz), 0, frames);
  range.end = std::clamp<int64_t>(FirstFrameAtOrAfter(end_s, rate_hz), range.first, frames);
  return range;
}

double RelativeTime(const MotionNode& node, int64_t j, double rate_hz) {
  const double duration = node.end_s - node.start_s;
  if (!(duration > 0)) return 0;
  const double t = static_cast<double>(node.first_frame + j) / rate_hz;
  return std::clamp((t - node.start_s) / duration, 0.0, std::nextafter(1.0, 0.0));
}

Result<std::vector<MotionNode>> ChopTake(const ChopInput& input,
                                         const align::Alignment& alignment,
                                         ChopSummary* summary) {
  if (!(input.rate_hz > 0)) {
    return Status::Error("take \"" + input.take + "\": frame rate " +
                         std::to_string(input.rate_hz) + " Hz is not positive");
  }
  const auto& phones = alignment.phones;
  for (size_t i = 0; i < phones.size(); ++i) {
    const bool backwards = !(phones[i].end > phones[i].start);
    const bool overlaps = i > 0 && phones[i].start < phones[i - 1].end - kBoundaryToleranceS;
    if (backwards || overlaps) {
      return Status::Error("take \"" + input.take + "\": alignment phone " + std::to_string(i + 1) +
                           " \"" + phones[i].label + "\" (" + std::to_string(phones[i].start) +
                           "–" + std::to_string(phones[i].end) + " s) is " +
                           (backwards ? "empty or reversed" : "overlapping the one before"));
    }
  }
  ChopSummary local;
  std::vector<MotionNode> nodes;
  int sub_sentence = 0;
  int position = 0;
  for (size_t i = 0; i < phones.size(); ++i) {
    ++local.phones;
    if (phones[i].label == "pau") {
      ++local.pauses;
      if (position > 0) ++sub_sentence;
      position = 0;
      continue;
    }
    const FrameRange range = FramesOf(phones[i].start, phones[i].end, input.rate_hz, input.frames);
    if (range.end <= range.first) {
      ++local.without_frames;
      continue;
    }
    MotionNode node;
    node.take = input.take;
    node.sentence = input.sentence;
    node.phone = phones[i].label;
    node.prev_phone = i > 0 ? phones[i - 1].label : "pau";
    node.next_phone = i + 1 < phones.size() ? phones[i + 1].label : "pau";
    node.emotion = input.emotion;
    node.first_frame = range.first;
    node.frames = range.end - range.first;
    node.start_s = phones[i].start;
    node.end_s = phones[i].end;
    node.sub_sentence = sub_sentence;
    node.position = position++;
    node.alignment_revision = input.alignment_revision;
    nodes.push_back(std::move(node));
  }
  local.sub_sentences = nodes.empty() ? 0 : nodes.back().sub_sentence + 1;
  if (summary) *summary = local;
  return nodes;
}

void LinkNodes(std::vector<MotionNode>& nodes) {
  for (size_t i = 0; i < nodes.size(); ++i) {
    nodes[i].pred = 0;
    nodes[i].succ = 0;
    if (i > 0 && nodes[i - 1].sub_sentence == nodes[i].sub_sentence &&
        nodes[i - 1].take == nodes[i].take) {
      nodes[i].pred = nodes[i - 1].id;
      nodes[i - 1].succ = nodes[i].id;
    }
  }
}

}  // namespace efase::database
