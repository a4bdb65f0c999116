#include "align/speech.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "align/audio.h"
#include "align/phone_set.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::align {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> Labels(const Speech& speech) {
  std::vector<std::string> labels;
  for (const Interval& p : speech.phones) labels.push_back(p.label);
  return labels;
}

bool Contains(const std::vector<std::string>& labels, const std::string& label) {
  return std::find(labels.begin(), labels.end(), label) != labels.end();
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Checks the shape Speak promises: Festival phones, contiguous from 0 to duration_s.
void ExpectContiguous(const Speech& speech) {
  ASSERT_FALSE(speech.phones.empty());
  EXPECT_EQ(speech.phones.front().start, 0);
  for (size_t i = 0; i < speech.phones.size(); ++i) {
    const Interval& p = speech.phones[i];
    EXPECT_TRUE(IsFestivalPhone(p.label)) << p.label;
    EXPECT_LT(p.start, p.end) << p.label;
    if (i > 0) {
      EXPECT_EQ(p.start, speech.phones[i - 1].end) << p.label;
    }
  }
  EXPECT_EQ(speech.phones.back().end, speech.duration_s);
}

TEST(Speak, Nominal) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path wav = dir / "said.wav";
  Result<Speech> speech = Speak("I know you meant it.", wav.string());
  ASSERT_TRUE(speech.ok()) << speech.message();
  ExpectContiguous(*speech);
  const std::vector<std::string> labels = Labels(*speech);
  EXPECT_EQ(labels.front(), "pau");
  EXPECT_EQ(labels.back(), "pau");
  for (const char* phone : {"ay", "n", "ow", "y", "uw", "m", "eh", "t", "ih"}) {
    EXPECT_TRUE(Contains(labels, phone)) << phone;
  }

  Result<Audio> audio = ReadWav(wav.string());
  ASSERT_TRUE(audio.ok()) << audio.message();
  EXPECT_EQ(audio->rate_hz, 16000);
  EXPECT_EQ(audio->channels, 1);
  EXPECT_NEAR(speech->duration_s, audio->seconds(), 0.010);
  EXPECT_GT(speech->duration_s, 0.8);

  // The temporary segment file and script are gone: the WAV is all that is left.
  std::vector<fs::path> left;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) left.push_back(e.path());
  EXPECT_EQ(left, std::vector<fs::path>{wav});
}

TEST(Speak, DurationStretchSpeaksSlower) {
  const fs::path dir = testing::CreateTestDir();
  Result<Speech> normal = Speak("I know you meant it.", (dir / "normal.wav").string());
  SpeechOptions slow_options;
  slow_options.duration_stretch = 1.5;
  Result<Speech> slow = Speak("I know you meant it.", (dir / "slow.wav").string(), slow_options);
  ASSERT_TRUE(normal.ok()) << normal.message();
  ASSERT_TRUE(slow.ok()) << slow.message();
  EXPECT_GT(slow->duration_s, 1.2 * normal->duration_s);
  EXPECT_EQ(Labels(*slow), Labels(*normal));
}

TEST(Speak, QuotesAndBackslashesAreSpokenSafely) {
  const fs::path dir = testing::CreateTestDir();
  // A text that would end the Scheme string early and run code of its own if not escaped.
  const std::string text = "She said \"yes\\\") (system \\\"touch " + (dir / "pwned").string() +
                           "\\\") (\" and went home.";
  Result<Speech> speech = Speak(text, (dir / "quoted.wav").string());
  ASSERT_TRUE(speech.ok()) << speech.message();
  ExpectContiguous(*speech);
  EXPECT_FALSE(fs::exists(dir / "pwned"));
  // It starts with "she" and ends with "home": the whole text reached Festival as one string.
  const std::vector<std::string> labels = Labels(*speech);
  ASSERT_GE(labels.size(), 8u);
  EXPECT_EQ(std::vector<std::string>(labels.begin(), labels.begin() + 3),
            (std::vector<std::string>{"pau", "sh", "iy"}));
  EXPECT_EQ(std::vector<std::string>(labels.end() - 4, labels.end()),
            (std::vector<std::string>{"hh", "ow", "m", "pau"}));
}

TEST(Speak, RejectsEmptyText) {
  const fs::path dir = testing::CreateTestDir();
  for (const std::string text : {"", "   ", " \t\r\n "}) {
    Result<Speech> speech = Speak(text, (dir / "empty.wav").string());
    ASSERT_FALSE(speech.ok());
    EXPECT_THAT(speech.message(), HasSubstr("cannot speak an empty text")) << speech.message();
  }
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(Speak, RejectsBadOptions) {
  const fs::path dir = testing::CreateTestDir();
  SpeechOptions options;
  options.duration_stretch = 0;
  Result<Speech> speech = Speak("Hello.", (dir / "a.wav").string(), options);
  ASSERT_FALSE(speech.ok());
  EXPECT_THAT(speech.message(), HasSubstr("duration_stretch must be > 0")) << speech.message();

  options = {};
  options.f0_mean_hz = -5;
  EXPECT_THAT(options.Check().message(), HasSubstr("f0_mean_hz"));
  options = {};
  options.f0_std_hz = NAN;
  EXPECT_THAT(options.Check().message(), HasSubstr("f0_std_hz"));
  EXPECT_TRUE(SpeechOptions().Check().ok());
}

TEST(Speak, FailsWhenTheWavCannotBeWritten) {
  const fs::path dir = testing::CreateTestDir();
  Result<Speech> speech = Speak("Hello.", (dir / "missing" / "a.wav").string());
  ASSERT_FALSE(speech.ok());
  EXPECT_THAT(speech.message(), HasSubstr("cannot write the Festival script")) << speech.message();
}

TEST(SpeakAll, Nominal) {
  const fs::path dir = testing::CreateTestDir();
  std::vector<SpeechRequest> requests(3);
  requests[0] = {"Hello there.", 1.0, 0, 0, (dir / "a.wav").string(), (dir / "a.lab").string()};
  requests[1] = {"Hello there.", 1.0, 180, 30, (dir / "b.wav").string(), (dir / "b.lab").string()};
  // After a request with its own pitch, 0 means the voice's own again, not the previous one's.
  requests[2] = {"Hello there.", 1.0, 0, 0, (dir / "c.wav").string(), (dir / "c.lab").string()};
  const fs::path script = dir / "speak.scm";
  const Status status = SpeakAll(requests, script.string());
  ASSERT_TRUE(status.ok()) << status.message();
  EXPECT_TRUE(fs::exists(script));
  for (const SpeechRequest& r : requests) {
    EXPECT_GT(fs::file_size(r.wav_path), 1000u) << r.wav_path;
    EXPECT_THAT(ReadBytes(r.lab_path), HasSubstr("pau")) << r.lab_path;
  }
  EXPECT_NE(ReadBytes(requests[0].wav_path), ReadBytes(requests[1].wav_path));
  EXPECT_EQ(ReadBytes(requests[0].wav_path), ReadBytes(requests[2].wav_path));
}

TEST(SpeakAll, RejectsBlankTextByIndex) {
  const fs::path dir = testing::CreateTestDir();
  std::vector<SpeechRequest> requests(2);
  requests[0] = {"Hello.", 1.0, 0, 0, (dir / "a.wav").string(), (dir / "a.lab").string()};
  requests[1] = {" ", 1.0, 0, 0, (dir / "b.wav").string(), (dir / "b.lab").string()};
  const Status status = SpeakAll(requests, (dir / "speak.scm").string());
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr("speech request 1: the text is empty"))
      << status.message();
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(SpeakAll, ReportsFestivalFailure) {
  const fs::path dir = testing::CreateTestDir();
  // Festival cannot write into a folder that does not exist.
  const std::vector<SpeechRequest> requests = {{"Hello.",
                                                1.0,
                                                0,
                                                0,
                                                (dir / "missing" / "a.wav").string(),
                                                (dir / "missing" / "a.lab").string()}};
  const Status status = SpeakAll(requests, (dir / "speak.scm").string());
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr("festival did not speak 'Hello.'")) << status.message();
  // Festival's own reason is quoted, not its closing remark about the script.
  EXPECT_THAT(status.message(), HasSubstr("failed to write wave")) << status.message();
}

}  // namespace
}  // namespace efase::align
