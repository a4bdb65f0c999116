#include "preview/alignment_edit.h"

#include <algorithm>

#include "align/audio.h"
#include "align/json_alignment.h"
#include "align/phone_set.h"
#include "preview/http_common.h"

namespace efase::preview {
namespace {

using nlohmann::json;

json TierJson(const std::vector<align::Interval>& tier, const char* label_key) {
  json out = json::array();
  for (const align::Interval& it : tier) {
    json item = {{label_key, it.label}, {"start", it.start}, {"end", it.end}};
    if (it.confidence) item["confidence"] = *it.confidence;  // the automatic aligner's
    out.push_back(std::move(item));
  }
  return out;
}

// Whether `text` has a control character (a byte below 0x20, or DEL).
bool HasControl(const std::string& text) {
  return std::any_of(text.begin(), text.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return u < 0x20 || u == 0x7f;
  });
}

[[noreturn]] void ThrowProblems(const std::vector<align::Problem>& problems) {
  throw HttpError{422,
                  "the alignment has " + std::to_string(problems.size()) +
                      " problem(s): " + problems.front().message,
                  {{"problems", ProblemsJson(problems)}}};
}

}  // namespace

json ProblemsJson(const std::vector<align::Problem>& problems) {
  json out = json::array();
  for (const align::Problem& p : problems)
    out.push_back({{"line", p.line}, {"message", p.message}});
  return out;
}

json AlignmentJson(const align::Alignment& alignment) {
  return {{"phones", TierJson(alignment.phones, "phone")},
          {"words", TierJson(alignment.words, "word")}};
}

align::Alignment StoredAlignment(const std::string& text) {
  std::vector<align::Problem> problems;
  Result<align::Alignment> alignment = align::ParseJsonAlignment(text, problems);
  if (!alignment.ok()) throw HttpError{500, "a stored alignment: " + alignment.message()};
  return std::move(alignment).value();
}

json StoredAlignmentJson(const std::string& text) { return AlignmentJson(StoredAlignment(text)); }

align::Alignment CheckedAlignment(const json& value, double duration_s) {
  if (!value.is_object()) {
    throw HttpError{400, "alignment: expected an object {\"phones\": [...], \"words\": [...]}"};
  }
  std::vector<align::Problem> problems;
  Result<align::Alignment> parsed = align::ParseJsonAlignment(value.dump(), problems);
  if (!parsed.ok()) throw HttpError{400, "alignment: " + parsed.message()};
  if (!problems.empty()) ThrowProblems(problems);
  for (align::Interval& it : parsed->phones) {
    Result<std::string> phone = align::MapPhone(it.label);
    if (phone.ok()) it.label = std::move(phone).value();
    it.frames_start.reset();  // what a client sends is a person's, not the aligner's search
  }
  // Word labels go into every file format and event as they are: one line, of a word's length.
  for (size_t i = 0; i < parsed->words.size(); ++i) {
    const std::string& w = parsed->words[i].label;
    if (HasControl(w) || w.size() > kMaxWordBytes) {
      problems.push_back({0,
                          "words[" + std::to_string(i) + "]: a word is one line of at most " +
                              std::to_string(kMaxWordBytes) + " bytes"});
    }
  }
  if (!problems.empty()) ThrowProblems(problems);
  align::ValidateOptions options;
  options.duration_s = duration_s;
  align::Alignment fixed;
  problems = align::Validate(*parsed, options, &fixed);
  if (!problems.empty()) ThrowProblems(problems);
  return fixed;
}

json RevisionJson(const std::string& take,
                  const store::AlignmentRevision& revision,
                  bool take_and_alignment) {
  json out = {{"revision", revision.revision},
              {"parent", revision.parent ? json(*revision.parent) : json(nullptr)},
              {"author", revision.author},
              {"created", revision.created},
              {"description", revision.description}};
  if (take_and_alignment) {
    out["take"] = take;
    out["alignment"] = StoredAlignmentJson(revision.alignment);
  }
  return out;
}

int64_t BaseField(const json& body) {
  if (!body.contains("base")) throw HttpError{400, "base: required (the revision edited; 0: none)"};
  const json& base = body["base"];
  if (!base.is_number_integer() || base.get<int64_t>() < 0) {
    throw HttpError{400, "base: expected an integer >= 0 (the revision edited; 0: none)"};
  }
  return base.get<int64_t>();
}

std::string LineField(const json& body, const char* name, size_t max_bytes) {
  const std::string text = StringField(body, name, true);
  if (text.empty()) throw HttpError{400, std::string(name) + ": must not be empty"};
  if (HasControl(text)) {
    throw HttpError{400, std::string(name) + ": must be one line, without control characters"};
  }
  if (text.size() > max_bytes) {
    throw HttpError{400, std::string(name) + ": at most " + std::to_string(max_bytes) + " bytes"};
  }
  return text;
}

double TakeDuration(store::Store& store, const std::string& take) {
  store::LoadParts parts;
  parts.raw = parts.clean = parts.poses = false;
  const store::TakeRecord record = OrHttp(store.LoadTake(take, parts), 500);
  for (const store::Attachment& a : record.attachments) {
    if (a.kind != store::AttachmentKind::kAudio) continue;
    Result<align::Audio> audio = align::ReadWavBytes(a.bytes);
    if (audio.ok()) return audio->seconds();
  }
  for (const store::TakeSummary& s : OrHttp(store.ListTakes(), 500)) {
    if (s.meta.id == take && s.meta.rate_hz > 0) {
      return static_cast<double>(s.frames) / s.meta.rate_hz;
    }
  }
  return -1;
}

}  // namespace efase::preview
