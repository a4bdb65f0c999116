#pragma once

// The server benchmarks' `efase serve`: started as a process of its own on a database, its port
// read from the URL it prints, and its resident memory.

#include <cstdlib>
#include <fstream>
#include <string>

#include <sys/types.h>
#include <unistd.h>

namespace efase {

struct ServeChild {
  pid_t pid = -1;
  int port = 0;  // 0 when it did not start
};

// Starts `efase_binary serve --db DB --port 0` and waits for the line with its URL.
inline ServeChild StartServe(const std::string& efase_binary, const std::string& db) {
  int out[2];
  if (pipe(out) != 0) return {};
  ServeChild c;
  c.pid = fork();
  if (c.pid == 0) {
    dup2(out[1], 1);
    close(out[0]);
    close(out[1]);
    execl(efase_binary.c_str(),
          efase_binary.c_str(),
          "serve",
          "--db",
          db.c_str(),
          "--port",
          "0",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  std::string line;
  char ch;
  while (read(out[0], &ch, 1) == 1 && ch != '\n') line += ch;
  close(out[0]);
  const size_t at = line.rfind(':');
  if (at != std::string::npos) c.port = std::atoi(line.c_str() + at + 1);
  return c;
}

// The resident memory of process `pid`, MB.
inline double RssMb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atof(line.c_str() + 6) / 1024.0;
  }
  return 0;
}

}  // namespace efase
