#pragma once

// Running Debian's `festival` in batch mode on a Scheme script we write: quoting for Scheme and
// for the shell, the process and its output. Shared by align/speech.h and align/pronounce.h.

#include <string>

#include "base/status.h"

namespace efase::align::internal {

// True when `text` holds nothing but white space.
bool IsBlank(const std::string& text);

// A Scheme string literal. Control characters (a line break in a typed text) become spaces:
// Festival reads them as word breaks anyway, and the script stays one request a line.
std::string SchemeString(const std::string& text);

// `text` in single quotes for /bin/sh, a quote inside as '\''.
std::string ShellQuote(const std::string& text);

// Runs `festival -b SCRIPT`; its exit status (as waitpid gives it), and its output (stdout and
// stderr) in `output`. Held to the calling thread's FestivalLimits (align/festival_limits.h).
// Errors: the process cannot be started; it was stopped by a limit (saying which).
Result<int> RunFestival(const std::string& script_path, std::string& output);

// The last line of festival's output that says what went wrong. Festival's batch mode ends a
// failed script with "closing a file left open: <script>", which says nothing; it is skipped.
std::string LastLine(const std::string& output);

// A name no other call of any process uses at the same time ("<pid>-<counter>").
std::string UniqueSuffix();

}  // namespace efase::align::internal
