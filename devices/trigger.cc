// The trigger's actions, its options, and the simulated pedal.

#include "devices/trigger.h"

#include <chrono>

#include "base/text.h"

namespace efase::devices {
namespace {

double Monotonic() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  for (std::string_view field : SplitFields(text, separator)) parts.emplace_back(Trim(field));
  return parts;
}

std::optional<long> ParseHex(const std::string& text, long max) {
  if (text.empty() || text.size() > 4) return std::nullopt;
  long v = 0;
  for (char c : text) {
    const char l = static_cast<char>(c | 0x20);
    if (c >= '0' && c <= '9') {
      v = v * 16 + (c - '0');
    } else if (l >= 'a' && l <= 'f') {
      v = v * 16 + (l - 'a' + 10);
    } else {
      return std::nullopt;
    }
  }
  return v <= max ? std::optional<long>(v) : std::nullopt;
}

}  // namespace

std::string_view TriggerActionName(TriggerAction action) {
  switch (action) {
    case TriggerAction::kToggle:
      return "toggle";
    case TriggerAction::kStart:
      return "start";
    case TriggerAction::kStop:
      return "stop";
    case TriggerAction::kMark:
      return "mark";
  }
  return "?";
}

Result<TriggerAction> ParseTriggerAction(std::string_view name) {
  for (TriggerAction a : {TriggerAction::kToggle,
                          TriggerAction::kStart,
                          TriggerAction::kStop,
                          TriggerAction::kMark}) {
    if (name == TriggerActionName(a)) return a;
  }
  return Status::Error("trigger action '" + Printable(name) +
                       "' (expected toggle, start, stop or mark)");
}

Status UsbTriggerOptions::Check() const {
  if (vendor_id == 0 && product_id == 0) {
    return Status::Error("a USB trigger needs its vendor and product ids (usb:VID:PID)");
  }
  if (actions.empty() || actions.size() > 64) {
    return Status::Error("a USB trigger needs 1 to 64 button actions");
  }
  if (!keycodes.empty() && keycodes.size() != actions.size()) {
    return Status::Error("a USB trigger needs one keycode per button action (" +
                         std::to_string(actions.size()) + " actions, " +
                         std::to_string(keycodes.size()) + " keycodes)");
  }
  return Status::Ok();
}

Result<UsbTriggerOptions> ParseUsbTrigger(const std::string& spec) {
  const auto bad = [&](const std::string& why) {
    return Status::Error("trigger " + Printable(spec, 80) + ": " + Printable(why, 120) +
                         " (expected usb:VID:PID[,keys=K,K..][,actions=A,A..], ids in hex)");
  };
  if (spec.rfind("usb:", 0) != 0) return bad("not a USB trigger");
  // "usb:0c45:7403,keys=05,06,actions=toggle,mark": options begin at the first ",name=".
  std::string ids = spec.substr(4), rest;
  if (const size_t comma = ids.find(','); comma != std::string::npos) {
    rest = ids.substr(comma + 1);
    ids.resize(comma);
  }
  const std::vector<std::string> id = Split(ids, ':');
  if (id.size() != 2) return bad("give the vendor and product ids");
  const std::optional<long> vendor = ParseHex(id[0], 0xffff), product = ParseHex(id[1], 0xffff);
  if (!vendor || !product) return bad("ids are 1 to 4 hexadecimal digits");
  UsbTriggerOptions o;
  o.vendor_id = static_cast<uint16_t>(*vendor);
  o.product_id = static_cast<uint16_t>(*product);
  std::string key;
  std::vector<TriggerAction> actions;
  for (const std::string& item : Split(rest, ',')) {
    if (item.empty()) continue;
    std::string value = item;
    if (const size_t eq = item.find('='); eq != std::string::npos) {
      key = item.substr(0, eq);
      value = item.substr(eq + 1);
    }
    if (key == "keys") {
      const std::optional<long> code = ParseHex(value, 0xff);
      if (!code) return bad("keycode '" + value + "' is not a hexadecimal byte");
      o.keycodes.push_back(static_cast<uint8_t>(*code));
    } else if (key == "actions") {
      Result<TriggerAction> a = ParseTriggerAction(value);
      if (!a.ok()) return bad(a.message());
      actions.push_back(*a);
    } else {
      return bad("unknown option '" + Printable(item) + "'");
    }
  }
  if (!actions.empty()) o.actions = actions;
  if (!o.keycodes.empty() && actions.empty()) {
    o.actions.resize(o.keycodes.size(), TriggerAction::kMark);
  }
  EFASE_RETURN_IF_ERROR(o.Check().WithContext("trigger " + Printable(spec, 80)));
  return o;
}

SimulatedTrigger::SimulatedTrigger(std::vector<TriggerAction> actions)
    : actions_(std::move(actions)) {
  status_.name = "simulated pedal";
  status_.attached = true;
  status_.attaches = 1;
}

std::optional<TriggerEvent> SimulatedTrigger::Next(double timeout_s) {
  std::unique_lock lock(mu_);
  cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return !queue_.empty(); });
  if (queue_.empty()) return std::nullopt;
  TriggerEvent e = queue_.front();
  queue_.erase(queue_.begin());
  return e;
}

TriggerStatus SimulatedTrigger::status() const {
  std::lock_guard lock(mu_);
  return status_;
}

void SimulatedTrigger::Press(int button) {
  std::lock_guard lock(mu_);
  if (!status_.attached || button < 0 || button >= static_cast<int>(actions_.size())) return;
  ++status_.presses;
  queue_.push_back({button, actions_[static_cast<size_t>(button)], Monotonic()});
  cv_.notify_all();
}

void SimulatedTrigger::Unplug() {
  std::lock_guard lock(mu_);
  if (!status_.attached) return;
  status_.attached = false;
  ++status_.detaches;
}

void SimulatedTrigger::Plug() {
  std::lock_guard lock(mu_);
  if (status_.attached) return;
  status_.attached = true;
  ++status_.attaches;
}

}  // namespace efase::devices
