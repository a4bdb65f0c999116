#pragma once

// The store's test writer (store_crash_writer, its path in EFASE_STORE_CRASH_WRITER) as a child
// process, its stdout read line by line.

#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace efase::store {

constexpr int kLineTimeoutMs = 20000;

// The writer, its stdout read through a pipe.
class Writer {
 public:
  explicit Writer(const std::vector<std::string>& args) {
    int fds[2];
    EXPECT_EQ(pipe(fds), 0);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[1]);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(EFASE_STORE_CRASH_WRITER));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    const int rc =
        posix_spawn(&pid_, EFASE_STORE_CRASH_WRITER, &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    EXPECT_EQ(rc, 0) << "cannot start " << EFASE_STORE_CRASH_WRITER << ": " << std::strerror(rc);
    close(fds[1]);
    out_ = fds[0];
    if (rc != 0) pid_ = -1;
  }
  ~Writer() {
    if (pid_ > 0) Kill();
    if (out_ >= 0) close(out_);
  }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  pid_t pid() const { return pid_; }

  // The next line the writer printed; nullopt when it ended or said nothing for too long.
  std::optional<std::string> ReadLine() {
    while (true) {
      const size_t end = buffer_.find('\n');
      if (end != std::string::npos) {
        std::string line = buffer_.substr(0, end);
        buffer_.erase(0, end + 1);
        return line;
      }
      pollfd p{out_, POLLIN, 0};
      if (poll(&p, 1, kLineTimeoutMs) <= 0) return std::nullopt;
      char chunk[4096];
      const ssize_t n = read(out_, chunk, sizeof(chunk));
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<size_t>(n));
    }
  }

  // Reads lines to the end and waits for the writer: its exit status (-1 when it was killed by a
  // signal); `lines` gets what it printed.
  int Finish(std::vector<std::string>* lines) {
    while (std::optional<std::string> line = ReadLine()) lines->push_back(*line);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  // SIGKILL; returns the lines the writer printed that were not read yet (all of them reached
  // the pipe before it died). Fails the test when the writer had already ended by itself.
  std::vector<std::string> Kill() {
    kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
        << "the writer ended by itself (exit status " << WEXITSTATUS(status)
        << "); see its message above";
    std::vector<std::string> lines;
    while (std::optional<std::string> line = ReadLine()) lines.push_back(*line);
    // A line cut short by the kill would be in buffer_: it did not count as printed.
    return lines;
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  std::string buffer_;
};

}  // namespace efase::store
