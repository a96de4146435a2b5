// adapters/crc32c.h: CRC-32C (Castagnoli), the checksum of index files.
//
// Crc32c() uses the SSE4.2 crc32 instruction where the CPU has it (checked
// once at run time) and slicing-by-8 tables otherwise; Crc32cPortable() is
// the table version alone, the scalar reference the tests hold the fast one
// to. Both give the standard values (RFC 3720: "123456789" -> 0xE3069283).
// CRC-32C rather than zlib's CRC-32: it has the instruction, so checking
// every byte of a 60 MB index costs ~10 ms instead of ~40 ms (docs/results.md).
//
// Thread safety: pure functions.

#ifndef KINEMATCH_ADAPTERS_CRC32C_H_
#define KINEMATCH_ADAPTERS_CRC32C_H_

#include <cstddef>
#include <cstdint>

namespace kinematch {

uint32_t Crc32c(const void* data, size_t size);
uint32_t Crc32cPortable(const void* data, size_t size);
// Whether Crc32c() runs on the CPU instruction.
bool Crc32cIsHardware();

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_CRC32C_H_
