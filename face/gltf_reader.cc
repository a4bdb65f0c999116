#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <optional>

#include <nlohmann/json.hpp>

#include "base/text.h"

#include "face/gltf.h"
#include "face/gltf_format.h"

namespace efase::face {
namespace {

using nlohmann::json;
using namespace gltf_format;

// ---- Reading ----

constexpr uint64_t kMaxCount = uint64_t{1} << 32;   // accessor counts, array indices
constexpr uint64_t kMaxBytes = uint64_t{1} << 53;   // byte offsets and lengths (exact in JSON)
constexpr uint64_t kMaxFloats = uint64_t{1} << 31;  // values of a model held at once (8 GB)

uint32_t GetU32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 |
         static_cast<uint32_t>(p[2]) << 16 | static_cast<uint32_t>(p[3]) << 24;
}

std::string Str(uint64_t v) { return std::to_string(v); }

const json* Member(const json& object, const char* key) {
  if (!object.is_object()) return nullptr;
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

// A JSON number that is an integer in 0..max (1.0 counts as 1), or nullopt.
std::optional<uint64_t> AsCount(const json& j, uint64_t max) {
  uint64_t v = 0;
  if (j.is_number_unsigned()) {
    v = j.get<uint64_t>();
  } else if (j.is_number_float()) {
    const double d = j.get<double>();
    if (!(d >= 0 && d <= static_cast<double>(max) && d == std::floor(d))) return std::nullopt;
    v = static_cast<uint64_t>(d);
  } else {
    return std::nullopt;  // negative, or not a number
  }
  if (v > max) return std::nullopt;
  return v;
}

// `object[key]` as an integer in 0..max into `out`; `fallback` when absent, else an error.
Status GetInt(const json& object,
              const char* key,
              const std::string& where,
              uint64_t max,
              uint64_t* out,
              std::optional<uint64_t> fallback = std::nullopt) {
  const json* j = Member(object, key);
  if (!j) {
    if (!fallback) return Status::Error(where + " has no " + key);
    *out = *fallback;
    return Status::Ok();
  }
  const std::optional<uint64_t> v = AsCount(*j, max);
  if (!v) return Status::Error(where + ": " + key + " is not an integer from 0 to " + Str(max));
  *out = *v;
  return Status::Ok();
}

// `doc[array][index]`, which must be an object; `what` is its kind ("accessor").
Status GetElement(
    const json& doc, const char* array, uint64_t index, const char* what, const json** out) {
  const json* list = Member(doc, array);
  const uint64_t n = list && list->is_array() ? list->size() : 0;
  if (index >= n) {
    return Status::Error(std::string(what) + " " + Str(index) + " does not exist (the file has " +
                         Str(n) + ")");
  }
  *out = &(*list)[index];
  if (!(*out)->is_object()) {
    return Status::Error(std::string(what) + " " + Str(index) + " is not a JSON object");
  }
  return Status::Ok();
}

// The document, its GLB BIN chunk if any, and the buffers loaded so far.
struct Document {
  json doc;
  bool glb = false;
  const uint8_t* bin = nullptr;  // the BIN chunk, inside the caller's bytes
  uint64_t bin_size = 0;
  bool has_bin = false;
  std::string base_dir;
  std::map<uint64_t, std::vector<uint8_t>> owned;  // decoded data URIs and external files
  std::map<uint64_t, std::pair<const uint8_t*, uint64_t>> buffers;  // data, byteLength
};

Status ParseJson(const uint8_t* begin, const uint8_t* end, const char* what, json* out) {
  try {
    *out = json::parse(begin, end);
  } catch (const json::parse_error& e) {
    return Status::Error(std::string(what) + " is not JSON (syntax error at byte " + Str(e.byte) +
                         ")");
  } catch (const json::exception&) {
    return Status::Error(std::string(what) + " is not JSON (a number out of range)");
  }
  if (!out->is_object()) return Status::Error(std::string(what) + " is not a JSON object");
  return Status::Ok();
}

// The GLB file format: the 12-byte header, the JSON chunk first, then chunks of (length, type,
// data); the first BIN chunk is buffer 0's data, other chunk types are skipped.
Status UnpackGlb(const std::vector<uint8_t>& bytes, Document* d) {
  if (bytes.size() < 12) {
    return Status::Error("truncated GLB: " + Str(bytes.size()) + " bytes, the header alone is 12");
  }
  const uint32_t version = GetU32(&bytes[4]), length = GetU32(&bytes[8]);
  if (version != 2) return Status::Error("GLB version " + Str(version) + ", expected 2");
  if (length > bytes.size()) {
    return Status::Error("truncated GLB: the header says " + Str(length) + " bytes, the file has " +
                         Str(bytes.size()));
  }
  if (length < 20) return Status::Error("truncated GLB: no JSON chunk after the header");
  if (GetU32(&bytes[16]) != kJsonChunk) return Status::Error("the GLB's first chunk is not JSON");
  const uint64_t json_length = GetU32(&bytes[12]);
  if (json_length > length - 20) {
    return Status::Error("the JSON chunk (" + Str(json_length) + " bytes) runs past the GLB's " +
                         Str(length) + " bytes: truncated?");
  }
  EFASE_RETURN_IF_ERROR(ParseJson(
      bytes.data() + 20, bytes.data() + 20 + json_length, "the GLB's JSON chunk", &d->doc));
  uint64_t at = 20 + json_length;
  while (length - at >= 8) {
    const uint64_t chunk = GetU32(bytes.data() + at);
    if (chunk > length - at - 8) {
      return Status::Error("the chunk at byte " + Str(at) + " (" + Str(chunk) +
                           " bytes) runs past the GLB's " + Str(length) + " bytes: truncated?");
    }
    if (GetU32(bytes.data() + at + 4) == kBinChunk && !d->has_bin) {
      d->bin = bytes.data() + at + 8;
      d->bin_size = chunk;
      d->has_bin = true;
    }
    at += 8 + chunk;
  }
  if (at != length) return Status::Error("truncated GLB chunk header at byte " + Str(at));
  d->glb = true;
  return Status::Ok();
}

Status Unpack(const std::vector<uint8_t>& bytes, Document* d) {
  if (bytes.size() >= 4 && GetU32(bytes.data()) == kGlbMagic) return UnpackGlb(bytes, d);
  size_t at = 0;
  if (bytes.size() >= 3 && bytes[0] == 0xEF && bytes[1] == 0xBB && bytes[2] == 0xBF) at = 3;
  while (at < bytes.size() &&
         (bytes[at] == ' ' || bytes[at] == '\t' || bytes[at] == '\r' || bytes[at] == '\n')) {
    ++at;
  }
  if (at == bytes.size() || bytes[at] != '{') {
    return Status::Error("not glTF: neither a GLB (magic \"glTF\") nor a JSON object");
  }
  return ParseJson(bytes.data(), bytes.data() + bytes.size(), "the glTF file", &d->doc);
}

// The checks on the document as a whole (the spec's "Asset" and "Specifying Extensions").
Status CheckAsset(const json& doc) {
  const json* asset = Member(doc, "asset");
  const json* version = asset ? Member(*asset, "version") : nullptr;
  if (!version || !version->is_string()) {
    return Status::Error("no asset.version: not a glTF document");
  }
  const std::string& v = version->get_ref<const std::string&>();
  if (v.rfind("2.", 0) != 0) {
    return Status::Error("glTF version \"" + Printable(v) + "\"; only 2.x is read");
  }
  if (const json* required = Member(doc, "extensionsRequired")) {
    if (!required->is_array()) return Status::Error("extensionsRequired is not a list");
    std::string names;
    for (const json& e : *required) {
      names +=
          (names.empty() ? "" : ", ") + (e.is_string() ? Printable(e.get<std::string>()) : "?");
      if (names.size() > 120) break;
    }
    if (!names.empty()) {
      return Status::Error("the file requires extension " + names + ", which is not supported");
    }
  }
  return Status::Ok();
}

// RFC 3986 section 2.1 percent-decoding; nullopt for a broken escape.
std::optional<std::string> PercentDecode(std::string_view uri) {
  std::string out;
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] != '%') {
      out.push_back(uri[i]);
      continue;
    }
    if (i + 2 >= uri.size() || !std::isxdigit(static_cast<uint8_t>(uri[i + 1])) ||
        !std::isxdigit(static_cast<uint8_t>(uri[i + 2]))) {
      return std::nullopt;
    }
    out.push_back(static_cast<char>(std::stoi(std::string(uri.substr(i + 1, 2)), nullptr, 16)));
    i += 2;
  }
  return out;
}

// A buffer in a file beside the glTF file: only relative paths without "..", so a file cannot
// make us read elsewhere. Reads the first `length` bytes.
Status ReadExternal(const std::string& base_dir,
                    const std::string& uri,
                    const std::string& where,
                    uint64_t length,
                    std::vector<uint8_t>* out) {
  const std::string shown = "'" + Printable(uri) + "'";
  const std::optional<std::string> path = PercentDecode(uri);
  if (!path || path->empty() || path->find('\0') != std::string::npos) {
    return Status::Error(where + ": uri " + shown + " is not a file name");
  }
  if (path->front() == '/' || path->front() == '\\' || path->find(':') != std::string::npos) {
    return Status::Error(where + ": uri " + shown +
                         " is absolute; only files beside the glTF file are read");
  }
  if (path->find("..") != std::string::npos) {
    return Status::Error(where + ": uri " + shown +
                         " contains \"..\"; only files beside the glTF file are read");
  }
  const std::filesystem::path file = std::filesystem::path(base_dir) / *path;
  std::error_code ec;
  const bool exists = std::filesystem::is_regular_file(file, ec);
  const uint64_t size = exists ? std::filesystem::file_size(file, ec) : 0;
  if (!exists || ec) return Status::Error(where + ": external file " + shown + " is missing");
  if (size < length) {
    return Status::Error(where + ": file " + shown + " holds " + Str(size) +
                         " bytes, fewer than its byteLength " + Str(length));
  }
  std::ifstream in(file, std::ios::binary);
  out->resize(length);
  if (!in.read(reinterpret_cast<char*>(out->data()), static_cast<std::streamsize>(length))) {
    return Status::Error(where + ": cannot read external file " + shown);
  }
  return Status::Ok();
}

// A buffer's bytes in a data URI: base64 of one of the two media types glTF names.
Status DecodeDataUri(std::string_view uri, const std::string& where, std::vector<uint8_t>* out) {
  const size_t comma = uri.find(',');
  const std::string_view head = uri.substr(0, comma);
  if (comma == std::string_view::npos || (head != "data:application/octet-stream;base64" &&
                                          head != "data:application/gltf-buffer;base64")) {
    return Status::Error(where + ": data URI '" + Printable(uri) +
                         "' is not application/octet-stream or gltf-buffer in base64");
  }
  if (!DecodeBase64(uri.substr(comma + 1), out)) {
    return Status::Error(where + ": its data URI is not valid base64");
  }
  return Status::Ok();
}

// Buffer `index`'s bytes ("Buffers and Buffer Views"), loaded once: a data URI, a file, or the BIN
// chunk.
Status GetBuffer(Document& d, uint64_t index, const uint8_t** data, uint64_t* length) {
  if (auto it = d.buffers.find(index); it != d.buffers.end()) {
    *data = it->second.first;
    *length = it->second.second;
    return Status::Ok();
  }
  const json* buffer = nullptr;
  EFASE_RETURN_IF_ERROR(GetElement(d.doc, "buffers", index, "buffer", &buffer));
  const std::string where = "buffer " + Str(index);
  EFASE_RETURN_IF_ERROR(GetInt(*buffer, "byteLength", where, kMaxBytes, length));
  const json* uri = Member(*buffer, "uri");
  const uint8_t* bytes = nullptr;
  uint64_t size = 0;
  if (!uri) {
    if (!(d.glb && index == 0 && d.has_bin)) {
      return Status::Error(where + " has no uri, and it is not a GLB's BIN chunk");
    }
    bytes = d.bin;
    size = d.bin_size;
  } else if (!uri->is_string()) {
    return Status::Error(where + ": uri is not a string");
  } else {
    const std::string& text = uri->get_ref<const std::string&>();
    std::vector<uint8_t>& owned = d.owned[index];
    if (text.rfind("data:", 0) == 0) {
      EFASE_RETURN_IF_ERROR(DecodeDataUri(text, where, &owned));
    } else {
      EFASE_RETURN_IF_ERROR(ReadExternal(d.base_dir, text, where, *length, &owned));
    }
    bytes = owned.data();
    size = owned.size();
  }
  if (size < *length) {
    return Status::Error(where + " holds " + Str(size) + " bytes, fewer than its byteLength " +
                         Str(*length) + ": truncated?");
  }
  d.buffers[index] = {bytes, *length};
  *data = bytes;
  return Status::Ok();
}

// A buffer view: a slice of a buffer, with an optional stride for vertex attributes.
Status GetBufferView(
    Document& d, uint64_t index, const uint8_t** data, uint64_t* length, uint64_t* stride) {
  const json* view = nullptr;
  EFASE_RETURN_IF_ERROR(GetElement(d.doc, "bufferViews", index, "bufferView", &view));
  const std::string where = "bufferView " + Str(index);
  uint64_t buffer = 0, offset = 0, buffer_length = 0;
  EFASE_RETURN_IF_ERROR(GetInt(*view, "buffer", where, kMaxCount, &buffer));
  EFASE_RETURN_IF_ERROR(GetInt(*view, "byteOffset", where, kMaxBytes, &offset, 0));
  EFASE_RETURN_IF_ERROR(GetInt(*view, "byteLength", where, kMaxBytes, length));
  EFASE_RETURN_IF_ERROR(GetInt(*view, "byteStride", where, 252, stride, 0));
  if (Member(*view, "byteStride") && *stride < 4) {
    return Status::Error(where + ": byteStride " + Str(*stride) + " is below 4");
  }
  const uint8_t* bytes = nullptr;
  EFASE_RETURN_IF_ERROR(GetBuffer(d, buffer, &bytes, &buffer_length));
  if (offset > buffer_length || *length > buffer_length - offset) {
    return Status::Error(where + " (bytes " + Str(offset) + " to " + Str(offset + *length) +
                         ") runs past the end of buffer " + Str(buffer) + " (" +
                         Str(buffer_length) + " bytes)");
  }
  *data = bytes + offset;
  return Status::Ok();
}

// An accessor resolved to its bytes: element i at data + i * stride; without a bufferView, all
// zeros.
struct Accessor {
  uint64_t index = 0;
  int component_type = 0;
  int components = 0;  // 1 for SCALAR, 3 for VEC3, ...
  bool normalized = false;
  uint64_t count = 0;
  bool has_view = false;
  const uint8_t* data = nullptr;
  uint64_t stride = 0;
};

int ComponentSize(int type) {
  switch (type) {
    case kByte:
    case kUnsignedByte:
      return 1;
    case kShort:
    case kUnsignedShort:
      return 2;
    case kUnsignedInt:
    case kFloat:
      return 4;
    default:
      return 0;
  }
}

int ComponentsOf(const json* type) {
  static const std::map<std::string, int> kTypes = {
      {"SCALAR", 1}, {"VEC2", 2}, {"VEC3", 3}, {"VEC4", 4}, {"MAT2", 4}, {"MAT3", 9}, {"MAT4", 16}};
  if (!type || !type->is_string()) return 0;
  const auto it = kTypes.find(type->get<std::string>());
  return it == kTypes.end() ? 0 : it->second;
}

// An accessor ("Accessors"), checked to lie inside its buffer view.
Status GetAccessor(Document& d, uint64_t index, Accessor* a) {
  const json* accessor = nullptr;
  EFASE_RETURN_IF_ERROR(GetElement(d.doc, "accessors", index, "accessor", &accessor));
  const std::string where = "accessor " + Str(index);
  if (Member(*accessor, "sparse")) {
    return Status::Error(where + " is sparse; sparse accessors are not supported");
  }
  uint64_t type = 0, offset = 0;
  EFASE_RETURN_IF_ERROR(GetInt(*accessor, "componentType", where, kMaxCount, &type));
  EFASE_RETURN_IF_ERROR(GetInt(*accessor, "count", where, kMaxCount, &a->count));
  EFASE_RETURN_IF_ERROR(GetInt(*accessor, "byteOffset", where, kMaxBytes, &offset, 0));
  a->index = index;
  a->component_type = static_cast<int>(type);
  a->components = ComponentsOf(Member(*accessor, "type"));
  const json* normalized = Member(*accessor, "normalized");
  a->normalized = normalized && normalized->is_boolean() && normalized->get<bool>();
  const uint64_t element = static_cast<uint64_t>(ComponentSize(a->component_type)) * a->components;
  if (element == 0) return Status::Error(where + " has an unknown componentType or type");
  uint64_t view = 0, length = 0;
  if (!Member(*accessor, "bufferView")) return Status::Ok();
  a->has_view = true;
  EFASE_RETURN_IF_ERROR(GetInt(*accessor, "bufferView", where, kMaxCount, &view));
  EFASE_RETURN_IF_ERROR(GetBufferView(d, view, &a->data, &length, &a->stride));
  if (a->stride == 0) a->stride = element;
  if (a->stride < element) {
    return Status::Error(where + ": bufferView " + Str(view) + "'s byteStride " + Str(a->stride) +
                         " is shorter than an element (" + Str(element) + " bytes)");
  }
  // offset <= 2^53, stride <= 252 and count <= 2^32: no overflow in 64 bits.
  const uint64_t end = a->count == 0 ? offset : offset + a->stride * (a->count - 1) + element;
  if (end > length) {
    return Status::Error(where + " needs bytes up to " + Str(end) + " of bufferView " + Str(view) +
                         ", which has " + Str(length) + ": outside its buffer view");
  }
  a->data += offset;
  return Status::Ok();
}

// POSITION accessors must be FLOAT VEC3 ("Meshes"; quantized positions are an extension).
Status CheckFloatVec3(const Accessor& a, const std::string& what) {
  const std::string where = what + " (accessor " + Str(a.index) + ")";
  if (a.component_type != kFloat || a.components != 3) {
    return Status::Error(where + " is not FLOAT VEC3 (componentType " + Str(a.component_type) +
                         ", " + Str(a.components) + " components)");
  }
  if (a.normalized) return Status::Error(where + " is normalized; only float positions are read");
  return Status::Ok();
}

// Column-major, as glTF stores node matrices: m[4 * column + row].
using Mat4 = std::array<double, 16>;

Mat4 Identity() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }

Mat4 Multiply(const Mat4& a, const Mat4& b) {
  Mat4 m{};
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) {
      for (int k = 0; k < 4; ++k) m[4 * c + r] += a[4 * k + r] * b[4 * c + k];
    }
  }
  return m;
}

// node[key]: `n` finite numbers into `out`, left as they are when the key is absent.
Status Numbers(const json& node, const char* key, size_t n, const std::string& where, double* out) {
  const json* j = Member(node, key);
  if (!j) return Status::Ok();
  if (!j->is_array() || j->size() != n) {
    return Status::Error(where + ": " + key + " is not a list of " + Str(n) + " numbers");
  }
  for (size_t i = 0; i < n; ++i) {
    if (!(*j)[i].is_number() || !std::isfinite((*j)[i].get<double>())) {
      return Status::Error(where + ": " + key + " has a value that is not a finite number");
    }
    out[i] = (*j)[i].get<double>();
  }
  return Status::Ok();
}

// A node's `matrix`, or translation * rotation * scale ("Transformations").
Status LocalTransform(const json& node, uint64_t index, Mat4* m) {
  const std::string where = "node " + Str(index);
  *m = Identity();
  if (Member(node, "matrix")) return Numbers(node, "matrix", 16, where, m->data());
  double t[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1}, s[3] = {1, 1, 1};
  EFASE_RETURN_IF_ERROR(Numbers(node, "translation", 3, where, t));
  EFASE_RETURN_IF_ERROR(Numbers(node, "rotation", 4, where, q));
  EFASE_RETURN_IF_ERROR(Numbers(node, "scale", 3, where, s));
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(norm > 0) || !std::isfinite(norm)) {
    return Status::Error(where + ": rotation is not a unit quaternion");
  }
  const double x = q[0] / norm, y = q[1] / norm, z = q[2] / norm, w = q[3] / norm;
  const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                          {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                          {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
  for (int c = 0; c < 3; ++c) {
    for (int row = 0; row < 3; ++row) (*m)[4 * c + row] = r[row][c] * s[c];
    (*m)[12 + c] = t[c];
  }
  return Status::Ok();
}

// The indices in node[key] (a node's children, a scene's nodes), each a node of the `count`.
Status NodeList(const json& object,
                const char* key,
                const std::string& where,
                uint64_t count,
                std::vector<uint64_t>* out) {
  const json* list = Member(object, key);
  if (!list) return Status::Ok();
  if (!list->is_array()) return Status::Error(where + ": " + key + " is not a list");
  for (const json& j : *list) {
    const std::optional<uint64_t> n = AsCount(j, kMaxCount);
    if (!n || *n >= count) {
      return Status::Error(where + ": " + key + " names a node that does not exist (the file has " +
                           Str(count) + ")");
    }
    out->push_back(*n);
  }
  return Status::Ok();
}

// Which mesh to read, and the transform placing it ("Scenes").
struct Placement {
  uint64_t mesh = 0;
  Mat4 world = Identity();
};

// The scene's root nodes: the default scene's, scene 0's, or node 0 when there are no scenes.
Status Roots(const json& doc, uint64_t nodes, std::vector<uint64_t>* roots) {
  const json* scenes = Member(doc, "scenes");
  if (!scenes || !scenes->is_array() || scenes->empty()) {
    if (nodes > 0) roots->push_back(0);
    return Status::Ok();
  }
  uint64_t s = 0;
  const json* scene = nullptr;
  EFASE_RETURN_IF_ERROR(GetInt(doc, "scene", "the document", kMaxCount, &s, 0));
  EFASE_RETURN_IF_ERROR(GetElement(doc, "scenes", s, "scene", &scene));
  return NodeList(*scene, "nodes", "scene " + Str(s), nodes, roots);
}

// The first node with a mesh, depth first from the scene's roots (any node with one when the
// scene has none), with the transforms of it and its parents; mesh 0 as it is when no node has
// a mesh.
Status PlaceMesh(const json& doc, Placement* place) {
  const json* list = Member(doc, "nodes");
  const uint64_t count = list && list->is_array() ? list->size() : 0;
  std::vector<std::vector<uint64_t>> children(count);
  std::vector<int64_t> parent(count, -1);
  for (uint64_t n = 0; n < count; ++n) {
    const json* node = nullptr;
    EFASE_RETURN_IF_ERROR(GetElement(doc, "nodes", n, "node", &node));
    EFASE_RETURN_IF_ERROR(NodeList(*node, "children", "node " + Str(n), count, &children[n]));
    for (uint64_t c : children[n]) {
      if (parent[c] < 0) parent[c] = static_cast<int64_t>(n);
    }
  }
  std::vector<uint64_t> stack;
  EFASE_RETURN_IF_ERROR(Roots(doc, count, &stack));
  std::reverse(stack.begin(), stack.end());
  std::vector<bool> seen(count, false);
  std::optional<uint64_t> found;
  while (!stack.empty() && !found) {
    const uint64_t n = stack.back();
    stack.pop_back();
    if (seen[n]) continue;
    seen[n] = true;
    if (Member((*list)[n], "mesh")) found = n;
    stack.insert(stack.end(), children[n].rbegin(), children[n].rend());
  }
  for (uint64_t n = 0; n < count && !found; ++n) {
    if (Member((*list)[n], "mesh")) found = n;
  }
  if (!found) return Status::Ok();
  EFASE_RETURN_IF_ERROR(
      GetInt((*list)[*found], "mesh", "node " + Str(*found), kMaxCount, &place->mesh));
  int64_t at = static_cast<int64_t>(*found);
  for (uint64_t steps = 0; at >= 0; ++steps) {
    if (steps > count) return Status::Error("the node hierarchy has a cycle");
    Mat4 local;
    EFASE_RETURN_IF_ERROR(LocalTransform((*list)[at], at, &local));
    place->world = Multiply(local, place->world);
    at = parent[at];
  }
  return Status::Ok();
}

// One TRIANGLES primitive's accessors ("Meshes", "Morph Targets").
struct Primitive {
  uint64_t index = 0;
  Accessor position;
  std::optional<Accessor> indices;
  std::vector<std::optional<Accessor>> targets;  // each target's POSITION; none: no displacement
  uint64_t vertex_offset = 0;                    // of its first vertex in the merged mesh
};

// The POSITION displacements of the primitive's morph targets, one per vertex each.
Status GetTargets(Document& d, const json& j, const std::string& where, Primitive* p) {
  const json* targets = Member(j, "targets");
  if (targets && !targets->is_array()) return Status::Error(where + ": targets is not a list");
  for (size_t k = 0; targets && k < targets->size(); ++k) {
    const std::string target = where + ": morph target " + Str(k);
    const json& t = (*targets)[k];
    std::optional<Accessor>& a = p->targets.emplace_back();
    if (!t.is_object()) return Status::Error(target + " is not a JSON object");
    if (!Member(t, "POSITION")) continue;
    uint64_t index = 0;
    EFASE_RETURN_IF_ERROR(GetInt(t, "POSITION", target, kMaxCount, &index));
    EFASE_RETURN_IF_ERROR(GetAccessor(d, index, &a.emplace()));
    EFASE_RETURN_IF_ERROR(CheckFloatVec3(*a, target + " POSITION"));
    if (a->count != p->position.count) {
      return Status::Error(target + " has " + Str(a->count) + " positions for " +
                           Str(p->position.count) + " vertices");
    }
  }
  return Status::Ok();
}

// The primitive's accessors; `*keep` false for other modes than TRIANGLES.
Status GetPrimitive(
    Document& d, const json& j, const std::string& where, Primitive* p, bool* keep) {
  if (!j.is_object()) return Status::Error(where + " is not a JSON object");
  uint64_t mode = 0;
  EFASE_RETURN_IF_ERROR(GetInt(j, "mode", where, kMaxCount, &mode, kTriangles));
  *keep = mode == kTriangles;
  if (!*keep) return Status::Ok();
  const json* attributes = Member(j, "attributes");
  const json* position = attributes ? Member(*attributes, "POSITION") : nullptr;
  uint64_t index = 0;
  if (!position) return Status::Error(where + " has no POSITION attribute");
  EFASE_RETURN_IF_ERROR(GetInt(*attributes, "POSITION", where, kMaxCount, &index));
  EFASE_RETURN_IF_ERROR(GetAccessor(d, index, &p->position));
  EFASE_RETURN_IF_ERROR(CheckFloatVec3(p->position, where + ": POSITION"));
  if (!p->position.has_view) return Status::Error(where + ": POSITION has no bufferView");
  if (Member(j, "indices")) {
    EFASE_RETURN_IF_ERROR(GetInt(j, "indices", where, kMaxCount, &index));
    p->indices.emplace();
    EFASE_RETURN_IF_ERROR(GetAccessor(d, index, &*p->indices));
    const int type = p->indices->component_type;
    if (p->indices->components != 1 ||
        (type != kUnsignedByte && type != kUnsignedShort && type != kUnsignedInt)) {
      return Status::Error(where +
                           ": indices are not UNSIGNED_BYTE, UNSIGNED_SHORT or "
                           "UNSIGNED_INT scalars");
    }
    if (!p->indices->has_view) return Status::Error(where + ": indices have no bufferView");
  }
  return GetTargets(d, j, where, p);
}

// `a`'s FLOAT VEC3 values as m * (v, w) (w 1 for points, 0 for displacements) in mm, into `out`
// (count × 3); left as they are (zeros) when `a` has no bufferView.
Status CopyVec3(const Accessor& a, const Mat4& m, double w, const std::string& what, float* out) {
  for (uint64_t i = 0; a.has_view && i < a.count; ++i) {
    const uint8_t* e = a.data + i * a.stride;
    double v[3];
    for (int k = 0; k < 3; ++k) v[k] = std::bit_cast<float>(GetU32(e + 4 * k));
    for (int r = 0; r < 3; ++r) {
      const double mm =
          kMmPerMetre * (m[r] * v[0] + m[4 + r] * v[1] + m[8 + r] * v[2] + m[12 + r] * w);
      // Also refuses values past float's range after scaling (and a NaN or infinite input).
      if (!(std::abs(mm) <= std::numeric_limits<float>::max())) {
        return Status::Error(what + " (accessor " + Str(a.index) + "): vertex " + Str(i) +
                             " is not finite (or beyond float range in mm)");
      }
      out[3 * i + r] = static_cast<float>(mm);
    }
  }
  return Status::Ok();
}

// The primitive's triangles, as indices into the merged mesh.
Status AppendTriangles(const Primitive& p, const std::string& where, std::vector<int32_t>* out) {
  const uint64_t vertices = p.position.count;
  if (!p.indices) {
    for (uint64_t i = 0; i < vertices; ++i)
      out->push_back(static_cast<int32_t>(p.vertex_offset + i));
    return Status::Ok();
  }
  const Accessor& a = *p.indices;
  const int size = ComponentSize(a.component_type);
  for (uint64_t i = 0; i < a.count; ++i) {
    const uint8_t* e = a.data + i * a.stride;
    const uint64_t v = size == 1 ? e[0] : size == 2 ? (e[0] | e[1] << 8) : GetU32(e);
    if (v >= vertices) {
      return Status::Error(where + ": index " + Str(i) + " is " + Str(v) + ", past its " +
                           Str(vertices) + " vertices");
    }
    out->push_back(static_cast<int32_t>(p.vertex_offset + v));
  }
  return Status::Ok();
}

// The triangle primitives of mesh `index`, with their vertex offsets and the totals.
Status GetPrimitives(Document& d, uint64_t index, std::vector<Primitive>* out, uint64_t* vertices) {
  const json* mesh = nullptr;
  EFASE_RETURN_IF_ERROR(GetElement(d.doc, "meshes", index, "mesh", &mesh));
  const std::string where = "mesh " + Str(index);
  const json* primitives = Member(*mesh, "primitives");
  if (!primitives || !primitives->is_array()) return Status::Error(where + " has no primitives");
  uint64_t indices = 0;
  for (size_t i = 0; i < primitives->size(); ++i) {
    Primitive p;
    bool keep = false;
    const std::string at = where + " primitive " + Str(i);
    EFASE_RETURN_IF_ERROR(GetPrimitive(d, (*primitives)[i], at, &p, &keep));
    if (!keep) continue;
    if (!out->empty() && p.targets.size() != out->front().targets.size()) {
      return Status::Error(at + " has " + Str(p.targets.size()) + " morph targets, primitive " +
                           Str(out->front().index) + " has " + Str(out->front().targets.size()));
    }
    const uint64_t corners = p.indices ? p.indices->count : p.position.count;
    if (corners % 3 != 0) {
      return Status::Error(at + ": " + Str(corners) + " triangle corners are not whole triangles");
    }
    p.index = i;
    p.vertex_offset = *vertices;
    *vertices += p.position.count;
    indices += corners;
    if (*vertices > kMaxFloats / 3 || indices > kMaxFloats / 3) {
      return Status::Error(where + " has more than " + Str(kMaxFloats / 3) +
                           " vertices or corners");
    }
    out->push_back(std::move(p));
  }
  if (out->empty()) {
    return Status::Error(where + " has no TRIANGLES primitives (mode 4); other modes are not read");
  }
  if (*vertices == 0) return Status::Error(where + " has no vertices");
  if (indices == 0) return Status::Error(where + " has no triangles");
  return Status::Ok();
}

// The mesh's names for its morph targets (mesh.extras.targetNames, a common convention), else
// "target_<k>".
std::vector<std::string> TargetNames(const json& mesh, size_t count) {
  const json* extras = Member(mesh, "extras");
  const json* names = extras ? Member(*extras, "targetNames") : nullptr;
  std::vector<std::string> out;
  for (size_t k = 0; k < count; ++k) {
    const bool named = names && names->is_array() && k < names->size() && (*names)[k].is_string();
    out.push_back(named ? (*names)[k].get<std::string>() : "target_" + Str(k));
  }
  return out;
}

Status ReadModel(Document& d, GltfModel* model) {
  EFASE_RETURN_IF_ERROR(CheckAsset(d.doc));
  Placement place;
  EFASE_RETURN_IF_ERROR(PlaceMesh(d.doc, &place));
  std::vector<Primitive> primitives;
  uint64_t vertices = 0;
  EFASE_RETURN_IF_ERROR(GetPrimitives(d, place.mesh, &primitives, &vertices));
  const uint64_t shapes = primitives.front().targets.size();
  if (shapes > kMaxFloats / (3 * vertices)) {
    return Status::Error(Str(shapes) + " morph targets of " + Str(vertices) +
                         " vertices are too many to hold");
  }
  Mesh& mesh = model->mesh;
  BlendshapeSet& set = model->blendshapes;
  mesh.vertices.resize(3 * vertices);
  set.deltas.assign(3 * vertices * shapes, 0.0f);
  for (const Primitive& p : primitives) {
    const std::string where = "mesh " + Str(place.mesh) + " primitive " + Str(p.index);
    EFASE_RETURN_IF_ERROR(CopyVec3(p.position,
                                   place.world,
                                   1,
                                   where + ": POSITION",
                                   mesh.vertices.data() + 3 * p.vertex_offset));
    EFASE_RETURN_IF_ERROR(AppendTriangles(p, where, &mesh.triangles));
    for (uint64_t k = 0; k < shapes; ++k) {
      if (!p.targets[k]) continue;
      float* out = set.deltas.data() + 3 * (vertices * k + p.vertex_offset);
      EFASE_RETURN_IF_ERROR(CopyVec3(
          *p.targets[k], place.world, 0, where + ": morph target " + Str(k) + " POSITION", out));
    }
  }
  if (shapes > 0) {
    const json* j = nullptr;
    EFASE_RETURN_IF_ERROR(GetElement(d.doc, "meshes", place.mesh, "mesh", &j));
    set.names = TargetNames(*j, shapes);
    set.vertices = static_cast<int>(vertices);
  }
  return Status::Ok();
}

}  // namespace

Result<GltfModel> ParseGltf(const std::vector<uint8_t>& bytes,
                            const std::string& name,
                            const std::string& base_dir) {
  Document d;
  d.base_dir = base_dir;
  GltfModel model;
  Status status = Unpack(bytes, &d);
  if (status.ok()) status = ReadModel(d, &model);
  if (!status.ok()) return status.WithContext(name);
  return model;
}

Result<GltfModel> ReadGltf(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot read the glTF file");
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
  const std::string dir = std::filesystem::path(path).parent_path().string();
  return ParseGltf(bytes, path, dir.empty() ? "." : dir);
}

}  // namespace efase::face
