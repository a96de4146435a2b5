// tests/tools/kinematch_process.h: a `kinematch` child process for the CLI
// tests that run services (serve_ops_test, osc_cli_test).
#ifndef KINEMATCH_TESTS_TOOLS_KINEMATCH_PROCESS_H_
#define KINEMATCH_TESTS_TOOLS_KINEMATCH_PROCESS_H_

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "tests/test_data.h"

namespace kinematch::testing {

// A kinematch process in the background: stdout and stderr to `log`, or
// stdout to `out` when given.
class Process {
 public:
  Process(const std::vector<std::string>& args, const std::string& log,
          const std::string& out = "")
      : log_(log) {
    std::vector<std::string> argv = {KinematchBinary()};
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<char*> c;
    for (std::string& a : argv) c.push_back(a.data());
    c.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, log.c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out.empty()) {
      posix_spawn_file_actions_adddup2(&fa, 2, 1);
    } else {
      posix_spawn_file_actions_addopen(&fa, 1, out.c_str(),
                                       O_WRONLY | O_CREAT | O_TRUNC, 0644);
    }
    if (posix_spawn(&pid_, c[0], &fa, nullptr, c.data(), environ) != 0) {
      pid_ = -1;
    }
    posix_spawn_file_actions_destroy(&fa);
  }
  ~Process() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      Wait(10);
    }
  }
  bool alive() {
    if (pid_ <= 0 || exited_) return false;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      exited_ = true;
      code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return false;
    }
    return true;
  }
  // Exit code (128 + signal), or -1 if still running after `seconds`.
  int Wait(double seconds) {
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::duration<double>(seconds);
    while (alive() && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return exited_ ? code_ : -1;
  }
  void Signal(int sig) {
    if (alive()) ::kill(pid_, sig);
  }
  std::string log() const { return ReadAll(log_); }
  // Waits until the log matches `re`; returns the first group ("" if none).
  std::string WaitForLog(const std::string& re, double seconds = 60) {
    const std::regex r(re);
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      std::smatch m;
      const std::string text = log();
      if (std::regex_search(text, m, r)) return m.size() > 1 ? m[1].str() : "!";
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return "";
  }

 private:
  std::string log_;
  pid_t pid_ = -1;
  bool exited_ = false;
  int code_ = -1;
};

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_TOOLS_KINEMATCH_PROCESS_H_
