// stream/index_watcher.cc
#include "stream/index_watcher.h"

#include <spdlog/spdlog.h>
#include <sys/stat.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <chrono>
#include <thread>

#ifdef __linux__
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#endif

#include "adapters/index_file.h"
#include "stream/service.h"

namespace kinematch {

FileIdentity StatFile(const std::string& path) {
  FileIdentity id;
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return id;
  id.exists = true;
  id.device = static_cast<uint64_t>(st.st_dev);
  id.inode = static_cast<uint64_t>(st.st_ino);
  id.size = static_cast<uint64_t>(st.st_size);
  id.mtime_ns =
      static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  return id;
}

namespace {

// Hands the heap's free pages back to the system (glibc: malloc_trim(0),
// every arena); returns its milliseconds. After a reload, the previous
// index's tables (or a refused file's) were just freed: without it glibc
// keeps such pages in its per-thread arenas, and serve's RSS steps up with
// swaps (issue 26's soak: RSS +20 MB by the 4th swap, 19 MB of it given
// back by one malloc_trim; the heap in use stayed 12-17 MB).
double TrimHeap() {
#ifdef __GLIBC__
  const auto t0 = std::chrono::steady_clock::now();
  ::malloc_trim(0);
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now() - t0)
      .count();
#else
  return 0;
#endif
}

}  // namespace

IndexWatcher::IndexWatcher(std::string path, bool log, IndexCopyOptions copy)
    : path_(std::move(path)), log_(log), copy_(copy) {}

namespace {

// LoadIndexCopy on a thread of its own at a lower priority (nice +10; its
// copying and checking threads inherit it): a reload under load takes the
// CPU the searches leave, instead of half of it (2 cores: the reload's two
// threads against the worker and the ingest thread).
StatusOr<std::unique_ptr<Database>> LoadInBackground(
    const std::string& path, const IndexCopyOptions& copy) {
  StatusOr<std::unique_ptr<Database>> db = Status::IoError("not loaded");
  std::thread loader([&] {
#ifdef __linux__
    const id_t tid = static_cast<id_t>(::syscall(SYS_gettid));
    errno = 0;
    const int nice = ::getpriority(PRIO_PROCESS, tid);
    if (errno == 0) (void)::setpriority(PRIO_PROCESS, tid, nice + 10);
#endif
    db = LoadIndexCopy(path, copy);
  });
  loader.join();
  return db;
}

}  // namespace

StatusOr<std::shared_ptr<const Database>> IndexWatcher::LoadStable(
    FileIdentity* id, bool background) {
  const FileIdentity before = StatFile(path_);
  StatusOr<std::unique_ptr<Database>> db =
      background ? LoadInBackground(path_, copy_) : LoadIndexCopy(path_, copy_);
  const FileIdentity after = StatFile(path_);
  *id = after;
  if (before != after) {
    // Written while being read: whatever was read is suspect. The identity
    // stays unknown so that the next poll tries again.
    *id = FileIdentity();
    id->size = ~uint64_t{0};
    return Status::IoError(path_ + ": changed while being loaded");
  }
  if (!db.ok()) return db.status();
  return std::shared_ptr<const Database>(std::move(*db));
}

StatusOr<std::shared_ptr<const Database>> IndexWatcher::LoadInitial() {
  FileIdentity id;
  StatusOr<std::shared_ptr<const Database>> db = LoadStable(&id, false);
  attempted_ = id;
  if (db.ok()) loaded_ = id;
  return db;
}

Status IndexWatcher::Reload(const std::string& why) {
  FileIdentity id;
  const auto t0 = std::chrono::steady_clock::now();
  StatusOr<std::shared_ptr<const Database>> db = LoadStable(&id, true);
  attempted_ = id;
  Status st = db.ok() ? Status::Ok() : db.status();
  std::shared_ptr<const Database> previous =
      service_ != nullptr ? service_->index() : nullptr;
  if (st.ok() && service_ != nullptr) st = service_->SwapIndex(*db);
  const double ms = std::chrono::duration<double, std::milli>(
                        std::chrono::steady_clock::now() - t0)
                        .count();
  if (st.ok()) {
    // The previous index is freed here, not by the worker whose search
    // drops the last reference to it (unmapping 1.4 GB stalled a worker's
    // MatchSets 0.44 s at 10 M frames): searches begun before the swap
    // end within milliseconds; past 2 s the last of them frees it.
    for (int i = 0; i < 200 && previous.use_count() > 1; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  std::weak_ptr<const Database> replaced = previous;
  previous.reset();
  // The previous index (freed just above, unless a search still holds it)
  // or a refused copy: its pages back to the system.
  const double trim_ms = TrimHeap();
  ++heap_trims_;
  if (st.ok() && !replaced.expired()) {
    // A search in flight still holds it: Poll trims once it is gone.
    replaced_ = std::move(replaced);
    trim_pending_ = true;
  }
  if (!st.ok()) {
    ++failures_;
    if (log_) {
      const std::shared_ptr<const Database> cur =
          service_ != nullptr ? service_->index() : nullptr;
      spdlog::error(
          "index reload ({}) failed: {}; still serving the previous index "
          "({} motions; heap trimmed in {:.1f} ms)",
          why, st.ToString(), cur != nullptr ? cur->num_motions() : 0, trim_ms);
    }
    return st;
  }
  loaded_ = id;
  ++reloads_;
  if (log_) {
    spdlog::info(
        "index reloaded ({}): {} ({} motions, {} frames) in {:.1f} ms; live "
        "sessions kept; heap trimmed in {:.1f} ms",
        why, path_, (*db)->num_motions(), (*db)->total_frames(), ms, trim_ms);
  }
  return Status::Ok();
}

bool IndexWatcher::Poll(bool auto_reload) {
  if (trim_pending_ && replaced_.expired()) {
    trim_pending_ = false;
    const double ms = TrimHeap();
    ++heap_trims_;
    if (log_) {
      spdlog::info(
          "the index the last reload replaced is gone (a search held it "
          "through the reload): heap trimmed in {:.1f} ms",
          ms);
    }
  }
  const FileIdentity now = StatFile(path_);
  if (now == attempted_) return false;
  if (log_) {
    if (!now.exists) {
      spdlog::warn("index file {} is gone; still serving the loaded copy",
                   path_);
    } else if (now.SameInode(loaded_)) {
      spdlog::warn(
          "index file {} was changed in place (same inode, {} -> {} bytes): "
          "serve holds a private copy and is unaffected; replace an index by "
          "rename (kinematch build --out does){}",
          path_, loaded_.size, now.size,
          auto_reload ? "; reloading" : "; SIGHUP reloads it");
    } else if (!auto_reload) {
      spdlog::info("index file {} was replaced; SIGHUP reloads it", path_);
    }
  }
  if (!auto_reload) {
    attempted_ = now;  // log each change once
    return false;
  }
  if (!now.exists) {
    attempted_ = now;
    return false;
  }
  return Reload("file changed").ok();
}

}  // namespace kinematch
