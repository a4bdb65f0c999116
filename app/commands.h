#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "align/formats.h"
#include "base/status.h"

#include "store/store.h"

namespace efase::app {

// Thrown by a command for bad input or usage: main prints "efase: <message>" and exits 2.
struct UsageError {
  std::string message;
};

// Bad input becomes a UsageError (exit 2) with the Status's one line.
template <typename T>
T OrFail(Result<T> result) {
  if (!result.ok()) throw UsageError{result.message()};
  return std::move(result).value();
}
inline void OrFail(const Status& status) {
  if (!status.ok()) throw UsageError{status.message()};
}

// Warns on stderr ("efase: COMMAND: warning: ...") when the plots it writes will have no text,
// the plot font being missing (base/plot.h); the plots are written all the same.
void WarnIfPlotsHaveNoText(const std::string& command);

// The store at `--db` PATH, which must exist (a file) or be a server's URL; opening errors as
// UsageError.
std::unique_ptr<store::Store> OpenExistingStore(const std::string& path);

// One subcommand: its name, a one-line summary for `efase help`, the usage lines, and how to
// register its flags. `setup` adds options to `command` and returns the action to run.
struct CommandSpec {
  std::string name;
  std::string summary;
  std::string usage;
  std::function<std::function<int()>(CLI::App& command)> setup;
};

// A subcommand added to its group's command, and what runs it when it was given.
struct SubcommandAction {
  CLI::App* command = nullptr;
  std::function<int()> run;
};

// What a command with subcommands runs: the one that was given (the command requires one;
// app/main.cc).
std::function<int()> RunGiven(std::vector<SubcommandAction> actions);

// The alignment format to write `out` in: `format` when given, else by the file's extension
// (.TextGrid, .lab, .json); a UsageError when neither says (app/align_commands.cc).
align::AlignFormat FormatFor(const std::string& out, const std::string& format);

// `efase align auto` (app/align_auto.cc), a subcommand of `efase align`.
SubcommandAction AddAlignAuto(CLI::App& align);

// The commands of each group, one file per group.
std::vector<CommandSpec> FileCommands();   // inspect, convert
CommandSpec SimCommand();                  // sim session, sim stream
CommandSpec AlignCommand();                // align check, align convert
std::vector<CommandSpec> StoreCommands();  // ingest, record, recordings, takes, export, pose
CommandSpec DbCommand();                   // db rebuild, stats, export, image, pick, nodes, ...
CommandSpec SynthCommand();                // synth
CommandSpec EvalCommand();                 // eval
CommandSpec ServeCommand();                // serve
CommandSpec DevicesCommand();              // devices
CommandSpec StreamCommand();               // stream decode
CommandSpec FaceCommand();                 // face add, list, remove, export

}  // namespace efase::app
