// The USB record trigger: a HID pedal or button box read with libusb.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <mutex>
#include <thread>

#include <libusb.h>

#include "devices/trigger.h"

namespace efase::devices {
namespace {

double Monotonic() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string Ids(uint16_t vendor, uint16_t product) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%04x:%04x", vendor, product);
  return buf;
}

// The first HID interface with an interrupt IN endpoint: (interface, endpoint, packet size).
struct HidEndpoint {
  int interface = -1;
  unsigned char endpoint = 0;
  int packet = 8;
};
HidEndpoint FindHidEndpoint(libusb_device* device) {
  HidEndpoint found;
  libusb_config_descriptor* config = nullptr;
  if (libusb_get_active_config_descriptor(device, &config) != 0 || !config) return found;
  for (int i = 0; i < config->bNumInterfaces && found.interface < 0; ++i) {
    const libusb_interface& itf = config->interface[i];
    for (int a = 0; a < itf.num_altsetting && found.interface < 0; ++a) {
      const libusb_interface_descriptor& d = itf.altsetting[a];
      if (d.bInterfaceClass != LIBUSB_CLASS_HID) continue;
      for (int e = 0; e < d.bNumEndpoints; ++e) {
        const libusb_endpoint_descriptor& ep = d.endpoint[e];
        if ((ep.bEndpointAddress & LIBUSB_ENDPOINT_IN) &&
            (ep.bmAttributes & 0x3) == LIBUSB_TRANSFER_TYPE_INTERRUPT) {
          found.interface = d.bInterfaceNumber;
          found.endpoint = ep.bEndpointAddress;
          found.packet = std::clamp<int>(ep.wMaxPacketSize & 0x7ff, 1, 1024);
          break;
        }
      }
    }
  }
  libusb_free_config_descriptor(config);
  return found;
}

std::string Text(libusb_device_handle* handle, uint8_t index) {
  if (!handle || index == 0) return "";
  unsigned char buf[128] = {};
  const int n = libusb_get_string_descriptor_ascii(handle, index, buf, sizeof buf);
  return n > 0 ? std::string(reinterpret_cast<char*>(buf), static_cast<size_t>(n)) : "";
}

class UsbTrigger final : public Trigger {
 public:
  explicit UsbTrigger(const UsbTriggerOptions& o) : options_(o) {
    status_.name = "USB " + Ids(o.vendor_id, o.product_id);
  }

  ~UsbTrigger() override {
    quit_ = true;
    if (thread_.joinable()) thread_.join();
    Release();
    if (context_) libusb_exit(context_);
  }

  Status Start() {
    const int r = libusb_init(&context_);
    if (r != 0) {
      context_ = nullptr;
      return Status::Error(std::string("libusb cannot start: ") + libusb_error_name(r));
    }
    thread_ = std::thread([this] { Run(); });
    return Status::Ok();
  }

  std::optional<TriggerEvent> Next(double timeout_s) override {
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return !queue_.empty(); });
    if (queue_.empty()) return std::nullopt;
    TriggerEvent e = queue_.front();
    queue_.pop_front();
    return e;
  }

  TriggerStatus status() const override {
    std::lock_guard lock(mu_);
    return status_;
  }

 private:
  // Looks for the device every half second while it is away (a scan works where libusb has no
  // hotplug events), reads its reports while it is there.
  void Run() {
    std::vector<unsigned char> report(1024), last(1024, 0);
    while (!quit_) {
      if (!handle_) {
        if (!Attach()) {
          for (int i = 0; i < 5 && !quit_; ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
          continue;
        }
        std::fill(last.begin(), last.end(), 0);
      }
      int n = 0;
      const int r =
          libusb_interrupt_transfer(handle_, hid_.endpoint, report.data(), hid_.packet, &n, 100);
      if (r == LIBUSB_ERROR_TIMEOUT) continue;
      if (r != 0) {
        Detach(r == LIBUSB_ERROR_NO_DEVICE ? ""
                                           : std::string("reading it: ") + libusb_error_name(r));
        continue;
      }
      Presses(report, last, n);
      std::copy(report.begin(), report.begin() + n, last.begin());
      std::fill(last.begin() + n, last.end(), 0);
    }
  }

  bool Attach() {
    libusb_device_handle* handle =
        libusb_open_device_with_vid_pid(context_, options_.vendor_id, options_.product_id);
    if (!handle) return false;
    libusb_device* device = libusb_get_device(handle);
    const HidEndpoint hid = FindHidEndpoint(device);
    std::string error;
    if (hid.interface < 0) {
      error = "it has no HID interface with an interrupt IN endpoint";
    } else {
      libusb_set_auto_detach_kernel_driver(handle, 1);  // given back when released
      const int r = libusb_claim_interface(handle, hid.interface);
      if (r != 0) error = std::string("cannot claim its HID interface: ") + libusb_error_name(r);
    }
    libusb_device_descriptor d{};
    libusb_get_device_descriptor(device, &d);
    const std::string product = Text(handle, d.iProduct);
    std::lock_guard lock(mu_);
    if (!error.empty()) {
      status_.last_error = error;
      libusb_close(handle);
      return false;
    }
    handle_ = handle;
    hid_ = hid;
    status_.attached = true;
    ++status_.attaches;
    status_.last_error.clear();
    status_.name = "USB " + Ids(options_.vendor_id, options_.product_id) +
                   (product.empty() ? "" : " (" + product + ")");
    return true;
  }

  void Detach(const std::string& error) {
    Release();
    std::lock_guard lock(mu_);
    status_.attached = false;
    ++status_.detaches;
    if (!error.empty()) status_.last_error = error;
  }

  void Release() {
    if (!handle_) return;
    libusb_release_interface(handle_, hid_.interface);
    libusb_close(handle_);
    handle_ = nullptr;
  }

  // Buttons pressed since the last report become events.
  void Presses(const std::vector<unsigned char>& now,
               const std::vector<unsigned char>& before,
               int n) {
    std::vector<int> pressed;
    const size_t buttons = options_.actions.size();
    if (options_.keycodes.empty()) {
      for (size_t b = 0; b < buttons && b / 8 < static_cast<size_t>(n); ++b) {
        const bool down = now[b / 8] & (1u << (b % 8)), was = before[b / 8] & (1u << (b % 8));
        if (down && !was) pressed.push_back(static_cast<int>(b));
      }
    } else {
      // A keyboard report: bytes 2-7 are the keys held down.
      const auto held = [n](const std::vector<unsigned char>& r, uint8_t key) {
        for (int i = 2; i < std::min(n, 8); ++i) {
          if (r[static_cast<size_t>(i)] == key) return true;
        }
        return false;
      };
      for (size_t b = 0; b < buttons; ++b) {
        if (held(now, options_.keycodes[b]) && !held(before, options_.keycodes[b])) {
          pressed.push_back(static_cast<int>(b));
        }
      }
    }
    if (pressed.empty()) return;
    std::lock_guard lock(mu_);
    for (int b : pressed) {
      queue_.push_back({b, options_.actions[static_cast<size_t>(b)], Monotonic()});
      ++status_.presses;
    }
    while (queue_.size() > 64) queue_.pop_front();
    cv_.notify_all();
  }

  const UsbTriggerOptions options_;
  libusb_context* context_ = nullptr;
  std::thread thread_;
  std::atomic<bool> quit_{false};
  libusb_device_handle* handle_ = nullptr;  // the thread's
  HidEndpoint hid_;

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<TriggerEvent> queue_;
  TriggerStatus status_;
};

}  // namespace

Result<std::unique_ptr<Trigger>> OpenUsbTrigger(const UsbTriggerOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  auto trigger = std::make_unique<UsbTrigger>(options);
  EFASE_RETURN_IF_ERROR(trigger->Start());
  return std::unique_ptr<Trigger>(std::move(trigger));
}

Result<std::vector<UsbDeviceInfo>> ListUsbDevices() {
  libusb_context* context = nullptr;
  if (const int r = libusb_init(&context); r != 0) {
    return Status::Error(std::string("libusb cannot start: ") + libusb_error_name(r));
  }
  libusb_device** list = nullptr;
  const ssize_t count = libusb_get_device_list(context, &list);
  std::vector<UsbDeviceInfo> devices;
  for (ssize_t i = 0; i < count; ++i) {
    libusb_device* device = list[i];
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(device, &d) != 0) continue;
    UsbDeviceInfo info;
    info.vendor_id = d.idVendor;
    info.product_id = d.idProduct;
    info.bus = libusb_get_bus_number(device);
    info.address = libusb_get_device_address(device);
    info.hid = FindHidEndpoint(device).interface >= 0;
    libusb_device_handle* handle = nullptr;
    if (libusb_open(device, &handle) == 0) {
      info.manufacturer = Text(handle, d.iManufacturer);
      info.product = Text(handle, d.iProduct);
      libusb_close(handle);
    }
    devices.push_back(std::move(info));
  }
  if (count >= 0) libusb_free_device_list(list, 1);
  libusb_exit(context);
  return devices;
}

}  // namespace efase::devices
