#pragma once

// The reference camera's video in the stage server:
//
//   GET /api/stage/camera.jpg           the camera's latest picture (404 without a camera, 503
//                                       before its first frame)
//   GET /api/takes/ID/video             the take's video frame times (ingest/take_video.h's
//                                       JSON) and frame_url, the pattern of the pictures' URLs
//   GET /api/takes/ID/video/N.jpg       video frame N (0-based) as a JPEG
//
// A take's frames are decoded once and kept for the last few takes asked for.

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace efase::preview::http {
class Router;
}  // namespace efase::preview::http

namespace efase::preview {

class Stage;

// The decoded videos of the takes asked for last, by take and version (its content hash and
// creation time: a take recorded again under its id has another).
class VideoCache {
 public:
  struct Entry {
    std::string take;
    std::string version;
    std::string times;
    std::vector<std::vector<uint8_t>> jpegs;
  };
  std::shared_ptr<const Entry> Find(const std::string& take, const std::string& version);
  void Put(std::shared_ptr<const Entry> entry);
  // Held while a take is decoded: one at a time, and a second request for it waits and finds it.
  std::mutex& loading() { return loading_; }

 private:
  static constexpr size_t kTakes = 4;
  std::mutex mu_;
  std::mutex loading_;
  std::vector<std::shared_ptr<const Entry>> entries_;  // most recent last
};

struct VideoContext {
  std::string db;
  Stage* stage = nullptr;
  VideoCache* cache = nullptr;
};

void AddVideoRoutes(http::Router& http, const VideoContext& context);

}  // namespace efase::preview
