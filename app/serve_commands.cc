// efase serve: the stage server on one database, until Ctrl-C.

#include <atomic>
#include <chrono>
#include <csignal>
#include <iostream>
#include <memory>
#include <thread>

#include "app/commands.h"
#include "preview/server.h"

namespace efase::app {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void OnServeSignal(int) { g_stop = true; }

int RunServe(const preview::ServerOptions& options, double seconds) {
  std::unique_ptr<preview::Server> server = OrFail(preview::Server::Start(options));
  std::signal(SIGINT, OnServeSignal);
  std::signal(SIGTERM, OnServeSignal);
  std::cout << "efase serve: " << options.db << " (device " << options.device << ") at "
            << server->url() << std::endl;
  std::cerr << "efase: serve: Ctrl-C stops\n";
  const auto start = std::chrono::steady_clock::now();
  while (!g_stop) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (seconds > 0 &&
        std::chrono::steady_clock::now() - start >= std::chrono::duration<double>(seconds))
      break;
  }
  server->Stop();
  std::cerr << "efase: serve: stopped\n";
  return 0;
}

}  // namespace

CommandSpec ServeCommand() {
  return {"serve",
          "the stage server: HTTP API, live event stream and the browser UI",
          "usage: efase serve --db DB [--device sim|tcp://HOST:PORT|none] [--bind 127.0.0.1]\n"
          "                   [--port 8080] [--token TOKEN] [--web DIR] [--seconds N]\n"
          "  --device: the stage's marker stream (sim: the simulated stage, on loopback).\n"
          "  --bind: any address but loopback needs --token (16 characters or more), and every\n"
          "  request then carries it. --port 0 picks a free port. Prints the URL to open.\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto o = std::make_shared<preview::ServerOptions>();
            auto seconds = std::make_shared<double>(0);
            cmd.add_option("--db", o->db, "the motion database")->required();
            cmd.add_option("--device", o->device, "sim, tcp://HOST:PORT or none (default sim)");
            cmd.add_option("--bind", o->bind, "address to listen on (default 127.0.0.1)");
            cmd.add_option("--port", o->port, "port (default 8080; 0: any free one)");
            cmd.add_option("--token", o->token, "required on every request (needed off loopback)");
            cmd.add_option("--web", o->web_root, "the UI folder (default: the built-in one)");
            cmd.add_option("--seed", o->seed, "the simulated stage's sentence");
            cmd.add_option("--seconds", *seconds, "stop after this long (default: until Ctrl-C)");
            return [o, seconds] { return RunServe(*o, *seconds); };
          }};
}

}  // namespace efase::app
