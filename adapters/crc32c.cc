#include "adapters/crc32c.h"

#include <array>
#include <cstring>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <nmmintrin.h>
#define KINEMATCH_HAVE_SSE42_CRC 1
#endif

namespace kinematch {

namespace {

// Reflected Castagnoli polynomial.
constexpr uint32_t kPoly = 0x82F63B78u;

using Tables = std::array<std::array<uint32_t, 256>, 8>;

const Tables& SlicingTables() {
  static const Tables tables = [] {
    Tables t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? kPoly ^ (c >> 1) : c >> 1;
      t[0][i] = c;
    }
    for (uint32_t i = 0; i < 256; ++i) {
      for (int s = 1; s < 8; ++s)
        t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFF];
    }
    return t;
  }();
  return tables;
}

#ifdef KINEMATCH_HAVE_SSE42_CRC
// The crc32 instruction has a latency of 3 cycles and a throughput of one
// per cycle, so one dependent chain runs at a third of the speed the unit
// allows. Long inputs are done 3 x kBlock bytes at a time as three
// independent chains, joined with the CRC's linearity:
//   raw(r, X || Y) = Shift(raw(r, X)) ^ raw(0, Y)   for |Y| = kBlock,
// where Shift multiplies by x^(8 kBlock) mod P (four 256-entry tables).
constexpr size_t kBlock = 4096;

__attribute__((target("sse4.2"))) uint32_t RawSse42(uint32_t crc,
                                                    const unsigned char* p,
                                                    size_t size) {
  uint64_t c = crc;
  while (size >= 8) {
    uint64_t v;
    std::memcpy(&v, p, 8);
    c = _mm_crc32_u64(c, v);
    p += 8;
    size -= 8;
  }
  while (size-- > 0) c = _mm_crc32_u8(static_cast<uint32_t>(c), *p++);
  return static_cast<uint32_t>(c);
}

struct ShiftTables {
  uint32_t t[4][256];
};

__attribute__((target("sse4.2"))) ShiftTables MakeShiftTables() {
  // Image of each register bit after kBlock zero bytes, then per-byte tables.
  uint32_t image[32];
  for (int i = 0; i < 32; ++i) {
    uint64_t c = uint64_t{1} << i;
    for (size_t k = 0; k < kBlock / 8; ++k) c = _mm_crc32_u64(c, 0);
    image[i] = static_cast<uint32_t>(c);
  }
  ShiftTables s{};
  for (int b = 0; b < 4; ++b) {
    for (uint32_t v = 0; v < 256; ++v) {
      uint32_t x = 0;
      for (int bit = 0; bit < 8; ++bit) {
        if (v & (1u << bit)) x ^= image[8 * b + bit];
      }
      s.t[b][v] = x;
    }
  }
  return s;
}

uint32_t Shift(const ShiftTables& s, uint32_t r) {
  return s.t[0][r & 0xFF] ^ s.t[1][(r >> 8) & 0xFF] ^ s.t[2][(r >> 16) & 0xFF] ^
         s.t[3][r >> 24];
}

__attribute__((target("sse4.2"))) uint32_t Crc32cSse42(const unsigned char* p,
                                                       size_t size) {
  uint32_t crc = 0xFFFFFFFFu;
  if (size >= 3 * kBlock) {
    static const ShiftTables tables = MakeShiftTables();
    while (size >= 3 * kBlock) {
      uint64_t a = crc, b = 0, c = 0;
      for (size_t i = 0; i < kBlock; i += 8) {
        uint64_t x, y, z;
        std::memcpy(&x, p + i, 8);
        std::memcpy(&y, p + kBlock + i, 8);
        std::memcpy(&z, p + 2 * kBlock + i, 8);
        a = _mm_crc32_u64(a, x);
        b = _mm_crc32_u64(b, y);
        c = _mm_crc32_u64(c, z);
      }
      crc = Shift(tables, Shift(tables, static_cast<uint32_t>(a)) ^
                              static_cast<uint32_t>(b)) ^
            static_cast<uint32_t>(c);
      p += 3 * kBlock;
      size -= 3 * kBlock;
    }
  }
  return RawSse42(crc, p, size) ^ 0xFFFFFFFFu;
}

bool CpuHasSse42() {
  static const bool has = __builtin_cpu_supports("sse4.2");
  return has;
}
#endif

}  // namespace

uint32_t Crc32cPortable(const void* data, size_t size) {
  // Slicing-by-8 (Intel's method): eight table lookups per 8 bytes.
  const Tables& t = SlicingTables();
  uint32_t crc = 0xFFFFFFFFu;
  const auto* p = static_cast<const unsigned char*>(data);
  while (size >= 8) {
    uint32_t lo, hi;
    std::memcpy(&lo, p, 4);
    std::memcpy(&hi, p + 4, 4);
    lo ^= crc;  // little-endian hosts (x86-64, aarch64)
    crc = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^
          t[4][lo >> 24] ^ t[3][hi & 0xFF] ^ t[2][(hi >> 8) & 0xFF] ^
          t[1][(hi >> 16) & 0xFF] ^ t[0][hi >> 24];
    p += 8;
    size -= 8;
  }
  while (size-- > 0) crc = t[0][(crc ^ *p++) & 0xFF] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFu;
}

bool Crc32cIsHardware() {
#ifdef KINEMATCH_HAVE_SSE42_CRC
  return CpuHasSse42();
#else
  return false;
#endif
}

uint32_t Crc32c(const void* data, size_t size) {
#ifdef KINEMATCH_HAVE_SSE42_CRC
  if (CpuHasSse42())
    return Crc32cSse42(static_cast<const unsigned char*>(data), size);
#endif
  return Crc32cPortable(data, size);
}

}  // namespace kinematch
