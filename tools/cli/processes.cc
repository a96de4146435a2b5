// tools/cli/processes.cc
#include "tools/cli/processes.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include "tools/cli/prometheus.h"

// Last: <resolv.h>, which httplib.h includes, defines the macro _res, a
// parameter name in Eigen's headers.
// clang-format off
#include <httplib.h>
// clang-format on

namespace kinematch::tools {

std::vector<int> FreeLoopbackPorts(int n) {
  std::vector<int> fds, ports(n, 0);
  for (int i = 0; i < n; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) break;
    fds.push_back(fd);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof(a);
    if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
      ports[i] = ntohs(a.sin_port);
    }
  }
  for (int fd : fds) ::close(fd);
  return ports;
}

int FreeLoopbackPort() { return FreeLoopbackPorts(1)[0]; }

std::string LoopbackEndpoint(int port) {
  return "tcp://127.0.0.1:" + std::to_string(port);
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  if (!log_path_.empty()) ::unlink(log_path_.c_str());
}

bool ChildProcess::Spawn(const std::vector<std::string>& argv) {
  char path[] = "/tmp/kinematch-child-XXXXXX";
  const int fd = ::mkstemp(path);
  if (fd < 0) return false;
  ::close(fd);
  log_path_ = path;
  std::vector<char*> cargv;
  for (const std::string& a : argv) {
    cargv.push_back(const_cast<char*>(a.c_str()));
  }
  cargv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, path, O_WRONLY | O_TRUNC, 0);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  const int rc =
      posix_spawn(&pid_, cargv[0], &fa, nullptr, cargv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    pid_ = -1;
    std::fprintf(stderr, "error: cannot run %s\n", cargv[0]);
    return false;
  }
  return true;
}

bool ChildProcess::Exited() {
  if (pid_ > 0 && ::waitpid(pid_, nullptr, WNOHANG) == pid_) pid_ = -1;
  return pid_ <= 0;
}

bool ChildProcess::Terminate() {
  if (pid_ <= 0) return false;
  ::kill(pid_, SIGTERM);
  for (int i = 0; i < 400; ++i) {
    if (Exited()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, nullptr, 0);
  pid_ = -1;
  return false;
}

std::string ChildProcess::Log() const {
  std::string out;
  std::FILE* f = std::fopen(log_path_.c_str(), "r");
  if (f == nullptr) return out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) out.append(buf, n);
  std::fclose(f);
  return out;
}

ServeProcess::ServeProcess() = default;
ServeProcess::~ServeProcess() = default;

Status ServeProcess::Start(const std::string& exe, const std::string& index,
                           const std::vector<std::string>& extra) {
  const std::vector<int> ports = FreeLoopbackPorts(3);
  const int http_port = ports[2];
  frames_ = LoopbackEndpoint(ports[0]);
  matches_ = LoopbackEndpoint(ports[1]);
  std::vector<std::string> argv = {
      exe,         "serve",
      "--index",   index,
      "--frames",  frames_,
      "--matches", matches_,
      "--http",    "127.0.0.1:" + std::to_string(http_port)};
  argv.insert(argv.end(), extra.begin(), extra.end());
  if (!child_.Spawn(argv)) return Status::IoError("cannot run " + exe);
  http_ = std::make_unique<httplib::Client>("127.0.0.1", http_port);
  http_->set_connection_timeout(1, 0);
  http_->set_read_timeout(5, 0);
  // Index load and its private copy take a while on a loaded machine.
  for (int i = 0; i < 1200 && !child_.Exited(); ++i) {
    if (auto res = http_->Get("/healthz"); res && res->status == 200) {
      return Status::Ok();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return Status::IoError(exe + " serve did not become ready; its log:\n" +
                         child_.Log());
}

std::map<std::string, double> ServeProcess::Metrics(uint64_t received) {
  std::map<std::string, double> m;
  if (http_ == nullptr) return m;
  for (int i = 0; i < 100; ++i) {
    auto res = http_->Get("/metrics");
    if (!res || res->status != 200) break;
    m = ParsePrometheus(res->body);
    if (m["kinematch_frames_received_total"] >= static_cast<double>(received)) {
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return m;
}

bool ServeProcess::Stop() { return child_.Terminate(); }

}  // namespace kinematch::tools
