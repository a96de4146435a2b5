#include "adapters/mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <utility>

#include "adapters/text_scanner.h"

namespace kinematch {

RegularFile::~RegularFile() {
  if (fd_ >= 0) ::close(fd_);
}

RegularFile::RegularFile(RegularFile&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      size_(other.size_),
      mode_(other.mode_),
      uid_(other.uid_) {}

RegularFile& RegularFile::operator=(RegularFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    size_ = other.size_;
    mode_ = other.mode_;
    uid_ = other.uid_;
  }
  return *this;
}

StatusOr<RegularFile> OpenRegularFile(const std::string& path) {
  RegularFile f;
  // O_NONBLOCK: opening a FIFO with no writer returns at once instead of
  // blocking (and a device's open cannot wait for a carrier).
  f.fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (f.fd_ < 0) {
    return Status::NotFound(path + ": cannot open (" + std::strerror(errno) +
                            ")");
  }
  struct stat st;
  if (::fstat(f.fd_, &st) != 0) {
    return Status::IoError(path + ": cannot stat (" + std::strerror(errno) +
                           ")");
  }
  if (!S_ISREG(st.st_mode)) {
    return Status::NotSupported(path + ": not a regular file (" +
                                FileTypeName(st.st_mode) + ")");
  }
  const int flags = ::fcntl(f.fd_, F_GETFL);
  if (flags < 0 || ::fcntl(f.fd_, F_SETFL, flags & ~O_NONBLOCK) != 0) {
    return Status::IoError(path + ": cannot clear O_NONBLOCK (" +
                           std::strerror(errno) + ")");
  }
  f.size_ = static_cast<int64_t>(st.st_size);
  f.mode_ = static_cast<unsigned>(st.st_mode);
  f.uid_ = static_cast<unsigned>(st.st_uid);
  return f;
}

Status ReadRegularFile(const std::string& path, int64_t max_bytes,
                       std::string* contents) {
  StatusOr<RegularFile> f = OpenRegularFile(path);
  if (!f.ok()) return f.status();
  const auto over = [&](const std::string& size) {
    return Status::NotSupported(path + ": " + size +
                                " bytes is over the limit of " +
                                std::to_string(max_bytes));
  };
  if (f->size() > max_bytes) return over(std::to_string(f->size()));
  // The size may change (or be wrong, /proc): read until EOF, at most
  // max_bytes + 1 bytes; the buffer grows only past the fstat() size.
  contents->assign(static_cast<size_t>(f->size()), '\0');
  size_t got = 0;
  const size_t limit = static_cast<size_t>(max_bytes) + 1;
  while (got < limit) {
    char probe[4096];
    const bool in_buffer = got < contents->size();
    char* dst = in_buffer ? contents->data() + got : probe;
    const size_t room = std::min(
        limit - got, in_buffer ? contents->size() - got : sizeof(probe));
    const ssize_t n = ::read(f->fd(), dst, room);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      contents->clear();
      return Status::IoError(path + ": cannot read (" + std::strerror(errno) +
                             ")");
    }
    if (n == 0) break;
    if (!in_buffer) {
      contents->resize(got);
      contents->append(probe, static_cast<size_t>(n));
    }
    got += static_cast<size_t>(n);
  }
  if (got > static_cast<size_t>(max_bytes)) {
    contents->clear();
    return over("more than " + std::to_string(max_bytes));
  }
  contents->resize(got);
  return Status::Ok();
}

StatusOr<std::shared_ptr<MappedFile>> MappedFile::Open(const std::string& path,
                                                       Populate populate) {
  StatusOr<RegularFile> file = OpenRegularFile(path);
  if (!file.ok()) return file.status();
  return Map(*file, path, populate);
}

#if defined(__linux__) && !defined(MADV_POPULATE_READ)
#define MADV_POPULATE_READ 22  // Linux 5.14 (older kernels: EINVAL)
#endif

namespace {

constexpr size_t kHugePage = size_t{2} << 20;

// Maps `size` bytes of fd read-only at a kHugePage-aligned address (a
// reservation of size + kHugePage, the file mapped over its aligned part,
// the slack returned), so that a file offset that is a multiple of 2 MiB
// is too in memory: where the page cache holds the file in 2 MiB folios a
// fault maps a whole one (a PMD). MAP_FAILED on failure.
void* MapAligned(int fd, size_t size) {
  void* reserved = ::mmap(nullptr, size + kHugePage, PROT_NONE,
                          MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (reserved == MAP_FAILED) return MAP_FAILED;
  const uintptr_t r = reinterpret_cast<uintptr_t>(reserved);
  const uintptr_t at = (r + kHugePage - 1) & ~(kHugePage - 1);
  void* p = ::mmap(reinterpret_cast<void*>(at), size, PROT_READ,
                   MAP_PRIVATE | MAP_FIXED, fd, 0);
  const int err = errno;
  if (p == MAP_FAILED) {
    ::munmap(reserved, size + kHugePage);
    errno = err;
    return MAP_FAILED;
  }
  // The slack on either side, in whole pages (mmap rounds lengths up).
  const size_t page = static_cast<size_t>(::sysconf(_SC_PAGESIZE));
  const uintptr_t reserved_end =
      r + (size + kHugePage + page - 1) / page * page;
  const uintptr_t end = at + (size + page - 1) / page * page;
  if (at > r) ::munmap(reserved, at - r);
  if (reserved_end > end) {
    ::munmap(reinterpret_cast<void*>(end), reserved_end - end);
  }
  return p;
}

}  // namespace

StatusOr<std::shared_ptr<MappedFile>> MappedFile::Map(const RegularFile& file,
                                                      const std::string& path,
                                                      Populate populate) {
  const size_t size = static_cast<size_t>(file.size());
  if (size == 0) {
    return std::shared_ptr<MappedFile>(new MappedFile("", 0, false));
  }
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (size >= kHugePage) {
    void* p = MapAligned(file.fd(), size);
    if (p == MAP_FAILED) {
      return Status::IoError(path + ": cannot map (" + std::strerror(errno) +
                             ")");
    }
    // Advised before any page is touched (a fault before it maps small
    // pages, and a cold read ahead fills 2 MiB folios only for it).
    ::madvise(p, size, MADV_HUGEPAGE);
    if (populate == Populate::kAll &&
        ::madvise(p, size, MADV_POPULATE_READ) != 0) {
      // A kernel before 5.14: fault each page in (what MAP_POPULATE did).
      const size_t page = static_cast<size_t>(::sysconf(_SC_PAGESIZE));
      const volatile char* bytes = static_cast<const char*>(p);
      for (size_t at = 0; at < size; at += page) (void)bytes[at];
    }
    return std::shared_ptr<MappedFile>(
        new MappedFile(static_cast<const char*>(p), size, true));
  }
#endif
  int flags = MAP_PRIVATE;
#ifdef MAP_POPULATE
  if (populate == Populate::kAll) flags |= MAP_POPULATE;
#else
  (void)populate;
#endif
  void* p = ::mmap(nullptr, size, PROT_READ, flags, file.fd(), 0);
  const int err = errno;  // closing `file` after this keeps the mapping
  if (p == MAP_FAILED) {
    return Status::IoError(path + ": cannot map (" + std::strerror(err) + ")");
  }
  return std::shared_ptr<MappedFile>(
      new MappedFile(static_cast<const char*>(p), size, true));
}

bool MappedFile::FirstHugePageMapped() const {
#if defined(__linux__) && defined(RUSAGE_THREAD)
  if (size_ < kHugePage) return false;
  struct rusage before, after;
  volatile char sink = data_[0];  // maps the first page (or 2 MiB)
  if (::getrusage(RUSAGE_THREAD, &before) != 0) return false;
  sink = data_[kHugePage / 2];  // past the 64 KiB a fault maps around
  (void)sink;
  if (::getrusage(RUSAGE_THREAD, &after) != 0) return false;
  return after.ru_minflt == before.ru_minflt &&
         after.ru_majflt == before.ru_majflt;
#else
  return false;
#endif
}

MappedFile::~MappedFile() {
  if (mapped_) ::munmap(const_cast<char*>(data_), size_);
}

}  // namespace kinematch
