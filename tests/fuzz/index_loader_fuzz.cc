// tests/fuzz/index_loader_fuzz.cc: libFuzzer harness for the index loader.
//
// Input: one mode byte, then the bytes of an index file. Mode bit 0 set
// "reseals" the bytes before loading: the header's file size, every
// in-bounds section's CRC-32C, the table's and the header's CRC-32C are
// recomputed as SaveIndex writes them, so mutations get past the checksums
// to the structural checks behind them (Database::FromColumns,
// KMeansTree::FromArrays), which must catch every inconsistency themselves.
// ParseIndex must give a database or an error; a database it gives must
// answer a search (its first motion as the query) without crashing, with
// hits that name its own motions.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "adapters/crc32c.h"
#include "adapters/index_file.h"
#include "core/database.h"
#include "tests/fuzz/fuzz_check.h"

namespace {

template <typename T>
T Get(const std::string& b, size_t at) {
  T v;
  std::memcpy(&v, b.data() + at, sizeof(T));
  return v;
}
template <typename T>
void Put(std::string* b, size_t at, T v) {
  std::memcpy(&(*b)[at], &v, sizeof(T));
}

// Recomputes what SaveIndex derives from the rest (layout: index_file.h).
void Reseal(std::string* b) {
  using namespace kinematch;
  if (b->size() < kIndexHeaderSize) return;
  Put<uint64_t>(b, 16, b->size());
  const uint32_t count = Get<uint32_t>(*b, 24);
  const uint64_t table = Get<uint64_t>(*b, 32);
  if (table == kIndexHeaderSize &&
      count <= (b->size() - table) / kIndexSectionEntrySize) {
    for (uint32_t k = 0; k < count; ++k) {
      const size_t e = table + k * kIndexSectionEntrySize;
      const uint64_t offset = Get<uint64_t>(*b, e + 8);
      const uint64_t size = Get<uint64_t>(*b, e + 16);
      if (offset <= b->size() && size <= b->size() - offset) {
        Put<uint32_t>(b, e + 24, Crc32c(b->data() + offset, size));
      }
    }
    Put<uint32_t>(b, 28,
                  Crc32c(b->data() + table, count * kIndexSectionEntrySize));
  }
  Put<uint32_t>(b, 60, Crc32c(b->data(), 60));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace kinematch;
  if (size == 0) return 0;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (data[0] & 1) Reseal(&bytes);
  StatusOr<std::unique_ptr<Database>> db = ParseIndex(bytes, "fuzz.kmi");
  if (!db.ok()) {
    fuzz::CheckError(db.status());
    return 0;
  }
  const Database& d = **db;
  KINEMATCH_FUZZ_CHECK(d.has_index());
  if (d.num_motions() == 0) return 0;
  SearchOptions search;
  search.top_k = 3;
  std::vector<Hit> hits = d.Search(d.motion(0), search, nullptr);
  KINEMATCH_FUZZ_CHECK(hits.size() <= 3);
  for (const Hit& h : hits) {
    KINEMATCH_FUZZ_CHECK(h.motion >= 0 && h.motion < d.num_motions());
  }
  return 0;
}
