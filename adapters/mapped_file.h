// adapters/mapped_file.h: a whole file mapped read-only into memory.
//
// The index loader maps its file instead of reading it: the Database's
// columns point straight into the mapping (no parse, no copy), and the
// pages are shared with the page cache, so a restart of `serve` or a
// one-shot `query` costs a map and the checks. Populate::kAll
// (MAP_POPULATE, Linux) faults every page in at once, which is faster than
// faulting them one by one when every byte is read (a checksum pass);
// kOnTouch maps only the pages a reader touches (the kernel's fault-around
// maps up to 16 cached pages a fault), which is faster when most are never
// read (a one-shot query). A file of 2 MiB or more is mapped at a 2 MiB-
// aligned address and advised MADV_HUGEPAGE (Linux) before any page is
// touched: where the page cache holds it in 2 MiB folios (SaveIndex writes
// an index so; a cold file read through such a mapping is read ahead so),
// a fault maps 2 MiB at once. On the VM this is measured on, touching every
// page of the 66.8 MB 477 k-frame index then costs 1-1.5 ms against 60-100
// ms through small pages (docs/design.md, "Start fast").
//
// OpenRegularFile() and ReadRegularFile() are how every file the programs
// read is opened (indexes, keys, joint maps, motion files): open() with
// O_NONBLOCK, so that a FIFO or a device cannot block the open itself (a FIFO
// with no writer blocks a plain open() forever, whatever signal arrives),
// then fstat() on that descriptor (not on the name: the name may be renamed
// over between the two), and anything but a regular file is refused before a
// byte is read; O_NONBLOCK is then cleared.
//
// Thread safety: immutable after Open; read from any thread. The free
// functions are thread-safe.

#ifndef KINEMATCH_ADAPTERS_MAPPED_FILE_H_
#define KINEMATCH_ADAPTERS_MAPPED_FILE_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "core/status.h"

namespace kinematch {

// An open, read-only descriptor of a regular file (closed on destruction).
class RegularFile {
 public:
  RegularFile() = default;
  ~RegularFile();
  RegularFile(RegularFile&& other) noexcept;
  RegularFile& operator=(RegularFile&& other) noexcept;
  RegularFile(const RegularFile&) = delete;
  RegularFile& operator=(const RegularFile&) = delete;

  int fd() const { return fd_; }
  // Size, mode (st_mode) and owner as fstat() saw them at open.
  int64_t size() const { return size_; }
  unsigned mode() const { return mode_; }
  unsigned uid() const { return uid_; }

 private:
  friend StatusOr<RegularFile> OpenRegularFile(const std::string& path);
  int fd_ = -1;
  int64_t size_ = 0;
  unsigned mode_ = 0, uid_ = 0;
};

// NotFound if `path` cannot be opened; NotSupported "PATH: not a regular file
// (a FIFO)" for a FIFO, a directory, a device or a socket. Never blocks.
StatusOr<RegularFile> OpenRegularFile(const std::string& path);

// The whole of a regular file, opened as OpenRegularFile() does. A file over
// `max_bytes` is refused (NotSupported) from its fstat() size before anything
// is allocated, and the read stops at max_bytes + 1 bytes, so a file that
// grows while being read (or lies about its size) is refused too.
Status ReadRegularFile(const std::string& path, int64_t max_bytes,
                       std::string* contents);

class MappedFile {
 public:
  enum class Populate { kAll, kOnTouch };
  // As OpenRegularFile() (NotFound, NotSupported for a FIFO and the like),
  // IoError if it cannot be mapped.
  // An empty file maps to size() == 0 (data() is then a valid empty string).
  static StatusOr<std::shared_ptr<MappedFile>> Open(
      const std::string& path, Populate populate = Populate::kAll);
  // Maps an open file (its size as fstat() saw it at open); `path` names it
  // in the error. The mapping outlives `file`.
  static StatusOr<std::shared_ptr<MappedFile>> Map(
      const RegularFile& file, const std::string& path,
      Populate populate = Populate::kAll);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  const char* data() const { return data_; }
  size_t size() const { return size_; }

  // Whether the first 2 MiB of the file are mapped by one huge page (the
  // page cache holds them as one 2 MiB folio; see the class comment):
  // touches a byte at 0 and at 1 MiB, and says whether the second took no
  // page fault of this thread (getrusage). False for a smaller file, or
  // where that cannot be told.
  bool FirstHugePageMapped() const;

 private:
  MappedFile(const char* data, size_t size, bool mapped)
      : data_(data), size_(size), mapped_(mapped) {}
  const char* data_;
  size_t size_;
  bool mapped_;
};

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_MAPPED_FILE_H_
