#include "align/acoustic_model.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>

namespace efase::align {
namespace {

constexpr int kWordPositions = 4;
// Variances below this are raised to it (the model's trainer floors them the same way; a few
// densities of the unused noise codebooks are 0).
constexpr float kVarianceFloor = 1e-4f;
// sendump's weights are -log_1.0001(w) shifted right by 10 bits and truncated: one step is
// 1024 · ln(1.0001) nats, and the truncation loses half a step on average.
const double kWeightStep = 1024.0 * std::log(1.0001);

Result<std::vector<uint8_t>> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open (is pocketsphinx-en-us installed?)");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  return bytes;
}

// Little- or big-endian 32-bit words and 16-bit halves from a byte array, bounds-checked.
class Reader {
 public:
  Reader(const std::vector<uint8_t>& bytes, std::string name)
      : bytes_(bytes), name_(std::move(name)) {}
  void set_swap(bool swap) { swap_ = swap; }
  size_t offset() const { return offset_; }
  void Seek(size_t offset) { offset_ = offset; }
  bool Has(size_t n) const { return offset_ + n <= bytes_.size(); }
  const uint8_t* Take(size_t n) {
    const uint8_t* p = bytes_.data() + offset_;
    offset_ += n;
    return p;
  }
  uint32_t Word() {
    uint32_t v;
    std::memcpy(&v, Take(4), 4);
    return swap_ ? __builtin_bswap32(v) : v;
  }
  int32_t Int() { return static_cast<int32_t>(Word()); }
  int16_t Half() {
    uint16_t v;
    std::memcpy(&v, Take(2), 2);
    return static_cast<int16_t>(swap_ ? __builtin_bswap16(v) : v);
  }
  float Float() { return std::bit_cast<float>(Word()); }
  // Bytes up to a zero byte (taken too) or the end.
  std::string CString() {
    std::string text;
    while (Has(1)) {
      const char c = static_cast<char>(*Take(1));
      if (c == '\0') break;
      text += c;
    }
    return text;
  }
  Status Truncated(const std::string& what) const {
    return Status::Error(name_ + ": truncated at byte " + std::to_string(offset_) + " (" + what +
                         ")");
  }
  const std::string& name() const { return name_; }

 private:
  const std::vector<uint8_t>& bytes_;
  std::string name_;
  size_t offset_ = 0;
  bool swap_ = false;
};

// An s3 parameter file: skips the text header, reads the byte-order word, and leaves the reader
// at the first count.
Status OpenS3(Reader& r, const std::vector<uint8_t>& bytes) {
  static constexpr std::string_view kEnd = "endhdr\n";
  const auto it = std::search(bytes.begin(), bytes.end(), kEnd.begin(), kEnd.end());
  if (bytes.size() < 2 || bytes[0] != 's' || bytes[1] != '3' || it == bytes.end()) {
    return Status::Error(r.name() + ": not a Sphinx s3 parameter file (no \"s3\" ... \"endhdr\")");
  }
  r.Seek(static_cast<size_t>(it - bytes.begin()) + kEnd.size());
  if (!r.Has(4)) return r.Truncated("byte-order word");
  const uint32_t magic = r.Word();
  if (magic == 0x44332211u) {
    r.set_swap(true);
  } else if (magic != 0x11223344u) {
    return Status::Error(r.name() + ": unknown byte-order word");
  }
  return Status::Ok();
}

}  // namespace

Result<std::shared_ptr<const AcousticModel>> AcousticModel::Load(const std::string& dir) {
  auto model = std::shared_ptr<AcousticModel>(new AcousticModel());
  model->dir_ = dir;
  EFASE_RETURN_IF_ERROR(model->ReadMdef(dir + "/mdef"));
  EFASE_RETURN_IF_ERROR(model->ReadGaussians(dir));
  EFASE_RETURN_IF_ERROR(model->ReadWeights(dir + "/sendump"));
  EFASE_RETURN_IF_ERROR(model->ReadTransitions(dir + "/transition_matrices"));
  EFASE_RETURN_IF_ERROR(model->ReadFeatureParams(dir + "/feat.params"));
  return std::shared_ptr<const AcousticModel>(std::move(model));
}

Result<std::shared_ptr<const AcousticModel>> AcousticModel::Default() {
  static std::mutex mutex;
  static std::shared_ptr<const AcousticModel> model;
  std::lock_guard<std::mutex> lock(mutex);
  if (model == nullptr) {
    Result<std::shared_ptr<const AcousticModel>> loaded = Load(kDefaultAcousticModelDir);
    if (!loaded.ok()) return loaded.status();
    model = *loaded;
  }
  return model;
}

// The binary model definition; its layout is described in the file's own text preamble.
Status AcousticModel::ReadMdef(const std::string& path) {
  Result<std::vector<uint8_t>> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  Reader r(*bytes, path);
  if (!r.Has(12) || std::memcmp(r.Take(4), "BMDF", 4) != 0) {
    return Status::Error(path + ": not a binary model definition (no \"BMDF\")");
  }
  const int32_t version = r.Int();
  if (version == 0x01000000) {
    r.set_swap(true);
  } else if (version != 1) {
    return Status::Error(path + ": model definition version " + std::to_string(version) +
                         ", expected 1");
  }
  const int32_t description = r.Int();
  if (description < 0 || !r.Has(static_cast<size_t>(description) + 40)) {
    return r.Truncated("header");
  }
  r.Take(static_cast<size_t>(description));
  const int n_ci = r.Int(), n_phone = r.Int(), n_emit = r.Int(), n_ci_sen = r.Int();
  const int n_sen = r.Int(), n_tmat = r.Int(), n_sseq = r.Int(), n_ctx = r.Int();
  const int n_tree = r.Int(), sil = r.Int();
  // Senone ids are 16-bit in the file; every matrix belongs to at least one phone.
  if (n_emit != kStates || n_ctx != 3 || n_ci <= 0 || n_ci > 255 || n_phone < n_ci ||
      n_sen < n_ci_sen || n_sen > 32767 || n_tmat <= 0 || n_tmat > n_phone || n_sseq <= 0 ||
      n_tree < kWordPositions || sil < 0 || sil >= n_ci) {
    return Status::Error(path + ": unexpected counts (" + std::to_string(n_emit) +
                         " states a phone, " + std::to_string(n_ctx) +
                         " phones of context); only 3-state triphone models are read");
  }
  for (int i = 0; i < n_ci; ++i) {
    const std::string name = r.CString();
    if (name.empty()) return r.Truncated("phone names");
    phones_.push_back(name);
    filler_.push_back(name.size() > 2 && name.front() == '+' && name.back() == '+');
  }
  silence_ = sil;
  r.Seek((r.offset() + 3) / 4 * 4);
  const size_t rest = static_cast<size_t>(n_tree) * 8 + static_cast<size_t>(n_phone) * 12 + 4 +
                      static_cast<size_t>(n_sseq) * kStates * 2;
  if (!r.Has(rest)) return r.Truncated("context tree, phones and senone sequences");
  tree_.resize(n_tree);
  for (TreeNode& node : tree_) {
    node.ctx = r.Half();
    node.children = r.Half();
    node.target = r.Int();
    // A node's children lie inside the tree; a leaf names a phone (-1: none there).
    const bool inside = node.children == 0 ? node.target >= -1 && node.target < n_phone
                                           : node.children > 0 && node.target >= 0 &&
                                                 int64_t{node.target} + node.children <= n_tree;
    if (!inside || node.ctx < 0 || node.ctx >= std::max(n_ci, kWordPositions)) {
      return Status::Error(path + ": context tree node " + std::to_string(&node - tree_.data()) +
                           " points outside the tree or names an unknown phone");
    }
  }
  entries_.resize(n_phone);
  for (PhoneEntry& entry : entries_) {
    entry.sseq = r.Int();
    entry.tmat = r.Int();
    r.Take(4);  // word position and context, also held by the tree
    if (entry.sseq < 0 || entry.sseq >= n_sseq || entry.tmat < 0 || entry.tmat >= n_tmat) {
      return Status::Error(path + ": a phone's senone sequence or matrix is out of range");
    }
  }
  // The senone sequences follow their number of values (not in the file's description).
  if (r.Int() != n_sseq * kStates) return Status::Error(path + ": senone sequences miscounted");
  sseq_.resize(n_sseq);
  for (auto& seq : sseq_) {
    for (int& senone : seq) {
      senone = r.Half();
      if (senone < 0 || senone >= n_sen) return Status::Error(path + ": senone out of range");
    }
  }
  log_tmat_.resize(n_tmat);
  return AssignSenoneCodebooks(path, n_ci, n_sen);
}

Status AcousticModel::AssignSenoneCodebooks(const std::string& path, int n_ci, int n_sen) {
  senone_codebook_.assign(n_sen, -1);
  for (int ci = 0; ci < n_ci; ++ci) {
    for (int senone : sseq_[entries_[ci].sseq]) senone_codebook_[senone] = ci;
  }
  for (int node = 0; node < kWordPositions; ++node) {
    const TreeNode& position = tree_[node];
    for (int c = 0; c < position.children; ++c) {
      const TreeNode& base = tree_[position.target + c];
      // Every leaf under this base phone is one of its triphones.
      if (base.ctx >= n_ci)
        return Status::Error(path + ": the context tree names an unknown phone");
      // Levels below: left context, right context (a deeper tree is not this format).
      std::vector<std::pair<int, int>> stack = {{position.target + c, 1}};
      while (!stack.empty()) {
        const auto [index, level] = stack.back();
        stack.pop_back();
        const TreeNode& n = tree_[index];
        if (n.children == 0) {
          if (n.target < 0) continue;
          for (int senone : sseq_[entries_[n.target].sseq]) senone_codebook_[senone] = base.ctx;
          continue;
        }
        if (level >= 3) return Status::Error(path + ": the context tree is deeper than 4 levels");
        for (int k = 0; k < n.children; ++k) stack.emplace_back(n.target + k, level + 1);
      }
    }
  }
  if (std::find(senone_codebook_.begin(), senone_codebook_.end(), -1) != senone_codebook_.end()) {
    return Status::Error(path + ": a senone belongs to no phone");
  }
  return Status::Ok();
}

Status AcousticModel::ReadGaussians(const std::string& dir) {
  for (const char* file : {"means", "variances"}) {
    const std::string path = dir + "/" + file;
    Result<std::vector<uint8_t>> bytes = ReadFile(path);
    if (!bytes.ok()) return bytes.status();
    Reader r(*bytes, path);
    EFASE_RETURN_IF_ERROR(OpenS3(r, *bytes));
    if (!r.Has(4 * (3 + kStreams + 1))) return r.Truncated("counts");
    const int n_codebooks = r.Int(), n_streams = r.Int(), n_densities = r.Int();
    bool dims_ok = n_streams == kStreams;
    for (int f = 0; f < n_streams && dims_ok; ++f) dims_ok = r.Int() == kStreamDims;
    if (n_codebooks != phone_count() || !dims_ok || n_densities <= 0 || n_densities > 4096) {
      return Status::Error(path + ": expected " + std::to_string(phone_count()) +
                           " codebooks of 3 streams of 13 dimensions");
    }
    const int64_t total = r.Int();
    const int64_t expected = int64_t{n_codebooks} * kStreams * n_densities * kStreamDims;
    if (total != expected) return Status::Error(path + ": wrong value count");
    if (!r.Has(static_cast<size_t>(total) * 4)) return r.Truncated("values");
    if (densities_ != 0 && n_densities != densities_) {
      return Status::Error(path + ": " + std::to_string(n_densities) +
                           " densities a codebook, the means have " + std::to_string(densities_));
    }
    densities_ = n_densities;
    std::vector<float>& out = std::string_view(file) == "means" ? means_ : variances_;
    out.resize(static_cast<size_t>(total));
    for (float& v : out) v = r.Float();
  }
  for (float& v : variances_) v = std::max(v, kVarianceFloor);
  return Status::Ok();
}

Status AcousticModel::ReadWeights(const std::string& path) {
  Result<std::vector<uint8_t>> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  Reader r(*bytes, path);
  if (!r.Has(4)) return r.Truncated("header");
  int32_t length = r.Int();
  if (length < 1 || length > 999) {
    r.set_swap(true);
    r.Seek(0);
    length = r.Int();
    if (length < 1 || length > 999) return Status::Error(path + ": not a senone dump");
  }
  // Header strings, each after its length, until a length of 0.
  int streams = kStreams, clusters = 0;
  while (length != 0) {
    if (length < 0 || !r.Has(static_cast<size_t>(length) + 4)) return r.Truncated("header");
    const std::string line(reinterpret_cast<const char*>(r.Take(length)), length - 1);
    if (line.rfind("feature_count ", 0) == 0) streams = std::atoi(line.c_str() + 14);
    if (line.rfind("cluster_count ", 0) == 0) clusters = std::atoi(line.c_str() + 14);
    length = r.Int();
  }
  if (clusters != 0 || streams != kStreams) {
    return Status::Error(path + ": clustered or non-3-stream weights are not read");
  }
  if (!r.Has(8)) return r.Truncated("counts");
  const int n_densities = r.Int(), n_senones = r.Int();
  if (n_densities != densities_ || n_senones != senone_count()) {
    return Status::Error(path + ": " + std::to_string(n_senones) + " senones of " +
                         std::to_string(n_densities) + " densities, expected " +
                         std::to_string(senone_count()) + " of " + std::to_string(densities_));
  }
  const size_t count = size_t{kStreams} * n_densities * n_senones;
  if (!r.Has(count)) return r.Truncated("weights");
  const uint8_t* q = r.Take(count);  // [stream][density][senone]
  weights_.assign(count, 0.f);
  for (int f = 0; f < kStreams; ++f) {
    for (int k = 0; k < n_densities; ++k) {
      for (int s = 0; s < n_senones; ++s) {
        const uint8_t v = q[(static_cast<size_t>(f) * n_densities + k) * n_senones + s];
        weights_[(static_cast<size_t>(s) * kStreams + f) * n_densities + k] =
            static_cast<float>(std::exp(-(v + 0.5) * kWeightStep));
      }
    }
  }
  for (size_t row = 0; row < weights_.size(); row += n_densities) {
    double sum = 0;
    for (int k = 0; k < n_densities; ++k) sum += weights_[row + k];
    for (int k = 0; k < n_densities; ++k)
      weights_[row + k] = static_cast<float>(weights_[row + k] / sum);
  }
  return Status::Ok();
}

Status AcousticModel::ReadTransitions(const std::string& path) {
  Result<std::vector<uint8_t>> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  Reader r(*bytes, path);
  EFASE_RETURN_IF_ERROR(OpenS3(r, *bytes));
  if (!r.Has(16)) return r.Truncated("counts");
  const int n_tmat = r.Int(), n_from = r.Int(), n_to = r.Int(), total = r.Int();
  if (n_tmat != static_cast<int>(log_tmat_.size()) || n_from != kStates || n_to != kStates + 1 ||
      total != n_tmat * n_from * n_to) {
    return Status::Error(path + ": expected " + std::to_string(log_tmat_.size()) +
                         " matrices of 3 x 4");
  }
  if (!r.Has(static_cast<size_t>(total) * 4)) return r.Truncated("values");
  for (auto& matrix : log_tmat_) {
    for (int from = 0; from < kStates; ++from) {
      std::array<double, 4> row{};
      double sum = 0;
      for (double& v : row) sum += (v = std::max(0.f, r.Float()));
      for (int to = 0; to < 4; ++to) {
        // Only forward transitions of at most two states exist in these HMMs.
        const bool allowed = to >= from && to <= from + 2 && row[to] > 0 && sum > 0;
        matrix[from][to] = allowed ? static_cast<float>(std::log(row[to] / sum))
                                   : -std::numeric_limits<float>::infinity();
      }
    }
  }
  return Status::Ok();
}

Status AcousticModel::ReadFeatureParams(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Error(path + ": cannot open");
  std::string key, value;
  while (in >> key >> value) {
    if (key.size() < 2 || key[0] != '-') {
      return Status::Error(path + ": expected \"-name value\" pairs, found \"" + key + "\"");
    }
    feature_params_[key.substr(1)] = value;
  }
  auto expect = [&](const char* name, const char* wanted) -> Status {
    auto it = feature_params_.find(name);
    if (it != feature_params_.end() && it->second != wanted) {
      return Status::Error(path + ": -" + std::string(name) + " " + it->second +
                           " is not supported (expected " + wanted + ")");
    }
    return Status::Ok();
  };
  EFASE_RETURN_IF_ERROR(expect("feat", "1s_c_d_dd"));
  EFASE_RETURN_IF_ERROR(expect("ncep", "13"));
  EFASE_RETURN_IF_ERROR(expect("samprate", "16000"));
  EFASE_RETURN_IF_ERROR(expect("frate", "100"));
  EFASE_RETURN_IF_ERROR(expect("agc", "none"));
  EFASE_RETURN_IF_ERROR(expect("varnorm", "no"));
  return Status::Ok();
}

int AcousticModel::PhoneId(std::string_view name) const {
  for (int i = 0; i < phone_count(); ++i) {
    if (phones_[i] == name) return i;
  }
  return -1;
}

int AcousticModel::FindPhone(int phone, int left, int right, int position) const {
  // The tree's levels: word position, base phone, left context, right context.
  const int ctx[4] = {position, phone, left, right};
  int first = 0, count = kWordPositions;
  for (int level = 0; level < 4; ++level) {
    int found = -1;
    for (int i = first; i < first + count; ++i) {
      if (tree_[i].ctx == ctx[level]) {
        found = i;
        break;
      }
    }
    if (found < 0) return -1;
    if (tree_[found].children == 0) return level == 3 ? tree_[found].target : -1;
    first = tree_[found].target;
    count = tree_[found].children;
  }
  return -1;
}

PhoneHmm AcousticModel::HmmOf(int entry) const {
  PhoneHmm hmm;
  hmm.senones = sseq_[entries_[entry].sseq];
  hmm.tmat = entries_[entry].tmat;
  hmm.context_dependent = entry >= phone_count();
  return hmm;
}

PhoneHmm AcousticModel::BaseHmm(int phone) const { return HmmOf(phone); }

PhoneHmm AcousticModel::Hmm(int phone, int left, int right, WordPosition position) const {
  if (filler_[phone] || phone == silence_) return HmmOf(phone);
  if (filler_[left]) left = silence_;
  if (filler_[right]) right = silence_;
  const int wanted = static_cast<int>(position);
  int entry = FindPhone(phone, left, right, wanted);
  for (int p = 0; p < kWordPositions && entry < 0; ++p) {
    if (p != wanted) entry = FindPhone(phone, left, right, p);
  }
  return HmmOf(entry >= 0 ? entry : phone);
}

}  // namespace efase::align
