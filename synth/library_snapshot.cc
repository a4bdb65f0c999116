// The node library's snapshot (synth/library.h): one file beside the database with everything
// Load derives from the store — the nodes in slot order, their frames' coefficients, their cost
// features, the rest poses — so that a reader maps it instead of reading 70,000 nodes and their
// takes and computing their features again.
//
// The file's layout and its check are in synth/library_format.h.

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <unordered_map>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "base/digest.h"
#include "synth/costs.h"
#include "synth/library.h"
#include "synth/library_format.h"

namespace efase::synth {
namespace {

using format::Header;
using format::kAlign;
using format::Record;
using format::Text;

// A digest with strings and numbers.
struct Hasher : Digest128 {
  void String(const std::string& s) { AddBytes(s.data(), s.size()); }
  void Number(int64_t v) { Add(static_cast<uint64_t>(v)); }
  void Bytes(const void* p, size_t n) { AddBytes(p, n); }
};

uint64_t Aligned(uint64_t offset) { return (offset + kAlign - 1) / kAlign * kAlign; }

// A file written in sections, each at an aligned offset.
class Writer {
 public:
  explicit Writer(std::FILE* f) : f_(f) {}
  uint64_t Start() {
    const uint64_t to = Aligned(at_);
    static const char zeros[kAlign] = {};
    Put(zeros, to - at_);
    return at_;
  }
  void Put(const void* p, size_t n) {
    if (n > 0 && std::fwrite(p, 1, n, f_) != n) ok_ = false;
    at_ += n;
  }
  bool ok() const { return ok_; }
  uint64_t at() const { return at_; }

 private:
  std::FILE* f_;
  uint64_t at_ = 0;
  bool ok_ = true;
};

// Strings of the nodes, each kept once.
class Strings {
 public:
  Text Add(const std::string& s) {
    auto [it, fresh] = index_.emplace(s, Text{});
    if (fresh) {
      it->second = {static_cast<uint32_t>(bytes_.size()), static_cast<uint32_t>(s.size())};
      bytes_ += s;
    }
    return it->second;
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::unordered_map<std::string, Text> index_;
  std::string bytes_;
};

}  // namespace

std::string NodeLibrary::SnapshotPath(const std::string& database) {
  std::error_code ec;
  if (database.empty() || !std::filesystem::is_regular_file(database, ec)) return "";
  return database + "-library";
}

NodeLibrary::Digest NodeLibrary::DigestOf(const store::ModelState& model,
                                          const devices::MarkerLayout& layout,
                                          const std::vector<std::string>& actors) {
  Hasher h;
  h.String("phone and pause nodes");  // what a snapshot holds: one written before pauses were
                                      // nodes is not this library's
  for (const std::string& actor : actors) h.String("actor " + actor);
  h.Number(model.generation);
  const PcaBasis& basis = *model.pca->basis;
  h.Number(basis.version);
  h.Bytes(basis.mean.data(), sizeof(double) * basis.mean.size());
  h.Bytes(basis.components.data(), sizeof(double) * basis.components.size());
  h.Bytes(basis.eigenvalues.data(), sizeof(double) * basis.eigenvalues.size());
  for (const store::ModelTake& t : model.takes) {
    h.String(t.take);
    h.Number(t.clean_revision);
    h.Number(t.frames);
    h.Number(t.basis_version);
    h.Number(t.alignment_revision);
  }
  for (const std::string& name : layout.names) h.String(name);
  return {h.a, h.b};
}

namespace {

// A node's record, its strings added to `strings`, its frames at float `coefficients`.
Record RecordOf(const LibraryNode& ln, uint64_t coefficients, Strings& strings) {
  const MotionNode& n = ln.node;
  return {n.id,
          n.first_frame,
          n.frames,
          n.pred,
          n.succ,
          n.alignment_revision,
          n.start_s,
          n.end_s,
          coefficients,
          n.sub_sentence,
          n.position,
          n.origin == database::NodeOrigin::kDrawn ? format::kDrawn : format::kCaptured,
          (n.deleted ? format::kDeleted : 0) | (ln.candidate ? format::kCandidate : 0),
          ln.predecessor,
          {0, 0, 0},
          strings.Add(n.take),
          strings.Add(n.sentence),
          strings.Add(n.phone),
          strings.Add(n.prev_phone),
          strings.Add(n.next_phone),
          strings.Add(n.emotion)};
}

}  // namespace

Status NodeLibrary::WriteSnapshot(const std::string& path, const Digest& digest) const {
  Strings strings;
  std::vector<Record> records(nodes_.size());
  uint64_t floats = 0;
  for (size_t s = 0; s < nodes_.size(); ++s) {
    records[s] = RecordOf(nodes_[s], floats, strings);
    floats += static_cast<uint64_t>(nodes_[s].node.frames) * dims_;
  }
  std::vector<Text> rest_names;
  for (const auto& [emotion, pose] : rest_.by_emotion) rest_names.push_back(strings.Add(emotion));

  const std::string temp = path + ".tmp" + std::to_string(::getpid());
  std::FILE* f = std::fopen(temp.c_str(), "wb");
  if (f == nullptr) return Status::Error(temp + ": " + std::strerror(errno));
  Header h;
  std::memset(&h, 0, sizeof h);
  std::memcpy(h.magic, format::kMagic, sizeof format::kMagic);
  h.format = format::kFormat;
  h.byte_order = format::kByteOrder;
  h.digest_a = digest.a;
  h.digest_b = digest.b;
  h.dims = dims_;
  h.samples = samples_;
  h.record_bytes = sizeof(Record);
  h.header_bytes = sizeof(Header);
  h.rate_hz = rate_hz_;
  h.variance = variance_;
  h.velocity_variance = velocity_variance_;
  h.nodes = nodes_.size();
  h.rest_poses = rest_names.size();
  Writer w(f);
  w.Put(&h, sizeof h);  // again at the end, with the offsets
  h.strings_offset = w.Start();
  h.strings_bytes = strings.bytes().size();
  w.Put(strings.bytes().data(), strings.bytes().size());
  h.records_offset = w.Start();
  w.Put(records.data(), records.size() * sizeof(Record));
  h.coefficients_offset = w.Start();
  h.coefficient_floats = floats;
  for (const LibraryNode& ln : nodes_) {
    w.Put(ln.coefficients, static_cast<size_t>(ln.node.frames) * dims_ * sizeof(float));
  }
  h.features_offset = w.Start();
  h.feature_floats = stride_ * nodes_.size();
  w.Put(features_, h.feature_floats * sizeof(float));
  h.rest_offset = w.Start();
  w.Put(rest_names.data(), rest_names.size() * sizeof(Text));
  for (const auto& [emotion, pose] : rest_.by_emotion) w.Put(pose.data(), dims_ * sizeof(float));
  w.Put(rest_.overall.data(), dims_ * sizeof(float));
  h.file_bytes = w.at();
  const bool written = w.ok() && std::fseek(f, 0, SEEK_SET) == 0 &&
                       std::fwrite(&h, sizeof h, 1, f) == 1 && std::fflush(f) == 0;
  const bool closed = std::fclose(f) == 0;
  std::error_code ec;
  if (!written || !closed) {
    std::filesystem::remove(temp, ec);
    return Status::Error(temp + ": could not be written");
  }
  std::filesystem::rename(temp, path, ec);
  if (ec) {
    std::filesystem::remove(temp, ec);
    return Status::Error(path + ": " + ec.message());
  }
  return Status::Ok();
}

std::shared_ptr<NodeLibrary> NodeLibrary::ReadSnapshot(const std::string& path,
                                                       const Digest& digest) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return nullptr;
  struct stat st;
  void* base = MAP_FAILED;
  if (::fstat(fd, &st) == 0 && static_cast<size_t>(st.st_size) >= sizeof(Header)) {
    base = ::mmap(nullptr, st.st_size, PROT_READ, MAP_PRIVATE, fd, 0);
  }
  ::close(fd);
  if (base == MAP_FAILED) return nullptr;
  const size_t size = st.st_size;
  std::shared_ptr<const void> mapping(
      base, [size](const void* p) { ::munmap(const_cast<void*>(p), size); });
  return FromSnapshot(std::move(mapping), static_cast<const uint8_t*>(base), size, &digest);
}

std::shared_ptr<NodeLibrary> NodeLibrary::FromSnapshot(std::shared_ptr<const void> owner,
                                                       const uint8_t* bytes,
                                                       size_t size,
                                                       const Digest* digest) {
  // Everything checked before anything is believed: a stale, cut or foreign file is ignored.
  const std::optional<format::View> view =
      format::Check(bytes, size, digest != nullptr, digest ? digest->a : 0, digest ? digest->b : 0);
  if (!view) return nullptr;
  const Header& h = view->header;
  std::shared_ptr<NodeLibrary> lib(new NodeLibrary());
  lib->dims_ = h.dims;
  lib->samples_ = h.samples;
  lib->stride_ = static_cast<size_t>(h.samples + 5) * h.dims;
  lib->rate_hz_ = h.rate_hz;
  lib->variance_ = h.variance;
  lib->velocity_variance_ = h.velocity_variance;
  lib->nodes_.resize(h.nodes);
  lib->ids_.resize(h.nodes);
  for (uint64_t s = 0; s < h.nodes; ++s) {
    const Record r = view->record(s);
    LibraryNode& ln = lib->nodes_[s];
    MotionNode& n = ln.node;
    n.id = r.id;
    n.origin =
        r.origin == format::kDrawn ? database::NodeOrigin::kDrawn : database::NodeOrigin::kCapture;
    n.take = view->text(r.take);
    n.sentence = view->text(r.sentence);
    n.phone = view->text(r.phone);
    n.prev_phone = view->text(r.prev);
    n.next_phone = view->text(r.next);
    n.emotion = view->text(r.emotion);
    n.first_frame = r.first_frame;
    n.frames = r.frames;
    n.start_s = r.start_s;
    n.end_s = r.end_s;
    n.sub_sentence = r.sub_sentence;
    n.position = r.position;
    n.pred = r.pred;
    n.succ = r.succ;
    n.deleted = (r.flags & format::kDeleted) != 0;
    n.alignment_revision = r.alignment_revision;
    ln.coefficients = view->coefficients + r.coefficients;
    ln.candidate = (r.flags & format::kCandidate) != 0;
    ln.predecessor = r.predecessor;
    ln.prev_phone = PhoneIndex(n.prev_phone);
    ln.next_phone = PhoneIndex(n.next_phone);
    lib->ids_[s] = n.id;
    if (ln.candidate) {
      lib->by_phone_[n.phone].push_back(static_cast<int>(s));
      if (n.phone != "pau") ++lib->candidate_count_;  // as MakeFeatures counts
    }
  }
  for (uint64_t i = 0; i < h.rest_poses; ++i) {
    const float* pose = view->rest_poses + i * h.dims;
    lib->rest_.by_emotion[view->text(view->rest_names[i])].assign(pose, pose + h.dims);
  }
  const float* overall = view->rest_poses + h.rest_poses * h.dims;
  lib->rest_.overall.assign(overall, overall + h.dims);
  lib->features_ = view->features;
  lib->mapping_ = std::move(owner);
  return lib;
}

}  // namespace efase::synth
