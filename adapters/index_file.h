// adapters/index_file.h: the kinematch index file (a built Database on disk).
//
// Format 4 is columnar and loads without parsing: the file is mapped into
// memory and the Database's columns (features, intervals, their means and
// sampled arcs, segments, descriptors) point straight into the mapping.
// Layout (little-endian; docs/index_format.md has the full table):
//   offset 0   8 bytes  magic "KMINDEX\0"
//          8   u32      format version (kIndexFormatVersion)
//         12   u32      flags (0)
//         16   u64      file size in bytes
//         24   u32      number of sections
//         28   u32      CRC-32C of the section table
//         32   u64      offset of the section table (64)
//         40   20 bytes reserved (0)
//         60   u32      CRC-32C of bytes [0, 60)
//         64   section table: one 32-byte entry per section
//              {u32 id, u32 element size, u64 offset, u64 bytes, u32 CRC-32C,
//              u32 reserved}, then the sections, each at a multiple of 64.
// Sections 1-13 are required; section 14 (the writing build's version) and
// section 15 (the confidence calibration, core/confidence.h: u32 version 1,
// u32 null samples, u64 seed, u32 quantile count K, u32 reserved, K f32
// quantiles) are optional, so format-4 files written before them still
// load; an index without section 15 scores every hit kConfidenceUnknown.
// Load checks the header, the table, the sizes against the options, and
// every frame range and tree link against what it indexes
// (Database::FromColumns, KMeansTree::FromArrays), so a damaged or foreign
// file gives a clear error (never a crash or a huge allocation). The CRC-32C
// of every section is checked except, by default, the bulk value columns
// (92 % of the 477 k-frame index), as leveldb checks block checksums only
// with ReadOptions::verify_checksums: see IndexLoadOptions. Files are
// written to a temporary name beside the target and renamed into place, so
// a reader never sees a half-written index; a mapped index stays valid
// while it is replaced (rename keeps the old inode). As with any mapped
// file, truncating or rewriting the index in place under a running reader
// is not supported (the kernel raises SIGBUS on the lost pages): replace it
// with `kinematch build --out`, which renames.
//
// Thread safety: the functions are reentrant; concurrent writers to the same
// path race on the final rename (the last one wins, both files are whole).

#ifndef KINEMATCH_ADAPTERS_INDEX_FILE_H_
#define KINEMATCH_ADAPTERS_INDEX_FILE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/database.h"
#include "core/status.h"

namespace kinematch {

constexpr uint32_t kIndexFormatVersion = 4;
constexpr size_t kIndexHeaderSize = 64;
constexpr size_t kIndexSectionEntrySize = 32;
constexpr size_t kIndexSectionAlignment = 64;

// Section ids (the order they are written in).
enum class IndexSection : uint32_t {
  kOptions = 1,          // DatabaseOptions, packed fields (bytes)
  kMotions = 2,          // one 64-byte record per motion
  kStrings = 3,          // names and labels (bytes)
  kFeatures = 4,         // f32, frames x dims
  kIntervals = 5,        // i32 pairs (start, end), frames local to the motion
  kIntervalMeans = 6,    // f32, intervals x dims
  kIntervalSamples = 7,  // f32, intervals x tracks x kArcSamples x 3
  kSegments = 8,         // i32 pairs
  kSegmentDescriptors = 9,  // f32, segments x dims
  kTreeNodes = 10,          // i32 x 4 per node (KMeansTreeNode)
  kTreeCentroids = 11,      // f32, nodes x dims
  kTreePermutation = 12,    // i32, units
  kTreePoints = 13,         // f32, units x dims
  kWriter = 14,        // "kinematch <version>" of the writing build (optional)
  kCalibration = 15,   // confidence calibration (optional; bytes)
  kClipSketches = 16,  // f32, motions x kSketchFrames x dims (optional)
  kNeighbourRadii = 17,  // f32, motions x 2 (core/hubness.h; optional)
};

// The calibration section's layout version (its first u32): 2 stores the
// spread floor in the f32 after the quantile count (1 had a zero u32 there
// and scores raw distances; both load).
constexpr uint32_t kCalibrationSectionVersion = 2;

// The writer section holds at most this many printable ASCII bytes.
constexpr size_t kMaxIndexWriterBytes = 256;

struct IndexSectionEntry {
  uint32_t id = 0;
  uint32_t element_size = 0;
  uint64_t offset = 0;
  uint64_t size = 0;  // bytes
  uint32_t crc = 0;   // CRC-32C of the section's bytes
};

// REQUIRES: db.has_index().
Status SaveIndex(const Database& db, const std::string& path);

// How much of the file a load reads (docs/design.md, "Start fast").
struct IndexLoadOptions {
  // Always checked: the header, the section table, the CRC-32C of every
  // section that holds structure or orders candidates (options, motion
  // records, names, interval and segment ranges, the tree's nodes,
  // centroids and permutation, the writer), and every range and link; the
  // tree's points, which the votes read, must be finite. With
  // verify_checksums, also the CRC-32C of the bulk value columns (features,
  // interval arc samples, both descriptor columns, the tree's copy of the
  // unit descriptors): every byte
  // of the file. Without it most of those pages are not even read until a
  // search touches them; a damaged value there gives wrong or non-finite
  // distances (which the search skips), never a crash or an out-of-range
  // read. `query` and `info` check them with --verify; `build` (its own
  // output) and `serve` (LoadIndexCopy, long-running) always do.
  bool verify_checksums = false;

  // LoadIndex only, without verify_checksums: the sections that the load
  // or a search reads whole (the checked ones, the tree's points and the
  // interval means; 15 % of the 477 k-frame index) are read with pread
  // into private transparent huge pages, instead of being faulted in from
  // the mapping; the features, arc samples and segment descriptors stay
  // mapped. Where a page fault is dear (the VM this is measured on: 35-55
  // us a fault) that is several times faster (docs/design.md, "Start
  // fast"); where the kernel gives no huge pages the whole file is mapped,
  // as with false. The loaded database is the same either way.
  bool read_whole_sections = true;

  // Build the clip sketches' lower bound (Database::sketch_bound, the
  // sketch route's ring scan: principal axes, k-means cells and copies in
  // scan order) at load: about 15 ms of a one-shot `query` at 477 k frames,
  // about 0.3 s at 10 M. false: none, and every search scores each clip's
  // sketch instead (an offline search measured no slower), with the same
  // candidates unless the search sets a read budget
  // (SearchOptions::sketch_read_max, which only the ring scan reads). `serve`
  // builds it (its clip answer reads with a budget); `query` and `info` do not
  // (docs/design.md, "A query process without the sketch bound").
  bool sketch_bound = true;

  // Every combination is valid (one flag); here so that every options
  // struct can be checked alike.
  bool IsValid(std::string* error) const;

  static IndexLoadOptions Verified() {
    IndexLoadOptions o;
    o.verify_checksums = true;
    return o;
  }
};

// Maps and loads an index written by SaveIndex. Only with verify_checksums
// are the pages faulted in at once (MAP_POPULATE); otherwise the sections
// read whole are read into private memory (read_whole_sections) and a
// query maps only the pages of the other columns it reads. IoError if the
// file reads shorter than its mapping (changed while loading).
StatusOr<std::unique_ptr<Database>> LoadIndex(
    const std::string& path, const IndexLoadOptions& options = {});

// Where LoadIndexCopy keeps its copy.
struct IndexCopyOptions {
  // Linux: a sealed memfd that the kernel fills page cache to page cache
  // (sendfile), mapped read-only; else (false, or no memfd in the kernel)
  // anonymous memory that read() fills. Both are private to the process;
  // the memfd is 2.6x less CPU at 10 M frames on the development VM
  // (docs/operations.md, "Sizing").
  bool memfd = true;
  // Before either: anonymous memory in 2 MiB transparent huge pages, where
  // the kernel gives them on advice ("[always]" or "[madvise]") and the file
  // is 2 MiB or more. A large index in 4 KiB pages stalled `serve`'s
  // threads for milliseconds twice a second on the development VM
  // (docs/design.md, "The 10 M live tail").
  bool huge_pages = true;
};

// Copies the whole file into private memory (no mapping of the file) and
// loads it with every checksum verified, so that a later in-place change of
// the file (truncation, overwrite) cannot reach the database; costs one
// copy of the file (docs/design.md; resident, as VmRSS counts it), and
// keeps the interval derivatives level 1 reads
// (Database::ComputeIntervalDerivatives). For long-running readers
// (`serve`, and its reloads).
StatusOr<std::unique_ptr<Database>> LoadIndexCopy(const std::string& path);
StatusOr<std::unique_ptr<Database>> LoadIndexCopy(
    const std::string& path, const IndexCopyOptions& options);

// In-memory forms (tests feed damaged bytes through these; ParseIndex keeps
// its own copy of the bytes for the database's columns).
Status SerializeIndex(const Database& db, std::string* out);
StatusOr<std::unique_ptr<Database>> ParseIndex(
    const std::string& bytes, const std::string& name,
    const IndexLoadOptions& options = {});

// The section table of index bytes after checking the header and the
// table's own CRC (not the sections'); for tests and `kinematch info`.
StatusOr<std::vector<IndexSectionEntry>> ReadIndexSections(
    const char* data, size_t size, const std::string& name);

// The build that wrote an index: the writer section's text, e.g.
// "kinematch 0.1.0", or "" for a format-4 file written before the section
// existed (loaders ignore sections they do not know, so both kinds of file
// load in both kinds of build). Checks the header, the table and the
// section's CRC; a damaged, oversized or non-printable section is
// Corruption.
StatusOr<std::string> ReadIndexWriter(const char* data, size_t size,
                                      const std::string& name);
StatusOr<std::string> ReadIndexWriter(const std::string& path);

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_INDEX_FILE_H_
