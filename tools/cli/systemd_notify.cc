// tools/cli/systemd_notify.cc
#include "tools/cli/systemd_notify.h"

#include <dlfcn.h>
#include <systemd/sd-daemon.h>

#include <cstdlib>

namespace kinematch::tools {

SystemdNotifier::SystemdNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  if (socket == nullptr || socket[0] == '\0') return;
  library_.reset(::dlopen("libsystemd.so.0", RTLD_NOW | RTLD_LOCAL));
  if (library_ == nullptr) {
    const char* e = ::dlerror();
    error_ = std::string(
                 "NOTIFY_SOCKET is set but libsystemd.so.0 does not "
                 "load (") +
             (e != nullptr ? e : "?") + "): no notifications";
    return;
  }
  // The prototypes of <systemd/sd-daemon.h> type the symbols.
  using NotifyFn = decltype(&sd_notify);
  using WatchdogFn = decltype(&sd_watchdog_enabled);
  auto notify =
      reinterpret_cast<NotifyFn>(::dlsym(library_.get(), "sd_notify"));
  auto watchdog = reinterpret_cast<WatchdogFn>(
      ::dlsym(library_.get(), "sd_watchdog_enabled"));
  if (notify == nullptr || watchdog == nullptr) {
    error_ = "libsystemd.so.0 lacks sd_notify or sd_watchdog_enabled";
    library_.reset();
    return;
  }
  notify_ = notify;
  uint64_t usec = 0;
  if (watchdog(0, &usec) > 0 && usec > 0) {
    watchdog_period_ = std::chrono::microseconds(usec / 2);
  }
}

SystemdNotifier::~SystemdNotifier() = default;

void SystemdNotifier::CloseLibrary::operator()(void* library) const {
  ::dlclose(library);
}

bool SystemdNotifier::Notify(const std::string& state) const {
  return notify_ != nullptr && notify_(0, state.c_str()) > 0;
}

}  // namespace kinematch::tools
