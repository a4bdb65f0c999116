#include "devices/c3d_parameters.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include "base/text.h"

namespace efase::devices {

std::string_view C3dProcessorName(C3dProcessor processor) {
  switch (processor) {
    case C3dProcessor::kIntel:
      return "intel";
    case C3dProcessor::kDec:
      return "dec";
    case C3dProcessor::kMips:
      return "mips";
  }
  return "intel";
}

namespace {

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    const auto ca = static_cast<unsigned char>(a[i]);
    const auto cb = static_cast<unsigned char>(b[i]);
    if (std::toupper(ca) != std::toupper(cb)) return false;
  }
  return true;
}

std::string TrimLabel(std::string_view text) {
  size_t first = 0;
  size_t last = text.size();
  auto blank = [](char c) { return c == ' ' || c == '\0' || c == '\t' || c == '\r' || c == '\n'; };
  while (first < last && blank(text[first])) ++first;
  while (last > first && blank(text[last - 1])) --last;
  return std::string(text.substr(first, last - first));
}

// Reads the section record by record; every read is bounds-checked against the section.
class SectionParser {
 public:
  SectionParser(std::span<const uint8_t> section,
                C3dProcessor processor,
                const std::string& name,
                int64_t section_offset)
      : s_(section), proc_(processor), name_(name), base_(section_offset) {}

  Result<C3dParameters> Parse();

 private:
  Status Error(size_t pos, const std::string& what) const {
    return Status::Error(name_ + ": parameter section, byte " + std::to_string(base_ + pos) + ": " +
                         what);
  }
  // Parses the record at `pos`; `record_end` is set to the byte after its description.
  Status ParseRecord(size_t pos, size_t end, C3dParameters& out, size_t& record_end);
  Status ParseParameterBody(size_t pos, size_t end, C3dParameter& p, size_t& record_end);

  std::span<const uint8_t> s_;
  C3dProcessor proc_;
  const std::string& name_;
  int64_t base_;
  std::string last_name_;  // the record parsed last, for messages
};

Result<C3dParameters> SectionParser::Parse() {
  C3dParameters out;
  if (s_.size() < 4) return Error(0, "section shorter than its 4-byte header");
  size_t pos = 4;
  while (pos + 2 <= s_.size()) {
    const auto name_len = static_cast<int8_t>(s_[pos]);
    if (name_len == 0) break;  // end of parameters
    const size_t len = static_cast<size_t>(std::abs(name_len));
    const size_t offset_pos = pos + 2 + len;
    if (offset_pos + 2 > s_.size()) {
      return Error(pos,
                   "record of " + std::to_string(len) +
                       "-character name runs past the end "
                       "of the section; truncated file?");
    }
    const int next = c3d::LoadI16(&s_[offset_pos], proc_);
    size_t record_end = 0;
    EFASE_RETURN_IF_ERROR(ParseRecord(pos, s_.size(), out, record_end));
    if (next == 0) break;  // the last record
    size_t next_pos = offset_pos + static_cast<size_t>(std::abs(next));
    if (next < 0 || next_pos > s_.size()) {
      // Vendor quirk: some MIPS writers store a record's offset with its bytes in Intel order.
      // The record itself is intact, so the walk goes on right after its description; should
      // that not be a record, the next step reports it.
      out.warnings.push_back("parameter record '" + last_name_ + "' at byte " +
                             std::to_string(base_ + pos) + ": next-record offset " +
                             std::to_string(next) +
                             " points outside the section; continuing "
                             "after the record");
      next_pos = record_end;
    }
    if (next_pos <= pos) return Error(offset_pos, "next-record offset does not move forward");
    pos = next_pos;
  }
  return out;
}

Status SectionParser::ParseRecord(size_t pos, size_t end, C3dParameters& out, size_t& record_end) {
  const auto name_len = static_cast<int8_t>(s_[pos]);
  const auto id = static_cast<int8_t>(s_[pos + 1]);
  const size_t len = static_cast<size_t>(std::abs(name_len));
  std::string name(reinterpret_cast<const char*>(&s_[pos + 2]), len);
  if (!IsPrintableAscii(name)) {
    return Error(pos, "record name '" + Printable(name) + "' is not printable ASCII");
  }
  name = TrimLabel(name);
  const size_t body = pos + 2 + len + 2;
  if (id == 0) return Error(pos + 1, "record '" + name + "' has group id 0");
  last_name_ = name;
  if (id < 0) {
    C3dGroup group;
    group.id = -id;
    group.name = name;
    group.locked = name_len < 0;
    record_end = body;
    if (body < end) {
      const size_t desc_len = std::min<size_t>(s_[body], end - body - 1);
      group.description =
          TrimLabel(std::string_view(reinterpret_cast<const char*>(&s_[body + 1]), desc_len));
      record_end = body + 1 + desc_len;
    }
    // A repeated group id keeps its first definition.
    if (std::none_of(out.groups().begin(), out.groups().end(), [&](const C3dGroup& g) {
          return g.id == group.id;
        })) {
      out.mutable_groups().push_back(std::move(group));
    }
    return Status::Ok();
  }
  C3dParameter p;
  p.group_id = id;
  p.name = name;
  p.locked = name_len < 0;
  EFASE_RETURN_IF_ERROR(ParseParameterBody(body, end, p, record_end));
  out.mutable_parameters().push_back(std::move(p));
  return Status::Ok();
}

Status SectionParser::ParseParameterBody(size_t pos,
                                         size_t end,
                                         C3dParameter& p,
                                         size_t& record_end) {
  const std::string what = "parameter '" + p.name + "'";
  if (pos + 2 > end) return Error(pos, what + " is cut short; truncated file?");
  const auto type = static_cast<int8_t>(s_[pos]);
  if (type != -1 && type != 1 && type != 2 && type != 4) {
    return Error(pos,
                 what + " has data type " + std::to_string(type) + " (expected -1, 1, 2 or 4)");
  }
  p.type = static_cast<C3dType>(type);
  const size_t ndims = s_[pos + 1];
  pos += 2;
  if (pos + ndims > end) return Error(pos, what + " dimensions run past the section end");
  int64_t count = 1;
  for (size_t d = 0; d < ndims; ++d) {
    p.dims.push_back(s_[pos + d]);
    count *= s_[pos + d];  // at most 255^255 in theory; bounded below before any use
    if (count > static_cast<int64_t>(end)) count = static_cast<int64_t>(end) + 1;
  }
  pos += ndims;
  const size_t elem = static_cast<size_t>(std::abs(type));
  const auto bytes = static_cast<size_t>(count) * elem;
  if (pos + bytes > end) {
    return Error(pos,
                 what + " needs " + std::to_string(bytes) + " data bytes, only " +
                     std::to_string(end - pos) + " remain in the section");
  }
  const uint8_t* d = &s_[pos];
  if (p.type == C3dType::kChar) {
    p.chars.assign(reinterpret_cast<const char*>(d), bytes);
  } else {
    p.values.resize(static_cast<size_t>(count));
    for (int64_t i = 0; i < count; ++i) {
      if (p.type == C3dType::kByte) p.values[i] = d[i];
      if (p.type == C3dType::kInt16) p.values[i] = c3d::LoadI16(d + 2 * i, proc_);
      if (p.type == C3dType::kFloat) p.values[i] = c3d::LoadF32(d + 4 * i, proc_);
    }
  }
  pos += bytes;
  record_end = pos;
  if (pos < end) {
    const size_t desc_len = std::min<size_t>(s_[pos], end - pos - 1);
    p.description =
        TrimLabel(std::string_view(reinterpret_cast<const char*>(&s_[pos + 1]), desc_len));
    record_end = pos + 1 + desc_len;
  }
  return Status::Ok();
}

}  // namespace

Result<C3dParameters> ParseC3dParameters(std::span<const uint8_t> section,
                                         C3dProcessor processor,
                                         const std::string& name,
                                         int64_t section_offset) {
  return SectionParser(section, processor, name, section_offset).Parse();
}

int64_t C3dParameter::count() const {
  int64_t n = 1;
  for (int d : dims) n *= d;
  return n;
}

std::vector<std::string> C3dParameter::Strings() const {
  std::vector<std::string> out;
  if (type != C3dType::kChar) return out;
  if (dims.size() <= 1) {
    out.push_back(TrimLabel(chars));
    return out;
  }
  const size_t len = static_cast<size_t>(dims[0]);
  if (len == 0) return out;
  for (size_t start = 0; start + len <= chars.size(); start += len) {
    out.push_back(TrimLabel(std::string_view(chars).substr(start, len)));
  }
  return out;
}

std::optional<double> C3dParameter::Number(int64_t i) const {
  if (i < 0 || i >= static_cast<int64_t>(values.size())) return std::nullopt;
  return values[static_cast<size_t>(i)];
}

std::optional<int64_t> C3dParameter::Unsigned(int64_t i) const {
  const std::optional<double> v = Number(i);
  if (!v) return std::nullopt;
  if (type == C3dType::kInt16) return static_cast<uint16_t>(static_cast<int16_t>(*v));
  if (*v < 0 || !(*v < 9.2e18)) return std::nullopt;
  return static_cast<int64_t>(*v);
}

const C3dGroup* C3dParameters::FindGroup(std::string_view group) const {
  for (const C3dGroup& g : groups_) {
    if (EqualsIgnoreCase(g.name, group)) return &g;
  }
  return nullptr;
}

const C3dParameter* C3dParameters::Find(std::string_view group, std::string_view name) const {
  const C3dGroup* g = FindGroup(group);
  if (g == nullptr) return nullptr;
  for (const C3dParameter& p : parameters_) {
    if (p.group_id == g->id && EqualsIgnoreCase(p.name, name)) return &p;
  }
  return nullptr;
}

std::optional<double> C3dParameters::Number(std::string_view group, std::string_view name) const {
  const C3dParameter* p = Find(group, name);
  return p ? p->Number(0) : std::nullopt;
}

std::vector<double> C3dParameters::Numbers(std::string_view group, std::string_view name) const {
  const C3dParameter* p = Find(group, name);
  return p ? p->values : std::vector<double>{};
}

std::vector<std::string> C3dParameters::Strings(std::string_view group,
                                                std::string_view name) const {
  const C3dParameter* p = Find(group, name);
  return p ? p->Strings() : std::vector<std::string>{};
}

std::string C3dParameters::String(std::string_view group, std::string_view name) const {
  const std::vector<std::string> s = Strings(group, name);
  return s.empty() ? std::string() : s.front();
}

int C3dParameters::AddGroup(std::string_view name, std::string_view description) {
  if (const C3dGroup* g = FindGroup(name)) return g->id;
  int id = 1;
  for (const C3dGroup& g : groups_) id = std::max(id, g.id + 1);
  EFASE_CHECK(id <= 127) << "too many C3D groups";
  groups_.push_back({id, std::string(name), std::string(description), false});
  return id;
}

void C3dParameters::Set(std::string_view group, C3dParameter parameter) {
  parameter.group_id = AddGroup(group);
  for (C3dParameter& p : parameters_) {
    if (p.group_id == parameter.group_id && EqualsIgnoreCase(p.name, parameter.name)) {
      p = std::move(parameter);
      return;
    }
  }
  parameters_.push_back(std::move(parameter));
}

void C3dParameters::SetInt(std::string_view group,
                           std::string_view name,
                           std::vector<int> values,
                           std::vector<int> dims) {
  C3dParameter p;
  p.name = name;
  p.type = C3dType::kInt16;
  if (dims.empty() && values.size() != 1) dims = {static_cast<int>(values.size())};
  p.dims = std::move(dims);
  p.values.assign(values.begin(), values.end());
  Set(group, std::move(p));
}

void C3dParameters::SetFloat(std::string_view group,
                             std::string_view name,
                             std::vector<float> values,
                             std::vector<int> dims) {
  C3dParameter p;
  p.name = name;
  p.type = C3dType::kFloat;
  if (dims.empty() && values.size() != 1) dims = {static_cast<int>(values.size())};
  p.dims = std::move(dims);
  p.values.assign(values.begin(), values.end());
  Set(group, std::move(p));
}

void C3dParameters::SetStrings(std::string_view group,
                               std::string_view name,
                               const std::vector<std::string>& strings,
                               bool scalar) {
  C3dParameter p;
  p.name = name;
  p.type = C3dType::kChar;
  size_t len = 1;
  for (const std::string& s : strings) len = std::max(len, s.size());
  if (scalar) {
    p.chars = strings.empty() ? std::string() : strings.front();
    p.dims = {static_cast<int>(p.chars.size())};
  } else {
    for (const std::string& s : strings) p.chars += s + std::string(len - s.size(), ' ');
    p.dims = {static_cast<int>(len), static_cast<int>(strings.size())};
  }
  Set(group, std::move(p));
}

namespace {

void AppendRecordHead(std::vector<uint8_t>& out, const std::string& name, bool locked, int id) {
  EFASE_CHECK(!name.empty() && name.size() <= 127) << "C3D name '" << name << "'";
  const int len = static_cast<int>(name.size());
  out.push_back(static_cast<uint8_t>(static_cast<int8_t>(locked ? -len : len)));
  out.push_back(static_cast<uint8_t>(static_cast<int8_t>(id)));
  out.insert(out.end(), name.begin(), name.end());
  out.push_back(0);  // next-record offset, filled in once the record's length is known
  out.push_back(0);
}

void AppendDescription(std::vector<uint8_t>& out, const std::string& description) {
  const size_t len = std::min<size_t>(description.size(), 255);
  out.push_back(static_cast<uint8_t>(len));
  out.insert(out.end(), description.begin(), description.begin() + static_cast<long>(len));
}

void AppendParameterBody(std::vector<uint8_t>& out, const C3dParameter& p) {
  out.push_back(static_cast<uint8_t>(static_cast<int8_t>(p.type)));
  EFASE_CHECK(p.dims.size() <= 7) << "parameter " << p.name << " has too many dimensions";
  out.push_back(static_cast<uint8_t>(p.dims.size()));
  for (int d : p.dims) {
    EFASE_CHECK(d >= 0 && d <= 255) << "parameter " << p.name << " dimension " << d;
    out.push_back(static_cast<uint8_t>(d));
  }
  if (p.type == C3dType::kChar) {
    EFASE_CHECK(static_cast<int64_t>(p.chars.size()) == p.count()) << "parameter " << p.name;
    out.insert(out.end(), p.chars.begin(), p.chars.end());
  } else {
    EFASE_CHECK(static_cast<int64_t>(p.values.size()) == p.count()) << "parameter " << p.name;
    for (double v : p.values) {
      uint8_t b[4];
      if (p.type == C3dType::kByte) out.push_back(static_cast<uint8_t>(v));
      if (p.type == C3dType::kInt16) {
        EFASE_CHECK(v >= -32768 && v <= 65535) << "parameter " << p.name << " value " << v;
        c3d::StoreU16(b, static_cast<uint16_t>(static_cast<int32_t>(v)));
        out.insert(out.end(), b, b + 2);
      }
      if (p.type == C3dType::kFloat) {
        c3d::StoreF32(b, static_cast<float>(v));
        out.insert(out.end(), b, b + 4);
      }
    }
  }
}

}  // namespace

std::vector<uint8_t> SerializeC3dParameters(const C3dParameters& parameters) {
  std::vector<uint8_t> out = {1, 0x50, 0, static_cast<uint8_t>(C3dProcessor::kIntel)};
  size_t last_offset_pos = 0;
  auto close_record = [&](size_t offset_pos) {
    const size_t next = out.size() - offset_pos;
    EFASE_CHECK(next <= 32767) << "C3D parameter record too long";
    c3d::StoreU16(&out[offset_pos], static_cast<uint16_t>(next));
    last_offset_pos = offset_pos;
  };
  for (const C3dGroup& g : parameters.groups()) {
    AppendRecordHead(out, g.name, g.locked, -g.id);
    const size_t offset_pos = out.size() - 2;
    AppendDescription(out, g.description);
    close_record(offset_pos);
    for (const C3dParameter& p : parameters.parameters()) {
      if (p.group_id != g.id) continue;
      AppendRecordHead(out, p.name, p.locked, p.group_id);
      const size_t param_offset_pos = out.size() - 2;
      AppendParameterBody(out, p);
      AppendDescription(out, p.description);
      close_record(param_offset_pos);
    }
  }
  if (last_offset_pos != 0) c3d::StoreU16(&out[last_offset_pos], 0);  // marks the last record
  out.resize((out.size() + 511) / 512 * 512, 0);
  // The block count is one byte; a larger section (which the caller rejects) says 255.
  out[2] = static_cast<uint8_t>(std::min<size_t>(out.size() / 512, 255));
  return out;
}

}  // namespace efase::devices
