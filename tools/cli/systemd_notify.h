// tools/cli/systemd_notify.h: serve's notifications to systemd (sd_notify(3)
// of libsystemd) for a Type=notify unit
// (deploy/systemd/kinematch-serve.service): READY=1 once the service serves
// (its /healthz answers 200), WATCHDOG=1 every half WatchdogSec while it runs,
// STOPPING=1 when the drain begins.
//
// libsystemd is opened (dlopen "libsystemd.so.0") only when the process runs
// under a notify-aware supervisor, i.e. when NOTIFY_SOCKET is set: no other
// command, and no serve outside systemd, loads it and its six dependencies
// before main (docs/design.md, Start fast; `kinematch --help` loads no more
// libraries than before). Without NOTIFY_SOCKET every call is a no-op; with
// it but without the library, error() says so (serve logs it) and the calls
// are no-ops. The messages are libsystemd's protocol: one datagram per
// Notify, newline-separated VAR=VALUE lines, to the socket NOTIFY_SOCKET
// names.
//
// Thread safety: immutable after construction; Notify from any thread.

#ifndef KINEMATCH_TOOLS_CLI_SYSTEMD_NOTIFY_H_
#define KINEMATCH_TOOLS_CLI_SYSTEMD_NOTIFY_H_

#include <chrono>
#include <memory>
#include <string>

namespace kinematch::tools {

// Not copyable or movable: it owns libsystemd's dlopen handle (docs/design.md,
// Copying).
class SystemdNotifier {
 public:
  // Reads NOTIFY_SOCKET (and, through sd_watchdog_enabled, WATCHDOG_USEC and
  // WATCHDOG_PID) of this process's environment.
  SystemdNotifier();
  ~SystemdNotifier();

  // NOTIFY_SOCKET is set and libsystemd loaded.
  bool enabled() const { return notify_ != nullptr; }
  // sd_notify(0, state), e.g. "READY=1\nSTATUS=serving"; false when not
  // enabled or the message could not be sent.
  bool Notify(const std::string& state) const;
  // How often to send WATCHDOG=1: half the watchdog timeout systemd set
  // (WatchdogSec=), or zero when there is none.
  std::chrono::microseconds watchdog_period() const { return watchdog_period_; }
  // Why it is not enabled though NOTIFY_SOCKET is set ("" otherwise).
  const std::string& error() const { return error_; }

 private:
  struct CloseLibrary {
    void operator()(void* library) const;  // dlclose
  };
  std::unique_ptr<void, CloseLibrary> library_;
  int (*notify_)(int, const char*) = nullptr;
  std::chrono::microseconds watchdog_period_{0};
  std::string error_;
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_SYSTEMD_NOTIFY_H_
