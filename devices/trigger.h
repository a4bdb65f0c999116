#pragma once

// The stage's record trigger: a foot pedal or button box the actor or technician presses to
// start and stop recording and to mark takes. A USB HID device read with libusb (vendor and
// product ids configurable; attached and detached while running), or a simulated one for tests.
// A trigger that is unplugged is not an error: it says so in its status and its presses come
// again when it is plugged back in.

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::devices {

enum class TriggerAction { kToggle, kStart, kStop, kMark };
std::string_view TriggerActionName(TriggerAction action);  // "toggle", "start", "stop", "mark"
Result<TriggerAction> ParseTriggerAction(std::string_view name);

struct TriggerEvent {
  int button = 0;  // which button (0-based)
  TriggerAction action = TriggerAction::kToggle;
  double time_s = 0;  // when it was pressed, CLOCK_MONOTONIC seconds
};

struct TriggerStatus {
  std::string name;       // "USB 0c45:7403 (PCsensor FootSwitch)", "simulated pedal"
  bool attached = false;  // plugged in and being read
  int64_t presses = 0;
  int64_t attaches = 0;  // times it was found (plugged in)
  int64_t detaches = 0;  // times it went away
  std::string last_error;
};

class Trigger {
 public:
  virtual ~Trigger() = default;
  // The next press, waiting up to `timeout_s`; nullopt on timeout (also while unplugged).
  virtual std::optional<TriggerEvent> Next(double timeout_s) = 0;
  virtual TriggerStatus status() const = 0;
};

struct UsbTriggerOptions {
  uint16_t vendor_id = 0;
  uint16_t product_id = 0;
  // What each button does: button i is bit i of the HID input report ("bits" devices, button
  // boxes) or, when `keycodes` is given, the key keycodes[i] in a keyboard report (pedals that
  // act as keyboards: bytes 2-7 hold the keys down).
  std::vector<TriggerAction> actions = {
      TriggerAction::kToggle, TriggerAction::kMark, TriggerAction::kStop};
  std::vector<uint8_t> keycodes;

  Status Check() const;
};

// Parses "usb:VID:PID" (hexadecimal ids, "usb:0c45:7403") with an optional
// ",keys=05,06,07" and ",actions=toggle,mark,stop".
Result<UsbTriggerOptions> ParseUsbTrigger(const std::string& spec);

// Watches for the device (libusb hotplug where the platform has it, otherwise a scan every
// second), claims its HID interface when it appears (detaching the kernel's driver, given back
// when it goes) and reads its input reports. Errors: libusb cannot start, bad options.
Result<std::unique_ptr<Trigger>> OpenUsbTrigger(const UsbTriggerOptions& options);

// What USB devices are attached (for `efase devices`): ids, names where readable, and whether
// one of their interfaces is HID.
struct UsbDeviceInfo {
  uint16_t vendor_id = 0, product_id = 0;
  int bus = 0, address = 0;
  std::string manufacturer, product;  // empty when the device cannot be opened to read them
  bool hid = false;
};
Result<std::vector<UsbDeviceInfo>> ListUsbDevices();

// The test twin: presses, unplugging and plugging back in, from the test.
class SimulatedTrigger final : public Trigger {
 public:
  explicit SimulatedTrigger(std::vector<TriggerAction> actions = {TriggerAction::kToggle,
                                                                  TriggerAction::kMark,
                                                                  TriggerAction::kStop});
  std::optional<TriggerEvent> Next(double timeout_s) override;
  TriggerStatus status() const override;

  // Presses button `button` (ignored while unplugged, as a real pedal's would be lost).
  void Press(int button);
  void Unplug();
  void Plug();

 private:
  const std::vector<TriggerAction> actions_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<TriggerEvent> queue_;
  TriggerStatus status_;
};

}  // namespace efase::devices
