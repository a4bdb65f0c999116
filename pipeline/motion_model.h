#pragma once

// What users do with the motion model once it is built (paper sections 4–5): pick a point on a
// phoneme-Isomap and get the frame it stands for, draw a trajectory to create a node, export a
// cluster, and read the model's figures.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "database/triangulation.h"

#include "store/store.h"

namespace efase::pipeline {

// The frame a picked point stands for.
struct PickedFrame {
  database::Pick pick;  // the covering triangle, barycentric weights, whether the point was snapped
  // The triangle's vertices: their nodes and frames (as PhonemeMap::frames).
  std::array<int64_t, 3> nodes{};
  std::array<int32_t, 3> frames{};
  std::vector<float> coefficients;  // basis dims: the weights' mix of the vertices' coefficients
  FloatBuffer markers;  // database markers × 3, mm, head frame: the mix of the vertices' frames
};

// One phoneme-Isomap loaded for picking many points (a preview hovering over a map). Loads the
// map, its triangulation and, as needed, the vertices' frames: when a point of a take (or a drawn
// node) is first needed, the frames of all the map's points from there are kept, and nothing
// else of it, so a picker holds at most the map's own frames.
class MapPicker {
 public:
  // Errors: no map for the phone (with a hint to rebuild), a store error.
  static Result<std::unique_ptr<MapPicker>> Load(store::Store& store, const std::string& phone);
  // A picker of a map not stored (pipeline/actor_maps.h) over `store`'s nodes and frames, and
  // `extra` nodes not stored (the pauses a library makes) with their takes' frames.
  static Result<std::unique_ptr<MapPicker>> FromMap(store::Store& store,
                                                    store::PhonemeMap map,
                                                    std::vector<database::MotionNode> extra = {});
  ~MapPicker();
  // The frame at map point (x, y) (map coordinates, PhonemeMap::view converts from pixels).
  Result<PickedFrame> Pick(double x, double y);
  const store::PhonemeMap& map() const { return map_; }
  // The phone's nodes (deleted ones included), by id.
  const std::unordered_map<int64_t, database::MotionNode>& nodes() const { return nodes_; }

 private:
  MapPicker(store::Store& store, store::PhonemeMap map);
  // Point `point`'s coefficients and markers, loading its source on first need.
  Status Vertex(int32_t point, const float*& coefficients, const float*& markers);
  Status LoadSource(int32_t source);

  store::Store& store_;
  store::PhonemeMap map_;
  std::unique_ptr<database::PointLocator> locator_;
  int dims_ = 0;
  int markers_ = 0;
  std::unordered_map<int64_t, database::MotionNode> nodes_;
  // Where the points' frames come from: takes, and drawn nodes ("#id"). Per point its source
  // (−1: its node is gone) and per source its points; a source is read once, on first need.
  std::vector<std::string> sources_;
  std::vector<int32_t> point_source_;
  std::vector<std::vector<int32_t>> source_points_;
  std::vector<char> source_loaded_;
  // Per point: dims coefficients and markers × 3 values (filled as sources load).
  std::unique_ptr<float[]> coefficients_;
  std::unique_ptr<float[]> markers_xyz_;
};

// A node drawn on a map: the points of a free-form trajectory (map coordinates, in order),
// resampled evenly along its length to duration_s · rate frames, each frame picked there.
struct DrawnNodeSpec {
  std::string phone;
  std::vector<std::array<double, 2>> trajectory;  // ≥ 1 point
  double duration_s = 0.1;                        // > 0
  std::string emotion;                            // one of the four
  std::string prev_phone = "pau";                 // its triphone context
  std::string next_phone = "pau";
  std::string author;
  std::string note;
};

// Creates the node in the store (the map shows it after the next rebuild). Returns its id.
// Errors: no map for the phone, a bad emotion, an empty trajectory, a duration shorter than one
// frame.
Result<int64_t> DrawNode(store::Store& store, const DrawnNodeSpec& spec);

// A cluster's points as `efase db export` writes them: per map point its node, emotion, relative
// time and coefficients, and its map coordinates.
struct ClusterRow {
  int64_t node = 0;
  std::string emotion;
  double rel_time = 0;
  std::vector<float> coefficients;
  double x = 0, y = 0;
};
Result<std::vector<ClusterRow>> ExportCluster(store::Store& store, const std::string& phone);

}  // namespace efase::pipeline
