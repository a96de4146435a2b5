// tools/cli/checked_write.cc
#include "tools/cli/checked_write.h"

#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>

#include "adapters/index_file.h"

namespace kinematch::tools {

namespace {

// The temporaries `build` may leave while it writes: OUT.tmp.PID (the staged
// index, checked before it is renamed over OUT) and OUT.tmp.PID.tmp.PID
// (SaveIndex's own temporary). Plain char arrays, so that the signal handler
// can unlink them (async-signal-safe) before the signal ends the process.
char g_staged[4096];
char g_staged_tmp[4096];

extern "C" void RemoveTemporariesAndDie(int sig) {
  if (g_staged[0] != '\0') ::unlink(g_staged);
  if (g_staged_tmp[0] != '\0') ::unlink(g_staged_tmp);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

// Why a write failed, when the OS says something more useful than "failed".
std::string WriteFailureHint(int err) {
  if (err == ENOSPC) return " (no space left on the device)";
  if (err == EDQUOT) return " (disk quota exceeded)";
  if (err == EFBIG) return " (file size limit exceeded)";
  if (err == EROFS) return " (read-only file system)";
  if (err == EACCES) return " (permission denied)";
  return "";
}

// Writes `db` to `out` so that `out` is never a file that cannot be loaded:
// the index goes to OUT.tmp.PID, is loaded back (every check LoadIndex
// makes: CRCs, sizes, finite centroids), and only then renamed over `out`.
// On any failure the temporaries are removed and `out` is left as it was.
}  // namespace

Status WriteCheckedIndex(const Database& db, const std::string& out) {
  const std::string staged = out + ".tmp." + std::to_string(::getpid());
  const std::string staged_tmp = staged + ".tmp." + std::to_string(::getpid());
  if (staged_tmp.size() >= sizeof(g_staged_tmp)) {
    return Status::InvalidArgument(out + ": path too long");
  }
  std::memcpy(g_staged_tmp, staged_tmp.c_str(), staged_tmp.size() + 1);
  std::memcpy(g_staged, staged.c_str(), staged.size() + 1);
  auto clear = [] {
    g_staged[0] = '\0';
    g_staged_tmp[0] = '\0';
  };
  errno = 0;
  Status s = SaveIndex(db, staged);
  if (!s.ok()) {
    const int err = errno;
    ::unlink(staged_tmp.c_str());
    ::unlink(staged.c_str());
    clear();
    return Status::IoError("cannot write the index" + WriteFailureHint(err) +
                           "; " + out + " was not changed: " + s.ToString());
  }
  {
    StatusOr<std::unique_ptr<Database>> check =
        LoadIndex(staged, IndexLoadOptions::Verified());
    if (!check.ok()) {
      ::unlink(staged.c_str());
      clear();
      return Status::Corruption(
          "the index built does not load back, so it was not written (" + out +
          " was not changed): " + check.status().ToString());
    }
  }
  if (std::rename(staged.c_str(), out.c_str()) != 0) {
    const int err = errno;
    ::unlink(staged.c_str());
    clear();
    return Status::IoError(out + ": cannot rename the new index into place: " +
                           std::strerror(err));
  }
  clear();
  return Status::Ok();
}

void RemoveStagedIndexOnSignals() {
  std::signal(SIGINT, RemoveTemporariesAndDie);
  std::signal(SIGTERM, RemoveTemporariesAndDie);
  std::signal(SIGHUP, RemoveTemporariesAndDie);
}

}  // namespace kinematch::tools
