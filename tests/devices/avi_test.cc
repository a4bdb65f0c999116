// The camera's MJPEG AVI files, checked against a writer and a reader that are not ours:
// OpenCV's AVI code (videoio, which only the tests link) reads what we write, we read what it
// writes. Each picture carries a frame code, so order and content are checked, not only counts.

#include "devices/avi.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "devices/camera.h"
#include "devices/video_codec.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

namespace fs = std::filesystem;
using namespace std::string_literals;

constexpr int kWidth = 256, kHeight = 32;  // the frame code's smallest picture

// Picture `k`: a grey field with k's frame code.
std::vector<uint8_t> Picture(uint32_t k, int width = kWidth, int height = kHeight) {
  std::vector<uint8_t> bgr(static_cast<size_t>(width) * height * 3, static_cast<uint8_t>(40 + k));
  DrawFrameCode(k, width, height, bgr.data());
  return bgr;
}

std::vector<uint8_t> Jpeg(uint32_t k, int width = kWidth, int height = kHeight) {
  const std::vector<uint8_t> bgr = Picture(k, width, height);
  Result<std::vector<uint8_t>> jpeg = EncodeJpeg(bgr.data(), width, height, 85);
  EXPECT_TRUE(jpeg.ok());
  return *jpeg;
}

std::string Slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void Spill(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// Every frame's code, as our reader gives the frames.
std::vector<uint32_t> CodesRead(const Result<AviInfo>& info,
                                const std::vector<std::vector<uint8_t>>& frames) {
  std::vector<uint32_t> codes;
  EXPECT_TRUE(info.ok()) << info.message();
  std::vector<uint8_t> bgr;
  for (const auto& f : frames) {
    int w = 0, h = 0;
    EXPECT_TRUE(DecodeJpeg(f, bgr, w, h).ok());
    codes.push_back(ReadFrameCode(bgr.data(), w, h).value_or(~0u));
  }
  return codes;
}

Result<AviInfo> ReadAll(const fs::path& path, std::vector<std::vector<uint8_t>>& frames) {
  frames.clear();
  return ReadAviFile(path.string(), [&](const uint8_t* data, size_t size) {
    frames.emplace_back(data, data + size);
    return Status::Ok();
  });
}

fs::path WriteOurs(const fs::path& dir, int frames, double fps, const std::string& name) {
  const fs::path path = dir / name;
  Result<std::unique_ptr<AviWriter>> avi = AviWriter::Create(path.string(), kWidth, kHeight, fps);
  EXPECT_TRUE(avi.ok()) << avi.message();
  for (int k = 0; k < frames; ++k) {
    const std::vector<uint8_t> jpeg = Jpeg(static_cast<uint32_t>(k));
    EXPECT_TRUE((*avi)->Add(jpeg.data(), jpeg.size()).ok());
  }
  EXPECT_TRUE((*avi)->Close().ok());
  return path;
}

std::vector<uint32_t> Expected(int frames) {
  std::vector<uint32_t> codes;
  for (int k = 0; k < frames; ++k) codes.push_back(static_cast<uint32_t>(k));
  return codes;
}

// Our file through an outside reader: OpenCV's own AVI code, or ffmpeg's (libavformat).
void ExpectReadBy(int backend, const fs::path& path, int frames, double fps) {
  cv::VideoCapture capture(path.string(), backend);
  ASSERT_TRUE(capture.isOpened()) << "backend " << backend;
  EXPECT_NEAR(capture.get(cv::CAP_PROP_FPS), fps, 1e-3);
  EXPECT_EQ(capture.get(cv::CAP_PROP_FRAME_COUNT), frames);
  std::vector<uint32_t> codes;
  cv::Mat frame;
  while (capture.read(frame) && !frame.empty()) {
    ASSERT_EQ(frame.cols, kWidth);
    ASSERT_EQ(frame.rows, kHeight);
    codes.push_back(ReadFrameCode(frame.data, frame.cols, frame.rows).value_or(~0u));
  }
  EXPECT_EQ(codes, Expected(frames)) << "backend " << backend;
}

TEST(Avi, OpenCvAndFfmpegReadEveryFrameWeWrite) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path path = WriteOurs(dir, 37, 29.97, "ours.avi");
  ExpectReadBy(cv::CAP_OPENCV_MJPEG, path, 37, 29.97);
  ExpectReadBy(cv::CAP_FFMPEG, path, 37, 29.97);
}

TEST(Avi, ReadsEveryFrameOpenCvWrites) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path path = dir / "opencv.avi";
  {
    cv::VideoWriter writer(path.string(),
                           cv::CAP_OPENCV_MJPEG,
                           cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                           25,
                           cv::Size(kWidth, kHeight),
                           true);
    ASSERT_TRUE(writer.isOpened());
    for (uint32_t k = 0; k < 41; ++k) {
      std::vector<uint8_t> bgr = Picture(k);
      writer.write(cv::Mat(kHeight, kWidth, CV_8UC3, bgr.data()));
    }
  }
  std::vector<std::vector<uint8_t>> frames;
  const Result<AviInfo> info = ReadAll(path, frames);
  ASSERT_TRUE(info.ok()) << info.message();
  EXPECT_EQ(info->fps, 25);
  EXPECT_EQ(info->width, kWidth);
  EXPECT_EQ(info->height, kHeight);
  EXPECT_EQ(info->codec, "MJPG");
  EXPECT_EQ(info->declared_frames, 41);
  EXPECT_FALSE(info->cut_short);
  EXPECT_EQ(CodesRead(info, frames), Expected(41));

  // The browser's frames: the file's own JPEGs.
  Result<VideoFrames> video = ReadVideoFrames(path.string());
  ASSERT_TRUE(video.ok()) << video.message();
  EXPECT_EQ(video->jpegs, frames);
  EXPECT_EQ(video->fps, 25);
}

TEST(Avi, OurOwnFilesReadBackWithTheirHeaders) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path path = WriteOurs(dir, 12, 120, "ours.avi");
  std::vector<std::vector<uint8_t>> frames;
  const Result<AviInfo> info = ReadAll(path, frames);
  ASSERT_TRUE(info.ok()) << info.message();
  EXPECT_EQ(info->fps, 120);
  EXPECT_EQ(info->declared_frames, 12);
  EXPECT_EQ(info->frames, 12);
  EXPECT_EQ(CodesRead(info, frames), Expected(12));
  // RIFF's size is the file's, less its own 8 bytes.
  const std::string bytes = Slurp(path);
  uint32_t riff = 0;
  std::memcpy(&riff, bytes.data() + 4, 4);
  EXPECT_EQ(riff + 8, bytes.size());
}

TEST(Avi, AFileWhoseWriterStoppedReadsAsFarAsItGoes) {
  const fs::path dir = testing::CreateTestDir();
  std::string bytes = Slurp(WriteOurs(dir, 10, 30, "whole.avi"));
  // What a writer killed mid-take leaves: sizes still 0, no index, the last frame half written.
  const size_t index = bytes.rfind("idx1");
  ASSERT_NE(index, std::string::npos);
  const size_t last = bytes.rfind("00dc", index);
  bytes.resize(last + 8 + 100);
  std::memset(bytes.data() + 4, 0, 4);
  std::memset(bytes.data() + 216, 0, 4);
  const fs::path cut = dir / "cut.avi";
  Spill(cut, bytes);
  std::vector<std::vector<uint8_t>> frames;
  const Result<AviInfo> info = ReadAll(cut, frames);
  ASSERT_TRUE(info.ok()) << info.message();
  EXPECT_TRUE(info->cut_short);
  EXPECT_EQ(CodesRead(info, frames), Expected(9));
}

TEST(Avi, AFullFileEndsTheVideoAndKeepsWhatItHolds) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path path = dir / "small.avi";
  const std::vector<uint8_t> jpeg = Jpeg(0);
  Result<std::unique_ptr<AviWriter>> avi =
      AviWriter::Create(path.string(), kWidth, kHeight, 30, 224 + 5 * (jpeg.size() + 40));
  ASSERT_TRUE(avi.ok());
  int added = 0;
  Status s = Status::Ok();
  for (uint32_t k = 0; k < 20 && s.ok(); ++k) {
    const std::vector<uint8_t> frame = Jpeg(k);
    s = (*avi)->Add(frame.data(), frame.size());
    if (s.ok()) ++added;
  }
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE((*avi)->full());
  EXPECT_THAT(s.message(), HasSubstr("an AVI file can hold"));
  EXPECT_GE(added, 3);
  ASSERT_TRUE((*avi)->Close().ok());
  cv::VideoCapture capture(path.string(), cv::CAP_OPENCV_MJPEG);
  ASSERT_TRUE(capture.isOpened());
  EXPECT_EQ(capture.get(cv::CAP_PROP_FRAME_COUNT), added);
}

TEST(Avi, RefusesWhatIsNotAnMjpegAvi) {
  const fs::path dir = testing::CreateTestDir();
  const auto none = [](const uint8_t*, size_t) { return Status::Ok(); };
  const std::string wav = "RIFF\x24\0\0\0WAVEfmt "s;
  EXPECT_THAT(ReadAviBytes(reinterpret_cast<const uint8_t*>(wav.data()), wav.size(), none),
              FailsWith("not an AVI file"));
  std::string bytes = Slurp(WriteOurs(dir, 3, 30, "ours.avi"));
  std::string h264 = bytes;
  for (const size_t at : {h264.find("MJPG"), h264.rfind("MJPG")}) h264.replace(at, 4, "H264");
  EXPECT_THAT(ReadAviBytes(reinterpret_cast<const uint8_t*>(h264.data()), h264.size(), none),
              FailsWith("video is 'H264', not MJPEG"));
  std::string audio = bytes;
  audio.replace(audio.find("vids"), 4, "auds");
  EXPECT_THAT(ReadAviBytes(reinterpret_cast<const uint8_t*>(audio.data()), audio.size(), none),
              FailsWith("no video stream"));
  // Lists inside lists, deeper than AVI files go.
  std::string deep = "RIFF\0\0\0\0AVI "s;
  for (int i = 0; i < 20; ++i) deep += "LIST\0\0\0\0movi"s;
  EXPECT_THAT(ReadAviBytes(reinterpret_cast<const uint8_t*>(deep.data()), deep.size(), none),
              FailsWith("deeper"));
  EXPECT_THAT(ReadAviFile((dir / "none.avi").string(), none),
              FailsWith("cannot open the video file"));
}

std::vector<uint8_t> WithoutHuffmanTables(std::vector<uint8_t> jpeg) {
  StripHuffmanTables(jpeg);
  return jpeg;
}

TEST(Avi, CameraFramesWithoutHuffmanTablesComeOutWhole) {
  const fs::path dir = testing::CreateTestDir();
  const std::vector<uint8_t> bare = WithoutHuffmanTables(Jpeg(5));
  ASSERT_TRUE(JpegHasHuffmanTables(Jpeg(5).data(), Jpeg(5).size()));
  ASSERT_FALSE(JpegHasHuffmanTables(bare.data(), bare.size()));
  std::vector<uint8_t> bgr;
  int w = 0, h = 0;
  ASSERT_TRUE(DecodeJpeg(bare, bgr, w, h).ok()) << "the standard tables are meant";
  EXPECT_EQ(ReadFrameCode(bgr.data(), w, h), 5u);

  // Stored as the camera sent it, handed to the browser with tables.
  const fs::path raw = dir / "raw.avi";
  {
    Result<std::unique_ptr<AviWriter>> avi = AviWriter::Create(raw.string(), kWidth, kHeight, 30);
    ASSERT_TRUE(avi.ok());
    ASSERT_TRUE((*avi)->Add(bare.data(), bare.size()).ok());
    ASSERT_TRUE((*avi)->Close().ok());
  }
  Result<VideoFrames> video = ReadVideoFrames(raw.string());
  ASSERT_TRUE(video.ok()) << video.message();
  ASSERT_EQ(video->jpegs.size(), 1u);
  EXPECT_TRUE(JpegHasHuffmanTables(video->jpegs[0].data(), video->jpegs[0].size()));

  // Through the take's writer: frames of its size with tables go in as they are, the others
  // are made whole (and scaled) first.
  const fs::path take = dir / "take.avi";
  Result<std::unique_ptr<VideoFileWriter>> writer =
      VideoFileWriter::Create(take.string(), kWidth, kHeight, 30);
  ASSERT_TRUE(writer.ok());
  const std::vector<uint8_t> whole = Jpeg(6);
  ASSERT_TRUE((*writer)->AddJpeg(whole, kWidth, kHeight).ok());
  ASSERT_TRUE((*writer)->AddJpeg(bare, kWidth, kHeight).ok());
  ASSERT_TRUE((*writer)->AddJpeg(Jpeg(7, 2 * kWidth, 2 * kHeight), 2 * kWidth, 2 * kHeight).ok());
  EXPECT_FALSE((*writer)->AddJpeg({1, 2, 3}, kWidth, kHeight).ok());
  ASSERT_TRUE((*writer)->Close().ok());
  std::vector<std::vector<uint8_t>> frames;
  const Result<AviInfo> info = ReadAll(take, frames);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0], whole);
  for (const auto& f : frames) EXPECT_TRUE(JpegHasHuffmanTables(f.data(), f.size()));
  ASSERT_TRUE(info.ok()) << info.message();
  int sw = 0, sh = 0;
  ASSERT_TRUE(JpegSize(frames[2], sw, sh).ok());
  EXPECT_EQ(sw, kWidth);
  EXPECT_EQ(sh, kHeight);
  frames.pop_back();  // scaled to half: its code's squares are too small to read
  EXPECT_EQ(CodesRead(info, frames), (std::vector<uint32_t>{6, 5}));
}

}  // namespace
}  // namespace efase::devices
