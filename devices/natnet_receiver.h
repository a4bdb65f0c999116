#pragma once

// From NatNet datagrams to marker frames, without sockets: what the NatNet source
// (MarkerSourceKind::kNatNet) and a replayed capture (kReplay) both run every packet through.
//
// The server's info packet gives the NatNet version (or the caller forces one); its model
// definitions give the take's layout: every labelled marker of a model (rigid body, skeleton,
// NatNet 4.1 asset) in definition order, named "<model>_<marker>" from the marker set of the same
// name (NatNet 3 and earlier) or the model's own marker names (4.x), numbered where neither names
// them; then the markers of marker sets that belong to no model (not "all", which repeats the
// others). A frame then fills that layout: model markers from the frame's labelled markers by
// (model id, marker id), missing when absent or occluded; the other sets' markers from the
// frame's marker-set data. Positions are converted from metres to millimetres.
//
// The layout is fixed by the first definitions. Definitions that change later (a marker added to
// a model, a model removed) are matched by name: a marker the layout lacks is not streamed (and
// reported), one the server no longer defines is missing. Frames before any definitions are
// dropped, and the receiver asks for definitions (again after a second when none came); it asks
// again when a frame says the tracked models changed, and after a restart. Frame numbers give
// lost frames (a gap) and restarts (a number more than a second of frames behind the last); a
// number up to a second behind is a datagram that came late or twice, and is dropped.
//
// The rate is the server's answer to a "FrameRate" request when one passed through (the client's
// request and the server's response, as a capture holds them), else the median step of the
// frames' timestamps (their arrival times for NatNet 2.5, which has none).

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "devices/marker_source.h"
#include "devices/natnet.h"
#include "devices/take.h"

namespace efase::devices {

class NatNetReceiver {
 public:
  // `version`: the NatNet version to read frames with when the server's info packet is not seen
  // (a capture started late, a single packet); the server's own version wins when it comes.
  explicit NatNetReceiver(std::optional<natnet::Version> version = std::nullopt);

  // What one datagram brought.
  struct Update {
    std::optional<StreamFrame> frame;  // a frame in the layout
    int64_t lost = 0;                  // sender frames missing before it
    bool restarted = false;            // its frame number went back: a new baseline
    bool wants_definitions = false;    // ask the server for its model definitions now
    std::string problem;               // why the datagram gave nothing, when it should have
  };

  // Decodes `datagram` (received at `received_s` on the steady clock) and updates the state.
  Update Accept(std::span<const uint8_t> datagram, double received_s);

  const MarkerLayout& layout() const { return layout_; }
  // The version frames are read with, once known.
  std::optional<natnet::Version> version() const;
  const std::optional<natnet::ServerInfo>& server() const { return server_; }
  // The sending application and its version, "Motive 2.1.0.0"; "" before the server's info.
  std::string ServerName() const;
  // The models of the definitions, one line each: "RigidBody (rigid body 2, 5 markers)".
  const std::vector<std::string>& models() const { return models_; }
  // The frame rate from the frames' timestamps (the median step of the last 32), Hz; 0 until two
  // frames with timestamps came.
  double rate_hz() const { return rate_hz_; }
  // The layout's name of the labelled marker `id` (model id << 16 | marker id) by the latest
  // definitions; "" when they do not define it.
  std::string LabelledName(uint32_t id) const;
  // Changes whenever the server info or the definitions do (what a status shows of them).
  int64_t generation() const { return generation_; }
  // Server-info packets accepted so far (each answers a connect).
  int64_t server_infos() const { return server_infos_; }

 private:
  void AcceptDefinitions(const natnet::ModelDefinitions& definitions, Update& update);
  void AcceptFrame(const natnet::FrameOfData& frame, double received_s, Update& update);
  void AcceptText(natnet::MessageId id, std::span<const uint8_t> datagram);
  void Ask(double received_s, Update& update);
  void LearnRate(const natnet::FrameOfData& frame, double received_s, int64_t step);
  StreamFrame Place(const natnet::FrameOfData& frame, double received_s) const;
  void IndexSlots();  // labelled_slot_ from slots_

  // Where a marker of the layout comes from in a frame.
  struct Slot {
    bool labelled = true;  // a model marker: from the labelled markers
    uint32_t id = 0;       // labelled: model id << 16 | marker id
    std::string set;       // not labelled: the marker set's name
    size_t index = 0;      // and the marker's place in it
  };
  struct Definitions {
    std::vector<std::string> names;
    std::vector<Slot> slots;
    std::vector<std::string> models;
  };
  static Definitions Describe(const natnet::ModelDefinitions& definitions);

  std::optional<natnet::Version> forced_version_;
  std::optional<natnet::ServerInfo> server_;
  MarkerLayout layout_;
  std::vector<std::optional<Slot>> slots_;  // per layout marker; none: no longer defined
  std::unordered_map<uint32_t, size_t> labelled_slot_;  // labelled marker id → layout marker
  std::vector<std::string> models_;
  std::optional<int64_t> last_frame_;
  std::vector<double> steps_s_;  // the last timestamp steps
  std::optional<double> last_time_s_;
  double rate_hz_ = 0;
  bool rate_from_server_ = false;  // the answer to "FrameRate"
  bool frame_rate_asked_ = false;  // a "FrameRate" request passed, unanswered
  bool definitions_wanted_ = false;
  std::optional<double> last_ask_s_;
  int64_t server_infos_ = 0;
  int64_t generation_ = 0;
};

}  // namespace efase::devices
