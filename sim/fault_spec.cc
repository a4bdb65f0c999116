#include "sim/fault_spec.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include "base/text.h"

namespace efase::sim {
namespace {

// One fault of the spec grammar (see FaultSpec).
struct FaultKind {
  std::string_view name;
  std::string_view unit;  // of the value: "seconds", "milliseconds"; "" for a fraction
  double max;             // largest value
  bool zero_ok;           // "missing:0" is allowed, "stall:0" is not
  double FaultSpec::*value;
  double FaultSpec::*period;  // nullptr: takes no @PERIOD
};

constexpr double kMaxPeriodS = 86400;
constexpr FaultKind kFaults[] = {
    {"drop", "seconds", kMaxPeriodS, false, &FaultSpec::drop_period_s, nullptr},
    {"stall", "seconds", 3600, false, &FaultSpec::stall_s, &FaultSpec::stall_period_s},
    {"jitter", "milliseconds", 1000, false, &FaultSpec::jitter_ms, nullptr},
    {"burst", "seconds", 10, false, &FaultSpec::burst_s, &FaultSpec::burst_period_s},
    {"missing", "", 1, true, &FaultSpec::missing_fraction, nullptr},
};

// The value of `kind` in `faults` is within the grammar's limits (0 is "off" unless `parsed`:
// a token must give a value above 0); the message lacks context.
Status CheckFault(const FaultKind& kind, const FaultSpec& faults, bool parsed) {
  const double value = faults.*kind.value;
  const bool zero_ok = kind.zero_ok || !parsed;
  if (!(value >= 0 && value <= kind.max) || (value == 0 && !zero_ok)) {
    return Status::Error(std::string(kind.name) + " must be " + (kind.zero_ok ? "0" : "above 0") +
                         " to " + Number(kind.max) + (kind.unit.empty() ? "" : " ") +
                         std::string(kind.unit) + ", got " + Number(value));
  }
  if (kind.period == nullptr || value == 0) return Status::Ok();
  const double period = faults.*kind.period;
  if (!(period > 0 && period <= kMaxPeriodS)) {
    return Status::Error(std::string(kind.name) + " period must be above 0 to " +
                         Number(kMaxPeriodS) + " seconds, got " + Number(period));
  }
  if (value >= period) {
    return Status::Error(std::string(kind.name) + " of " + Number(value) +
                         " s must be shorter than its period of " + Number(period) + " s");
  }
  return Status::Ok();
}

std::string KnownFaults() { return "drop, stall, jitter, burst, missing"; }

// Parses one NAME:VALUE[@PERIOD] token into `faults`.
Status ParseFaultToken(std::string_view token, FaultSpec& faults, std::vector<bool>& seen) {
  const std::string quoted = "bad fault spec \"" + Printable(token, 60) + "\": ";
  const size_t colon = token.find(':');
  if (colon == std::string_view::npos) {
    return Status::Error(quoted + "expected NAME:VALUE, NAME one of " + KnownFaults());
  }
  const std::string_view name = token.substr(0, colon);
  size_t k = 0;
  while (k < std::size(kFaults) && kFaults[k].name != name) ++k;
  if (k == std::size(kFaults)) {
    return Status::Error(quoted + "unknown fault \"" + Printable(name) +
                         "\"; known: " + KnownFaults());
  }
  const FaultKind& kind = kFaults[k];
  if (seen[k]) return Status::Error(quoted + std::string(kind.name) + " given twice");
  seen[k] = true;
  std::string_view value_text = token.substr(colon + 1);
  const size_t at = value_text.find('@');
  if (at != std::string_view::npos) {
    if (kind.period == nullptr) {
      return Status::Error(quoted + std::string(kind.name) + " takes no @PERIOD");
    }
    const std::optional<double> period = ParseDouble(value_text.substr(at + 1));
    if (!period || !std::isfinite(*period)) {
      return Status::Error(quoted + "\"" + Printable(value_text.substr(at + 1)) +
                           "\" is not a period in seconds");
    }
    faults.*kind.period = *period;
    value_text = value_text.substr(0, at);
  }
  const std::optional<double> value = ParseDouble(value_text);
  if (!value || !std::isfinite(*value)) {
    const std::string expected =
        kind.unit.empty() ? "a fraction from 0 to 1" : "a number of " + std::string(kind.unit);
    return Status::Error(quoted + "\"" + Printable(value_text) + "\" is not " + expected);
  }
  faults.*kind.value = *value;
  const Status valid = CheckFault(kind, faults, /*parsed=*/true);
  return valid.ok() ? valid : Status::Error(quoted + valid.message());
}

}  // namespace

std::string Number(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", v);
  return text;
}

bool FaultSpec::empty() const {
  for (const FaultKind& kind : kFaults) {
    if (this->*kind.value != 0) return false;
  }
  return true;
}

Status FaultSpec::Check() const {
  for (const FaultKind& kind : kFaults) {
    const Status s = CheckFault(kind, *this, /*parsed=*/false);
    if (!s.ok()) return Status::Error("FaultSpec: " + s.message());
  }
  return Status::Ok();
}

Result<FaultSpec> ParseFaultSpec(std::string_view spec) {
  FaultSpec faults;
  const std::string_view trimmed = Trim(spec);
  if (trimmed.empty() || trimmed == "none") return faults;
  std::vector<bool> seen(std::size(kFaults), false);
  for (std::string_view token : SplitFields(trimmed, ',')) {
    EFASE_RETURN_IF_ERROR(ParseFaultToken(Trim(token), faults, seen));
  }
  return faults;
}

std::string FormatFaultSpec(const FaultSpec& faults) {
  std::string out;
  for (const FaultKind& kind : kFaults) {
    const double value = faults.*kind.value;
    if (value == 0) continue;
    if (!out.empty()) out += ",";
    out += std::string(kind.name) + ":" + Number(value);
    if (kind.period != nullptr) out += "@" + Number(faults.*kind.period);
  }
  return out.empty() ? "none" : out;
}

}  // namespace efase::sim
