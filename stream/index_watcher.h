// stream/index_watcher.h: re-opening `serve`'s index path without a restart.
//
// The service searches a private in-memory copy of the index
// (LoadIndexCopy), so nothing done to the file afterwards (a rename over it,
// a truncation, an in-place overwrite) can fault or silently change the
// running index. Reload() (SIGHUP) and Poll() with auto_reload
// (`--watch-index`) load the file at the path again and hand it to
// Service::SwapIndex; a file that fails to load (or that the service
// refuses) leaves the running index in place, with an error log line that
// names the file and the reason. Poll() compares the path's identity
// (device, inode, size, mtime) with that of the last load attempt: a new
// inode is a replacement (`kinematch build --out` renames, the documented
// way), the same inode with a new size or mtime is an in-place change,
// logged as such (and reloaded when auto_reload: once the writer is done, a
// later poll sees the final identity and loads it). A reload copies the
// file at a lower CPU priority (nice +10) than the searches it runs beside,
// and frees the index it replaced on the calling thread once the searches
// that held it are done (at most 2 s later), never in a worker.
//
// Thread safety: one thread (serve's main loop) calls everything.

#ifndef KINEMATCH_STREAM_INDEX_WATCHER_H_
#define KINEMATCH_STREAM_INDEX_WATCHER_H_

#include <cstdint>
#include <memory>
#include <string>

#include "adapters/index_file.h"
#include "core/database.h"
#include "core/status.h"

namespace kinematch {

class Service;

struct FileIdentity {
  bool exists = false;
  uint64_t device = 0, inode = 0, size = 0;
  int64_t mtime_ns = 0;
  bool operator==(const FileIdentity& o) const {
    return exists == o.exists && device == o.device && inode == o.inode &&
           size == o.size && mtime_ns == o.mtime_ns;
  }
  bool operator!=(const FileIdentity& o) const { return !(*this == o); }
  bool SameInode(const FileIdentity& o) const {
    return exists && o.exists && device == o.device && inode == o.inode;
  }
};

FileIdentity StatFile(const std::string& path);

class IndexWatcher {
 public:
  // copy: how each load keeps its private copy (adapters/index_file.h).
  IndexWatcher(std::string path, bool log, IndexCopyOptions copy = {});

  // The first load (no service yet).
  StatusOr<std::shared_ptr<const Database>> LoadInitial();
  // Service to swap into (set once it exists).
  void set_service(Service* service) { service_ = service; }

  // Loads the path now and swaps it in; `why` names the trigger in logs.
  Status Reload(const std::string& why);
  // Checks the path's identity; reloads on a change when auto_reload.
  // Returns true when it reloaded successfully. Also trims the heap once
  // the index a reload replaced is gone (a search that held it through the
  // reload's own trim frees its tables later).
  bool Poll(bool auto_reload);

  uint64_t reloads() const { return reloads_; }
  uint64_t failures() const { return failures_; }
  // Heap trims: one per load attempt, one more when a replaced index
  // outlived its reload.
  uint64_t heap_trims() const { return heap_trims_; }

 private:
  // background: on a thread of lower priority (reloads under load).
  StatusOr<std::shared_ptr<const Database>> LoadStable(FileIdentity* id,
                                                       bool background);

  const std::string path_;
  const bool log_;
  const IndexCopyOptions copy_;
  Service* service_ = nullptr;
  FileIdentity loaded_;     // of the index being served
  FileIdentity attempted_;  // of the last load attempt (good or bad)
  uint64_t reloads_ = 0, failures_ = 0, heap_trims_ = 0;
  // The index the last reload replaced, while a search may still hold it;
  // trim_pending_ until Poll has trimmed the heap after its release.
  std::weak_ptr<const Database> replaced_;
  bool trim_pending_ = false;
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_INDEX_WATCHER_H_
