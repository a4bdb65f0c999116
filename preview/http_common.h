#pragma once

// What the stage server's route files share (internal to preview/): errors thrown by handlers
// as HttpError and answered as {"error": message}, JSON and binary answers, JSON request bodies,
// and the take-id routes' helpers.

#include <cstddef>
#include <memory>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "preview/http.h"

#include "store/store.h"

namespace efase::preview {

// An answer that is not 2xx: {"error": message} with `status`, and the members of `extra` (an
// object, or null for none). Handlers throw it; Wrap answers.
struct HttpError {
  int status;
  std::string message;
  nlohmann::json extra = nullptr;
};

// The answer of `error`.
void SendError(http::Response& res, const HttpError& error);

// Sets `body` as the answer with its Content-Type.
void SendBody(http::Response& res, std::string body, const std::string& type);

void SendJson(http::Response& res, const nlohmann::json& body, int status = 200);
void SendError(http::Response& res, int status, const std::string& message);
// Frames as float32 (frames × markers × 3), the counts in X-Efase-Frames, X-Efase-Markers and
// X-Efase-Rate.
void SendFrames(http::Response& res, const float* xyz, size_t values, int markers, double rate);

// The value of `r`, or an HttpError with `status` and its message.
template <typename T>
T OrHttp(Result<T> r, int status = 400) {
  if (!r.ok()) throw HttpError{status, r.message()};
  return std::move(r).value();
}

// A POST's body: JSON only (a form or text/plain post from another site is refused, 415:
// browsers must ask first before they send application/json elsewhere); an empty body is {}.
// Throws HttpError 400 for text that is not a JSON object.
nlohmann::json ParseBody(const http::Request& req);

// The string member `name` of `body`: "" when absent or null (an HttpError 400 when `required`),
// an HttpError 400 when it is not a string.
std::string StringField(const nlohmann::json& body, const char* name, bool required = false);

// `handler` as a route handler whose HttpError becomes its {"error"} answer and any other
// exception a 500.
template <typename Handler>
http::Handler Wrap(Handler handler) {
  return [handler = std::move(handler)](const http::Request& req, http::Response& res) {
    try {
      handler(req, res);
    } catch (const HttpError& e) {
      SendError(res, e);
    } catch (const std::exception& e) {
      SendError(res, 500, std::string("internal error: ") + e.what());
    }
  };
}

// `handler(context, req, res)` as a Wrap-ped route handler; `context` is copied into it.
template <typename Context, typename Handler>
http::Handler Bound(const Context& context, Handler handler) {
  return Wrap([context, handler](const http::Request& req, http::Response& res) {
    handler(context, req, res);
  });
}

// A whole file's bytes ("" when it cannot be read).
std::string ReadFileBytes(const std::string& path);

// The take-id pattern of every /api/takes/ID route, a regex group.
inline constexpr const char* kTakeIdPattern = "([A-Za-z0-9._~-]+)";

// The route /api/takes/ID followed by `rest` (a regex), the take id its first group.
inline std::string TakeRoute(const char* rest) {
  return std::string("/api/takes/") + kTakeIdPattern + rest;
}

// The take id of a route matched with kTakeIdPattern as its first group.
std::string TakeId(const http::Request& req);

// Opens the database for one request; an HttpError 500 when it cannot.
std::unique_ptr<store::Store> OpenStore(const std::string& db);

// An HttpError 404 unless the store holds take `id`.
void RequireTake(store::Store& store, const std::string& id);

}  // namespace efase::preview
