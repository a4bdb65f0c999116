// libFuzzer target for the JSON the ingest reads: a session.json (as `efase sim session` writes
// it; read through a file, as efase ingest does) and the head model kept in the database's
// settings. Any bytes must give items or a one-line error; a head model that parses must keep
// its invariants and read back the same from its own JSON.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "ingest/head_motion.h"

#include "pipeline/import_items.h"

namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "session_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

const std::string& SessionPath() {
  static const std::string path = [] {
    const auto dir = std::filesystem::temp_directory_path() /
                     ("efase_session_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return (dir / "session.json").string();
  }();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  {
    std::ofstream out(SessionPath(), std::ios::binary | std::ios::trunc);
    out << text;
  }
  efase::Result<std::vector<efase::pipeline::ImportItem>> items =
      efase::pipeline::ItemsFromSession(SessionPath());
  if (items.ok()) {
    Require(!items->empty(), "a session has takes");
    for (const efase::pipeline::ImportItem& item : *items) {
      Require(!item.motion_path.empty(), "every take names its motion file");
      Require(std::filesystem::is_regular_file(item.motion_path), "the motion file exists");
    }
  } else {
    Require(!items.message().empty(), "an error has a message");
    Require(items.message().find('\n') == std::string::npos, "an error is one line");
  }
  efase::Result<efase::ingest::HeadModel> model = efase::ingest::HeadModel::FromJson(text);
  if (model.ok()) {
    Require(model->rigid.size() >= 3, "a head model has three rigid markers");
    Require(model->reference.size() == model->rigid.size(), "a reference position per marker");
    efase::Result<efase::ingest::HeadModel> back =
        efase::ingest::HeadModel::FromJson(model->ToJson());
    Require(back.ok(), "a head model reads back");
    Require(back->rigid == model->rigid && back->origin == model->origin,
            "a head model reads back the same");
  } else {
    Require(model.message().find('\n') == std::string::npos, "an error is one line");
  }
  return 0;
}
