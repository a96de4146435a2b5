#include "adapters/index_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#ifdef __linux__
#include <sys/sendfile.h>
#endif
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>
#include <type_traits>
#include <vector>

#include "adapters/crc32c.h"
#include "adapters/mapped_file.h"
#include "adapters/version.h"
#include "core/confidence.h"
#include "core/kmeans_tree.h"

namespace kinematch {

namespace {

constexpr char kMagic[8] = {'K', 'M', 'I', 'N', 'D', 'E', 'X', '\0'};

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the index file is little-endian and mapped as is");

// --- writing ---------------------------------------------------------------

class Writer {
 public:
  explicit Writer(std::string* out) : out_(out) {}
  template <typename T>
  void Pod(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_->append(reinterpret_cast<const char*>(&v), sizeof(T));
  }

 private:
  std::string* out_;
};

// --- reading ---------------------------------------------------------------

// Bounds-checked reader over the options section. Every failure records the
// byte offset and what was being read; later reads are no-ops.
class Reader {
 public:
  Reader(const char* data, size_t size, std::string name)
      : data_(data), size_(size), name_(std::move(name)) {}

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  void Fail(const std::string& what) {
    if (!ok()) return;
    std::ostringstream s;
    s << name_ << ": corrupt index options at byte " << pos_ << ": " << what;
    error_ = s.str();
  }

  template <typename T>
  T Pod(const char* what) {
    T v{};
    if (!ok()) return v;
    if (size_ - pos_ < sizeof(T)) {
      Fail(std::string("truncated reading ") + what);
      return v;
    }
    std::memcpy(&v, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  bool AtEnd() const { return pos_ == size_; }

 private:
  const char* data_;
  size_t size_;
  size_t pos_ = 0;
  std::string name_;
  std::string error_;
};

void WriteOptions(Writer* w, const DatabaseOptions& o) {
  w->Pod<int32_t>(static_cast<int32_t>(o.normalize.feature_set));
  w->Pod(o.normalize.fps);
  w->Pod(o.normalize.root_weight);
  w->Pod(o.ki.tau);
  w->Pod<int32_t>(o.ki.min_frames);
  w->Pod<int32_t>(o.ki.max_frames);
  w->Pod<uint8_t>(o.ki.refine_with_lm ? 1 : 0);
  w->Pod(o.segmenter.range);
  w->Pod(o.segment_min_seconds);
  w->Pod(o.segmenter.sigma_floor);
  w->Pod<int32_t>(o.tree.branching);
  w->Pod<int32_t>(o.tree.leaf_size);
  w->Pod<int32_t>(static_cast<int32_t>(o.index_unit));
  w->Pod(o.interval_max_seconds);
  w->Pod(o.normalize.turn_seconds);  // appended; see ReadOptions
  w->Pod(o.normalize.turn_weight);
  w->Pod(o.normalize.turn_rate_cap);  // appended after them
}

DatabaseOptions ReadOptions(Reader* r) {
  DatabaseOptions o;
  const int32_t set = r->Pod<int32_t>("feature set");
  if (r->ok() && (set < 0 || set > static_cast<int32_t>(FeatureSet::kAll))) {
    r->Fail("unknown feature set " + std::to_string(set));
  }
  o.normalize.feature_set = static_cast<FeatureSet>(set);
  o.normalize.fps = r->Pod<double>("feature fps");
  o.normalize.root_weight = r->Pod<float>("root weight");
  o.ki.tau = r->Pod<double>("tau");
  o.ki.min_frames = r->Pod<int32_t>("KI min frames");
  o.ki.max_frames = r->Pod<int32_t>("KI max frames");
  o.ki.refine_with_lm = r->Pod<uint8_t>("KI refine flag") != 0;
  o.segmenter.range = r->Pod<double>("segment range");
  o.segment_min_seconds = r->Pod<double>("segment min seconds");
  o.segmenter.sigma_floor = r->Pod<double>("segment sigma floor");
  o.tree.branching = r->Pod<int32_t>("tree branching");
  o.tree.leaf_size = r->Pod<int32_t>("tree leaf size");
  const int32_t unit = r->Pod<int32_t>("index unit");
  if (r->ok() && unit != 0 && unit != 1) {
    r->Fail("unknown index unit " + std::to_string(unit));
  }
  o.index_unit = static_cast<DatabaseOptions::IndexUnit>(unit);
  o.interval_max_seconds = r->Pod<double>("interval max seconds");
  // Appended fields: an index written before them has the per-frame yaw
  // rate at weight 1 (turn_seconds 0, turn_weight 1), which is what its
  // queries must be analysed with.
  o.normalize.turn_seconds = 0;
  o.normalize.turn_weight = 1.0f;
  if (r->ok() && !r->AtEnd()) {
    o.normalize.turn_seconds = r->Pod<double>("turn seconds");
    o.normalize.turn_weight = r->Pod<float>("turn weight");
  }
  // Appended after them: a file written before it has no cap on the
  // heading rate.
  o.normalize.turn_rate_cap = 0;
  if (r->ok() && !r->AtEnd()) {
    o.normalize.turn_rate_cap = r->Pod<double>("turn rate cap");
  }
  std::string error;
  if (r->ok() && !o.IsValid(&error)) r->Fail("options: " + error);
  return o;
}

// One motion in the kMotions section (64 bytes, naturally aligned).
struct MotionRecord {
  uint64_t strings_offset;  // name then label in kStrings
  double source_fps;
  int64_t frame_begin;
  uint32_t name_size;
  uint32_t label_size;
  int32_t source_frames;
  int32_t num_frames;
  int32_t interval_begin;
  int32_t num_intervals;
  int32_t segment_begin;
  int32_t num_segments;
  float body_size;
  uint32_t reserved;
};
static_assert(sizeof(MotionRecord) == 64, "MotionRecord is 64 bytes on disk");
static_assert(sizeof(FrameRange) == 8, "FrameRange is two i32 on disk");
static_assert(sizeof(KMeansTreeNode) == 16,
              "KMeansTreeNode is four i32 on disk");

// A motion's extent between its MotionRecord (on disk) and its
// MotionExtent (in the database): the fields both have, by name.
template <typename From, typename To>
void CopyExtent(const From& from, To* to) {
  to->frame_begin = from.frame_begin;
  to->num_frames = from.num_frames;
  to->interval_begin = from.interval_begin;
  to->num_intervals = from.num_intervals;
  to->segment_begin = from.segment_begin;
  to->num_segments = from.num_segments;
  to->body_size = from.body_size;
}

template <typename T>
void PutAt(std::string* out, size_t at, T v) {
  std::memcpy(&(*out)[at], &v, sizeof(T));
}
template <typename T>
T GetAt(const char* data, size_t at) {
  T v;
  std::memcpy(&v, data + at, sizeof(T));
  return v;
}

struct SectionSpec {
  IndexSection id;
  uint32_t element_size;
  const char* name;
  bool required = true;  // files written before it existed lack it
};
constexpr SectionSpec kSections[] = {
    {IndexSection::kOptions, 1, "options"},
    {IndexSection::kMotions, sizeof(MotionRecord), "motions"},
    {IndexSection::kStrings, 1, "strings"},
    {IndexSection::kFeatures, 4, "features"},
    {IndexSection::kIntervals, 8, "intervals"},
    {IndexSection::kIntervalMeans, 4, "interval means"},
    {IndexSection::kIntervalSamples, 4, "interval samples"},
    {IndexSection::kSegments, 8, "segments"},
    {IndexSection::kSegmentDescriptors, 4, "segment descriptors"},
    {IndexSection::kTreeNodes, sizeof(KMeansTreeNode), "tree nodes"},
    {IndexSection::kTreeCentroids, 4, "tree centroids"},
    {IndexSection::kTreePermutation, 4, "tree permutation"},
    {IndexSection::kTreePoints, 4, "tree points"},
    {IndexSection::kWriter, 1, "writer", false},
    {IndexSection::kCalibration, 1, "confidence calibration", false},
    {IndexSection::kClipSketches, 4, "clip sketches", false},
    {IndexSection::kNeighbourRadii, 4, "neighbour radii", false},
};
constexpr size_t kNumSections = sizeof(kSections) / sizeof(kSections[0]);
// The optional sections' slots in kSections, written last (each only when
// the database has it).
constexpr size_t kCalibrationSlot = 14;
constexpr size_t kSketchSlot = 15;
constexpr size_t kRadiiSlot = 16;
static_assert(kSections[kCalibrationSlot].id == IndexSection::kCalibration);
static_assert(kSections[kSketchSlot].id == IndexSection::kClipSketches);
static_assert(kSections[kRadiiSlot].id == IndexSection::kNeighbourRadii);
static_assert(kNumSections == kRadiiSlot + 1);

// The value columns whose CRC-32C only IndexLoadOptions::verify_checksums
// checks: nothing in them is a size, an offset or a link, and a damaged
// float there gives a wrong or non-finite distance, which the search skips
// (the tree's points must also be finite, KMeansTree::FromArrays). The
// votes that order the candidates read the descriptors from the tree's
// points (core/search.cc), not from these columns.
bool IsBulkSection(uint32_t id) {
  switch (static_cast<IndexSection>(id)) {
    case IndexSection::kFeatures:
    case IndexSection::kIntervalMeans:
    case IndexSection::kIntervalSamples:
    case IndexSection::kSegmentDescriptors:
    case IndexSection::kTreePoints:
      return true;
    default:
      return false;
  }
}

Status CrcMismatch(const IndexSectionEntry& e, const std::string& name) {
  return Status::Corruption(name + ": checksum mismatch in section " +
                            std::to_string(e.id) + " (bytes " +
                            std::to_string(e.offset) + "-" +
                            std::to_string(e.offset + e.size) + ")");
}

// Where a loaded file's bytes are: `file` holds them all (a mapping or a
// copy), except the ranges that LoadIndex read into memory of its own
// (ReadWholeSections), which are read from there instead.
struct IndexBytes {
  struct Range {
    uint64_t offset, size;  // in the file
    const char* data;       // its bytes
  };
  const char* file = nullptr;
  std::vector<Range> read;  // disjoint

  // The bytes of `e` (within the file: ReadIndexSections checked).
  const char* At(const IndexSectionEntry& e) const {
    for (const Range& r : read) {
      if (e.offset >= r.offset && e.offset + e.size <= r.offset + r.size) {
        return r.data + (e.offset - r.offset);
      }
    }
    return file + e.offset;
  }
};

// Per entry of `table`: whether its CRC-32C matches, for the sections
// `load` checks (the others: true). Over 16 MiB to check, on two threads,
// whole sections each (largest first, to the less loaded): at 10 M frames
// the first pass over a fresh copy is most of the check (docs/operations.md).
std::vector<char> CheckCrcs(const IndexBytes& data,
                            const std::vector<IndexSectionEntry>& table,
                            const IndexLoadOptions& load) {
  std::vector<char> ok(table.size(), 1);
  std::vector<size_t> todo;
  uint64_t bytes = 0;
  for (size_t t = 0; t < table.size(); ++t) {
    if (load.verify_checksums || !IsBulkSection(table[t].id)) {
      todo.push_back(t);
      bytes += table[t].size;
    }
  }
  auto check = [&](const std::vector<size_t>& which) {
    for (size_t t : which) {
      const IndexSectionEntry& e = table[t];
      ok[t] = Crc32c(data.At(e), e.size) == e.crc;
    }
  };
  constexpr uint64_t kParallelBytes = uint64_t{16} << 20;
  if (bytes < kParallelBytes) {
    check(todo);
    return ok;
  }
  std::sort(todo.begin(), todo.end(),
            [&](size_t a, size_t b) { return table[a].size > table[b].size; });
  std::vector<size_t> bins[2];
  uint64_t load_of[2] = {0, 0};
  for (size_t t : todo) {
    const int b = load_of[0] <= load_of[1] ? 0 : 1;
    bins[b].push_back(t);
    load_of[b] += table[t].size;
  }
  std::thread other([&] { check(bins[1]); });
  check(bins[0]);
  other.join();
  return ok;
}

// The file as pieces: the header and table, and each section's bytes (small
// ones owned here, the columns borrowed from the database), with offsets.
struct FileLayout {
  std::string head;  // header + section table + padding to the first section
  // options, motion records, strings, writer, calibration
  std::string small[5];
  struct Piece {
    const char* data;
    size_t size;
    size_t offset;
    size_t slot;  // in kSections
  };
  std::vector<Piece> pieces;  // in file order
  size_t file_size = 0;
};

template <typename T>
FileLayout::Piece PieceOf(Span<T> v) {
  return {reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T), 0, 0};
}

size_t AlignUp(size_t n) {
  return (n + kIndexSectionAlignment - 1) / kIndexSectionAlignment *
         kIndexSectionAlignment;
}

void LayOut(const Database& db, FileLayout* f) {
  {
    Writer w(&f->small[0]);
    WriteOptions(&w, db.options());
  }
  std::string& motions = f->small[1];
  std::string& strings = f->small[2];
  for (int id = 0; id < db.num_motions(); ++id) {
    const MotionInfo& info = db.info(id);
    const MotionExtent& e = db.extent(id);
    MotionRecord r{};
    r.strings_offset = strings.size();
    r.source_fps = info.source_fps;
    r.name_size = static_cast<uint32_t>(info.name.size());
    r.label_size = static_cast<uint32_t>(info.label.size());
    r.source_frames = info.source_frames;
    CopyExtent(e, &r);
    strings += info.name;
    strings += info.label;
    motions.append(reinterpret_cast<const char*>(&r), sizeof(r));
  }
  f->small[3] = std::string("kinematch ") + KinematchVersion();
  const Database::Columns& c = db.columns();
  const KMeansTree& tree = *db.tree();
  f->pieces = {PieceOf(Span<char>(f->small[0].data(), f->small[0].size())),
               PieceOf(Span<char>(f->small[1].data(), f->small[1].size())),
               PieceOf(Span<char>(f->small[2].data(), f->small[2].size())),
               PieceOf(c.features),
               PieceOf(c.intervals),
               PieceOf(c.interval_means),
               PieceOf(c.interval_samples),
               PieceOf(c.segments),
               PieceOf(c.segment_descriptors),
               PieceOf(Span<KMeansTreeNode>(tree.nodes())),
               PieceOf(Span<float>(tree.centroids())),
               PieceOf(Span<int>(tree.permutation())),
               PieceOf(Span<float>(tree.points())),
               PieceOf(Span<char>(f->small[3].data(), f->small[3].size()))};
  for (size_t k = 0; k < f->pieces.size(); ++k) f->pieces[k].slot = k;
  // The calibration (last in kSections) only when the database has one.
  if (const ConfidenceCalibration* cal = db.calibration(); cal != nullptr) {
    Writer w(&f->small[4]);
    w.Pod<uint32_t>(kCalibrationSectionVersion);
    w.Pod<uint32_t>(cal->samples());
    w.Pod<uint64_t>(cal->seed());
    w.Pod<uint32_t>(static_cast<uint32_t>(cal->quantiles().size()));
    w.Pod<float>(cal->spread_floor());
    for (float q : cal->quantiles()) w.Pod(q);
    f->pieces.push_back(
        PieceOf(Span<char>(f->small[4].data(), f->small[4].size())));
    f->pieces.back().slot = kCalibrationSlot;
  }
  if (!db.sketches().empty()) {
    f->pieces.push_back(PieceOf(db.sketches()));
    f->pieces.back().slot = kSketchSlot;
  }
  if (db.has_neighbour_radii()) {
    f->pieces.push_back(PieceOf(Span<float>(db.neighbour_radii())));
    f->pieces.back().slot = kRadiiSlot;
  }
  const size_t sections = f->pieces.size();
  const size_t table = kIndexHeaderSize;
  size_t at = AlignUp(table + sections * kIndexSectionEntrySize);
  for (FileLayout::Piece& p : f->pieces) {
    p.offset = at;
    at = AlignUp(at + p.size);
  }
  f->file_size = at;
  std::string& h = f->head;
  h.assign(f->pieces[0].offset, '\0');
  std::memcpy(&h[0], kMagic, sizeof(kMagic));
  PutAt<uint32_t>(&h, 8, kIndexFormatVersion);
  PutAt<uint32_t>(&h, 12, 0);
  PutAt<uint64_t>(&h, 16, f->file_size);
  PutAt<uint32_t>(&h, 24, static_cast<uint32_t>(sections));
  PutAt<uint64_t>(&h, 32, table);
  for (size_t k = 0; k < sections; ++k) {
    const size_t e = table + k * kIndexSectionEntrySize;
    const FileLayout::Piece& p = f->pieces[k];
    PutAt<uint32_t>(&h, e, static_cast<uint32_t>(kSections[p.slot].id));
    PutAt<uint32_t>(&h, e + 4, kSections[p.slot].element_size);
    PutAt<uint64_t>(&h, e + 8, p.offset);
    PutAt<uint64_t>(&h, e + 16, p.size);
    PutAt<uint32_t>(&h, e + 24, Crc32c(p.data, p.size));
  }
  PutAt<uint32_t>(&h, 28,
                  Crc32c(h.data() + table, sections * kIndexSectionEntrySize));
  PutAt<uint32_t>(&h, 60, Crc32c(h.data(), 60));
}

// Writes the laid-out file through `write(data, size)`, zeros between
// sections.
template <typename Write>
void Emit(const FileLayout& f, Write write) {
  static const char kZeros[kIndexSectionAlignment] = {};
  write(f.head.data(), f.head.size());
  size_t at = f.head.size();
  for (const FileLayout::Piece& p : f.pieces) {
    if (p.offset > at) write(kZeros, p.offset - at);
    write(p.data, p.size);
    at = p.offset + p.size;
  }
  if (f.file_size > at) write(kZeros, f.file_size - at);
}

}  // namespace

Status SerializeIndex(const Database& db, std::string* out) {
  if (!db.has_index()) return Status::InvalidArgument("database has no index");
  FileLayout f;
  LayOut(db, &f);
  out->clear();
  out->reserve(f.file_size);
  Emit(f, [out](const char* p, size_t n) { out->append(p, n); });
  return Status::Ok();
}

StatusOr<std::vector<IndexSectionEntry>> ReadIndexSections(
    const char* data, size_t size, const std::string& name) {
  if (size < sizeof(kMagic) || std::memcmp(data, kMagic, sizeof(kMagic)) != 0) {
    return Status::Corruption(name + ": not a kinematch index (bad magic)");
  }
  if (size < 12) {
    return Status::Corruption(name + ": index header truncated (" +
                              std::to_string(size) + " of " +
                              std::to_string(kIndexHeaderSize) + " bytes)");
  }
  const uint32_t version = GetAt<uint32_t>(data, 8);
  if (version != kIndexFormatVersion) {
    return Status::NotSupported(
        name + ": index format version " + std::to_string(version) +
        ", this build reads " + std::to_string(kIndexFormatVersion) +
        " (rebuild the index)");
  }
  if (size < kIndexHeaderSize) {
    return Status::Corruption(name + ": index header truncated (" +
                              std::to_string(size) + " of " +
                              std::to_string(kIndexHeaderSize) + " bytes)");
  }
  if (GetAt<uint32_t>(data, 60) != Crc32c(data, 60)) {
    return Status::Corruption(name + ": index header checksum mismatch");
  }
  const uint64_t file_size = GetAt<uint64_t>(data, 16);
  if (file_size != size) {
    return Status::Corruption(
        name + ": index is " + std::to_string(size) + " bytes, header says " +
        std::to_string(file_size) +
        (size < file_size ? " (truncated)" : " (trailing bytes)"));
  }
  const uint32_t count = GetAt<uint32_t>(data, 24);
  const uint64_t table = GetAt<uint64_t>(data, 32);
  if (table != kIndexHeaderSize ||
      count > (size - table) / kIndexSectionEntrySize) {
    return Status::Corruption(name + ": section table (" +
                              std::to_string(count) + " entries at byte " +
                              std::to_string(table) + ") is outside the file");
  }
  if (GetAt<uint32_t>(data, 28) !=
      Crc32c(data + table, count * kIndexSectionEntrySize)) {
    return Status::Corruption(name + ": index section table checksum mismatch");
  }
  std::vector<IndexSectionEntry> out(count);
  const uint64_t data_begin =
      table + static_cast<uint64_t>(count) * kIndexSectionEntrySize;
  for (uint32_t k = 0; k < count; ++k) {
    const char* e = data + table + k * kIndexSectionEntrySize;
    IndexSectionEntry& s = out[k];
    s.id = GetAt<uint32_t>(e, 0);
    s.element_size = GetAt<uint32_t>(e, 4);
    s.offset = GetAt<uint64_t>(e, 8);
    s.size = GetAt<uint64_t>(e, 16);
    s.crc = GetAt<uint32_t>(e, 24);
    if (s.offset % kIndexSectionAlignment != 0 || s.offset < data_begin ||
        s.offset > size || s.size > size - s.offset || s.element_size == 0 ||
        s.size % s.element_size != 0) {
      return Status::Corruption(
          name + ": section " + std::to_string(s.id) + " (" +
          std::to_string(s.size) + " bytes at " + std::to_string(s.offset) +
          ") is misaligned, outside the file or not whole elements");
    }
  }
  // No two sections may share bytes.
  std::vector<IndexSectionEntry> sorted = out;
  std::sort(sorted.begin(), sorted.end(),
            [](const IndexSectionEntry& a, const IndexSectionEntry& b) {
              return a.offset < b.offset;
            });
  for (size_t k = 1; k < sorted.size(); ++k) {
    if (sorted[k].offset < sorted[k - 1].offset + sorted[k - 1].size) {
      return Status::Corruption(name + ": sections " +
                                std::to_string(sorted[k - 1].id) + " and " +
                                std::to_string(sorted[k].id) + " overlap");
    }
  }
  return out;
}

namespace {

// The calibration section (index_file.h gives its layout).
StatusOr<ConfidenceCalibration> ReadCalibration(const char* data, size_t size,
                                                const std::string& name) {
  constexpr size_t kHead = 24;
  auto bad = [&](const std::string& what) {
    return Status::Corruption(name +
                              ": confidence calibration section: " + what);
  };
  if (size < kHead)
    return bad("truncated (" + std::to_string(size) + " bytes)");
  const uint32_t version = GetAt<uint32_t>(data, 0);
  if (version != 1 && version != kCalibrationSectionVersion) {
    return bad("unknown layout version " + std::to_string(version));
  }
  // Version 1 scored raw distances (floor 0; its u32 there is reserved).
  const float floor = version == 1 ? 0.0f : GetAt<float>(data, 20);
  const uint32_t count = GetAt<uint32_t>(data, 16);
  if ((size - kHead) % 4 != 0 || (size - kHead) / 4 != count) {
    return bad(std::to_string(count) + " quantiles do not fill its " +
               std::to_string(size) + " bytes");
  }
  std::vector<float> q(count);
  if (count > 0) std::memcpy(q.data(), data + kHead, 4 * size_t{count});
  StatusOr<ConfidenceCalibration> c = ConfidenceCalibration::FromQuantiles(
      std::move(q), GetAt<uint32_t>(data, 4), GetAt<uint64_t>(data, 8), floor);
  if (!c.ok()) return bad(c.status().message());
  return c;
}

// The known sections of `table` by slot (kSections order; nullptr where
// absent), each checked for its element size and (as `load` asks) its
// checksum; a repeated, malformed or missing required section is an error.
StatusOr<std::vector<const IndexSectionEntry*>> FindSections(
    const IndexBytes& data, const std::vector<IndexSectionEntry>& table,
    const std::string& name, const IndexLoadOptions& load) {
  std::vector<const IndexSectionEntry*> found(kNumSections, nullptr);
  const std::vector<char> crc_ok = CheckCrcs(data, table, load);
  for (size_t t = 0; t < table.size(); ++t) {
    const IndexSectionEntry& e = table[t];
    for (size_t k = 0; k < kNumSections; ++k) {
      if (e.id != static_cast<uint32_t>(kSections[k].id)) continue;
      if (found[k] != nullptr) {
        return Status::Corruption(name + ": section '" + kSections[k].name +
                                  "' appears twice");
      }
      if (e.element_size != kSections[k].element_size) {
        return Status::Corruption(name + ": section '" + kSections[k].name +
                                  "' has " + std::to_string(e.element_size) +
                                  "-byte elements, expected " +
                                  std::to_string(kSections[k].element_size));
      }
      found[k] = &e;
    }
    if (!crc_ok[t]) return CrcMismatch(e, name);
  }
  for (size_t k = 0; k < kNumSections; ++k) {
    if (found[k] == nullptr && kSections[k].required) {
      return Status::Corruption(name + ": section '" + kSections[k].name +
                                "' is missing");
    }
  }
  return found;
}

// The section's bytes as an array of T (in place: the file's bytes, or
// LoadIndex's read of them).
template <typename T>
Span<T> SectionSpan(const IndexBytes& data, const IndexSectionEntry& e) {
  return Span<T>(reinterpret_cast<const T*>(data.At(e)), e.size / sizeof(T));
}

// Each motion's name, label and extents from the records and strings
// sections.
Status ReadMotions(Span<MotionRecord> records, Span<char> strings,
                   const std::string& name, std::vector<MotionInfo>* infos,
                   std::vector<MotionExtent>* extents) {
  infos->resize(records.size());
  extents->resize(records.size());
  for (size_t id = 0; id < records.size(); ++id) {
    const MotionRecord& m = records[id];
    if (m.strings_offset > strings.size() ||
        static_cast<uint64_t>(m.name_size) + m.label_size >
            strings.size() - m.strings_offset) {
      return Status::Corruption(name + ": motion " + std::to_string(id) +
                                " has a name outside the strings section");
    }
    MotionInfo& info = (*infos)[id];
    info.name.assign(strings.data() + m.strings_offset, m.name_size);
    info.label.assign(strings.data() + m.strings_offset + m.name_size,
                      m.label_size);
    info.source_fps = m.source_fps;
    info.source_frames = m.source_frames;
    CopyExtent(m, &(*extents)[id]);
  }
  return Status::Ok();
}

// Gives *db the tree, and the calibration, sketches and radii where the
// file has them; the tree and the sketches borrow their arrays from `owner`.
Status AttachIndex(const IndexBytes& data,
                   const std::vector<const IndexSectionEntry*>& found,
                   const std::string& name, const DatabaseOptions& options,
                   const IndexLoadOptions& load,
                   std::shared_ptr<const void> owner, Database* db) {
  auto span_of = [&](size_t k, auto tag) {
    return SectionSpan<decltype(tag)>(data, *found[k]);
  };
  std::shared_ptr<const void> owner_copy = owner;
  auto tree = std::make_unique<KMeansTree>();
  Status s =
      tree->FromArrays(options.normalize.dims(), span_of(9, KMeansTreeNode{}),
                       span_of(10, float{}), span_of(11, int{}),
                       span_of(12, float{}), std::move(owner));
  if (!s.ok()) return s.WithPrefix(name);
  s = db->SetTree(std::move(tree));
  if (!s.ok()) return s.WithPrefix(name);
  if (found[kCalibrationSlot] != nullptr) {
    StatusOr<ConfidenceCalibration> cal = ReadCalibration(
        data.At(*found[kCalibrationSlot]), found[kCalibrationSlot]->size, name);
    if (!cal.ok()) return cal.status();
    db->SetCalibration(
        std::make_shared<const ConfidenceCalibration>(std::move(*cal)));
  }
  if (found[kSketchSlot] != nullptr) {
    s = db->SetSketches(span_of(kSketchSlot, float{}), owner_copy,
                        load.sketch_bound);
    if (!s.ok()) return s.WithPrefix(name);
  }
  if (found[kRadiiSlot] != nullptr) {
    // Copied (8 bytes a motion): the database owns its radii.
    const Span<float> radii = span_of(kRadiiSlot, float{});
    s = db->SetNeighbourRadii(std::vector<float>(radii.begin(), radii.end()));
    if (!s.ok()) {
      return Status::Corruption(name +
                                ": section 'neighbour radii': " + s.message());
    }
  }
  return Status::Ok();
}

// The database of a file whose section table (ReadIndexSections) is
// `table` and whose bytes are `data`; `owner` keeps them alive.
StatusOr<std::unique_ptr<Database>> ParseSections(
    const IndexBytes& data, const std::vector<IndexSectionEntry>& table,
    std::shared_ptr<const void> owner, const std::string& name,
    const IndexLoadOptions& load) {
  if ((reinterpret_cast<uintptr_t>(data.file) & 7) != 0) {
    return Status::InvalidArgument(
        name + ": index bytes are not 8-byte aligned in memory");
  }
  StatusOr<std::vector<const IndexSectionEntry*>> sections =
      FindSections(data, table, name, load);
  if (!sections.ok()) return sections.status();
  const std::vector<const IndexSectionEntry*>& found = *sections;
  auto span_of = [&](size_t k, auto tag) {
    return SectionSpan<decltype(tag)>(data, *found[k]);
  };

  Reader r(data.At(*found[0]), found[0]->size, name);
  const DatabaseOptions options = ReadOptions(&r);
  if (!r.ok()) return Status::Corruption(r.error());
  if (!r.AtEnd())
    return Status::Corruption(name + ": trailing bytes in the options section");

  std::vector<MotionInfo> infos;
  std::vector<MotionExtent> extents;
  if (Status s = ReadMotions(span_of(1, MotionRecord{}), span_of(2, char{}),
                             name, &infos, &extents);
      !s.ok()) {
    return s;
  }
  Database::Columns c;
  c.features = span_of(3, float{});
  c.intervals = span_of(4, FrameRange{});
  c.interval_means = span_of(5, float{});
  c.interval_samples = span_of(6, float{});
  c.segments = span_of(7, FrameRange{});
  c.segment_descriptors = span_of(8, float{});
  StatusOr<std::unique_ptr<Database>> db = Database::FromColumns(
      options, std::move(infos), std::move(extents), c, owner);
  if (!db.ok()) return db.status().WithPrefix(name);
  if (Status s = AttachIndex(data, found, name, options, load, std::move(owner),
                             db->get());
      !s.ok()) {
    return s;
  }
  return db;
}

// ParseSections of index bytes `data` (all of them, in one block).
StatusOr<std::unique_ptr<Database>> ParseMapped(
    const char* data, size_t size, std::shared_ptr<const void> owner,
    const std::string& name, const IndexLoadOptions& load) {
  StatusOr<std::vector<IndexSectionEntry>> table =
      ReadIndexSections(data, size, name);
  if (!table.ok()) return table.status();
  IndexBytes bytes;
  bytes.file = data;
  return ParseSections(bytes, *table, std::move(owner), name, load);
}

}  // namespace

bool IndexLoadOptions::IsValid(std::string* /*error*/) const { return true; }

StatusOr<std::unique_ptr<Database>> ParseIndex(
    const std::string& bytes, const std::string& name,
    const IndexLoadOptions& options) {
  auto copy = std::make_shared<const std::string>(bytes);
  const char* data = copy->data();
  const size_t size = copy->size();
  return ParseMapped(data, size, std::move(copy), name, options);
}

namespace {

// Writes to `fd` in whole 2 MiB pieces at 2 MiB-aligned file offsets (the
// last one shorter), staging what comes in smaller parts: the page cache
// then takes the new file in 2 MiB folios where the file system can (ext4
// and xfs on Linux 6.x), so that a reader mapping it (MappedFile) faults in
// 2 MiB at a time.
class ChunkedWriter {
 public:
  static constexpr size_t kChunk = size_t{2} << 20;
  explicit ChunkedWriter(int fd) : fd_(fd) {}

  void Write(const char* p, size_t n) {
    while (n > 0 && error_ == 0) {
      if (staged_.empty() && n >= kChunk) {  // at a chunk boundary
        const size_t whole = n / kChunk * kChunk;
        WriteAll(p, whole);
        p += whole;
        n -= whole;
        continue;
      }
      if (staged_.capacity() < kChunk) staged_.reserve(kChunk);
      const size_t take = std::min(n, kChunk - staged_.size());
      staged_.insert(staged_.end(), p, p + take);
      p += take;
      n -= take;
      if (staged_.size() == kChunk) Flush();
    }
  }
  // errno of the first failed write, or 0.
  int Finish() {
    Flush();
    return error_;
  }

 private:
  void Flush() {
    WriteAll(staged_.data(), staged_.size());
    staged_.clear();
  }
  void WriteAll(const char* p, size_t n) {
    while (n > 0 && error_ == 0) {
      const ssize_t w = ::write(fd_, p, n);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        error_ = w < 0 ? errno : EIO;
        return;
      }
      p += w;
      n -= static_cast<size_t>(w);
    }
  }

  int fd_;
  int error_ = 0;
  std::vector<char> staged_;
};

}  // namespace

Status SaveIndex(const Database& db, const std::string& path) {
  if (!db.has_index()) return Status::InvalidArgument("database has no index");
  FileLayout layout;
  LayOut(db, &layout);  // the columns are written from where they lie
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd =
      ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) return Status::IoError(tmp + ": cannot open for writing");
  ChunkedWriter out(fd);
  Emit(layout, [&out](const char* p, size_t n) { out.Write(p, n); });
  int err = out.Finish();
  if (::close(fd) != 0 && err == 0) err = errno;
  if (err != 0) {
    std::remove(tmp.c_str());
    return Status::IoError(tmp + ": write failed (" + std::strerror(err) + ")");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return Status::IoError(path + ": cannot rename the new index into place");
  }
  return Status::Ok();
}

StatusOr<std::string> ReadIndexWriter(const char* data, size_t size,
                                      const std::string& name) {
  StatusOr<std::vector<IndexSectionEntry>> table =
      ReadIndexSections(data, size, name);
  if (!table.ok()) return table.status();
  for (const IndexSectionEntry& e : *table) {
    if (e.id != static_cast<uint32_t>(IndexSection::kWriter)) continue;
    if (Crc32c(data + e.offset, e.size) != e.crc) {
      return Status::Corruption(name + ": checksum mismatch in section " +
                                std::to_string(e.id) + " (writer)");
    }
    if (e.size > kMaxIndexWriterBytes) {
      return Status::Corruption(name + ": writer section is " +
                                std::to_string(e.size) + " bytes (at most " +
                                std::to_string(kMaxIndexWriterBytes) + ")");
    }
    std::string writer(data + e.offset, e.size);
    for (char c : writer) {
      if (c < 0x20 || c > 0x7e) {
        return Status::Corruption(name +
                                  ": writer section is not printable ASCII");
      }
    }
    return writer;
  }
  return std::string();
}

StatusOr<std::string> ReadIndexWriter(const std::string& path) {
  StatusOr<std::shared_ptr<MappedFile>> file = MappedFile::Open(path);
  if (!file.ok()) return file.status();
  return ReadIndexWriter((*file)->data(), (*file)->size(), path);
}

namespace {

// LoadIndexCopy's private copy of the file, mapped read-only: a sealed
// memfd (Linux), or anonymous memory where there is none.
struct PrivateCopy {
  char* data = nullptr;
  size_t size = 0;
  // What mmap gave, where it is more than [data, data + size) (the huge
  // page copy's alignment slack); null: the mapping is exactly that.
  char* mapping = nullptr;
  size_t mapping_size = 0;
  PrivateCopy() = default;
  PrivateCopy(const PrivateCopy&) = delete;
  PrivateCopy& operator=(const PrivateCopy&) = delete;
  ~PrivateCopy() {
    if (mapping != nullptr) {
      ::munmap(mapping, mapping_size);
    } else if (data != nullptr) {
      ::munmap(data, size);
    }
  }
};

// Reads up to `size` bytes of fd from `offset` into `to`; returns how many
// (fewer: an error, or the file shrank while being read).
size_t ReadAt(int fd, size_t offset, size_t size, char* to) {
  size_t got = 0;
  while (got < size) {
    const ssize_t n =
        ::pread(fd, to + got, size - got, static_cast<off_t>(offset + got));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got += static_cast<size_t>(n);
  }
  return got;
}

Status ShortRead(const std::string& path, size_t got, size_t size) {
  return Status::IoError(path + ": read " + std::to_string(got) + " of " +
                         std::to_string(size) +
                         " bytes (changed while reading?)");
}

// All `size` bytes of fd into `to`, in two halves read at once (the second
// from an `align`-aligned offset, in a second thread): the page faults and
// the copy are the kernel's work in the reading thread.
Status ReadInHalves(int fd, size_t size, size_t align, const std::string& path,
                    char* to) {
  const size_t half =
      size >= 2 * align ? (size / 2 + align - 1) / align * align : size;
  size_t got_back = 0;
  std::thread back;
  if (half < size) {
    back = std::thread(
        [&] { got_back = ReadAt(fd, half, size - half, to + half); });
  }
  const size_t got_front = ReadAt(fd, 0, half, to);
  if (back.joinable()) back.join();
  if (got_front + got_back != size) {
    return ShortRead(path, got_front + got_back, size);
  }
  return Status::Ok();
}

#ifdef __linux__
// Copies bytes [from, to) of `in` into the same bytes of `out` (its file
// offset already at `from`) by sendfile. How many were copied, or -1 with
// errno set.
int64_t SendRange(int out, int in, size_t from, size_t to) {
  off_t at = static_cast<off_t>(from);
  while (static_cast<size_t>(at) < to) {
    const ssize_t n = ::sendfile(out, in, &at, to - static_cast<size_t>(at));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return -1;
    if (n == 0) break;  // the file shrank
  }
  return static_cast<int64_t>(at) - static_cast<int64_t>(from);
}

struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// The file's bytes into a memfd by sendfile (the kernel copies page cache
// to page cache: no user buffer, no zeroing of whole pages; the back half
// on a second thread through a second open of the memfd), sealed against
// any change, then mapped read-only and faulted in. NotSupported where the
// kernel has no memfd or cannot sendfile into one: the caller falls back.
Status CopyToMemfd(int fd, size_t size, const std::string& path,
                   PrivateCopy* out) {
  const Fd mfd(
      ::memfd_create("kinematch-index", MFD_CLOEXEC | MFD_ALLOW_SEALING));
  if (mfd.fd < 0) return Status::NotSupported("memfd_create");
  // The back half's own file offset: a second open file description (no
  // /proc: one thread does it all).
  constexpr size_t kAlign = 4096;
  size_t half =
      size >= 2 * kAlign ? (size / 2 + kAlign - 1) / kAlign * kAlign : size;
  const Fd back_fd(
      half < size ? ::open(("/proc/self/fd/" + std::to_string(mfd.fd)).c_str(),
                           O_WRONLY | O_CLOEXEC)
                  : -1);
  if (back_fd.fd < 0 ||
      ::lseek(back_fd.fd, static_cast<off_t>(half), SEEK_SET) < 0) {
    half = size;
  }
  int64_t got_back = 0;
  int back_errno = 0;
  std::thread back;
  if (half < size) {
    back = std::thread([&] {
      got_back = SendRange(back_fd.fd, fd, half, size);
      back_errno = errno;
    });
  }
  const int64_t got_front = SendRange(mfd.fd, fd, 0, half);
  const int front_errno = errno;
  if (back.joinable()) back.join();
  for (const auto& [got, err] :
       {std::pair(got_front, front_errno), std::pair(got_back, back_errno)}) {
    if (got >= 0) continue;
    if (err == EINVAL || err == ENOSYS) {
      return Status::NotSupported("sendfile into a memfd");
    }
    if (err == ENOMEM || err == ENOSPC) {
      return Status::IoError(path + ": cannot allocate " +
                             std::to_string(size) + " bytes");
    }
    return Status::IoError(path + ": cannot copy (" + std::strerror(err) + ")");
  }
  const size_t got = static_cast<size_t>(got_front + got_back);
  struct stat st;
  if (got != size || ::fstat(mfd.fd, &st) != 0 ||
      static_cast<size_t>(st.st_size) != size) {
    return ShortRead(path, got, size);
  }
  // Nothing can change the copy now (a write, a truncation, a mapping for
  // writing); sealing is a guard, so a kernel without it still serves.
  (void)::fcntl(mfd.fd, F_ADD_SEALS,
                F_SEAL_SHRINK | F_SEAL_GROW | F_SEAL_WRITE | F_SEAL_SEAL);
  int flags = MAP_SHARED;
#ifdef MAP_POPULATE
  flags |= MAP_POPULATE;
#endif
  void* p = ::mmap(nullptr, size, PROT_READ, flags, mfd.fd, 0);
  if (p == MAP_FAILED) {
    return Status::IoError(path + ": cannot map its copy (" +
                           std::strerror(errno) + ")");
  }
  out->data = static_cast<char*>(p);
  out->size = size;
  return Status::Ok();
}
#endif

bool HugePagesOnAdvice();

// The file's bytes into anonymous memory in 2 MiB transparent huge pages
// (advised before the first touch; the read faults them in, on two threads
// for the two halves), then made read-only. A 1.4 GB index in 4 KiB pages is
// 350 k page-table entries, and on the development VM (a PVM guest, shadow
// paging) a process holding that many was stalled 2-6 ms about twice a
// second, whichever of its threads ran (docs/design.md, "The 10 M live tail");
// 2 MiB pages make it 700 entries. NotSupported where transparent huge pages
// are off or the file is under 2 MiB: the caller falls back.
Status CopyToHugePages(int fd, size_t size, const std::string& path,
                       PrivateCopy* out) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr size_t kHuge = size_t{2} << 20;
  if (size < kHuge || !HugePagesOnAdvice()) {
    return Status::NotSupported("transparent huge pages");
  }
  const size_t want = (size + kHuge - 1) / kHuge * kHuge;
  void* p = ::mmap(nullptr, want + kHuge, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (p == MAP_FAILED) {
    return Status::IoError(path + ": cannot allocate " + std::to_string(size) +
                           " bytes");
  }
  out->mapping = static_cast<char*>(p);
  out->mapping_size = want + kHuge;
  const uintptr_t at = reinterpret_cast<uintptr_t>(p);
  out->data = reinterpret_cast<char*>((at + kHuge - 1) & ~(kHuge - 1));
  out->size = size;
  if (::madvise(out->data, want, MADV_HUGEPAGE) != 0) {
    return Status::NotSupported("MADV_HUGEPAGE");  // the destructor unmaps
  }
  const Status read = ReadInHalves(fd, size, kHuge, path, out->data);
  if (!read.ok()) return read;
  // Read-only from here, as the memfd copy is (a stray write faults).
  (void)::mprotect(out->data, want, PROT_READ);
  return Status::Ok();
#else
  (void)fd;
  (void)size;
  (void)path;
  (void)out;
  return Status::NotSupported("transparent huge pages");
#endif
}

// The file's bytes into anonymous memory, faulted in at once (MAP_POPULATE:
// a heap buffer takes one page fault per 4 KiB on first touch, several
// times the read), read in two halves at once (the faults and the copy are
// the kernel's work in the reading thread).
Status CopyToAnonymous(int fd, size_t size, const std::string& path,
                       PrivateCopy* out) {
  int flags = MAP_PRIVATE | MAP_ANONYMOUS;
#ifdef MAP_POPULATE
  flags |= MAP_POPULATE;
#endif
  void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, flags, -1, 0);
  if (p == MAP_FAILED) {
    return Status::IoError(path + ": cannot allocate " + std::to_string(size) +
                           " bytes");
  }
  out->data = static_cast<char*>(p);
  out->size = size;
  return ReadInHalves(fd, size, 4096, path, out->data);
}

// The sections that a load or a one-shot search reads whole: every one
// the load checks (the structure, the tree, the sketches, the radii), the
// tree's points (checked finite) and the interval means (level 1 reads
// every candidate's); 10.2 MB of the 66.8 MB 477 k-frame index. Not the
// features and the interval arc samples (read only for the candidates
// ranked in full) or the segment descriptors (the votes read the tree's
// copy), nor sections this build does not know.
bool IsReadWhole(uint32_t id) {
  switch (static_cast<IndexSection>(id)) {
    case IndexSection::kFeatures:
    case IndexSection::kIntervalSamples:
    case IndexSection::kSegmentDescriptors:
      return false;
    default:
      for (const SectionSpec& spec : kSections) {
        if (static_cast<uint32_t>(spec.id) == id) return true;
      }
      return false;
  }
}

// Whether anonymous memory advised MADV_HUGEPAGE gets transparent huge
// pages ("[always]" or "[madvise]" in sysfs; read once).
bool HugePagesOnAdvice() {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  static const bool on = [] {
    std::string mode;
    if (!ReadRegularFile("/sys/kernel/mm/transparent_hugepage/enabled", 4096,
                         &mode)
             .ok()) {
      return false;
    }
    return mode.find("[always]") != std::string::npos ||
           mode.find("[madvise]") != std::string::npos;
  }();
  return on;
#else
  return false;
#endif
}

// Anonymous memory in whole 2 MiB transparent huge pages, for the
// sections LoadIndex reads (unmapped on destruction).
struct HugeBuffer {
  static constexpr size_t kHuge = size_t{2} << 20;
  char* mapping = nullptr;  // what mmap gave (size + kHuge bytes)
  char* data = nullptr;     // 2 MiB-aligned
  size_t size = 0;
  HugeBuffer() = default;
  HugeBuffer(const HugeBuffer&) = delete;
  HugeBuffer& operator=(const HugeBuffer&) = delete;
  ~HugeBuffer() {
    if (mapping != nullptr) ::munmap(mapping, size + kHuge);
  }
  // False (nothing allocated) where there are no huge pages to advise.
  bool Allocate(size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const size_t want = (bytes + kHuge - 1) / kHuge * kHuge;
    void* p = ::mmap(nullptr, want + kHuge, PROT_READ | PROT_WRITE,
                     MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) return false;
    mapping = static_cast<char*>(p);
    size = want;
    const uintptr_t at = reinterpret_cast<uintptr_t>(mapping);
    data = reinterpret_cast<char*>((at + kHuge - 1) & ~(kHuge - 1));
    return ::madvise(data, size, MADV_HUGEPAGE) == 0;
#else
    (void)bytes;
    return false;
#endif
  }
};

// A mapped index and the sections LoadIndex read out of it.
struct MappedIndex {
  std::shared_ptr<MappedFile> file;
  HugeBuffer read;
};

// Reads the IsReadWhole sections of `table` (neighbours less than 64 KiB
// apart in one pread, with the bytes between) from `fd` into index->read,
// and says where in *bytes. On this VM a page of a file mapping costs
// 35-55 us a fault (16 pages mapped) and a fresh 4 KiB anonymous page
// 20-30 us, while reading into huge pages costs 0.25 ms per MB
// (docs/design.md, "Start fast"). Leaves *bytes as it is (every section
// from the mapping) where there are no huge pages; IoError if the file
// reads short.
Status ReadWholeSections(int fd, const std::vector<IndexSectionEntry>& table,
                         const std::string& path, MappedIndex* index,
                         IndexBytes* bytes) {
  if (!HugePagesOnAdvice()) return Status::Ok();
  std::vector<IndexSectionEntry> whole;
  for (const IndexSectionEntry& e : table) {
    if (IsReadWhole(e.id) && e.size > 0) whole.push_back(e);
  }
  std::sort(whole.begin(), whole.end(),
            [](const IndexSectionEntry& a, const IndexSectionEntry& b) {
              return a.offset < b.offset;
            });
  constexpr uint64_t kMergeGap = uint64_t{64} << 10;
  constexpr uint64_t kPage = 4096;
  std::vector<IndexBytes::Range> ranges;
  for (const IndexSectionEntry& e : whole) {
    if (!ranges.empty() &&
        e.offset <= ranges.back().offset + ranges.back().size + kMergeGap) {
      ranges.back().size = e.offset + e.size - ranges.back().offset;
    } else {
      ranges.push_back({e.offset, e.size, nullptr});
    }
  }
  uint64_t total = 0;
  for (const IndexBytes::Range& r : ranges) {
    total += (r.size + kPage - 1) / kPage * kPage;
  }
  if (ranges.empty() || !index->read.Allocate(total)) return Status::Ok();
  char* at = index->read.data;
  for (IndexBytes::Range& r : ranges) {
    const size_t got = ReadAt(fd, r.offset, r.size, at);
    if (got != r.size) return ShortRead(path, got, r.size);
    r.data = at;
    at += (r.size + kPage - 1) / kPage * kPage;
  }
  bytes->read = std::move(ranges);
  return Status::Ok();
}

}  // namespace

StatusOr<std::unique_ptr<Database>> LoadIndex(const std::string& path,
                                              const IndexLoadOptions& options) {
  StatusOr<RegularFile> fd = OpenRegularFile(path);
  if (!fd.ok()) {
    if (fd.status().code() == Status::Code::kNotFound) {
      return Status::NotFound(path + ": cannot open index");
    }
    return fd.status();
  }
  // Faulting every page in at once pays only when every byte is read.
  StatusOr<std::shared_ptr<MappedFile>> file = MappedFile::Map(
      *fd, path,
      options.verify_checksums ? MappedFile::Populate::kAll
                               : MappedFile::Populate::kOnTouch);
  if (!file.ok()) return file.status();
  auto index = std::make_shared<MappedIndex>();
  index->file = std::move(*file);
  StatusOr<std::vector<IndexSectionEntry>> table =
      ReadIndexSections(index->file->data(), index->file->size(), path);
  if (!table.ok()) return table.status();
  IndexBytes bytes;
  bytes.file = index->file->data();
  // Where the file is mapped in 2 MiB pages, reading it costs less than a
  // copy would.
  if (!options.verify_checksums && options.read_whole_sections &&
      !index->file->FirstHugePageMapped()) {
    Status s = ReadWholeSections(fd->fd(), *table, path, index.get(), &bytes);
    if (!s.ok()) return s;
  }
  return ParseSections(bytes, *table, std::move(index), path, options);
}

StatusOr<std::unique_ptr<Database>> LoadIndexCopy(const std::string& path) {
  return LoadIndexCopy(path, IndexCopyOptions());
}

StatusOr<std::unique_ptr<Database>> LoadIndexCopy(
    const std::string& path, const IndexCopyOptions& options) {
  // Never blocks: a FIFO renamed over a watched index is refused here
  // instead of stalling the reload thread until a writer comes.
  StatusOr<RegularFile> file = OpenRegularFile(path);
  if (!file.ok()) {
    if (file.status().code() == Status::Code::kNotFound) {
      return Status::NotFound(path + ": cannot open index");
    }
    return file.status();
  }
  const int fd = file->fd();
  auto copy = std::make_shared<PrivateCopy>();
  const size_t size = static_cast<size_t>(file->size());
  if (size > 0) {
    Status s = Status::NotSupported("memfd");
    if (options.huge_pages) {
      s = CopyToHugePages(fd, size, path, copy.get());
      if (s.code() == Status::Code::kNotSupported) {
        copy = std::make_shared<PrivateCopy>();  // nothing of it kept
      }
    }
#ifdef __linux__
    if (s.code() == Status::Code::kNotSupported && options.memfd) {
      s = CopyToMemfd(fd, size, path, copy.get());
    }
#endif
    if (s.code() == Status::Code::kNotSupported) {
      s = CopyToAnonymous(fd, size, path, copy.get());
    }
    if (!s.ok()) return s;
  }
  const char* data = size > 0 ? copy->data : "";
  StatusOr<std::unique_ptr<Database>> db = ParseMapped(
      data, size, std::move(copy), path, IndexLoadOptions::Verified());
  // A copy is for a process that serves many queries.
  if (db.ok()) (*db)->ComputeIntervalDerivatives();
  return db;
}

}  // namespace kinematch
