#pragma once

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace efase::app {

// Thrown by a command for bad input or usage: main prints "efase: <message>" and exits 2.
struct UsageError {
  std::string message;
};

// One subcommand: its name, a one-line summary for `efase help`, the usage lines, and how to
// register its flags. `setup` adds options to `command` and returns the action to run.
struct CommandSpec {
  std::string name;
  std::string summary;
  std::string usage;
  std::function<std::function<int()>(CLI::App& command)> setup;
};

// The commands of each group, one file per group.
std::vector<CommandSpec> FileCommands();  // inspect, convert
CommandSpec SimCommand();                 // sim session, sim stream

}  // namespace efase::app
