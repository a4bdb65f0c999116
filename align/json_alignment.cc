#include "align/json_alignment.h"

#include <cmath>

#include <nlohmann/json.hpp>

namespace efase::align {
namespace {

using nlohmann::json;

std::vector<Interval> ParseTier(const json& array,
                                const char* tier,
                                const char* label_key,
                                std::vector<Problem>& problems) {
  std::vector<Interval> intervals;
  for (size_t i = 0; i < array.size(); ++i) {
    const json& item = array[i];
    const std::string where = std::string(tier) + "[" + std::to_string(i) + "]";
    if (!item.is_object()) {
      problems.push_back({0, where + ": expected an object, found " + item.type_name()});
      continue;
    }
    const auto label = item.find(label_key);
    const auto start = item.find("start");
    const auto end = item.find("end");
    if (label == item.end() || !label->is_string()) {
      problems.push_back({0, where + ": expected a string \"" + label_key + "\""});
      continue;
    }
    if (start == item.end() || !start->is_number() || end == item.end() || !end->is_number()) {
      problems.push_back({0, where + ": expected numbers \"start\" and \"end\" (seconds)"});
      continue;
    }
    Interval interval{label->get<std::string>(), start->get<double>(), end->get<double>(), 0, {}};
    if (const auto c = item.find("confidence"); c != item.end() && !c->is_null()) {
      if (!c->is_number() || !(c->get<double>() >= 0 && c->get<double>() <= 1)) {
        problems.push_back({0, where + ": \"confidence\" must be a number in 0..1"});
        continue;
      }
      interval.confidence = c->get<double>();
    }
    if (const auto f = item.find("frames_start"); f != item.end() && !f->is_null()) {
      if (!f->is_number() || !std::isfinite(f->get<double>())) {
        problems.push_back({0, where + ": \"frames_start\" must be a number (seconds)"});
        continue;
      }
      interval.frames_start = f->get<double>();
    }
    intervals.push_back(std::move(interval));
  }
  return intervals;
}

json WriteTier(const std::vector<Interval>& intervals, const char* label_key) {
  json array = json::array();
  for (const Interval& it : intervals) {
    json item = {{label_key, it.label}, {"start", it.start}, {"end", it.end}};
    if (it.confidence) item["confidence"] = *it.confidence;
    if (it.frames_start) item["frames_start"] = *it.frames_start;
    array.push_back(std::move(item));
  }
  return array;
}

}  // namespace

Result<Alignment> ParseJsonAlignment(std::string_view text, std::vector<Problem>& problems) {
  const json document = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (document.is_discarded()) return Status::Error("not valid JSON");
  if (!document.is_object()) {
    return Status::Error(std::string("expected a JSON object, found ") + document.type_name());
  }
  const auto phones = document.find("phones");
  if (phones == document.end() || !phones->is_array()) {
    return Status::Error("expected a \"phones\" array of {phone, start, end}");
  }
  Alignment alignment;
  alignment.phones = ParseTier(*phones, "phones", "phone", problems);
  const auto words = document.find("words");
  if (words != document.end()) {
    if (words->is_array()) {
      alignment.words = ParseTier(*words, "words", "word", problems);
    } else if (!words->is_null()) {
      problems.push_back({0, "\"words\" must be an array of {word, start, end}"});
    }
  }
  return alignment;
}

std::string WriteJsonAlignment(const Alignment& alignment) {
  json document = json::object();
  document["phones"] = WriteTier(alignment.phones, "phone");
  if (!alignment.words.empty()) document["words"] = WriteTier(alignment.words, "word");
  return document.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

}  // namespace efase::align
