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

namespace httplib {
class Server;
}  // namespace httplib

namespace efase::preview {

class Stage;

// The decoded videos of the takes asked for last: (take, its video's size) -> JPEGs.
class VideoCache {
 public:
  struct Entry {
    std::string take;
    size_t bytes = 0;  // the stored video's size: a take recorded again has another
    std::string times;
    std::vector<std::vector<uint8_t>> jpegs;
  };
  std::shared_ptr<const Entry> Find(const std::string& take, size_t bytes);
  void Put(std::shared_ptr<const Entry> entry);

 private:
  static constexpr size_t kTakes = 4;
  std::mutex mu_;
  std::vector<std::shared_ptr<const Entry>> entries_;  // most recent last
};

struct VideoContext {
  std::string db;
  Stage* stage = nullptr;
  VideoCache* cache = nullptr;
};

void AddVideoRoutes(httplib::Server& http, const VideoContext& context);

}  // namespace efase::preview
