#include "store/libpq.h"

#include <mutex>
#include <string>

#include <dlfcn.h>

#include "base/check.h"

namespace efase::store::internal {
namespace {

// The library's name as Debian's libpq5 installs it (its ABI version is in the name).
constexpr const char* kLibpq = "libpq.so.5";

template <typename F>
void Resolve(void* handle, const char* name, F* out, std::string& missing) {
  *out = reinterpret_cast<F>(dlsym(handle, name));
  if (*out == nullptr) missing += std::string(missing.empty() ? "" : ", ") + name;
}

Libpq loaded;
bool ready = false;

}  // namespace

Result<const Libpq*> LoadLibpq() {
  static std::once_flag once;
  static std::string error;
  std::call_once(once, [] {
    void* handle = dlopen(kLibpq, RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* why = dlerror();
      error = std::string("PostgreSQL's client library cannot be loaded (") +
              (why != nullptr ? why : kLibpq) + "); install it: apt-get install libpq5";
      return;
    }
    Libpq l{};
    std::string missing;
    Resolve(handle, "PQclear", &l.PQclear, missing);
    Resolve(handle, "PQcmdTuples", &l.PQcmdTuples, missing);
    Resolve(handle, "PQconnectdb", &l.PQconnectdb, missing);
    Resolve(handle, "PQconsumeInput", &l.PQconsumeInput, missing);
    Resolve(handle, "PQerrorMessage", &l.PQerrorMessage, missing);
    Resolve(handle, "PQexec", &l.PQexec, missing);
    Resolve(handle, "PQexecPrepared", &l.PQexecPrepared, missing);
    Resolve(handle, "PQfinish", &l.PQfinish, missing);
    Resolve(handle, "PQfreemem", &l.PQfreemem, missing);
    Resolve(handle, "PQftype", &l.PQftype, missing);
    Resolve(handle, "PQgetisnull", &l.PQgetisnull, missing);
    Resolve(handle, "PQgetlength", &l.PQgetlength, missing);
    Resolve(handle, "PQgetvalue", &l.PQgetvalue, missing);
    Resolve(handle, "PQnotifies", &l.PQnotifies, missing);
    Resolve(handle, "PQntuples", &l.PQntuples, missing);
    Resolve(handle, "PQprepare", &l.PQprepare, missing);
    Resolve(handle, "PQreset", &l.PQreset, missing);
    Resolve(handle, "PQresultErrorMessage", &l.PQresultErrorMessage, missing);
    Resolve(handle, "PQresultStatus", &l.PQresultStatus, missing);
    Resolve(handle, "PQsocket", &l.PQsocket, missing);
    Resolve(handle, "PQstatus", &l.PQstatus, missing);
    Resolve(handle, "PQtransactionStatus", &l.PQtransactionStatus, missing);
    if (!missing.empty()) {
      error = std::string(kLibpq) + " lacks " + missing + "; is it an old PostgreSQL client?";
      return;
    }
    loaded = l;
    ready = true;
  });
  if (!ready) return Status::Error(error);
  return &loaded;
}

const Libpq& Pq() {
  EFASE_CHECK(ready) << "libpq used before LoadLibpq";
  return loaded;
}

}  // namespace efase::store::internal
