// stream/shard.h: which `serve --shard I/N` owns a session.
//
// A session belongs to shard Fnv1a64(name) mod N, where name is the session
// name's bytes as they appear in the topic "frame.<name>" (no terminator, no
// normalisation) and Fnv1a64 is the 64-bit FNV-1a hash (offset basis
// 0xcbf29ce484222325, prime 0x100000001b3). The hash is part of the
// deployment contract (docs/operations.md): a site may compute it in any
// language to know which shard serves a session. Example: "bench0" with N = 3
// is shard 2 (tests/stream/shard_test.cc checks published FNV-1a vectors).
//
// Thread safety: pure functions and a value type.

#ifndef KINEMATCH_STREAM_SHARD_H_
#define KINEMATCH_STREAM_SHARD_H_

#include <cstdint>
#include <string>
#include <string_view>

namespace kinematch {

uint64_t Fnv1a64(std::string_view bytes);

struct ShardSpec {
  int index = 0;  // I in [0, count)
  int count = 1;  // N >= 1; 1 = unsharded (owns every session)

  // Parses "I/N" (0 <= I < N <= 4096); false with *error set otherwise.
  static bool Parse(std::string_view text, ShardSpec* out, std::string* error);
  bool sharded() const { return count > 1; }
  bool Owns(std::string_view session) const {
    return count <= 1 || Fnv1a64(session) % static_cast<uint64_t>(count) ==
                             static_cast<uint64_t>(index);
  }
  std::string ToString() const;
};

// The shard of `session` among `count`.
inline int ShardOf(std::string_view session, int count) {
  return count <= 1 ? 0
                    : static_cast<int>(Fnv1a64(session) %
                                       static_cast<uint64_t>(count));
}

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_SHARD_H_
