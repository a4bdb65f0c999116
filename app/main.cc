// The efase command line: a table of subcommands (one file per group), argument parsing and
// wiring only. Exit codes: 0 done, 2 bad input or usage, 1 internal failure.

#include <iostream>
#include <optional>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "app/commands.h"
#include "base/check.h"

namespace efase::app {

std::function<int()> RunGiven(std::vector<SubcommandAction> actions) {
  return [actions = std::move(actions)] {
    for (const SubcommandAction& a : actions) {
      if (a.command->parsed()) return a.run();
    }
    return 2;
  };
}

}  // namespace efase::app

namespace {

using efase::app::CommandSpec;

std::vector<CommandSpec> AllCommands() {
  std::vector<CommandSpec> all;
  for (auto& c : efase::app::FileCommands()) all.push_back(std::move(c));
  all.push_back(efase::app::SimCommand());
  for (auto& c : efase::app::StoreCommands()) all.push_back(std::move(c));
  all.push_back(efase::app::AlignCommand());
  all.push_back(efase::app::DbCommand());
  all.push_back(efase::app::SynthCommand());
  all.push_back(efase::app::FaceCommand());
  all.push_back(efase::app::EvalCommand());
  all.push_back(efase::app::ServeCommand());
  all.push_back(efase::app::DevicesCommand());
  all.push_back(efase::app::StreamCommand());
  return all;
}

void PrintHelp(const std::vector<CommandSpec>& commands, const std::string& topic) {
  if (!topic.empty()) {
    for (const CommandSpec& c : commands) {
      if (c.name == topic) {
        std::cout << c.summary << "\n\n" << c.usage;
        return;
      }
    }
    throw efase::app::UsageError{topic + ": no such command (see 'efase help')"};
  }
  std::cout << "efase: facial motion capture to expressive animation (eFASE)\n\n"
               "usage: efase <command> [options]\n\ncommands:\n";
  for (const CommandSpec& c : commands) {
    std::cout << "  " << c.name << std::string(c.name.size() < 10 ? 10 - c.name.size() : 1, ' ')
              << c.summary << "\n";
  }
  std::cout << "  help      this text; 'efase help <command>' for one command\n\n"
               "Exit codes: 0 done, 2 bad input or usage, 1 internal failure.\n";
}

// One line for a CLI11 parse error: "efase: <input>: <what is wrong>".
std::string ParseErrorLine(const CLI::Error& e, const std::string& command) {
  std::string what = e.what();
  if (!what.empty() && what.back() == '\n') what.pop_back();
  return "efase: " + (command.empty() ? std::string("arguments") : command) + ": " + what +
         " (see 'efase help " + command + "')";
}

int Run(int argc, char** argv) {
  const std::vector<CommandSpec> commands = AllCommands();
  if (argc < 2 || std::string(argv[1]) == "help" || std::string(argv[1]) == "--help" ||
      std::string(argv[1]) == "-h") {
    PrintHelp(commands, argc >= 3 && std::string(argv[1]) == "help" ? argv[2] : "");
    return argc < 2 ? 2 : 0;
  }
  const std::string name = argv[1];
  for (const CommandSpec& spec : commands) {
    if (spec.name != name) continue;
    CLI::App app(spec.summary, "efase " + name);
    app.set_help_flag();  // help is 'efase help <command>'
    std::function<int()> action = spec.setup(app);
    try {
      app.parse(argc - 1, argv + 1);
    } catch (const CLI::Error& e) {
      std::cerr << ParseErrorLine(e, name) << "\n";
      return 2;
    }
    return action();
  }
  throw efase::app::UsageError{name + ": no such command (see 'efase help')"};
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_default_logger(spdlog::stderr_color_st("efase"));
  spdlog::set_pattern("efase: %l: %v");
  try {
    return Run(argc, argv);
  } catch (const efase::app::UsageError& e) {
    std::cerr << "efase: " << e.message << "\n";
    return 2;
  } catch (const efase::InternalError& e) {
    std::cerr << "efase: internal error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "efase: internal error: " << e.what() << "\n";
    return 1;
  }
}
