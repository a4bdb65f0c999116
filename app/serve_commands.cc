// efase serve: the stage server on one database, until Ctrl-C.

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <thread>

#include "app/commands.h"
#include "base/text.h"
#include "preview/server.h"

namespace efase::app {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void OnServeSignal(int) { g_stop = true; }

int RunServe(const preview::ServerOptions& options, double seconds) {
  std::unique_ptr<preview::Server> server = OrFail(preview::Server::Start(options));
  std::signal(SIGINT, OnServeSignal);
  std::signal(SIGTERM, OnServeSignal);
  std::cout << "efase serve: " << store::Store::Redacted(options.db) << " (device "
            << options.device << ") at " << server->url() << std::endl;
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
          "                   [--port 8080] [--token-file FILE | --token TOKEN] [--web DIR]\n"
          "                   [--seconds N]\n"
          "                   [--camera none|sim|/dev/videoN] [--camera-format auto|YUYV|MJPG]\n"
          "                   [--camera-size 640x480] [--camera-fps 30]\n"
          "                   [--trigger none|sim|usb:VID:PID[,keys=K,..][,actions=A,..]]\n"
          "  --device: the stage's marker stream (sim: the simulated stage, on loopback).\n"
          "  --camera: the reference camera; each recorded take keeps its video, timed to its\n"
          "  markers, shown beside the face in take playback (sim films the simulated stage).\n"
          "  --trigger: a USB foot pedal or button box (HID; ids in hex): button 1 starts and\n"
          "  stops recording the take armed on the stage page, button 2 marks a moment of it,\n"
          "  button 3 stops (or as actions= says: toggle, start, stop, mark); a pedal that acts\n"
          "  as a keyboard: keys= gives its keycodes. It may be plugged in and out while serving.\n"
          "  --bind: any address but loopback needs --token (16 characters or more), and every\n"
          "  request then carries it. --token-file reads it from the file's first line, and\n"
          "  without either the environment's EFASE_TOKEN is used: a --token on the command\n"
          "  line can be read by anyone on the machine (ps). --port 0 picks a free port.\n"
          "  Prints the URL to open.\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto o = std::make_shared<preview::ServerOptions>();
            auto seconds = std::make_shared<double>(0);
            cmd.add_option("--db", o->db, "the motion database")->required();
            cmd.add_option("--device", o->device, "sim, tcp://HOST:PORT or none (default sim)");
            cmd.add_option("--bind", o->bind, "address to listen on (default 127.0.0.1)");
            cmd.add_option("--port", o->port, "port (default 8080; 0: any free one)");
            cmd.add_option("--token", o->token, "required on every request (needed off loopback)");
            auto token_file = std::make_shared<std::string>();
            cmd.add_option("--token-file", *token_file, "a file whose first line is the token");
            cmd.add_option("--web", o->web_root, "the UI folder (default: the built-in one)");
            cmd.add_option("--seed", o->seed, "the simulated stage's sentence");
            cmd.add_option("--seconds", *seconds, "stop after this long (default: until Ctrl-C)");
            cmd.add_option("--camera", o->camera, "none, sim or /dev/videoN (default none)");
            cmd.add_option("--camera-format", o->camera_format, "auto, YUYV or MJPG");
            auto size = std::make_shared<std::string>();
            cmd.add_option("--camera-size", *size, "WIDTHxHEIGHT to ask the camera for");
            cmd.add_option("--camera-fps", o->camera_fps, "frames a second to ask for");
            cmd.add_option("--trigger", o->trigger, "none, sim or usb:VID:PID (default none)");
            return [o, seconds, size, token_file] {
              if (!token_file->empty() && !o->token.empty()) {
                throw UsageError{"--token and --token-file: give one"};
              }
              if (!token_file->empty()) {
                std::ifstream in(*token_file);
                std::string line;
                if (!in || !std::getline(in, line) || Trim(line).empty()) {
                  throw UsageError{"--token-file " + *token_file +
                                   ": cannot read a token from its first line"};
                }
                o->token = std::string(Trim(line));
              } else if (!o->token.empty()) {
                std::cerr << "efase: serve: warning: a --token on the command line is visible "
                             "to every user of this machine (ps); --token-file or EFASE_TOKEN "
                             "keep it private\n";
              } else if (const char* env = std::getenv("EFASE_TOKEN"); env != nullptr && *env) {
                o->token = std::string(Trim(env));
              }
              if (!size->empty()) {
                int w = 0, h = 0;
                char extra = 0;
                if (std::sscanf(size->c_str(), "%dx%d%c", &w, &h, &extra) != 2) {
                  throw UsageError{"--camera-size " + *size + ": expected WIDTHxHEIGHT"};
                }
                o->camera_width = w;
                o->camera_height = h;
              }
              return RunServe(*o, *seconds);
            };
          }};
}

}  // namespace efase::app
