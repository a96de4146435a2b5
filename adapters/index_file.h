// adapters/index_file.h: the kinematch index file (a built Database on disk).
//
// Layout (little-endian), documented for other readers in docs/index_format.md:
//   offset 0   8 bytes  magic "KMINDEX\0"
//          8   u32      format version (kIndexFormatVersion)
//         12   u32      flags (0)
//         16   u64      payload size in bytes
//         24   u32      CRC-32 (IEEE) of the payload
//         28   u32      reserved (0)
//         32   payload: options, then each motion (name, label, rates,
//              features, intervals with their arcs, segments), then the
//              k-means tree arrays.
// Every count read from the payload is checked against the bytes left before
// anything is allocated, so a corrupt or foreign file gives a clear error
// (never a crash or a huge allocation). Files are written to a temporary
// name beside the target and renamed into place, so a reader never sees a
// half-written index.
//
// Thread safety: the functions are reentrant; concurrent writers to the same
// path race on the final rename (the last one wins, both files are whole).

#ifndef KINEMATCH_ADAPTERS_INDEX_FILE_H_
#define KINEMATCH_ADAPTERS_INDEX_FILE_H_

#include <cstdint>
#include <memory>
#include <string>

#include "core/database.h"
#include "core/status.h"

namespace kinematch {

constexpr uint32_t kIndexFormatVersion = 3;

// REQUIRES: db.has_index().
Status SaveIndex(const Database& db, const std::string& path);

// Loads an index written by SaveIndex.
StatusOr<std::unique_ptr<Database>> LoadIndex(const std::string& path);

// In-memory forms (tests feed damaged bytes through these).
Status SerializeIndex(const Database& db, std::string* out);
StatusOr<std::unique_ptr<Database>> ParseIndex(const std::string& bytes,
                                               const std::string& name);

// CRC-32 (IEEE 802.3, reflected, as zlib's crc32).
uint32_t Crc32(const void* data, size_t size);

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_INDEX_FILE_H_
