#include "align/audio.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <samplerate.h>
#include <sndfile.h>

namespace efase::align {
namespace {

// A read-only view of bytes in memory behind libsndfile's virtual I/O callbacks.
struct MemoryFile {
  const std::vector<uint8_t>* bytes = nullptr;
  sf_count_t position = 0;
};

sf_count_t MemoryLength(void* user) {
  return static_cast<sf_count_t>(static_cast<MemoryFile*>(user)->bytes->size());
}

sf_count_t MemorySeek(sf_count_t offset, int whence, void* user) {
  auto* file = static_cast<MemoryFile*>(user);
  const auto size = static_cast<sf_count_t>(file->bytes->size());
  sf_count_t target = offset;
  if (whence == SEEK_CUR) {
    target += file->position;
  } else if (whence == SEEK_END) {
    target += size;
  }
  if (target < 0 || target > size) {
    return -1;
  }
  file->position = target;
  return target;
}

sf_count_t MemoryRead(void* destination, sf_count_t count, void* user) {
  auto* file = static_cast<MemoryFile*>(user);
  const auto size = static_cast<sf_count_t>(file->bytes->size());
  const sf_count_t n =
      std::clamp<sf_count_t>(size - file->position, 0, std::max<sf_count_t>(count, 0));
  if (n > 0) {
    std::memcpy(destination, file->bytes->data() + file->position, static_cast<size_t>(n));
  }
  file->position += n;
  return n;
}

sf_count_t MemoryWrite(const void*, sf_count_t, void*) { return 0; }  // read-only

sf_count_t MemoryTell(void* user) { return static_cast<MemoryFile*>(user)->position; }

struct SndfileCloser {
  void operator()(SNDFILE* file) const { sf_close(file); }
};
using SndfilePtr = std::unique_ptr<SNDFILE, SndfileCloser>;

// libsndfile reads a WAV whose data chunk was cut short without complaint: it shortens the frame
// count to the bytes present and logs "data : <declared> (should be <present>)". We reject that
// line, except for a declared size of 0 or 0xFFFFFFFF, which streaming writers leave in place
// when they cannot seek back to patch the header (tolerated on purpose).
Status CheckDataChunk(SNDFILE* file, const std::string& name) {
  std::string log(8192, '\0');
  sf_command(file, SFC_GET_LOG_INFO, log.data(), static_cast<int>(log.size()));
  log.resize(log.find('\0'));
  const size_t start = log.find("\ndata : ");
  if (start == std::string::npos) {
    return Status::Ok();
  }
  const size_t end = log.find('\n', start + 1);
  const std::string line = log.substr(start + 1, end == std::string::npos ? end : end - start - 1);
  if (line.find("should be") == std::string::npos) {
    return Status::Ok();
  }
  const unsigned long long declared = std::strtoull(line.c_str() + 7, nullptr, 10);
  if (declared == 0 || declared == 0xFFFFFFFFull) {
    return Status::Ok();
  }
  return Status::Error(name + ": truncated: the data chunk declares " + std::to_string(declared) +
                       " bytes, the file holds fewer (libsndfile: \"" + line + "\")");
}

// Decodes every frame of an opened file. libsndfile scales PCM to -1..1 (SFC_SET_NORM_FLOAT is
// on by default).
Result<Audio> Decode(SNDFILE* file, const SF_INFO& info, const std::string& name) {
  if (info.channels <= 0 || info.samplerate <= 0 || info.frames < 0) {
    return Status::Error(name + ": invalid header: " + std::to_string(info.channels) +
                         " channels at " + std::to_string(info.samplerate) + " Hz, " +
                         std::to_string(info.frames) + " frames");
  }
  EFASE_RETURN_IF_ERROR(CheckDataChunk(file, name));
  if (info.frames == 0) {
    return Status::Error(name + ": no audio frames");
  }
  Audio audio;
  audio.rate_hz = info.samplerate;
  audio.channels = info.channels;
  audio.samples.resize(static_cast<size_t>(info.frames) * info.channels);
  const sf_count_t read = sf_readf_float(file, audio.samples.data(), info.frames);
  if (sf_error(file) != SF_ERR_NO_ERROR) {
    return Status::Error(name + ": libsndfile: " + sf_strerror(file));
  }
  if (read != info.frames) {
    return Status::Error(name + ": truncated: the header declares " + std::to_string(info.frames) +
                         " frames, the data holds " + std::to_string(read));
  }
  return audio;
}

}  // namespace

std::vector<float> Audio::Mono() const {
  if (channels <= 1) {
    return samples;
  }
  const size_t frames = samples.size() / channels;
  std::vector<float> mono(frames);
  const float scale = 1.0f / static_cast<float>(channels);
  for (size_t f = 0; f < frames; ++f) {
    float sum = 0;
    for (int c = 0; c < channels; ++c) {
      sum += samples[f * channels + c];
    }
    mono[f] = sum * scale;
  }
  return mono;
}

double Audio::seconds() const {
  if (rate_hz <= 0 || channels <= 0) {
    return 0;
  }
  return static_cast<double>(samples.size() / channels) / rate_hz;
}

Result<std::vector<float>> MonoAt(const Audio& audio, int rate_hz) {
  if (rate_hz <= 0 || audio.rate_hz <= 0) {
    return Status::Error("cannot resample from " + std::to_string(audio.rate_hz) + " Hz to " +
                         std::to_string(rate_hz) + " Hz");
  }
  std::vector<float> mono = audio.Mono();
  if (audio.rate_hz == rate_hz || mono.empty()) return mono;
  const double ratio = static_cast<double>(rate_hz) / audio.rate_hz;
  std::vector<float> out(static_cast<size_t>(std::ceil(mono.size() * ratio)) + 16);
  SRC_DATA data{};
  data.data_in = mono.data();
  data.input_frames = static_cast<long>(mono.size());
  data.data_out = out.data();
  data.output_frames = static_cast<long>(out.size());
  data.src_ratio = ratio;
  const int error = src_simple(&data, SRC_SINC_MEDIUM_QUALITY, 1);
  if (error != 0)
    return Status::Error(std::string("resampling: libsamplerate: ") + src_strerror(error));
  out.resize(static_cast<size_t>(data.output_frames_gen));
  return out;
}

Result<AudioInfo> ProbeWav(const std::string& path) {
  SF_INFO info{};
  SndfilePtr file(sf_open(path.c_str(), SFM_READ, &info));
  if (!file)
    return Status::Error(path + ": cannot read audio: libsndfile: " + sf_strerror(nullptr));
  if (info.channels <= 0 || info.samplerate <= 0 || info.frames <= 0) {
    return Status::Error(path + ": no audio frames");
  }
  return AudioInfo{info.samplerate, info.channels, static_cast<int64_t>(info.frames)};
}

Result<Audio> ReadWav(const std::string& path) {
  SF_INFO info{};
  SndfilePtr file(sf_open(path.c_str(), SFM_READ, &info));
  if (!file) {
    // sf_strerror(nullptr) reports the last failed open: libsndfile keeps it in a global.
    return Status::Error(path + ": cannot read audio: libsndfile: " + sf_strerror(nullptr));
  }
  return Decode(file.get(), info, path);
}

Result<Audio> ReadWavBytes(const std::vector<uint8_t>& bytes) {
  static const std::string kName = "<memory>";
  SF_VIRTUAL_IO io{};
  io.get_filelen = MemoryLength;
  io.seek = MemorySeek;
  io.read = MemoryRead;
  io.write = MemoryWrite;
  io.tell = MemoryTell;
  MemoryFile memory{&bytes, 0};
  SF_INFO info{};
  SndfilePtr file(sf_open_virtual(&io, SFM_READ, &info, &memory));
  if (!file) {
    return Status::Error(kName + " (" + std::to_string(bytes.size()) +
                         " bytes): cannot read audio: libsndfile: " + sf_strerror(nullptr));
  }
  return Decode(file.get(), info, kName);
}

std::vector<uint8_t> EncodeWav(const Audio& audio) {
  const uint32_t channels = static_cast<uint32_t>(std::max(1, audio.channels));
  const auto rate = static_cast<uint32_t>(audio.rate_hz);
  const auto data_bytes = static_cast<uint32_t>(audio.samples.size() * 2);
  std::vector<uint8_t> out(44 + static_cast<size_t>(data_bytes));
  size_t at = 0;
  const auto text = [&](const char* t) {
    for (int k = 0; k < 4; ++k) out[at++] = static_cast<uint8_t>(t[k]);
  };
  const auto put = [&](uint32_t v, int bytes) {
    for (int k = 0; k < bytes; ++k) out[at++] = static_cast<uint8_t>(v >> (8 * k));
  };
  // RIFF header, "fmt " chunk (PCM), "data" chunk; little-endian throughout.
  text("RIFF");
  put(36 + data_bytes, 4);
  text("WAVE");
  text("fmt ");
  put(16, 4);
  put(1, 2);
  put(channels, 2);
  put(rate, 4);
  put(rate * channels * 2, 4);
  put(channels * 2, 2);
  put(16, 2);
  text("data");
  put(data_bytes, 4);
  for (float x : audio.samples) {
    const float c = std::isfinite(x) ? std::clamp(x, -1.0f, 1.0f) : 0.0f;
    put(static_cast<uint16_t>(static_cast<int16_t>(std::lround(c * 32767.0f))), 2);
  }
  return out;
}

}  // namespace efase::align
