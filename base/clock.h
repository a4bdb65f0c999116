#pragma once

// The wall clock and the machine, as text for records and names; the process's peak memory.

#include <string>

namespace efase {

// The current UTC time in strftime `format`, to the second; by default ISO 8601
// ("2026-12-18T06:00:00Z").
std::string UtcNow(const char* format = "%Y-%m-%dT%H:%M:%SZ");

// This machine's host name; empty when it cannot be read.
std::string HostName();

// The most memory this process has held resident so far, in MB (getrusage's ru_maxrss).
double PeakResidentMegabytes();

}  // namespace efase
