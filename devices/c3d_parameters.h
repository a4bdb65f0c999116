#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "devices/c3d_bytes.h"

namespace efase::devices {

// The C3D parameter section (spec chapter "The parameter section"): named groups, each holding
// typed, multi-dimensional parameters. Values are decoded to host representation on parse.

// Parameter data types as the file stores them.
enum class C3dType : int8_t { kChar = -1, kByte = 1, kInt16 = 2, kFloat = 4 };

struct C3dGroup {
  int id = 0;  // positive group number (the file stores it negated)
  std::string name;
  std::string description;
  bool locked = false;  // the file gave a negative name length
};

struct C3dParameter {
  int group_id = 0;
  std::string name;
  std::string description;
  bool locked = false;
  C3dType type = C3dType::kInt16;
  std::vector<int> dims;  // dimensions, first varies fastest; empty for a scalar
  // kChar: the raw characters (product of dims bytes). Other types: one entry per element,
  // kByte as unsigned 0..255, kInt16 as signed -32768..32767, kFloat as the float value.
  std::string chars;
  std::vector<double> values;

  // Number of elements (product of dims, 1 for a scalar).
  int64_t count() const;
  // kChar with dims [length, n...]: the n strings, trimmed of spaces and NULs at both ends. A
  // one-dimensional char parameter is one string.
  std::vector<std::string> Strings() const;
  // Element i as a number, or nullopt when out of range or not numeric.
  std::optional<double> Number(int64_t i = 0) const;
  // Element i of a kInt16 read as unsigned (0..65535): counts above 32767 are stored this way.
  std::optional<int64_t> Unsigned(int64_t i = 0) const;
};

class C3dParameters {
 public:
  // Group and parameter names compare case-insensitively (the spec says names are upper case,
  // but writers differ).
  const C3dGroup* FindGroup(std::string_view group) const;
  const C3dParameter* Find(std::string_view group, std::string_view name) const;

  // Helpers for the common shapes; nullopt / empty when absent or of another shape.
  std::optional<double> Number(std::string_view group, std::string_view name) const;
  std::vector<double> Numbers(std::string_view group, std::string_view name) const;
  std::vector<std::string> Strings(std::string_view group, std::string_view name) const;
  std::string String(std::string_view group, std::string_view name) const;

  // Adds a group (when absent) and returns its id.
  int AddGroup(std::string_view name, std::string_view description = "");
  // Adds or replaces a parameter; its group is created when absent.
  void Set(std::string_view group, C3dParameter parameter);
  void SetInt(std::string_view group,
              std::string_view name,
              std::vector<int> values,
              std::vector<int> dims = {});
  void SetFloat(std::string_view group,
                std::string_view name,
                std::vector<float> values,
                std::vector<int> dims = {});
  // Strings padded with spaces to the longest, dims [length, n] (or [length] when `scalar`).
  void SetStrings(std::string_view group,
                  std::string_view name,
                  const std::vector<std::string>& strings,
                  bool scalar = false);

  const std::vector<C3dGroup>& groups() const { return groups_; }
  const std::vector<C3dParameter>& parameters() const { return parameters_; }
  std::vector<C3dGroup>& mutable_groups() { return groups_; }
  std::vector<C3dParameter>& mutable_parameters() { return parameters_; }
  // Vendor quirks tolerated while parsing, one line each.
  std::vector<std::string> warnings;

 private:
  std::vector<C3dGroup> groups_;
  std::vector<C3dParameter> parameters_;
};

// Parses a parameter section. `section` starts at the section's first byte (the 4-byte
// header: two reserved bytes, the block count, the processor byte) and holds every block the
// file has for it. `name` is used in messages; offsets in messages are from the file start,
// for which `section_offset` is the section's position. Records are followed through their
// next-record offsets across block boundaries; the walk stops at a zero offset, a zero name
// length, or the end of the section. A record that points outside the section is an error.
Result<C3dParameters> ParseC3dParameters(std::span<const uint8_t> section,
                                         C3dProcessor processor,
                                         const std::string& name,
                                         int64_t section_offset);

// Serializes parameters as an Intel parameter section (processor byte 84), padded to whole
// 512-byte blocks, with the block count filled in (a section over 255 blocks does not fit the
// format: callers check the size). Names longer than 127 characters or values
// too large for the format are an internal error (the writer builds only valid sets).
std::vector<uint8_t> SerializeC3dParameters(const C3dParameters& parameters);

}  // namespace efase::devices
