#pragma once

// What an ingest is asked to bring in, before anything is read: the takes a session.json, a
// folder or command-line paths name, with the files beside them (speech, the stage's alignment,
// the sentence, the tags). Only names and small text files are read here; the motion files are
// read by the importer (pipeline/importer.h).

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/take.h"

namespace efase::pipeline {

// One take to import.
struct ImportItem {
  std::string motion_path;     // .c3d or .trc (by content)
  devices::TakeMetadata tags;  // id, sentence, text, emotion, actor, session; id empty: the stem
  std::string audio_path;      // .wav, optional
  std::string alignment_path;  // the stage's phone alignment (Festival labels), optional
  // A performance without words ("smile", "sigh", ...; session.json's or the tags' "nonspeech"):
  // without an alignment file its first revision is one interval "ns_<kind>" over the whole
  // take, which makes it one motion node (align/phone_set.h).
  std::string nonspeech;
};

// (A take with audio and a text but no alignment file is aligned automatically at ingest:
// ImportOptions::auto_align.)

// The takes of a session.json (`efase sim session`'s format, docs/cli.md); paths relative to its
// folder; ids, sentences, texts and emotions kept. Errors: unreadable or malformed JSON, a take
// entry without its fields, a file it names that does not exist (all named in one message).
Result<std::vector<ImportItem>> ItemsFromSession(const std::string& session_json);

// Every .c3d and .trc file in `dir` (not recursive, sorted by name), each with <stem>.wav,
// <stem>.lab and <stem>.txt (the sentence spoken, which the aligner aligns the speech to when
// there is no .lab) beside it when present; id = stem. A folder holding session.json is read as
// that session. Errors: not a folder, no motion files in it.
Result<std::vector<ImportItem>> ItemsFromFolder(const std::string& dir);

// The sentence in a text file beside a take (<stem>.txt): its lines joined by spaces, white space
// collapsed. Errors: unreadable, a zero byte (not text), longer than 64 KiB.
Result<std::string> ReadSentenceFile(const std::string& path);

// Items from command-line paths: session.json files, folders, or single motion files (which get
// `tags`; with several files, tags.id must be empty). Errors name the path.
Result<std::vector<ImportItem>> ItemsFromPaths(const std::vector<std::string>& paths,
                                               const devices::TakeMetadata& tags,
                                               const std::string& audio_path,
                                               const std::string& alignment_path);

// The tags of a <stem>.tags.json file; its "nonspeech" kind, if any, into `nonspeech`. Errors:
// unreadable, not a JSON object, a field that is not a string, an unknown emotion or field, a
// non-speech kind that is not 1 to 24 lower-case letters, digits or underscores.
Result<devices::TakeMetadata> ReadTagsFile(const std::string& path,
                                           std::string* nonspeech = nullptr);

// Whether `kind` names a non-speech performance ("smile"): "ns_" + kind is a non-speech label;
// otherwise an error that says what a kind is.
Status CheckNonSpeechKind(const std::string& kind);

// A whole file's bytes. Errors: cannot open, a read error (both name the path).
Result<std::vector<uint8_t>> ReadFileBytes(const std::string& path);

}  // namespace efase::pipeline
