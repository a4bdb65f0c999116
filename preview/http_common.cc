#include "preview/http_common.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>

#include "base/text.h"

namespace efase::preview {

using nlohmann::json;

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void SendBody(http::Response& res, std::string body, const std::string& type) {
  res.set_content(std::move(body), type);
}

void SendJson(http::Response& res, const json& body, int status) {
  res.status = status;
  // Text that is not UTF-8 (a name from an old file, echoed in a message) is sent with U+FFFD
  // in its place rather than failing the answer.
  SendBody(res, body.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
}

void SendError(http::Response& res, int status, const std::string& message) {
  SendJson(res, json{{"error", message}}, status);
}

void SendError(http::Response& res, const HttpError& error) {
  json body = {{"error", error.message}};
  if (error.extra.is_object()) body.update(error.extra);
  SendJson(res, body, error.status);
}

void SendFrames(http::Response& res, const float* xyz, size_t values, int markers, double rate) {
  const size_t frames = markers > 0 ? values / (3 * static_cast<size_t>(markers)) : 0;
  res.set_header("X-Efase-Frames", std::to_string(frames));
  res.set_header("X-Efase-Markers", std::to_string(markers));
  res.set_header("X-Efase-Rate", std::to_string(rate));
  SendBody(res,
           std::string(reinterpret_cast<const char*>(xyz), values * sizeof(float)),
           "application/octet-stream");
}

json ParseBody(const http::Request& req) {
  // The media type itself, without its parameters (charset): application/json exactly, so
  // that application/jsonp or application/json-seq do not pass for it.
  const std::string type = req.get_header_value("Content-Type");
  if (Lower(Trim(std::string_view(type).substr(0, type.find(';')))) != "application/json") {
    throw HttpError{415, "POST bodies are JSON: Content-Type: application/json"};
  }
  if (req.body.empty()) return json::object();
  try {
    json body = json::parse(req.body);
    if (!body.is_object()) throw HttpError{400, "the request body must be a JSON object"};
    return body;
  } catch (const json::parse_error& e) {
    throw HttpError{400, std::string("the request body is not JSON: ") + e.what()};
  }
}

std::string StringField(const json& body, const char* name, bool required) {
  if (!body.contains(name) || body[name].is_null()) {
    if (required) throw HttpError{400, std::string(name) + ": required"};
    return "";
  }
  if (!body[name].is_string()) throw HttpError{400, std::string(name) + ": expected a string"};
  return body[name].get<std::string>();
}

std::string TakeId(const http::Request& req) { return std::string(req.matches[1]); }

std::unique_ptr<store::Store> OpenStore(const std::string& db) {
  return OrHttp(store::Store::Open(db), 500);
}

void RequireTake(store::Store& store, const std::string& id) {
  if (!OrHttp(store.HasTake(id), 500)) throw HttpError{404, "take \"" + id + "\": no such take"};
}

}  // namespace efase::preview
