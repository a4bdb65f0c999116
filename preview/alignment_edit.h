#pragma once

// The alignment editor's requests and answers as JSON (internal to preview/): alignments sent by
// the browser, checked as a save checks them; stored revisions; the fields a save carries.
// Bad input is thrown as HttpError (http_common.h).

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "align/alignment.h"

#include "store/store.h"

namespace efase::preview {

// [{"line", "message"}, ...].
nlohmann::json ProblemsJson(const std::vector<align::Problem>& problems);

// {"phones": [{phone, start, end}], "words": [{word, start, end}]}, both always there.
nlohmann::json AlignmentJson(const align::Alignment& alignment);

// A stored revision's alignment text (align/json_alignment.h), parsed; as AlignmentJson gives it.
// HttpError 500 when the stored text is not an alignment.
align::Alignment StoredAlignment(const std::string& text);
nlohmann::json StoredAlignmentJson(const std::string& text);

// `value` ({"phones", "words"} as AlignmentJson writes it) as a checked alignment: phone labels
// mapped onto Festival's set (align::MapPhone; an unknown one stays for Validate to name), then
// align::Validate against the take's `duration_s` (< 0: unknown); returns the alignment with its
// gaps filled by silence. HttpError 400 when `value` is not an alignment object; 422 with
// {"problems"} when it has problems.
align::Alignment CheckedAlignment(const nlohmann::json& value, double duration_s);

// {"revision", "parent" (a number or null), "author", "created", "description"}; with
// `take_and_alignment` also "take" and "alignment" (StoredAlignmentJson).
nlohmann::json RevisionJson(const std::string& take,
                            const store::AlignmentRevision& revision,
                            bool take_and_alignment);

// A save's "base": an integer >= 0, required; HttpError 400 otherwise.
int64_t BaseField(const nlohmann::json& body);

// A required one-line string field of a save ("author", "description"), under the store's rule:
// not empty, no line break. HttpError 400 otherwise.
std::string LineField(const nlohmann::json& body, const char* name, size_t max_bytes);

// Longest author, note and word label a request may carry, bytes.
inline constexpr size_t kMaxAuthorBytes = 200;
inline constexpr size_t kMaxNoteBytes = 2000;
inline constexpr size_t kMaxWordBytes = 200;

// The take's duration, seconds: its audio's when it has audio that decodes, else frames / rate;
// -1 when neither is known.
double TakeDuration(store::Store& store, const std::string& take);

}  // namespace efase::preview
