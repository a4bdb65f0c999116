// libFuzzer target for the marker stream decoder: any bytes, fed whole and in pieces, must give
// the same messages, keeping the format's invariants, or a one-line error naming a byte offset;
// a whole hello decoded must encode back to the same bytes, a whole frame to the same header,
// index, time and count (its samples may differ where a non-finite one was made NaN).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/marker_stream.h"

namespace {

using efase::devices::FrameMessage;
using efase::devices::HelloMessage;
using efase::devices::StreamDecoder;
using efase::devices::StreamMessage;

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "marker_stream_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

void CheckError(const efase::Status& status) {
  const std::string& message = status.message();
  Require(message.rfind("byte ", 0) == 0, "an error starts with its byte offset");
  Require(message.find('\n') == std::string::npos, "an error is one line");
}

void CheckHello(const HelloMessage& hello) {
  Require(hello.layout.size() >= 1 && hello.layout.size() <= efase::devices::kMaxStreamMarkers,
          "marker count within limits");
  Require(hello.rate_hz > 0 && hello.rate_hz <= efase::devices::kMaxStreamRateHz, "rate valid");
  Require(hello.layout.roles.empty() || hello.layout.roles.size() == hello.layout.names.size(),
          "roles empty or one per marker");
  efase::Result<std::vector<uint8_t>> again = efase::devices::EncodeHello(hello);
  Require(again.ok(), "a decoded hello encodes again");
  Require(efase::devices::DecodeHello(*again).ok(), "the re-encoded hello decodes");
}

void CheckFrame(const FrameMessage& frame, int markers) {
  Require(frame.markers() == markers, "a frame has the hello's marker count");
  Require(frame.index >= 0 && std::isfinite(frame.time_s), "index and time valid");
  for (size_t i = 0; i < frame.xyz.size(); i += 3) {
    const int nans =
        std::isnan(frame.xyz[i]) + std::isnan(frame.xyz[i + 1]) + std::isnan(frame.xyz[i + 2]);
    Require(nans == 0 || nans == 3, "a sample is all NaN or has no NaN");
    for (int c = 0; c < 3; ++c) Require(!std::isinf(frame.xyz[i + c]), "no infinite coordinate");
  }
}

// Decodes `data` fed in pieces of `step` bytes; returns the messages decoded.
int DecodeInPieces(std::span<const uint8_t> data, size_t step) {
  StreamDecoder decoder;
  int messages = 0;
  for (size_t at = 0; at < data.size(); at += step) {
    decoder.Append(data.subspan(at, std::min(step, data.size() - at)));
    while (true) {
      efase::Result<std::optional<StreamMessage>> m = decoder.Next();
      if (!m.ok()) {
        CheckError(m.status());
        return messages;
      }
      if (!m->has_value()) break;
      ++messages;
      if (const auto* hello = std::get_if<HelloMessage>(&**m)) CheckHello(*hello);
      if (const auto* frame = std::get_if<FrameMessage>(&**m))
        CheckFrame(*frame, decoder.markers());
    }
    Require(decoder.buffered() <=
                efase::devices::kStreamHeaderBytes + efase::devices::kMaxPayloadBytes + step,
            "at most one message buffered");
  }
  return messages;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const uint8_t> bytes(data, size);
  const int whole = DecodeInPieces(bytes, size > 0 ? size : 1);
  const int pieces = DecodeInPieces(bytes, 7);
  Require(whole == pieces, "the same messages whatever the read sizes");
  // The standalone decoders on the input as one message must not crash either.
  const efase::Result<HelloMessage> hello = efase::devices::DecodeHello(bytes);
  if (hello.ok()) {
    CheckHello(*hello);
    const std::vector<uint8_t> again = efase::devices::EncodeHello(*hello).value();
    Require(std::equal(again.begin(), again.end(), bytes.begin(), bytes.end()),
            "a hello encodes back to its bytes");
  } else {
    CheckError(hello.status());
  }
  const efase::Result<FrameMessage> frame = efase::devices::DecodeFrame(bytes, 3);
  if (frame.ok()) {
    CheckFrame(*frame, 3);
    std::vector<uint8_t> again;
    efase::devices::EncodeFrame(frame->index, frame->time_s, frame->xyz, again);
    Require(again.size() == size && std::equal(again.begin(), again.begin() + 32, bytes.begin()),
            "a frame encodes back to its header, index, time and count");
  } else {
    CheckError(frame.status());
  }
  return 0;
}
