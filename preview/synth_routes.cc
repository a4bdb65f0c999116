// The synthesis routes of animator_routes.h.

#include <chrono>
#include <cmath>
#include <memory>
#include <string>

#include "base/text.h"
#include "preview/animator_routes.h"
#include "preview/http_common.h"
#include "preview/map_cache.h"
#include "preview/synth_session.h"

namespace efase::preview {
namespace {

using nlohmann::json;

int64_t ResultIdOf(const http::Request& req) {
  const std::string digits = req.matches[1];
  return digits.size() <= 18 ? std::stoll(digits) : -1;
}

void Synthesize(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  const auto start = std::chrono::steady_clock::now();
  const json body = ParseBody(req);
  SynthRequest r;
  r.text = StringField(body, "text");
  r.phonemes = StringField(body, "phonemes");
  r.take = StringField(body, "take");
  r.emotions = StringField(body, "emotions");
  r.constraints = StringField(body, "constraints");
  r.weights = StringField(body, "weights");
  r.nodes.actor = StringField(body, "actor");
  if (body.contains("library")) r.nodes.library = StringField(body, "library");
  if (body.contains("pause_nodes")) {
    if (!body["pause_nodes"].is_boolean())
      throw HttpError{400, "pause_nodes: expected true or false"};
    r.pause_nodes = body["pause_nodes"].get<bool>();
  }
  r.cancelled = [&req] { return req.client_gone(); };
  if (body.contains("recording")) {
    // A recorded line, as a WAV file's bytes in base64 (the page sends 16 kHz mono).
    if (!body["recording"].is_string() ||
        !DecodeBase64(body["recording"].get_ref<const std::string&>(), &r.recording) ||
        r.recording.empty()) {
      throw HttpError{400, "recording: expected a WAV file's bytes in base64"};
    }
  }
  if (body.contains("emotion")) {
    r.emotion = StringField(body, "emotion");
  } else if (!r.take.empty()) {
    r.emotion = "";  // the take's own
  }
  if (body.contains("from")) {
    if (!body["from"].is_number_integer() || body["from"].get<int64_t>() < 1) {
      throw HttpError{400, "from: expected the id of a result"};
    }
    r.from = body["from"].get<int64_t>();
  }
  int status = 400;
  std::shared_ptr<const SynthResult> kept;
  Result<json> report = c.synthesis->Synthesize(r, status, &kept);
  if (!report.ok()) throw HttpError{status, report.message()};
  if (req.get_param_value("frames") != "1") {
    SendJson(res, report.value());
    return;
  }
  // The report and the frames in one answer (one round trip less for a page that shows them at
  // once): the report's length (uint32, little-endian), the report (JSON, padded with spaces to
  // a multiple of 4 bytes), then the frames as /frames sends them.
  const devices::Take& take = kept->synthesis.take;
  std::string text = report.value().dump(-1, ' ', false, json::error_handler_t::replace);
  text.append((4 - text.size() % 4) % 4, ' ');
  std::string answer(4, '\0');
  const uint32_t length = static_cast<uint32_t>(text.size());
  for (int k = 0; k < 4; ++k) answer[k] = static_cast<char>((length >> (8 * k)) & 0xff);
  answer += text;
  answer.append(reinterpret_cast<const char*>(take.xyz.data()), take.xyz.size() * sizeof(float));
  res.set_header("X-Efase-Frames", std::to_string(take.frames()));
  res.set_header("X-Efase-Markers", std::to_string(take.markers()));
  res.set_header("X-Efase-Rate", std::to_string(kept->synthesis.rate_hz));
  // The whole request's time in the server (a page tells it from its own time on the network).
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  res.set_header("Server-Timing", "synth;dur=" + std::to_string(ms));
  SendBody(res, std::move(answer), "application/octet-stream");
}

std::shared_ptr<const SynthResult> RequireResult(const AnimatorContext& c, int64_t id) {
  std::shared_ptr<const SynthResult> r = c.synthesis->Find(id);
  if (!r) {
    throw HttpError{
        404, "synthesis " + std::to_string(id) + ": no such result (the latest 16 are kept)"};
  }
  return r;
}

void Frames(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  std::shared_ptr<const SynthResult> r = RequireResult(c, ResultIdOf(req));
  const devices::Take& take = r->synthesis.take;
  SendFrames(res, take.xyz.data(), take.xyz.size(), take.markers(), r->synthesis.rate_hz);
}

void Audio(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  const int64_t id = ResultIdOf(req);
  std::shared_ptr<const SpeechFile> speech = c.synthesis->FindSpeech(id);
  const std::string name = "synthesis " + std::to_string(id);
  if (!speech) {
    RequireResult(c, id);
    throw HttpError{404, name + " has no audio"};
  }
  std::string wav = ReadFileBytes(speech->path);
  if (wav.empty()) throw HttpError{404, name + ": its audio is no longer kept"};
  SendBody(res, std::move(wav), "audio/wav");
}

void Export(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  const int64_t id = ResultIdOf(req);
  const std::string format = req.has_param("format") ? req.get_param_value("format") : "c3d";
  int status = 400;
  Result<std::string> bytes = c.synthesis->Export(id, format, status);
  if (!bytes.ok()) throw HttpError{status, bytes.message()};
  res.set_header("Content-Disposition",
                 "attachment; filename=\"synthesis_" + std::to_string(id) + "." + format + "\"");
  SendBody(res,
           std::move(bytes).value(),
           format == "c3d" ? "application/octet-stream" : "text/plain; charset=utf-8");
}

void Recommend(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  const int64_t id = ResultIdOf(req);
  const json body = ParseBody(req);
  if (!body.contains("index") || !body["index"].is_number_integer()) {
    throw HttpError{400, "index: expected the input phone's index (from 0, pauses counted)"};
  }
  const int64_t index = body["index"].get<int64_t>();
  double relative_time = 0.5;
  if (body.contains("relative_time")) {
    if (!body["relative_time"].is_number() || !(body["relative_time"].get<double>() >= 0) ||
        body["relative_time"].get<double>() > 1) {
      throw HttpError{400, "relative_time: expected a number from 0 to 1"};
    }
    relative_time = body["relative_time"].get<double>();
  }
  if (index < 0 || index > 1000000) throw HttpError{400, "index: out of range"};
  int status = 400;
  Result<Recommended> recommended =
      c.synthesis->Recommend(id, static_cast<int>(index), relative_time, status);
  if (!recommended.ok()) throw HttpError{status, recommended.message()};
  const synth::Recommendations* r = &recommended->recommendations;
  // Where each candidate's time-correct frame lies on its phone's map (a substitute of another
  // phone lies on that phone's map).
  std::map<std::string, std::shared_ptr<MapEntry>> maps;
  // The actor's own map, or the stored one where the actor's cannot be made (too few frames).
  std::string map_actor = recommended->map_actor;
  if (!map_actor.empty()) {
    Result<std::shared_ptr<MapEntry>> own = MapFor(c, r->phone, map_actor);
    if (own.ok()) {
      maps.emplace(r->phone, own.value());
    } else {
      map_actor.clear();
    }
  }
  auto map_of = [&](const std::string& phone) -> MapEntry* {
    auto it = maps.find(phone);
    if (it == maps.end()) {
      Result<std::shared_ptr<MapEntry>> m = MapFor(c, phone, map_actor);
      it = maps.emplace(phone, m.ok() ? m.value() : nullptr).first;
    }
    return it->second.get();
  };
  json nodes = json::array();
  for (size_t k = 0; k < r->nodes.size(); ++k) {
    const synth::Recommendation& n = r->nodes[k];
    const std::string& phone = recommended->phones[k];
    json j = {{"node", n.node},
              {"phone", phone},
              {"cost", n.cost},
              {"context_correct", n.context_correct},
              {"time_correct_frame", n.time_correct_frame},
              {"emotion", n.emotion},
              {"chosen", n.chosen},
              {"x", nullptr},
              {"y", nullptr}};
    if (MapEntry* m = map_of(phone)) {
      if (auto at = m->Where(n.node, n.time_correct_frame)) {
        j["x"] = (*at)[0];
        j["y"] = (*at)[1];
      }
    }
    nodes.push_back(std::move(j));
  }
  MapEntry* own = map_of(r->phone);
  SendJson(res,
           {{"index", r->index},
            {"phone", r->phone},
            {"relative_time", r->relative_time},
            {"best_cost", r->best_cost},
            {"map_version", own ? json(own->version()) : json(nullptr)},
            {"map_actor", map_actor.empty() ? json(nullptr) : json(map_actor)},
            {"nodes", std::move(nodes)}});
}

// GET /api/synth/library?actor=A&library=own|combined|others: the actors and what the choice's
// library holds, its non-speech nodes listed.
void Library(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  LibraryChoice choice;
  choice.actor = req.get_param_value("actor");
  if (req.has_param("library")) choice.library = req.get_param_value("library");
  int status = 400;
  Result<json> library = c.synthesis->Library(choice, status);
  if (!library.ok()) throw HttpError{status, library.message()};
  SendJson(res, library.value());
}

}  // namespace

void AddSynthRoutes(http::Router& http, const AnimatorContext& context) {
  auto on = [&context](auto handler) { return Bound(context, handler); };
  http.Post("/api/synth", on(Synthesize));
  http.Get("/api/synth/library", on(Library));
  http.Get(R"(/api/synth/(\d+)/frames)", on(Frames));
  http.Get(R"(/api/synth/(\d+)/audio)", on(Audio));
  http.Get(R"(/api/synth/(\d+)/export)", on(Export));
  http.Post(R"(/api/synth/(\d+)/recommend)", on(Recommend));
}

}  // namespace efase::preview
