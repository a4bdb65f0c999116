#include "base/clock.h"

#include <ctime>

#include <unistd.h>

namespace efase {

std::string UtcNow(const char* format) {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[64];
  if (std::strftime(text, sizeof text, format, &utc) == 0) return "";
  return text;
}

std::string HostName() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0) return "";
  return name;
}

}  // namespace efase
