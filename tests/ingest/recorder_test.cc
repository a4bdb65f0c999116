// Recording from a live source: the simulated stage's stream server over loopback TCP, with and
// without dropped connections, into a sink that keeps what it is given.

#include "ingest/recorder.h"

#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "devices/marker_source.h"
#include "sim/stream_server.h"

#include "tests/support/matchers.h"

namespace efase::ingest {
namespace {

using devices::MarkerSourceKind;
using devices::MarkerSourceOptions;

constexpr int kMarkers = 6;
constexpr int kFrames = 600;

// A take whose samples say which frame they are: x = frame, y = marker, z = 1.
devices::Take CountingTake() {
  devices::Take take;
  take.meta.rate_hz = 120;
  for (int m = 0; m < kMarkers; ++m) take.layout.names.push_back("M" + std::to_string(m));
  for (int f = 0; f < kFrames; ++f) {
    for (int m = 0; m < kMarkers; ++m) {
      take.xyz.push_back(static_cast<float>(f));
      take.xyz.push_back(static_cast<float>(m));
      take.xyz.push_back(1);
    }
  }
  return take;
}

// Keeps the frames and gaps it is given, in memory, with the time of every call.
class MemorySink : public RecordingSink {
 public:
  explicit MemorySink(int64_t fail_after = -1) : fail_after_(fail_after) {}
  Status Append(const float* xyz, int64_t frames) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (fail_after_ >= 0 && frames_ + frames > fail_after_) return Status::Error("disk full");
    xyz_.insert(xyz_.end(), xyz, xyz + frames * 3 * kMarkers);
    frames_ += frames;
    calls_.push_back(devices::internal::MonotonicSeconds());
    return Status::Ok();
  }
  Status AppendGap(int64_t frames, const std::string& reason) override {
    std::lock_guard<std::mutex> lock(mu_);
    gaps_.push_back({frames_, frames});
    reasons_.push_back(reason);
    xyz_.insert(xyz_.end(), static_cast<size_t>(frames * 3 * kMarkers), NAN);
    frames_ += frames;
    return Status::Ok();
  }
  int64_t frames() const { return frames_; }
  const std::vector<float>& xyz() const { return xyz_; }
  const std::vector<std::pair<int64_t, int64_t>>& gaps() const { return gaps_; }
  const std::vector<std::string>& reasons() const { return reasons_; }
  const std::vector<double>& calls() const { return calls_; }

 private:
  std::mutex mu_;
  int64_t fail_after_;
  int64_t frames_ = 0;
  std::vector<float> xyz_;
  std::vector<std::pair<int64_t, int64_t>> gaps_;
  std::vector<std::string> reasons_;
  std::vector<double> calls_;
};

struct Stage {
  std::unique_ptr<sim::StreamServer> server;
  std::unique_ptr<devices::MarkerSource> source;
  std::unique_ptr<Recorder> recorder;
};

Stage StartStage(const sim::FaultSpec& faults) {
  Stage stage;
  sim::StreamServerOptions so;
  so.faults = faults;
  Result<std::unique_ptr<sim::StreamServer>> server = sim::StreamServer::Start(so, CountingTake());
  EXPECT_TRUE(server.ok()) << server.message();
  if (!server.ok()) return stage;
  stage.server = std::move(*server);
  MarkerSourceOptions mo;
  mo.kind = MarkerSourceKind::kTcp;
  mo.address = "tcp://127.0.0.1:" + std::to_string(stage.server->port());
  mo.reconnect_interval_s = 0.1;
  Result<std::unique_ptr<devices::MarkerSource>> source = devices::CreateMarkerSource(mo);
  EXPECT_TRUE(source.ok()) << source.message();
  stage.source = std::move(*source);
  Result<std::unique_ptr<Recorder>> recorder = Recorder::Create(*stage.source);
  EXPECT_TRUE(recorder.ok()) << recorder.message();
  stage.recorder = std::move(*recorder);
  EXPECT_TRUE(stage.recorder->WaitForLayout(5.0));
  return stage;
}

// Every recorded frame outside the gaps is the take's frame (first + i) mod kFrames: nothing was
// lost, repeated or moved, and the gaps hold exactly the frames that did not come.
void ExpectTakeClock(const MemorySink& sink) {
  ASSERT_GT(sink.frames(), 0);
  const std::vector<float>& x = sink.xyz();
  ASSERT_FALSE(std::isnan(x[0]));
  const auto first = static_cast<int64_t>(x[0]);
  int64_t present = 0;
  for (int64_t i = 0; i < sink.frames(); ++i) {
    const float* row = x.data() + i * 3 * kMarkers;
    if (std::isnan(row[0])) continue;
    ++present;
    ASSERT_EQ(static_cast<int64_t>(row[0]), (first + i) % kFrames) << "frame " << i;
    for (int m = 0; m < kMarkers; ++m) ASSERT_EQ(row[3 * m + 1], static_cast<float>(m));
  }
  int64_t gap_frames = 0;
  for (const auto& g : sink.gaps()) gap_frames += g.second;
  EXPECT_EQ(present + gap_frames, sink.frames());
}

TEST(Recorder, RecordsEveryFrameBetweenStartAndStop) {
  Stage stage = StartStage({});
  ASSERT_TRUE(stage.recorder);
  EXPECT_EQ(stage.recorder->layout().size(), kMarkers);
  EXPECT_EQ(stage.recorder->rate_hz(), 120);
  MemorySink sink;
  ASSERT_TRUE(stage.recorder->Start(sink).ok());
  EXPECT_FALSE(stage.recorder->Start(sink).ok());  // already recording
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_TRUE(stage.recorder->status().recording);
  EXPECT_GT(stage.recorder->status().frames_flushed, 0);  // appended while recording
  Result<RecorderStatus> done = stage.recorder->Stop();
  ASSERT_TRUE(done.ok()) << done.message();
  EXPECT_FALSE(done->recording);
  EXPECT_EQ(done->frames, sink.frames());
  EXPECT_EQ(done->frames_flushed, sink.frames());
  EXPECT_NEAR(static_cast<double>(sink.frames()), 180, 20);
  EXPECT_EQ(done->gaps, 0);
  ExpectTakeClock(sink);
  // Appends came at least every half second: a crash loses less than a second.
  for (size_t i = 1; i < sink.calls().size(); ++i) {
    EXPECT_LT(sink.calls()[i] - sink.calls()[i - 1], 0.5);
  }
  EXPECT_GE(sink.calls().size(), 4u);
  EXPECT_FALSE(stage.recorder->Stop().ok());  // not recording
  // Not recording: frames keep coming for a live view, and none go to the sink.
  const int64_t kept = sink.frames();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_TRUE(stage.recorder->latest().has_value());
  EXPECT_EQ(sink.frames(), kept);
}

TEST(Recorder, MarksTheGapsOfALostConnection) {
  sim::FaultSpec faults;
  faults.drop_period_s = 0.6;  // the server closes the connection every 0.6 s
  Stage stage = StartStage(faults);
  ASSERT_TRUE(stage.recorder);
  MemorySink sink;
  ASSERT_TRUE(stage.recorder->Start(sink).ok());
  const auto start = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  Result<RecorderStatus> done = stage.recorder->Stop();
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(done.ok()) << done.message();
  EXPECT_GE(done->gaps, 2);
  EXPECT_GT(done->gap_frames, 0);
  ASSERT_EQ(sink.reasons().size(), static_cast<size_t>(done->gaps));
  // The take keeps the stage's clock: its length is the time recorded, gaps included.
  EXPECT_NEAR(static_cast<double>(sink.frames()) / 120.0, elapsed, 0.15);
  ExpectTakeClock(sink);
}

TEST(Recorder, ReportsASinkFailure) {
  Stage stage = StartStage({});
  ASSERT_TRUE(stage.recorder);
  MemorySink sink(/*fail_after=*/40);
  ASSERT_TRUE(stage.recorder->Start(sink).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  EXPECT_FALSE(stage.recorder->status().last_error.empty());
  Result<RecorderStatus> done = stage.recorder->Stop();
  ASSERT_FALSE(done.ok());
  EXPECT_THAT(done.message(), HasSubstr("disk full"));
  EXPECT_LE(sink.frames(), 40);
  // The recorder can record again afterwards.
  MemorySink next;
  ASSERT_TRUE(stage.recorder->Start(next).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(stage.recorder->Stop().ok());
  EXPECT_GT(next.frames(), 0);
  ExpectTakeClock(next);
}

TEST(Recorder, RefusesToStartBeforeTheSourceIsKnown) {
  MarkerSourceOptions mo;
  mo.kind = MarkerSourceKind::kTcp;
  mo.address = "tcp://127.0.0.1:9";  // nothing listens there
  Result<std::unique_ptr<devices::MarkerSource>> source = devices::CreateMarkerSource(mo);
  ASSERT_TRUE(source.ok());
  Result<std::unique_ptr<Recorder>> recorder = Recorder::Create(**source);
  ASSERT_TRUE(recorder.ok());
  EXPECT_FALSE((*recorder)->WaitForLayout(0.1));
  MemorySink sink;
  const Status s = (*recorder)->Start(sink);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("not announced")) << s.message();
  RecorderOptions bad;
  bad.flush_interval_s = 2;
  EXPECT_FALSE(Recorder::Create(**source, bad).ok());
}

}  // namespace
}  // namespace efase::ingest

namespace efase::ingest {
namespace {

// A source that plays a fixed list of frames (index, arrival time) or errors, for sequences a
// network sender only makes by accident: huge jumps of the frame count, a permanent failure.
class ScriptedSource : public devices::MarkerSource {
 public:
  struct Step {
    int64_t index = 0;
    double received_s = 0;  // relative to the source's creation
    bool error = false;
  };
  explicit ScriptedSource(std::vector<Step> steps) : steps_(std::move(steps)) {
    for (int m = 0; m < kMarkers; ++m) layout_.names.push_back("M" + std::to_string(m));
    start_ = devices::internal::MonotonicSeconds() + 0.2;
  }
  const devices::MarkerLayout& layout() const override { return layout_; }
  Result<std::optional<devices::StreamFrame>> Next(double timeout_s) override {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(timeout_s, 0.005)));
    std::lock_guard<std::mutex> lock(mu_);
    if (next_ >= steps_.size() || devices::internal::MonotonicSeconds() < start_) {
      return std::optional<devices::StreamFrame>();
    }
    const Step& s = steps_[next_++];
    if (s.error) return Status::Error("the sender's layout changed");
    devices::StreamFrame f;
    f.index = s.index;
    f.received_s = start_ + s.received_s;
    for (int m = 0; m < kMarkers; ++m) {
      f.xyz.push_back(static_cast<float>(s.index % kFrames));
      f.xyz.push_back(static_cast<float>(m));
      f.xyz.push_back(1);
    }
    return std::optional<devices::StreamFrame>(std::move(f));
  }
  devices::SourceStatus status() const override {
    devices::SourceStatus st;
    st.connected = true;
    st.nominal_rate_hz = 120;
    return st;
  }
  bool done() const {
    std::lock_guard<std::mutex> lock(mu_);
    return next_ >= steps_.size();
  }

 private:
  devices::MarkerLayout layout_;
  std::vector<Step> steps_;
  mutable std::mutex mu_;
  size_t next_ = 0;
  double start_ = 0;
};

void WaitUntilDone(const ScriptedSource& source) {
  for (int i = 0; i < 400 && !source.done(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

TEST(Recorder, GapsFollowTheClockWhenTheCountJumps) {
  // Frames 0..9, then the count jumps by 2^50 a tenth of a second later, then goes on.
  std::vector<ScriptedSource::Step> steps;
  for (int i = 0; i < 10; ++i) steps.push_back({i, i / 120.0});
  const int64_t far = int64_t{1} << 50;
  for (int i = 0; i < 10; ++i) steps.push_back({far + i, (21 + i) / 120.0});
  ScriptedSource source(steps);
  Result<std::unique_ptr<Recorder>> recorder = Recorder::Create(source);
  ASSERT_TRUE(recorder.ok());
  ASSERT_TRUE((*recorder)->WaitForLayout(1));
  MemorySink sink;
  ASSERT_TRUE((*recorder)->Start(sink).ok());
  WaitUntilDone(source);
  Result<RecorderStatus> done = (*recorder)->Stop();
  ASSERT_TRUE(done.ok()) << done.message();
  ASSERT_EQ(sink.gaps().size(), 1u);
  EXPECT_EQ(sink.gaps()[0].first, 10);
  EXPECT_EQ(sink.gaps()[0].second, 11);  // frames 10..20 by the clock, not 2^50
  EXPECT_EQ(sink.frames(), 31);
}

TEST(Recorder, KeepsTheFramesBeforeASourceFailure) {
  std::vector<ScriptedSource::Step> steps;
  for (int i = 0; i < 5; ++i) steps.push_back({i, i / 120.0});
  steps.push_back({0, 0, true});
  ScriptedSource source(steps);
  Result<std::unique_ptr<Recorder>> recorder = Recorder::Create(source);
  ASSERT_TRUE(recorder.ok());
  ASSERT_TRUE((*recorder)->WaitForLayout(1));
  MemorySink sink;
  ASSERT_TRUE((*recorder)->Start(sink).ok());
  WaitUntilDone(source);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_FALSE((*recorder)->status().last_error.empty());
  Result<RecorderStatus> done = (*recorder)->Stop();
  ASSERT_FALSE(done.ok());
  EXPECT_THAT(done.message(), HasSubstr("layout changed")) << done.message();
  EXPECT_EQ(sink.frames(), 5);  // the frames that came, and no gap padded after them
  EXPECT_TRUE(sink.gaps().empty());
  EXPECT_FALSE((*recorder)->Start(sink).ok());  // the source is gone for good
}

}  // namespace
}  // namespace efase::ingest
