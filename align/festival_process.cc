#include "align/festival_process.h"

#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string_view>

#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "align/festival_limits.h"
#include "base/text.h"

namespace efase::align::internal {

bool IsBlank(const std::string& text) {
  for (char c : text) {
    if (!std::isspace(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

std::string SchemeString(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += static_cast<unsigned char>(c) < 0x20 ? ' ' : c;
  }
  return out + "\"";
}

std::string ShellQuote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string LastLine(const std::string& output) {
  std::string_view text = Trim(output);
  while (!text.empty()) {
    const size_t newline = text.find_last_of('\n');
    const std::string_view line =
        Trim(newline == std::string_view::npos ? text : text.substr(newline + 1));
    if (line.rfind("closing a file left open", 0) != 0) return std::string(line);
    text = newline == std::string_view::npos ? std::string_view() : Trim(text.substr(0, newline));
  }
  return "";
}

Result<int> RunFestival(const std::string& script_path, std::string& output) {
  const FestivalLimits& limits = CurrentFestivalLimits();
  int out[2];
  if (pipe2(out, O_CLOEXEC) != 0) return Status::Error("cannot start festival (no pipe)");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out[1], 1);
  posix_spawn_file_actions_adddup2(&actions, out[1], 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  // Nothing else of this process (a server's client sockets, a database) goes with it.
  posix_spawn_file_actions_addclosefrom_np(&actions, 3);
  posix_spawnattr_t attributes;
  posix_spawnattr_init(&attributes);
  // A process group of its own, so that stopping it stops all of it.
  posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attributes, 0);
  std::string program = "festival", batch = "-b", script = script_path;
  char* argv[] = {program.data(), batch.data(), script.data(), nullptr};
  pid_t pid = -1;
  const int spawned = posix_spawnp(&pid, "festival", &actions, &attributes, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attributes);
  close(out[1]);
  if (spawned != 0) {
    close(out[0]);
    return Status::Error(std::string("cannot start festival: ") + std::strerror(spawned));
  }
  fcntl(out[0], F_SETFL, O_NONBLOCK);
  const auto start = std::chrono::steady_clock::now();
  std::string stopped;  // why it was stopped, if it was
  int status = 0;
  bool reading = true;
  char buf[4096];
  auto drain = [&] {  // what the pipe holds now; false at its end
    for (;;) {
      const ssize_t n = read(out[0], buf, sizeof buf);
      if (n > 0) {
        output.append(buf, static_cast<size_t>(n));
        // Its last lines say what went wrong; a process that only talks is not kept whole.
        if (output.size() > (size_t{8} << 20)) output.erase(0, output.size() - (size_t{4} << 20));
        continue;
      }
      return n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR);
    }
  };
  for (;;) {
    if (reading) {
      pollfd p{out[0], POLLIN, 0};
      if (poll(&p, 1, 50) != 0) reading = drain();
    } else {
      poll(nullptr, 0, 20);
    }
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid || (done < 0 && errno != EINTR)) {
      if (reading) drain();
      break;
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (limits.time_limit_s > 0 && elapsed > limits.time_limit_s) {
      stopped = "festival stopped after " + std::to_string(static_cast<int>(limits.time_limit_s)) +
                " s, its time limit";
    } else if (limits.cancelled && limits.cancelled()) {
      stopped = "festival stopped: nobody waits for its answer any more";
    }
    if (!stopped.empty()) {
      kill(-pid, SIGKILL);
      while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
      break;
    }
  }
  close(out[0]);
  if (!stopped.empty()) return Status::Error(stopped);
  return status;
}

namespace {
thread_local FestivalLimits g_limits;
}  // namespace

std::string UniqueSuffix() {
  static std::atomic<unsigned long> counter{0};
  return std::to_string(getpid()) + "-" + std::to_string(counter.fetch_add(1));
}

}  // namespace efase::align::internal

namespace efase::align {

ScopedFestivalLimits::ScopedFestivalLimits(FestivalLimits limits) : previous_(internal::g_limits) {
  internal::g_limits = std::move(limits);
}

ScopedFestivalLimits::~ScopedFestivalLimits() { internal::g_limits = std::move(previous_); }

const FestivalLimits& CurrentFestivalLimits() { return internal::g_limits; }

}  // namespace efase::align
