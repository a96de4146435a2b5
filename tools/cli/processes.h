// tools/cli/processes.h: the child processes the tools run and read as any
// operator would: `kinematch serve` on loopback ports chosen up front,
// ready when its /healthz answers, its counters from /metrics (never from
// its log); and the plain child process underneath. `bench stream` and
// `eval --protocol performance` use them.
//
// Thread safety: one thread per object.

#ifndef KINEMATCH_TOOLS_CLI_PROCESSES_H_
#define KINEMATCH_TOOLS_CLI_PROCESSES_H_

#include <sys/types.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"

namespace httplib {
class Client;
}

namespace kinematch::tools {

// A free TCP port on 127.0.0.1 (bound to port 0, read back, closed); 0 on
// failure. Another process may take it before a child binds it: the child
// then fails to start and its log says so.
int FreeLoopbackPort();
// n distinct free ports: all bound at once, then closed (a port closed by
// FreeLoopbackPort may come back from the next call). 0s on failure.
std::vector<int> FreeLoopbackPorts(int n);
// "tcp://127.0.0.1:PORT".
std::string LoopbackEndpoint(int port);

// A child process, its stdout and stderr in a temporary file (Log()), which
// is removed with the object. Killed (SIGKILL) if still running then.
// Not copyable or movable: it owns the child and its log file. Nothing it holds
// forbids a copy, so it deletes one (docs/design.md, Copying).
class ChildProcess {
 public:
  ChildProcess() = default;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ~ChildProcess();

  // argv[0] is a path. False (with a message on stderr) when it cannot run.
  bool Spawn(const std::vector<std::string>& argv);
  // True once the child has exited (reaped).
  bool Exited();
  // SIGTERM, then up to 20 s for it to exit (else SIGKILL). True when it
  // exited by itself.
  bool Terminate();
  pid_t pid() const { return pid_; }
  std::string Log() const;

 private:
  pid_t pid_ = -1;
  std::string log_path_;
};

// A `kinematch serve` child on free loopback ports with --http.
// Not copyable or movable: it owns the child process (docs/design.md, Copying).
class ServeProcess {
 public:
  ServeProcess();
  ~ServeProcess();

  // Runs `exe serve --index index --frames .. --matches .. --http .. extra`
  // and waits (up to 60 s) for /healthz to answer 200. The error carries
  // serve's log when it exits or never becomes ready.
  Status Start(const std::string& exe, const std::string& index,
               const std::vector<std::string>& extra);
  const std::string& frames_endpoint() const { return frames_; }
  const std::string& matches_endpoint() const { return matches_; }
  pid_t pid() const { return child_.pid(); }

  // /metrics parsed (tools/cli/prometheus.h), after waiting up to 2 s for
  // kinematch_frames_received_total to reach `received`; empty when
  // /metrics does not answer.
  std::map<std::string, double> Metrics(uint64_t received = 0);

  // SIGTERM (serve drains and exits 0); true when it exited by itself.
  bool Stop();
  std::string Log() const { return child_.Log(); }

 private:
  ChildProcess child_;
  std::unique_ptr<httplib::Client> http_;
  std::string frames_, matches_;
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_PROCESSES_H_
