#pragma once

// The phoneme-Isomaps as the animator's pages use them (internal to preview/): per phone the
// map's JSON answer, its pictures and a picker, kept for the few phones looked at last and
// replaced when a rebuild rewrites the map or a node edit changes which of its nodes count.

#include <array>
#include <cstdint>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "base/status.h"

#include "pipeline/motion_model.h"
#include "store/store.h"

namespace efase::preview {

// One map loaded. Thread-safe.
class MapEntry {
 public:
  // The stored map of `phone`. Errors: no map for the phone (its message says how to get one),
  // the store's.
  static Result<std::shared_ptr<MapEntry>> Load(const std::string& db, const std::string& phone);
  // A map made elsewhere (an actor's own, pipeline/actor_maps.h; the pauses' of a library),
  // with the nodes it names that the store does not hold.
  struct Made {
    store::PhonemeMap map;
    std::vector<database::MotionNode> nodes;
  };
  static Result<std::shared_ptr<MapEntry>> FromMade(const std::string& db,
                                                    Made made,
                                                    const std::string& actor);

  const std::string& phone() const { return phone_; }
  const store::PhonemeMap& map() const { return picker_->map(); }
  // Each point's identity across maps made at different times (pipeline::FrameKey; ~0 for a
  // point whose node is gone).
  std::vector<uint64_t> Keys() const;
  const std::string& actor() const { return actor_; }  // "" for the stored map
  int64_t version() const { return version_; }
  // The map as the pages draw it: {phone, actor (null for the stored map), version, built, method,
  // points, accuracies, view, markers (the database layout's names, as a picked frame has them), x,
  // y (map coordinates per point), node (index into nodes per point), frame (the point's frame in
  // its node, 0-based), nodes [node JSON with "first_point" and "point_count"]}.
  const std::string& json_text() const { return json_; }
  // The density picture `width` pixels wide (the height as the view's aspect), emotion colours,
  // no trajectories (the pages draw those), deleted nodes left out. Cached per width.
  Result<std::string> Png(int width);
  Result<pipeline::PickedFrame> Pick(double x, double y);
  const database::MapView& view() const { return picker_->map().view; }
  // Where frame `frame` (0-based in the node) of node `node` lies on the map: the node's point
  // nearest that frame; nullopt when the node has no point here.
  std::optional<std::array<double, 2>> Where(int64_t node, int frame) const;

 private:
  MapEntry() = default;
  // The rest of loading, once the picker is there.
  Status Finish(const std::string& phone, const std::string& actor);
  void MakeJson(const std::vector<std::string>& markers);

  std::string phone_;
  std::string actor_;
  int64_t version_ = 0;
  std::unique_ptr<store::Store> store_;  // the picker's
  std::mutex mu_;                        // the picker and the pictures
  std::unique_ptr<pipeline::MapPicker> picker_;
  std::string json_;
  std::map<int, std::string> pngs_;
  // Per node: its first point and point count (its points are consecutive).
  std::unordered_map<int64_t, std::pair<int32_t, int32_t>> points_of_;
};

// The maps of the phones looked at last. Thread-safe.
class MapCache {
 public:
  explicit MapCache(std::string db, size_t keep = 6) : db_(std::move(db)), keep_(keep) {}

  // The phone's map as stored now (loaded again when its version moved or it was dropped); with
  // `actor`, that actor's map of the model now (made again after a rebuild or a node edit).
  // Errors: no map (404 by the routes), the store's.
  // `make`, when given, makes a map the store does not hold (the pauses'), of the model now,
  // given the map it replaces (null the first time) and that map's Keys(), whose orientation
  // it keeps.
  using MakeMap = std::function<Result<MapEntry::Made>(const store::PhonemeMap* previous,
                                                       const std::vector<uint64_t>& keys)>;
  Result<std::shared_ptr<MapEntry>> Get(const std::string& phone,
                                        const std::string& actor = "",
                                        const MakeMap& make = nullptr);
  // Forgets the phone's map (its nodes changed); every map when `phone` is empty.
  void Drop(const std::string& phone = "");

 private:
  std::string db_;
  size_t keep_;
  std::mutex mu_;
  std::unique_ptr<store::Store> probe_;           // reads the maps' versions
  std::list<std::shared_ptr<MapEntry>> entries_;  // the last used first
};

}  // namespace efase::preview
