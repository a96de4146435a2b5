#include "adapters/mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace kinematch {

StatusOr<std::shared_ptr<MappedFile>> MappedFile::Open(const std::string& path,
                                                       Populate populate) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    return Status::NotFound(path + ": cannot open (" + std::strerror(errno) +
                            ")");
  }
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    const int err = errno;
    ::close(fd);
    return Status::IoError(
        path + ": not a regular file" +
        (err != 0 ? std::string(" (") + std::strerror(err) + ")" : ""));
  }
  const size_t size = static_cast<size_t>(st.st_size);
  if (size == 0) {
    ::close(fd);
    return std::shared_ptr<MappedFile>(new MappedFile("", 0, false));
  }
  int flags = MAP_PRIVATE;
#ifdef MAP_POPULATE
  if (populate == Populate::kAll) flags |= MAP_POPULATE;
#else
  (void)populate;
#endif
  void* p = ::mmap(nullptr, size, PROT_READ, flags, fd, 0);
  const int err = errno;
  ::close(fd);  // the mapping keeps the file
  if (p == MAP_FAILED) {
    return Status::IoError(path + ": cannot map (" + std::strerror(err) + ")");
  }
  return std::shared_ptr<MappedFile>(
      new MappedFile(static_cast<const char*>(p), size, true));
}

MappedFile::~MappedFile() {
  if (mapped_) ::munmap(const_cast<char*>(data_), size_);
}

}  // namespace kinematch
