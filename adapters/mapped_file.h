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
// read (a one-shot query).
//
// Thread safety: immutable after Open; read from any thread.

#ifndef KINEMATCH_ADAPTERS_MAPPED_FILE_H_
#define KINEMATCH_ADAPTERS_MAPPED_FILE_H_

#include <cstddef>
#include <memory>
#include <string>

#include "core/status.h"

namespace kinematch {

class MappedFile {
 public:
  enum class Populate { kAll, kOnTouch };
  // NotFound if the file cannot be opened, IoError if it cannot be mapped.
  // An empty file maps to size() == 0 (data() is then a valid empty string).
  static StatusOr<std::shared_ptr<MappedFile>> Open(
      const std::string& path, Populate populate = Populate::kAll);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  const char* data() const { return data_; }
  size_t size() const { return size_; }

 private:
  MappedFile(const char* data, size_t size, bool mapped)
      : data_(data), size_(size), mapped_(mapped) {}
  const char* data_;
  size_t size_;
  bool mapped_;
};

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_MAPPED_FILE_H_
