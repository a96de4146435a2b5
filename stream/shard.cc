// stream/shard.cc
#include "stream/shard.h"

#include <charconv>

namespace kinematch {

uint64_t Fnv1a64(std::string_view bytes) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

bool ShardSpec::Parse(std::string_view text, ShardSpec* out,
                      std::string* error) {
  auto fail = [&] {
    if (error) {
      *error = "shard must be I/N with 0 <= I < N <= 4096, e.g. 0/3";
    }
    return false;
  };
  const size_t slash = text.find('/');
  if (slash == std::string_view::npos) return fail();
  int i = -1, n = -1;
  const char* a = text.data();
  auto r1 = std::from_chars(a, a + slash, i);
  if (r1.ec != std::errc() || r1.ptr != a + slash) return fail();
  auto r2 = std::from_chars(a + slash + 1, a + text.size(), n);
  if (r2.ec != std::errc() || r2.ptr != a + text.size()) return fail();
  if (n < 1 || n > 4096 || i < 0 || i >= n) return fail();
  out->index = i;
  out->count = n;
  return true;
}

std::string ShardSpec::ToString() const {
  return std::to_string(index) + "/" + std::to_string(count);
}

}  // namespace kinematch
