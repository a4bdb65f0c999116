// The reference camera's video of a take, lined up with the markers of the same take: the
// simulated camera films the simulated stage (each picture stamped with the stream frame being
// performed when it was exposed), the markers come over TCP from the simulated stream.

#include "ingest/take_video.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "devices/marker_source.h"
#include "devices/video_codec.h"
#include "ingest/recorder.h"
#include "sim/stream_server.h"

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::ingest {
namespace {

namespace fs = std::filesystem;
using devices::MakeTake;

void Sleep(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

class CountingSink : public RecordingSink {
 public:
  Status Append(const float*, int64_t frames) override {
    frames_ += frames;
    return Status::Ok();
  }
  Status AppendGap(int64_t frames, const std::string&) override {
    frames_ += frames;
    return Status::Ok();
  }
  int64_t frames() const { return frames_; }

 private:
  std::atomic<int64_t> frames_{0};
};

// The simulated camera filming the stage: each picture carries the number of the stream frame
// the stage performs at the moment it is exposed.
devices::SimulatedScene FilmTheStage(const sim::StreamServer& server, double rate_hz) {
  return [&server, rate_hz](int64_t, double time_s, int width, int height, uint8_t* bgr) {
    std::fill(bgr, bgr + static_cast<size_t>(width) * height * 3, 90);
    const double performed = std::floor((time_s - server.start_s()) * rate_hz);
    devices::DrawFrameCode(static_cast<uint32_t>(std::max(0.0, performed)), width, height, bgr);
  };
}

CameraOpener SimCamera(devices::SimulatedCameraOptions options) {
  return [options]() { return devices::OpenSimulatedCamera(options); };
}

TEST(TakeVideo, FramesLineUpWithTheMarkersWithinOneVideoFrame) {
  const devices::Take take = MakeTake(4, 600, 0);  // 120 Hz
  auto server = sim::StreamServer::Start({}, take);
  ASSERT_TRUE(server.ok()) << server.message();
  while ((*server)->start_s() == 0) Sleep(0.005);
  devices::MarkerSourceOptions mo;
  mo.kind = devices::MarkerSourceKind::kTcp;
  mo.address = "tcp://127.0.0.1:" + std::to_string((*server)->port());
  auto source = devices::CreateMarkerSource(mo);
  ASSERT_TRUE(source.ok()) << source.message();
  std::mutex mu;
  std::vector<std::pair<int64_t, double>> arrivals;
  RecorderOptions ro;
  ro.on_frame = [&](const devices::StreamFrame& f) {
    std::lock_guard lock(mu);
    arrivals.emplace_back(f.index, f.received_s);
  };
  auto markers = Recorder::Create(**source, ro);
  ASSERT_TRUE(markers.ok()) << markers.message();
  ASSERT_TRUE((*markers)->WaitForLayout(3));

  devices::SimulatedCameraOptions co;
  co.width = 320;
  co.height = 240;
  co.fps = 30;
  co.scene = FilmTheStage(**server, 120);
  auto camera = TakeVideoRecorder::Create(SimCamera(co));
  ASSERT_TRUE(camera.ok()) << camera.message();
  Sleep(0.2);

  const fs::path avi = testing::CreateTestDir() / "take.avi";
  CountingSink sink;
  ASSERT_TRUE((*markers)->Start(sink).ok());
  ASSERT_TRUE((*camera)->Start(avi.string()).ok());
  Sleep(1.5);
  Result<TakeVideo> video = (*camera)->Stop();
  Result<RecorderStatus> done = (*markers)->Stop();
  ASSERT_TRUE(video.ok()) << video.message();
  ASSERT_TRUE(done.ok()) << done.message();
  EXPECT_TRUE(video->ended.empty()) << video->ended;
  ASSERT_GE(video->frames(), 40);

  // When the take's frame 0 was captured, from its frames' arrivals.
  TakeClock clock;
  {
    std::lock_guard lock(mu);
    for (const auto& [index, received] : arrivals) {
      const int64_t k = index - done->first_index;
      if (k >= 0 && k < done->frames) clock.Add(k, received, 120);
    }
  }
  ASSERT_TRUE(clock.known());
  const nlohmann::json times = nlohmann::json::parse(VideoTimesJson(*video, clock.start_s(), 120));
  ASSERT_EQ(times["frames"], video->frames());

  // Each picture read back from the file: which marker frame it shows, against the frame the
  // times say it goes with.
  Result<devices::VideoFrames> frames = devices::ReadVideoFrames(avi.string());
  ASSERT_TRUE(frames.ok()) << frames.message();
  ASSERT_EQ(static_cast<int64_t>(frames->jpegs.size()), video->frames());
  EXPECT_EQ(frames->width, 320);
  double worst = 0;
  std::vector<uint8_t> bgr;
  for (size_t j = 0; j < frames->jpegs.size(); ++j) {
    int w = 0, h = 0;
    ASSERT_TRUE(devices::DecodeJpeg(frames->jpegs[j], bgr, w, h).ok());
    const std::optional<uint32_t> performed = devices::ReadFrameCode(bgr.data(), w, h);
    ASSERT_TRUE(performed.has_value()) << "frame " << j;
    const double shown = static_cast<double>(*performed) - static_cast<double>(done->first_index);
    const double said = times["time_s"][j].get<double>() * 120;
    worst = std::max(worst, std::abs(said - shown));
  }
  // One video frame is 4 marker frames at 30 fps and 120 Hz.
  EXPECT_LT(worst, 120.0 / 30) << "video and markers disagree by " << worst << " marker frames";
  std::cout << "video frames " << frames->jpegs.size() << ", worst offset " << worst
            << " marker frames\n";
}

TEST(TakeVideo, CameraUnpluggedMidTakeEndsTheVideoCleanlyAndComesBack) {
  std::atomic<int> opened{0};
  devices::SimulatedCameraOptions co;
  co.fps = 50;
  co.fourcc = "YUYV";
  co.width = 256;
  co.height = 64;
  auto camera = TakeVideoRecorder::Create([&]() {
    devices::SimulatedCameraOptions o = co;
    o.unplug_after_frames = opened++ == 0 ? 25 : -1;  // the first plug-in is lost after 0.5 s
    return devices::OpenSimulatedCamera(o);
  });
  ASSERT_TRUE(camera.ok()) << camera.message();
  const fs::path avi = testing::CreateTestDir() / "cut.avi";
  ASSERT_TRUE((*camera)->Start(avi.string()).ok());
  Sleep(0.8);
  Result<TakeVideo> video = (*camera)->Stop();
  ASSERT_TRUE(video.ok()) << video.message();
  EXPECT_THAT(video->ended, HasSubstr("disappeared")) << video->ended;
  EXPECT_GT(video->ended_s, video->started_s);
  EXPECT_LT(video->ended_s, video->stopped_s);
  EXPECT_GT(video->frames(), 10);
  EXPECT_LE(video->frames(), 25);
  Result<devices::VideoFrames> frames = devices::ReadVideoFrames(avi.string());
  ASSERT_TRUE(frames.ok()) << frames.message();
  EXPECT_EQ(static_cast<int64_t>(frames->jpegs.size()), video->frames()) << "a whole file";
  const nlohmann::json times = nlohmann::json::parse(VideoTimesJson(*video, video->started_s, 120));
  EXPECT_GT(times["ended_at_s"].get<double>(), 0);
  EXPECT_THAT(times["ended"].get<std::string>(), HasSubstr("disappeared"));

  // Plugged in again: the recorder opens it within about a second, and the next take has video.
  const auto start = std::chrono::steady_clock::now();
  while (!(*camera)->camera_status().streaming &&
         std::chrono::steady_clock::now() - start < std::chrono::seconds(3)) {
    Sleep(0.05);
  }
  ASSERT_TRUE((*camera)->camera_status().streaming);
  ASSERT_TRUE((*camera)->Start((avi.parent_path() / "next.avi").string()).ok());
  Sleep(0.3);
  Result<TakeVideo> next = (*camera)->Stop();
  ASSERT_TRUE(next.ok()) << next.message();
  EXPECT_TRUE(next->ended.empty());
  EXPECT_GE(next->frames(), 10);
  EXPECT_EQ(opened, 2);
  ASSERT_TRUE((*camera)->LatestJpeg().has_value());
}

TEST(TakeVideo, CameraJpegsWithoutTablesOrDamagedKeepTheVideoGoing) {
  // A UVC camera's MJPEG: no Huffman tables in any frame, and every fifth frame damaged.
  devices::SimulatedCameraOptions co;
  co.width = 256;
  co.height = 64;
  co.fps = 50;
  co.omit_huffman_tables = true;
  co.damage_every = 5;
  auto camera = TakeVideoRecorder::Create(SimCamera(co));
  ASSERT_TRUE(camera.ok()) << camera.message();
  const fs::path avi = testing::CreateTestDir() / "uvc.avi";
  ASSERT_TRUE((*camera)->Start(avi.string()).ok());
  Sleep(0.6);
  Result<TakeVideo> video = (*camera)->Stop();
  ASSERT_TRUE(video.ok()) << video.message();
  EXPECT_TRUE(video->ended.empty()) << video->ended;
  ASSERT_GE(video->frames(), 10);
  Result<devices::VideoFrames> frames = devices::ReadVideoFrames(avi.string());
  ASSERT_TRUE(frames.ok()) << frames.message();
  ASSERT_EQ(static_cast<int64_t>(frames->jpegs.size()), video->frames());
  // Each stored frame is whole, shows its camera frame, and no damaged one (4, 9, 14, ...) is in.
  std::vector<uint8_t> bgr;
  std::optional<uint32_t> last;
  for (const std::vector<uint8_t>& jpeg : frames->jpegs) {
    EXPECT_TRUE(devices::JpegHasHuffmanTables(jpeg.data(), jpeg.size()));
    int w = 0, h = 0;
    ASSERT_TRUE(devices::DecodeJpeg(jpeg, bgr, w, h).ok());
    const std::optional<uint32_t> code = devices::ReadFrameCode(bgr.data(), w, h);
    ASSERT_TRUE(code.has_value());
    EXPECT_NE(*code % 5, 4u) << "damaged frame " << *code << " was stored";
    if (last) {
      EXPECT_GT(*code, *last);
    }
    last = code;
  }
}

TEST(TakeVideo, FrameCodeSurvivesJpeg) {
  std::vector<uint8_t> bgr(320 * 32 * 3, 30);
  devices::DrawFrameCode(0xA5C3F00Du, 320, 32, bgr.data());
  Result<std::vector<uint8_t>> jpeg = devices::EncodeJpeg(bgr.data(), 320, 32, 60);
  ASSERT_TRUE(jpeg.ok());
  std::vector<uint8_t> back;
  int w = 0, h = 0;
  ASSERT_TRUE(devices::DecodeJpeg(*jpeg, back, w, h).ok());
  EXPECT_EQ(devices::ReadFrameCode(back.data(), w, h), 0xA5C3F00Du);
  std::fill(back.begin(), back.end(), 128);
  EXPECT_FALSE(devices::ReadFrameCode(back.data(), w, h).has_value());
  EXPECT_FALSE(devices::DecodeJpeg({1, 2, 3}, back, w, h).ok());
}

}  // namespace
}  // namespace efase::ingest
