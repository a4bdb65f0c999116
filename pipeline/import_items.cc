#include "pipeline/import_items.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include <nlohmann/json.hpp>

#include "align/phone_set.h"
#include "base/text.h"

namespace efase::pipeline {
namespace {

namespace fs = std::filesystem;

bool IsMotionFile(const fs::path& p) {
  const std::string ext = Lower(p.extension().string());
  return ext == ".c3d" || ext == ".trc";
}

}  // namespace

Result<std::vector<uint8_t>> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  if (in.bad()) return Status::Error(path + ": read error");
  return bytes;
}

Result<std::vector<ImportItem>> ItemsFromSession(const std::string& session_json) {
  std::ifstream in(session_json);
  if (!in) return Status::Error(session_json + ": cannot open");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(session_json + ": not valid JSON (" + e.what() + ")");
  }
  const fs::path dir = fs::path(session_json).parent_path();
  std::vector<ImportItem> items;
  std::vector<std::string> missing;
  try {
    const nlohmann::json& takes = j.at("takes");
    if (!takes.is_array()) return Status::Error(session_json + ": \"takes\" is not a list");
    for (const nlohmann::json& t : takes) {
      ImportItem item;
      item.tags.id = t.at("id").get<std::string>();
      item.tags.sentence_id = t.value("sentence", "");
      item.tags.text = t.value("text", "");
      item.tags.actor = t.value("actor", "");
      item.nonspeech = t.value("nonspeech", "");
      if (!item.nonspeech.empty()) {
        EFASE_RETURN_IF_ERROR(CheckNonSpeechKind(item.nonspeech)
                                  .WithContext(session_json + ": take " + item.tags.id));
      }
      if (t.contains("emotion")) {
        Result<devices::Emotion> e = devices::ParseEmotion(t.at("emotion").get<std::string>());
        if (!e.ok()) return e.status().WithContext(session_json + ": take " + item.tags.id);
        item.tags.emotion = *e;
      }
      auto resolve = [&](const char* key, bool required, std::string& out) {
        if (!t.contains(key)) {
          if (required) missing.push_back(item.tags.id + " has no \"" + key + "\"");
          return;
        }
        const fs::path p = dir / t.at(key).get<std::string>();
        std::error_code ec;
        if (!fs::is_regular_file(p, ec)) missing.push_back(p.string());
        out = p.string();
      };
      resolve("c3d", true, item.motion_path);
      resolve("wav", false, item.audio_path);
      resolve("lab", false, item.alignment_path);
      items.push_back(std::move(item));
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(session_json + ": " + e.what());
  }
  if (!missing.empty()) {
    std::string list = missing[0];
    for (size_t i = 1; i < std::min<size_t>(missing.size(), 5); ++i) list += ", " + missing[i];
    if (missing.size() > 5) list += ", ...";
    return Status::Error(session_json + ": " + std::to_string(missing.size()) +
                         " file(s) it names are missing: " + list);
  }
  if (items.empty()) return Status::Error(session_json + ": the session has no takes");
  return items;
}

Result<std::string> ReadSentenceFile(const std::string& path_name) {
  const fs::path path(path_name);
  Result<std::vector<uint8_t>> bytes = ReadFileBytes(path.string());
  if (!bytes.ok()) return bytes.status();
  if (bytes->size() > 65536)
    return Status::Error(path.string() + ": over 64 KiB; is it the take's sentence?");
  std::string text;
  bool space = false;
  // A byte-order mark (editors on Windows write one) is not part of the first word.
  const size_t skip =
      bytes->size() >= 3 && (*bytes)[0] == 0xEF && (*bytes)[1] == 0xBB && (*bytes)[2] == 0xBF ? 3
                                                                                              : 0;
  for (uint8_t b :
       std::vector<uint8_t>(bytes->begin() + static_cast<std::ptrdiff_t>(skip), bytes->end())) {
    if (b == 0) return Status::Error(path.string() + ": not a text file (a zero byte)");
    if (std::isspace(b)) {
      space = !text.empty();
      continue;
    }
    if (space) text += ' ';
    space = false;
    text += static_cast<char>(b);
  }
  return text;
}

Result<std::vector<ImportItem>> ItemsFromFolder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::Error(dir + ": not a folder");
  if (fs::is_regular_file(fs::path(dir) / "session.json", ec)) {
    return ItemsFromSession((fs::path(dir) / "session.json").string());
  }
  std::vector<fs::path> files;
  fs::directory_iterator it(dir, ec);
  for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
    std::error_code type_ec;
    if (it->is_regular_file(type_ec) && IsMotionFile(it->path())) files.push_back(it->path());
  }
  if (ec) return Status::Error(dir + ": " + ec.message());
  std::sort(files.begin(), files.end());
  if (files.empty()) return Status::Error(dir + ": no .c3d or .trc files in the folder");
  std::vector<ImportItem> items;
  for (const fs::path& p : files) {
    ImportItem item;
    item.motion_path = p.string();
    fs::path wav = p, lab = p, txt = p;
    wav.replace_extension(".wav");
    lab.replace_extension(".lab");
    txt.replace_extension(".txt");
    if (fs::is_regular_file(wav, ec)) item.audio_path = wav.string();
    if (fs::is_regular_file(lab, ec)) item.alignment_path = lab.string();
    if (fs::is_regular_file(txt, ec)) {
      Result<std::string> text = ReadSentenceFile(txt.string());
      if (!text.ok()) return text.status();
      item.tags.text = *text;
    }
    items.push_back(std::move(item));
  }
  return items;
}

Result<std::vector<ImportItem>> ItemsFromPaths(const std::vector<std::string>& paths,
                                               const devices::TakeMetadata& tags,
                                               const std::string& audio_path,
                                               const std::string& alignment_path) {
  if (paths.empty())
    return Status::Error("nothing to ingest: give a session.json, a folder or files");
  std::vector<ImportItem> items;
  int singles = 0;
  for (const std::string& p : paths) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      Result<std::vector<ImportItem>> more = ItemsFromFolder(p);
      if (!more.ok()) return more.status();
      items.insert(items.end(), more->begin(), more->end());
    } else if (Lower(fs::path(p).extension().string()) == ".json") {
      Result<std::vector<ImportItem>> more = ItemsFromSession(p);
      if (!more.ok()) return more.status();
      items.insert(items.end(), more->begin(), more->end());
    } else {
      if (!fs::is_regular_file(p, ec)) return Status::Error(p + ": no such file");
      ImportItem item;
      item.motion_path = p;
      item.tags = tags;
      item.audio_path = audio_path;
      item.alignment_path = alignment_path;
      items.push_back(std::move(item));
      ++singles;
    }
  }
  if (singles > 1 && (!tags.id.empty() || !audio_path.empty() || !alignment_path.empty())) {
    return Status::Error("--id, --audio and --alignment name one take; " + std::to_string(singles) +
                         " files were given");
  }
  if (singles == 0 && (!audio_path.empty() || !alignment_path.empty())) {
    return Status::Error("--audio and --alignment go with a single motion file");
  }
  for (const std::string& extra : {audio_path, alignment_path}) {
    std::error_code ec;
    if (!extra.empty() && !fs::is_regular_file(extra, ec)) {
      return Status::Error(extra + ": no such file");
    }
  }
  return items;
}

Status CheckNonSpeechKind(const std::string& kind) {
  if (align::IsNonSpeechLabel(std::string(align::kNonSpeechPrefix) + kind)) return Status::Ok();
  return Status::Error("non-speech kind \"" + Printable(kind, 40) +
                       "\" is not 1 to 24 lower-case letters, digits or underscores");
}

Result<devices::TakeMetadata> ReadTagsFile(const std::string& path, std::string* nonspeech) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot read the tags");
  std::stringstream text;
  text << in.rdbuf();
  const nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Status::Error(path + ": the tags are not valid JSON");
  if (!j.is_object()) return Status::Error(path + ": the tags must be a JSON object");
  devices::TakeMetadata m;
  for (const auto& [key, value] : j.items()) {
    if (!value.is_string()) {
      return Status::Error(path + ": tag \"" + Printable(key) + "\" must be a string");
    }
    const std::string v = value.get<std::string>();
    if (key == "id") {
      m.id = v;
    } else if (key == "sentence") {
      m.sentence_id = v;
    } else if (key == "text") {
      m.text = v;
    } else if (key == "actor") {
      m.actor = v;
    } else if (key == "session") {
      m.session = v;
    } else if (key == "emotion") {
      Result<devices::Emotion> e = devices::ParseEmotion(v);
      if (!e.ok()) return Status::Error(path + ": " + Printable(e.message(), 120));
      m.emotion = *e;
    } else if (key == "nonspeech") {
      EFASE_RETURN_IF_ERROR(CheckNonSpeechKind(v).WithContext(path));
      if (nonspeech != nullptr) *nonspeech = v;
    } else {
      return Status::Error(path + ": unknown tag \"" + Printable(key) +
                           "\" (known: id, sentence, text, emotion, actor, session, nonspeech)");
    }
  }
  return m;
}

}  // namespace efase::pipeline
