#include "preview/editor_routes.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "align/audio.h"
#include "align/formats.h"
#include "align/json_alignment.h"
#include "align/phone_set.h"
#include "base/text.h"
#include "preview/alignment_edit.h"
#include "preview/audio_views.h"
#include "preview/http_common.h"
#include "preview/rebuild_job.h"

#include "pipeline/auto_alignments.h"

namespace efase::preview {
namespace {

using nlohmann::json;

// The editor's state: the context and the audio views of the takes opened last (4 takes'
// waveform and spectrogram; a 60 s take's pair is about 6 MB).
struct Editor {
  EditorContext context;
  AudioViewCache views{8, size_t{96} << 20};
};

std::string Quoted(const std::string& id) { return "take \"" + id + "\""; }

// The revision number of a route's second group; -1 when it has too many digits to be one.
int64_t RevisionOf(const http::Request& req) {
  const std::string digits = req.matches[2];
  return digits.size() <= 18 ? std::stoll(digits) : -1;
}

std::optional<store::AlignmentRevision> Latest(store::Store& store, const std::string& id) {
  return OrHttp(store.LoadAlignment(id), 500);
}

// Revision `n` of the take; HttpError 404 when there is none such.
store::AlignmentRevision RequireRevision(store::Store& store, const std::string& id, int64_t n) {
  const std::optional<store::AlignmentRevision> latest = Latest(store, id);
  if (n < 1 || !latest || n > latest->revision) {
    const std::string number = n < 0 ? "of that number" : std::to_string(n);
    const std::string has =
        latest ? "its latest is " + std::to_string(latest->revision) : "it has none";
    throw HttpError{404, Quoted(id) + " has no alignment revision " + number + " (" + has + ")"};
  }
  return *OrHttp(store.LoadAlignment(id, n), 500);
}

// The bytes of the take's audio attachment; HttpError 404 when it has none.
std::vector<uint8_t> AudioBytes(store::Store& store, const std::string& id) {
  store::LoadParts parts;
  parts.raw = parts.clean = parts.poses = false;
  store::TakeRecord take = OrHttp(store.LoadTake(id, parts), 500);
  for (store::Attachment& a : take.attachments) {
    if (a.kind == store::AttachmentKind::kAudio) return std::move(a.bytes);
  }
  throw HttpError{404, Quoted(id) + " has no audio"};
}

// The take's audio (decoded only when its view is not cached).
align::Audio DecodeAudio(const std::vector<uint8_t>& bytes, const std::string& id) {
  Result<align::Audio> audio = align::ReadWavBytes(bytes);
  if (!audio.ok()) throw HttpError{500, Quoted(id) + ": its audio: " + audio.message()};
  return std::move(audio).value();
}

// What identifies the take's audio without reading it (a take's attachments are written with
// it and never replaced: only a take deleted and stored again under its id has other audio, and
// a new creation time). HttpError 404 when there is no such take or it has no audio.
std::string AudioKey(store::Store& store, const std::string& id) {
  for (const store::TakeSummary& s : OrHttp(store.ListTakes(), 500)) {
    if (s.meta.id != id) continue;
    if (std::find(s.attachments.begin(), s.attachments.end(), store::AttachmentKind::kAudio) ==
        s.attachments.end()) {
      throw HttpError{404, Quoted(id) + " has no audio"};
    }
    return id + " " + s.created + " " + s.content_hash + " " + std::to_string(s.clean_revision);
  }
  throw HttpError{404, Quoted(id) + ": no such take"};
}

// Sends the cached body itself, without a copy.
void SendView(http::Response& res, std::shared_ptr<const AudioView> view, bool hit) {
  for (const auto& [name, value] : view->headers) res.set_header(name, value);
  res.set_header("X-Efase-Cache", hit ? "hit" : "miss");
  res.set_header("Cache-Control", "no-cache");
  const size_t size = view->body.size();
  const char* data = view->body.data();
  res.set_shared_content(
      std::shared_ptr<const char>(std::move(view), data), size, "application/octet-stream");
}

// Serves the take's view `kind` (its parameters included) from the cache, made by `make` from the
// take's audio when it is not there.
void ServeView(Editor& editor,
               const http::Request& req,
               http::Response& res,
               const std::string& kind,
               const std::function<AudioView(const align::Audio&)>& make) {
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  bool hit = false;
  auto view = editor.views.Get(
      kind + " " + AudioKey(*store, id),
      [&] { return make(DecodeAudio(AudioBytes(*store, id), id)); },
      &hit);
  SendView(res, std::move(view), hit);
}

// A number from the query, or `fallback` when absent; HttpError 400 when it is not a number.
double NumberParam(const http::Request& req, const char* name, double fallback) {
  if (!req.has_param(name)) return fallback;
  const std::string text = req.get_param_value(name);
  const std::optional<double> value = ParseDouble(text);
  if (!value || !std::isfinite(*value)) {
    throw HttpError{400, std::string(name) + " " + Printable(text) + ": expected a number"};
  }
  return *value;
}

void Waveform(Editor& editor, const http::Request& req, http::Response& res) {
  ServeView(editor, req, res, "waveform", [](const align::Audio& audio) {
    return WaveformView(audio.Mono(), audio.rate_hz);
  });
}

void Spectrogram(Editor& editor, const http::Request& req, http::Response& res) {
  SpectrogramViewOptions options;
  options.max_hz = NumberParam(req, "max_hz", options.max_hz);
  options.range_db = NumberParam(req, "range_db", options.range_db);
  options.hop_ms = NumberParam(req, "hop_ms", options.hop_ms);
  if (const Status check = options.Check(); !check.ok()) throw HttpError{400, check.message()};
  // To 10 Hz and 1 dB, so that near-equal requests share one cached analysis.
  options.max_hz = std::max(10.0, std::round(options.max_hz / 10) * 10);
  options.range_db = std::round(options.range_db);
  options.hop_ms = std::round(options.hop_ms);
  char kind[80];
  std::snprintf(kind,
                sizeof kind,
                "spectrogram %.9g %.9g %.9g",
                options.max_hz,
                options.range_db,
                options.hop_ms);
  ServeView(editor, req, res, kind, [&](const align::Audio& audio) {
    return OrHttp(SpectrogramView(audio.Mono(), audio.rate_hz, options), 500);
  });
}

// After a refused save: 409 with the latest revision when `base` is not the latest (another
// save came first, checked by the store in the save's own transaction), else the store's error.
[[noreturn]] void Refused(store::Store& store,
                          const std::string& id,
                          int64_t base,
                          const Status& status) {
  const std::optional<store::AlignmentRevision> latest = Latest(store, id);
  if ((latest ? latest->revision : 0) != base) {
    throw HttpError{409,
                    status.message(),
                    {{"latest", latest ? RevisionJson(id, *latest, true) : json(nullptr)}}};
  }
  throw HttpError{500, status.message()};
}

// The rebuild that will see a save just made: one queued and not started, or a new one.
int64_t RebuildAfterSave(const EditorContext& context, const std::string& id) {
  return SubmitRebuild(
      *context.jobs, context.db, false, "incremental (alignment of " + id + ")", true);
}

// Answers a save or a restore: 201 with the new revision, its event and its rebuild job.
void AnswerSaved(const EditorContext& context,
                 store::Store& store,
                 const std::string& id,
                 int64_t base,
                 const Result<int64_t>& saved,
                 http::Response& res) {
  if (!saved.ok()) Refused(store, id, base, saved.status());
  const store::AlignmentRevision r = *OrHttp(store.LoadAlignment(id, *saved), 500);
  context.hub->Publish("alignment",
                       json{{"take", id},
                            {"revision", r.revision},
                            {"author", r.author},
                            {"description", r.description}}
                           .dump());
  const int64_t job = RebuildAfterSave(context, id);
  SendJson(res,
           {{"take", id},
            {"revision", r.revision},
            {"parent", r.parent ? json(*r.parent) : json(nullptr)},
            {"job", job},
            {"alignment", StoredAlignmentJson(r.alignment)}},
           201);
}

void Save(Editor& editor, const http::Request& req, http::Response& res) {
  const json body = ParseBody(req);
  const int64_t base = BaseField(body);
  const std::string author = LineField(body, "author", kMaxAuthorBytes);
  const std::string description = LineField(body, "description", kMaxNoteBytes);
  if (!body.contains("alignment")) throw HttpError{400, "alignment: required"};
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  RequireTake(*store, id);
  const align::Alignment alignment = CheckedAlignment(body["alignment"], TakeDuration(*store, id));
  const Result<int64_t> saved =
      store->SaveAlignment(id, base, author, description, align::WriteJsonAlignment(alignment));
  AnswerSaved(editor.context, *store, id, base, saved, res);
}

void Restore(Editor& editor, const http::Request& req, http::Response& res) {
  const json body = ParseBody(req);
  const int64_t base = BaseField(body);
  const std::string author = LineField(body, "author", kMaxAuthorBytes);
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  RequireTake(*store, id);
  const int64_t revision = RequireRevision(*store, id, RevisionOf(req)).revision;
  const Result<int64_t> saved = store->RestoreAlignment(id, revision, base, author);
  AnswerSaved(editor.context, *store, id, base, saved, res);
}

void History(Editor& editor, const http::Request& req, http::Response& res) {
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  RequireTake(*store, id);
  json revisions = json::array();
  int64_t latest = 0;
  for (const store::AlignmentRevision& r : OrHttp(store->AlignmentHistory(id), 500)) {
    revisions.push_back(RevisionJson(id, r, false));
    latest = r.revision;
  }
  SendJson(res, {{"take", id}, {"latest", latest}, {"revisions", revisions}});
}

void Revision(Editor& editor, const http::Request& req, http::Response& res) {
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  RequireTake(*store, id);
  SendJson(res, RevisionJson(id, RequireRevision(*store, id, RevisionOf(req)), true));
}

void LatestRevision(Editor& editor, const http::Request& req, http::Response& res) {
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  RequireTake(*store, id);
  const std::optional<store::AlignmentRevision> latest = Latest(*store, id);
  if (!latest) throw HttpError{404, Quoted(id) + " has no alignment"};
  SendJson(res, RevisionJson(id, *latest, true));
}

const char* Extension(align::AlignFormat format) {
  switch (format) {
    case align::AlignFormat::kTextGrid:
      return ".TextGrid";
    case align::AlignFormat::kJson:
      return ".json";
    case align::AlignFormat::kFestival:
    case align::AlignFormat::kHtk:
      break;
  }
  return ".lab";
}

void SendAlignmentFile(http::Response& res,
                       const align::Alignment& alignment,
                       align::AlignFormat format) {
  SendBody(res, align::WriteAlignment(alignment, format), "text/plain; charset=utf-8");
}

void Export(Editor& editor, const http::Request& req, http::Response& res) {
  const std::string name = req.has_param("format") ? req.get_param_value("format") : "textgrid";
  const align::AlignFormat format = OrHttp(align::ParseAlignFormat(name));
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  RequireTake(*store, id);
  const store::AlignmentRevision r = RequireRevision(*store, id, RevisionOf(req));
  res.set_header("Content-Disposition",
                 "attachment; filename=\"" + id + "_r" + std::to_string(r.revision) +
                     Extension(format) + "\"");
  SendAlignmentFile(res, StoredAlignment(r.alignment), format);
}

void Parse(const http::Request& req, http::Response& res) {
  const json body = ParseBody(req);
  const std::string text = StringField(body, "text", true);
  align::ReadOptions options;
  options.tier = StringField(body, "tier");
  const align::ReadResult read =
      OrHttp(align::ReadAlignment(text, StringField(body, "name"), options));
  SendJson(res,
           {{"format", std::string(align::AlignFormatName(read.format))},
            {"alignment", AlignmentJson(read.alignment)},
            {"problems", ProblemsJson(read.problems)}});
}

void Write(const http::Request& req, http::Response& res) {
  const json body = ParseBody(req);
  const std::string name = body.contains("format") ? StringField(body, "format") : "textgrid";
  const align::AlignFormat format = OrHttp(align::ParseAlignFormat(name));
  if (!body.contains("alignment")) throw HttpError{400, "alignment: required"};
  SendAlignmentFile(res, CheckedAlignment(body["alignment"], -1), format);
}

// The linguists' review list: takes by their least confident phone.
void Review(Editor& editor, const http::Request&, http::Response& res) {
  auto store = OpenStore(editor.context.db);
  json takes = json::array();
  for (const pipeline::ReviewEntry& e : OrHttp(pipeline::ReviewOrder(*store), 500)) {
    takes.push_back({{"take", e.take},
                     {"revision", e.revision},
                     {"author", e.author},
                     {"phone", e.phone},
                     {"start", e.start_s},
                     {"confidence", e.confidence},
                     {"mean_confidence", e.mean_confidence},
                     {"phones", e.phones}});
  }
  SendJson(res, {{"takes", takes}});
}

// "Align again": the automatic aligner on the take's speech and text, saved on top of `base`.
void AlignAgain(Editor& editor, const http::Request& req, http::Response& res) {
  const json body = ParseBody(req);
  const int64_t base = BaseField(body);
  const std::string id = TakeId(req);
  auto store = OpenStore(editor.context.db);
  RequireTake(*store, id);
  const std::optional<store::AlignmentRevision> latest = Latest(*store, id);
  if ((latest ? latest->revision : 0) != base) {
    Refused(*store,
            id,
            base,
            Status::Error(Quoted(id) + ": another revision was saved since " +
                          std::to_string(base) + "; reload it first"));
  }
  pipeline::AutoAlignTakesOptions options;
  options.force = true;  // a person asked: on top of whoever saved last
  const pipeline::AutoAlignReport report =
      OrHttp(pipeline::AutoAlignTakes(*store, {id}, options), 500);
  const pipeline::AutoAlignOutcome& o = report.takes.front();
  switch (o.what) {
    case pipeline::AutoAlignOutcome::What::kAligned:
      AnswerSaved(editor.context, *store, id, base, o.revision, res);
      return;
    case pipeline::AutoAlignOutcome::What::kLeft:
      SendJson(res,
               {{"take", id}, {"revision", base}, {"unchanged", true}, {"message", o.message}});
      return;
    case pipeline::AutoAlignOutcome::What::kFailed:
      break;
  }
  throw HttpError{422, Quoted(id) + ": " + o.message};
}

void Phones(const http::Request&, http::Response& res) {
  SendJson(res, {{"phones", align::FestivalPhones()}, {"silence", "pau"}});
}

}  // namespace

void AddEditorRoutes(http::Router& http, EditorContext context) {
  auto editor = std::make_shared<Editor>();
  editor->context = std::move(context);
  // A handler of the editor: the shared state, then the request.
  auto on = [editor](void (*handler)(Editor&, const http::Request&, http::Response&)) {
    return Wrap([editor, handler](const http::Request& req, http::Response& res) {
      handler(*editor, req, res);
    });
  };
  http.Get("/api/phones", Wrap(Phones));
  http.Get(TakeRoute("/waveform"), on(Waveform));
  http.Get(TakeRoute("/spectrogram"), on(Spectrogram));
  http.Get(TakeRoute("/alignment"), on(LatestRevision));
  http.Post(TakeRoute("/alignment"), on(Save));
  http.Get(TakeRoute("/alignments"), on(History));
  http.Get(TakeRoute("/alignments/(\\d+)"), on(Revision));
  http.Get(TakeRoute("/alignments/(\\d+)/export"), on(Export));
  http.Post(TakeRoute("/alignments/(\\d+)/restore"), on(Restore));
  http.Post(TakeRoute("/align"), on(AlignAgain));
  http.Get("/api/review", on(Review));
  http.Post("/api/align/parse", Wrap(Parse));
  http.Post("/api/align/write", Wrap(Write));
}

}  // namespace efase::preview
