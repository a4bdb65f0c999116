#include "preview/video_routes.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "devices/video_codec.h"
#include "preview/http_common.h"
#include "preview/stage.h"

#include "store/store.h"

namespace efase::preview {
namespace {

namespace fs = std::filesystem;

// The take's video, decoded (from the cache when it holds this version).
std::shared_ptr<const VideoCache::Entry> LoadVideo(const VideoContext& c, const std::string& id) {
  auto store = OpenStore(c.db);
  std::string version;
  for (const store::TakeSummary& t : OrHttp(store->ListTakes(), 500)) {
    if (t.meta.id == id) version = t.content_hash + "@" + t.created;
  }
  if (version.empty()) throw HttpError{404, "no take \"" + id + "\" in the database"};
  if (auto hit = c.cache->Find(id, version)) return hit;
  std::lock_guard loading(c.cache->loading());
  if (auto hit = c.cache->Find(id, version)) return hit;  // decoded while this one waited
  store::LoadParts parts;
  parts.raw = parts.clean = parts.poses = false;
  const store::TakeRecord t = OrHttp(store->LoadTake(id, parts), 500);
  const store::Attachment* video = nullptr;
  const store::Attachment* times = nullptr;
  for (const store::Attachment& a : t.attachments) {
    if (a.kind == store::AttachmentKind::kVideo) video = &a;
    if (a.kind == store::AttachmentKind::kVideoTimes) times = &a;
  }
  if (!video || !times) throw HttpError{404, "take \"" + id + "\" has no video"};
  // OpenCV reads video from files only: the bytes go through a temporary one.
  char path[] = "/tmp/efase-video-XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) throw HttpError{500, "cannot make a temporary file for the video"};
  close(fd);
  {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(video->bytes.data()),
              static_cast<std::streamsize>(video->bytes.size()));
  }
  Result<devices::VideoFrames> frames = devices::ReadVideoFrames(path);
  std::error_code ec;
  fs::remove(path, ec);
  if (!frames.ok()) throw HttpError{500, "take \"" + id + "\": " + frames.message()};
  auto entry = std::make_shared<VideoCache::Entry>();
  entry->take = id;
  entry->version = version;
  entry->times.assign(times->bytes.begin(), times->bytes.end());
  entry->jpegs = std::move(frames->jpegs);
  c.cache->Put(entry);
  return entry;
}

void Times(const VideoContext& c, const http::Request& req, http::Response& res) {
  const std::string id = TakeId(req);
  auto video = LoadVideo(c, id);
  nlohmann::json out = nlohmann::json::parse(video->times, nullptr, false);
  if (out.is_discarded()) throw HttpError{500, "take \"" + id + "\": its video times are damaged"};
  out["frame_url"] = "/api/takes/" + id + "/video/{n}.jpg";
  out["decoded_frames"] = video->jpegs.size();
  SendJson(res, out);
}

void Frame(const VideoContext& c, const http::Request& req, http::Response& res) {
  const std::string id = TakeId(req);
  auto video = LoadVideo(c, id);
  const std::string n = req.matches[2];
  const size_t frame = n.size() < 9 ? std::stoul(n) : video->jpegs.size();
  if (frame >= video->jpegs.size()) {
    throw HttpError{404,
                    "take \"" + id + "\" has " + std::to_string(video->jpegs.size()) +
                        " video frames, no frame " + n};
  }
  res.set_header("Cache-Control", "max-age=3600");
  const std::vector<uint8_t>& jpeg = video->jpegs[frame];
  res.set_content(std::string(jpeg.begin(), jpeg.end()), "image/jpeg");
}

void Live(const VideoContext& c, const http::Request&, http::Response& res) {
  if (!c.stage) throw HttpError{404, "there is no stage"};
  const std::optional<std::vector<uint8_t>> jpeg = c.stage->CameraJpeg();
  if (!jpeg)
    throw HttpError{c.stage->Report()["camera"]["kind"] == "none" ? 404 : 503,
                    "no camera picture (no camera, or none yet)"};
  res.set_header("Cache-Control", "no-store");
  res.set_content(std::string(jpeg->begin(), jpeg->end()), "image/jpeg");
}

}  // namespace

std::shared_ptr<const VideoCache::Entry> VideoCache::Find(const std::string& take,
                                                          const std::string& version) {
  std::lock_guard lock(mu_);
  auto it = std::find_if(entries_.begin(), entries_.end(), [&](const auto& e) {
    return e->take == take && e->version == version;
  });
  if (it == entries_.end()) return nullptr;
  std::shared_ptr<const Entry> found = *it;
  entries_.erase(it);
  entries_.push_back(found);
  return found;
}

void VideoCache::Put(std::shared_ptr<const Entry> entry) {
  std::lock_guard lock(mu_);
  std::erase_if(entries_, [&](const auto& e) { return e->take == entry->take; });
  entries_.push_back(std::move(entry));
  if (entries_.size() > kTakes) entries_.erase(entries_.begin());
}

void AddVideoRoutes(http::Router& http, const VideoContext& context) {
  http.Get("/api/stage/camera.jpg", Bound(context, Live));
  http.Get(TakeRoute("/video"), Bound(context, Times));
  http.Get(TakeRoute(R"(/video/(\d+)\.jpg)"), Bound(context, Frame));
}

}  // namespace efase::preview
