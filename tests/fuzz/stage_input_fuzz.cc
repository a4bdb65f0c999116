// libFuzzer target for what the stage devices read from people: a record trigger's spec
// (--trigger usb:VID:PID,...) and a watched take's <stem>.tags.json (read through a file, as the
// watch folder does). The first byte picks which ('U' the spec, anything else the tags). Any
// bytes must give a result or a one-line error; a spec that parses must pass its own check.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "devices/trigger.h"

#include "pipeline/import_items.h"

namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "stage_input_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

const std::string& TagsPath() {
  static const std::string path = [] {
    const auto dir =
        std::filesystem::temp_directory_path() / ("efase_stage_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return (dir / "take.tags.json").string();
  }();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (data[0] == 'U') {
    const efase::Result<efase::devices::UsbTriggerOptions> o =
        efase::devices::ParseUsbTrigger(text);
    if (o.ok()) {
      Require(o->Check().ok(), "a parsed trigger spec passes its check");
      Require(o->keycodes.empty() || o->keycodes.size() == o->actions.size(),
              "one keycode per action");
    } else {
      Require(o.message().find('\n') == std::string::npos, "one-line error");
    }
    return 0;
  }
  {
    std::ofstream out(TagsPath(), std::ios::binary | std::ios::trunc);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
  }
  const efase::Result<efase::devices::TakeMetadata> tags =
      efase::pipeline::ReadTagsFile(TagsPath());
  if (!tags.ok()) {
    Require(!tags.message().empty(), "an error says what is wrong");
    Require(tags.message().find('\n') == std::string::npos, "one-line error");
  }
  return 0;
}
