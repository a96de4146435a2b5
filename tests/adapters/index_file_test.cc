// Tests for adapters/index_file: the save/load round trip of a database built
// from real files, damage of every kind (each a clear Corruption, never a
// crash or a huge allocation) both caught by the checksums and behind valid
// ones, atomic writes, and CRC-32C against a bitwise oracle.
#include "adapters/index_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "adapters/crc32c.h"
#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/version.h"
#include "core/database.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::TempDir;
using ::kinematch::testing::WriteAll;

// Small dev files: four HDM05 AMC clips and two Bandai BVH takes.
const char* const kFiles[] = {
    "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc",
    "hdm05/train/8/HDM_bd_rotateArmsBothBackward1Reps_001_120.amc",
    "hdm05/train/2/HDM_bd_elbowToKnee1RepsLelbowStart_001_120.amc",
    "hdm05/train/10/HDM_bd_squat1Reps_001_120.amc",
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_bow_normal_001.bvh",
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_bye_normal_001.bvh",
};

// Queries: a database member and two takes the database lacks.
const char* const kQueries[] = {
    "hdm05/train/10/HDM_bd_squat1Reps_001_120.amc",
    "hdm05/train/10/HDM_bd_squat1Reps_002_120.amc",
    "hdm05/train/6/HDM_bd_kickLFront1Reps_002_120.amc",
};

AnalyzedMotion Analyze(const std::string& relative,
                       const DatabaseOptions& options) {
  StatusOr<Motion> motion = LoadMotionFile(DataPath(relative));
  EXPECT_TRUE(motion.ok()) << motion.status().ToString();
  if (!motion.ok()) return {};
  StatusOr<std::vector<int>> map = MapToBody(motion->skeleton);
  EXPECT_TRUE(map.ok()) << map.status().ToString();
  if (!map.ok()) return {};
  return AnalyzeMotion(ExtractBody(*motion, *map), options);
}

std::unique_ptr<Database> BuildDatabase(int num_files,
                                        DatabaseOptions options = {}) {
  auto db = std::make_unique<Database>(options);
  for (int i = 0; i < num_files; ++i) {
    MotionInfo info;
    info.name = kFiles[i];
    info.label = "label-" + std::to_string(i);
    StatusOr<Motion> motion = LoadMotionFile(DataPath(kFiles[i]));
    EXPECT_TRUE(motion.ok()) << motion.status().ToString();
    if (!motion.ok()) return nullptr;
    info.source_fps = motion->fps;
    info.source_frames = motion->num_frames;
    db->Add(std::move(info), Analyze(kFiles[i], options));
  }
  Status s = db->BuildIndex();
  EXPECT_TRUE(s.ok()) << s.ToString();
  return db;
}

template <typename T>
T Get(const std::string& bytes, size_t offset) {
  T v{};
  std::memcpy(&v, bytes.data() + offset, sizeof(T));
  return v;
}

template <typename T>
void Put(std::string* bytes, size_t offset, T v) {
  std::memcpy(&(*bytes)[offset], &v, sizeof(T));
}

// CRC-32C one bit at a time: the oracle for both implementations.
uint32_t BitwiseCrc32c(const void* data, size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < size; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
  }
  return c ^ 0xFFFFFFFFu;
}

// The file layout as documented in index_file.h, read directly (not through
// the code under test).
constexpr size_t kHeader = 64;
constexpr size_t kEntry = 32;
uint32_t SectionCount(const std::string& b) { return Get<uint32_t>(b, 24); }
size_t EntryAt(uint32_t k) { return kHeader + k * kEntry; }
// Table index of the section with this id (the writer's order is the id
// order, checked by LayoutMatchesTheDocumentedFormat).
uint32_t IndexOf(IndexSection id) { return static_cast<uint32_t>(id) - 1; }
uint64_t SectionOffset(const std::string& b, IndexSection id) {
  return Get<uint64_t>(b, EntryAt(IndexOf(id)) + 8);
}
uint64_t SectionSize(const std::string& b, IndexSection id) {
  return Get<uint64_t>(b, EntryAt(IndexOf(id)) + 16);
}

// Recomputes the file size, every section CRC, the table CRC and the header
// CRC after an edit, so the loader's own structure checks are what has to
// catch it.
void Reseal(std::string* b) {
  Put<uint64_t>(b, 16, b->size());
  const uint32_t n = SectionCount(*b);
  for (uint32_t k = 0; k < n && EntryAt(k) + kEntry <= b->size(); ++k) {
    const uint64_t off = Get<uint64_t>(*b, EntryAt(k) + 8);
    const uint64_t size = Get<uint64_t>(*b, EntryAt(k) + 16);
    if (off <= b->size() && size <= b->size() - off) {
      Put<uint32_t>(b, EntryAt(k) + 24, BitwiseCrc32c(b->data() + off, size));
    }
  }
  if (kHeader + size_t{n} * kEntry <= b->size()) {
    Put<uint32_t>(b, 28, BitwiseCrc32c(b->data() + kHeader, n * kEntry));
  }
  Put<uint32_t>(b, 60, BitwiseCrc32c(b->data(), 60));
}

// Byte offsets inside the first motion record (64 bytes, index_file.cc):
// u64 strings offset, f64 source fps, i64 frame begin, u32 name size,
// u32 label size, i32 source frames, i32 frames, i32 interval begin,
// i32 intervals, i32 segment begin, i32 segments, f32 body size.
constexpr size_t kRecStrings = 0, kRecSourceFps = 8, kRecFrameBegin = 16,
                 kRecNameSize = 24, kRecFrames = 36, kRecIntervalBegin = 40,
                 kRecIntervals = 44, kRecSegments = 52;

class IndexFileTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    db_ = BuildDatabase(6).release();
    ASSERT_NE(db_, nullptr);
    ASSERT_TRUE(SerializeIndex(*db_, &bytes_).ok());
  }
  static void TearDownTestSuite() {
    delete db_;
    db_ = nullptr;
  }

  static size_t Record(int motion) {
    return SectionOffset(bytes_, IndexSection::kMotions) + 64 * motion;
  }

  // Parses damaged bytes; expects Corruption whose message names the index.
  static std::string ExpectCorrupt(const std::string& bytes) {
    StatusOr<std::unique_ptr<Database>> db = ParseIndex(bytes, "dmg.kmi");
    EXPECT_FALSE(db.ok());
    if (db.ok()) return "";
    EXPECT_EQ(db.status().code(), Status::Code::kCorruption)
        << db.status().ToString();
    EXPECT_CONTAINS(db.status().message(), "dmg.kmi");
    return db.status().message();
  }
  // The same after resealing.
  static std::string ExpectCorruptResealed(std::string bytes) {
    Reseal(&bytes);
    return ExpectCorrupt(bytes);
  }

  static Database* db_;
  static std::string bytes_;
};

Database* IndexFileTest::db_ = nullptr;
std::string IndexFileTest::bytes_;

template <typename T>
std::vector<T> ToVector(Span<T> s) {
  return std::vector<T>(s.begin(), s.end());
}

// ---------------------------------------------------------------------------
// Round trip.

TEST_F(IndexFileTest, LayoutMatchesTheDocumentedFormat) {
  EXPECT_EQ(std::string(bytes_.data(), 8), std::string("KMINDEX\0", 8));
  EXPECT_EQ(Get<uint32_t>(bytes_, 8), kIndexFormatVersion);
  EXPECT_EQ(Get<uint64_t>(bytes_, 16), bytes_.size());
  EXPECT_EQ(Get<uint64_t>(bytes_, 32), kHeader);
  EXPECT_EQ(Get<uint32_t>(bytes_, 60), BitwiseCrc32c(bytes_.data(), 60));
  const uint32_t n = SectionCount(bytes_);
  ASSERT_EQ(n, 15u);  // 1-14, then the clip sketches (16): no calibration
  EXPECT_EQ(Get<uint32_t>(bytes_, 28),
            BitwiseCrc32c(bytes_.data() + kHeader, n * kEntry));
  for (uint32_t k = 0; k < n; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(
        Get<uint32_t>(bytes_, EntryAt(k)),
        k < 14 ? k + 1 : static_cast<uint32_t>(IndexSection::kClipSketches));
    const uint64_t off = Get<uint64_t>(bytes_, EntryAt(k) + 8);
    const uint64_t size = Get<uint64_t>(bytes_, EntryAt(k) + 16);
    EXPECT_EQ(off % 64, 0u);
    ASSERT_LE(off + size, bytes_.size());
    EXPECT_EQ(Get<uint32_t>(bytes_, EntryAt(k) + 24),
              BitwiseCrc32c(bytes_.data() + off, size));
  }
  const Database& db = *db_;
  const size_t d = db.options().normalize.dims();
  EXPECT_EQ(SectionSize(bytes_, IndexSection::kMotions),
            64u * db.num_motions());
  EXPECT_EQ(SectionSize(bytes_, IndexSection::kFeatures),
            4u * d * db.total_frames());
  EXPECT_EQ(SectionSize(bytes_, IndexSection::kIntervals),
            8u * db.total_intervals());
  EXPECT_EQ(SectionSize(bytes_, IndexSection::kSegments),
            8u * db.total_segments());
  // The second motion's record, field by field.
  const size_t r = Record(1);
  EXPECT_EQ(Get<uint64_t>(bytes_, r + kRecStrings),
            db.info(0).name.size() + db.info(0).label.size());
  EXPECT_EQ(Get<double>(bytes_, r + kRecSourceFps), db.info(1).source_fps);
  EXPECT_EQ(Get<int64_t>(bytes_, r + kRecFrameBegin), db.motion(0).num_frames);
  EXPECT_EQ(Get<uint32_t>(bytes_, r + kRecNameSize), db.info(1).name.size());
  EXPECT_EQ(Get<int32_t>(bytes_, r + kRecFrames), db.motion(1).num_frames);
  EXPECT_EQ(Get<int32_t>(bytes_, r + kRecIntervalBegin),
            db.motion(0).num_intervals());
  EXPECT_EQ(Get<int32_t>(bytes_, r + kRecIntervals),
            db.motion(1).num_intervals());
  EXPECT_EQ(Get<int32_t>(bytes_, r + kRecSegments),
            db.motion(1).num_segments());
  // The first interval of the intervals column.
  const size_t iv = SectionOffset(bytes_, IndexSection::kIntervals);
  EXPECT_EQ(Get<int32_t>(bytes_, iv), db.motion(0).intervals[0].start);
  EXPECT_EQ(Get<int32_t>(bytes_, iv + 4), db.motion(0).intervals[0].end);
}

TEST_F(IndexFileTest, SaveThenLoadKeepsEveryMotion) {
  const std::string path = TempDir() + "/roundtrip.kmi";
  ASSERT_TRUE(SaveIndex(*db_, path).ok());
  StatusOr<std::unique_ptr<Database>> loaded = LoadIndex(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  const Database& b = **loaded;
  ASSERT_TRUE(b.has_index());
  ASSERT_EQ(b.num_motions(), db_->num_motions());
  EXPECT_EQ(b.total_segments(), db_->total_segments());
  EXPECT_EQ(b.total_frames(), db_->total_frames());
  EXPECT_EQ(b.options().normalize.dims(), db_->options().normalize.dims());
  for (int i = 0; i < b.num_motions(); ++i) {
    SCOPED_TRACE(db_->info(i).name);
    EXPECT_EQ(b.info(i).name, db_->info(i).name);
    EXPECT_EQ(b.info(i).label, db_->info(i).label);
    EXPECT_EQ(b.info(i).source_fps, db_->info(i).source_fps);
    EXPECT_EQ(b.info(i).source_frames, db_->info(i).source_frames);
    const MotionView x = db_->motion(i);
    const MotionView y = b.motion(i);
    EXPECT_EQ(y.num_frames, x.num_frames);
    EXPECT_EQ(y.dims, x.dims);
    EXPECT_EQ(y.body_size, x.body_size);
    EXPECT_EQ(ToVector(y.features), ToVector(x.features));
    ASSERT_EQ(y.num_intervals(), x.num_intervals());
    ASSERT_GT(x.num_intervals(), 0);
    for (int k = 0; k < x.num_intervals(); ++k) {
      EXPECT_EQ(y.intervals[k].start, x.intervals[k].start);
      EXPECT_EQ(y.intervals[k].end, x.intervals[k].end);
    }
    EXPECT_EQ(ToVector(y.interval_means), ToVector(x.interval_means));
    EXPECT_EQ(ToVector(y.interval_samples), ToVector(x.interval_samples));
    ASSERT_EQ(y.segments.size(), x.segments.size());
    for (size_t s = 0; s < x.segments.size(); ++s) {
      EXPECT_EQ(y.segments[s].start, x.segments[s].start);
      EXPECT_EQ(y.segments[s].end, x.segments[s].end);
    }
    EXPECT_EQ(ToVector(y.segment_descriptors), ToVector(x.segment_descriptors));
  }
}

// SaveIndex writes in 2 MiB pieces through a staging buffer (index_file.cc
// ChunkedWriter): a file of several pieces, whose sections start and end
// anywhere in them, holds exactly SerializeIndex's bytes, and loads (its
// mapping 2 MiB-aligned) to the saved database.
TEST_F(IndexFileTest, SaveIndexWritesEveryByteOfAFileOfSeveralPieces) {
  Database big(db_->options());
  for (int copy = 0; copy < 96; ++copy) {
    for (int id = 0; id < db_->num_motions(); ++id) {
      big.Add(db_->info(id), db_->motion(id));
    }
  }
  ASSERT_TRUE(big.BuildIndex().ok());
  std::string bytes;
  ASSERT_TRUE(SerializeIndex(big, &bytes).ok());
  ASSERT_GT(bytes.size(), size_t{2} * (2 << 20));
  const std::string path = TempDir() + "/pieces.kmi";
  ASSERT_TRUE(SaveIndex(big, path).ok());
  EXPECT_TRUE(ReadAll(path) == bytes);
  for (const IndexLoadOptions& load :
       {IndexLoadOptions(), IndexLoadOptions::Verified()}) {
    StatusOr<std::unique_ptr<Database>> loaded = LoadIndex(path, load);
    ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
    std::string again;
    ASSERT_TRUE(SerializeIndex(**loaded, &again).ok());
    EXPECT_TRUE(again == bytes);
    const AnalyzedMotion query = Analyze(kQueries[2], db_->options());
    SearchOptions so;
    so.top_k = 6;
    const std::vector<Hit> saved = big.Search(query, so, nullptr);
    const std::vector<Hit> hits = (*loaded)->Search(query, so, nullptr);
    ASSERT_EQ(hits.size(), saved.size());
    for (size_t r = 0; r < saved.size(); ++r) {
      EXPECT_EQ(hits[r].motion, saved[r].motion) << "rank " << r;
      EXPECT_EQ(hits[r].distance, saved[r].distance) << "rank " << r;
    }
  }
  std::remove(path.c_str());
}

TEST_F(IndexFileTest, TheTreeAndSegmenterOptionsRoundTrip) {
  // DatabaseOptions holds the tree's and the segmenter's options; the file
  // keeps the fields it always kept, at the values in effect before they
  // were nested (leaf size 16, not the tree's own 32; sigma floor 0.005,
  // not the segmenter's 0.01).
  StatusOr<std::unique_ptr<Database>> loaded = ParseIndex(bytes_, "mem");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  const DatabaseOptions& o = (*loaded)->options();
  EXPECT_EQ(o.tree.branching, 8);
  EXPECT_EQ(o.tree.leaf_size, 16);
  EXPECT_EQ(o.segmenter.range, 2.0);
  EXPECT_EQ(o.segmenter.sigma_floor, 0.005);
  EXPECT_EQ(o.segment_min_seconds, 0.25);
  EXPECT_EQ(o.tree.leaf_size, db_->options().tree.leaf_size);
  EXPECT_EQ(o.segmenter.sigma_floor, db_->options().segmenter.sigma_floor);
}

TEST(IndexFile, LoadOptionsAreAlwaysValid) {
  std::string error;
  EXPECT_TRUE(IndexLoadOptions().IsValid(&error));
  EXPECT_TRUE(IndexLoadOptions::Verified().IsValid(&error));
}

TEST_F(IndexFileTest, LoadedDatabaseBorrowsTheMappedBytes) {
  // The loaded columns are the file's bytes, not a parsed copy.
  StatusOr<std::unique_ptr<Database>> loaded = ParseIndex(bytes_, "mem");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  const Database::Columns& c = (*loaded)->columns();
  const char* f = reinterpret_cast<const char*>(c.features.data());
  const char* iv = reinterpret_cast<const char*>(c.intervals.data());
  EXPECT_EQ(iv - f, static_cast<ptrdiff_t>(
                        SectionOffset(bytes_, IndexSection::kIntervals) -
                        SectionOffset(bytes_, IndexSection::kFeatures)));
  // Adding a motion copies the columns into the database's own storage and
  // keeps every earlier motion.
  Database& db = **loaded;
  const std::vector<float> first(db.motion(0).features.begin(),
                                 db.motion(0).features.end());
  const int id = db.Add(db.info(2), db.motion(2));
  EXPECT_EQ(id, db_->num_motions());
  EXPECT_EQ(ToVector(db.motion(0).features), first);
  EXPECT_EQ(ToVector(db.motion(id).features),
            ToVector(db_->motion(2).features));
  EXPECT_FALSE(db.has_index());
  EXPECT_TRUE(db.BuildIndex().ok());
}

// The same hits, rank for rank: motion, frames and distance (none empty).
void ExpectSameHits(const std::vector<Hit>& expected,
                    const std::vector<Hit>& got) {
  ASSERT_FALSE(expected.empty());
  ASSERT_EQ(got.size(), expected.size());
  for (size_t r = 0; r < got.size(); ++r) {
    EXPECT_EQ(got[r].motion, expected[r].motion) << "rank " << r;
    EXPECT_EQ(got[r].start_frame, expected[r].start_frame) << "rank " << r;
    EXPECT_EQ(got[r].end_frame, expected[r].end_frame) << "rank " << r;
    EXPECT_EQ(got[r].distance, expected[r].distance) << "rank " << r;
  }
}

TEST_F(IndexFileTest, LoadedIndexSearchesExactlyLikeTheBuiltOne) {
  StatusOr<std::unique_ptr<Database>> loaded = ParseIndex(bytes_, "mem");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  for (const char* q : kQueries) {
    const AnalyzedMotion query = Analyze(q, db_->options());
    for (SearchMethod method :
         {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
      SCOPED_TRACE(std::string(q) + (method == SearchMethod::kTwoLevel
                                         ? " two-level"
                                         : " exhaustive"));
      SearchOptions so;
      so.method = method;
      so.top_k = 6;
      ExpectSameHits(db_->Search(query, so, nullptr),
                     (*loaded)->Search(query, so, nullptr));
    }
  }
}

TEST_F(IndexFileTest, SerializingALoadedIndexGivesTheSameBytes) {
  StatusOr<std::unique_ptr<Database>> loaded = ParseIndex(bytes_, "mem");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  std::string again;
  ASSERT_TRUE(SerializeIndex(**loaded, &again).ok());
  EXPECT_TRUE(again == bytes_);
}

TEST(IndexFile, DatabaseWithoutIndexIsNotSaved) {
  Database db{DatabaseOptions{}};
  std::string bytes;
  EXPECT_EQ(SerializeIndex(db, &bytes).code(), Status::Code::kInvalidArgument);
  const std::string path = TempDir() + "/noindex.kmi";
  EXPECT_FALSE(SaveIndex(db, path).ok());
  EXPECT_FALSE(std::filesystem::exists(path));
}

// ---------------------------------------------------------------------------
// Damage: header and framing.

TEST_F(IndexFileTest, EmptyFileIsNotAnIndex) {
  const std::string path = TempDir() + "/empty.kmi";
  WriteAll(path, "");
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(path);
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), Status::Code::kCorruption);
  EXPECT_CONTAINS(db.status().message(), path);
  EXPECT_CONTAINS(db.status().message(), "not a kinematch index");
}

TEST_F(IndexFileTest, MissingFileIsNotFound) {
  const std::string path = TempDir() + "/does-not-exist.kmi";
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(path);
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), Status::Code::kNotFound);
  EXPECT_CONTAINS(db.status().message(), path);
}

TEST_F(IndexFileTest, AFolderIsNotAnIndex) {
  const std::string dir = TempDir() + "/a-folder.kmi";
  std::filesystem::create_directories(dir);
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(dir);
  ASSERT_FALSE(db.ok());
  EXPECT_CONTAINS(db.status().message(), dir);
}

TEST_F(IndexFileTest, ForeignFileHasWrongMagic) {
  const std::string bvh = DataPath(kFiles[4]);
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(bvh);
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), Status::Code::kCorruption);
  EXPECT_CONTAINS(db.status().message(), bvh);
  EXPECT_CONTAINS(db.status().message(), "bad magic");
}

TEST_F(IndexFileTest, OtherFormatVersionIsNotSupported) {
  for (uint32_t v : {kIndexFormatVersion - 1, kIndexFormatVersion + 1}) {
    std::string bytes = bytes_;
    Put<uint32_t>(&bytes, 8, v);
    StatusOr<std::unique_ptr<Database>> db = ParseIndex(bytes, "old.kmi");
    ASSERT_FALSE(db.ok());
    EXPECT_EQ(db.status().code(), Status::Code::kNotSupported);
    EXPECT_CONTAINS(db.status().message(), "old.kmi");
    EXPECT_CONTAINS(db.status().message(), "version " + std::to_string(v));
    EXPECT_CONTAINS(db.status().message(), "rebuild");
  }
}

TEST_F(IndexFileTest, HeaderCutShortSaysTruncated) {
  for (size_t n : {size_t{8}, size_t{12}, size_t{20}, kHeader - 1}) {
    SCOPED_TRACE(n);
    EXPECT_CONTAINS(ExpectCorrupt(bytes_.substr(0, n)), "truncated");
  }
}

TEST_F(IndexFileTest, FileCutShortSaysTruncated) {
  for (size_t n :
       {kHeader, kHeader + 1, bytes_.size() / 2, bytes_.size() - 1}) {
    SCOPED_TRACE(n);
    const std::string msg = ExpectCorrupt(bytes_.substr(0, n));
    EXPECT_CONTAINS(msg, "truncated");
    EXPECT_CONTAINS(msg, std::to_string(bytes_.size()));
  }
}

TEST_F(IndexFileTest, TruncatedFileOnDiskNamesTheFile) {
  const std::string path = TempDir() + "/cut.kmi";
  WriteAll(path, bytes_.substr(0, bytes_.size() / 3));
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(path);
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), Status::Code::kCorruption);
  EXPECT_CONTAINS(db.status().message(), path);
}

// The bulk value columns, whose checksums only verify_checksums checks
// (index_file.h): both descriptor columns (the votes read the tree's
// units' descriptors from the tree's points, which must be finite), the
// features, arc samples and the tree's points, whatever the tree's units.
bool IsBulk(uint32_t id, DatabaseOptions::IndexUnit /*unit*/) {
  switch (static_cast<IndexSection>(id)) {
    case IndexSection::kFeatures:
    case IndexSection::kIntervalSamples:
    case IndexSection::kTreePoints:
    case IndexSection::kIntervalMeans:
    case IndexSection::kSegmentDescriptors:
      return true;
    default:
      return false;
  }
}

// The first, middle and last byte of every section: with verify_checksums
// every one is caught; by default every one outside the bulk columns is.
void ExpectFlipsCaught(const std::string& index,
                       DatabaseOptions::IndexUnit unit) {
  int verified_by_default = 0;
  for (uint32_t k = 0; k < SectionCount(index); ++k) {
    const uint32_t id = Get<uint32_t>(index, EntryAt(k));
    const uint64_t off = Get<uint64_t>(index, EntryAt(k) + 8);
    const uint64_t size = Get<uint64_t>(index, EntryAt(k) + 16);
    ASSERT_GT(size, 0u);
    for (uint64_t at : {off, off + size / 2, off + size - 1}) {
      SCOPED_TRACE(::testing::Message() << "section " << id << " byte " << at);
      std::string bytes = index;
      bytes[at] ^= 0x10;
      StatusOr<std::unique_ptr<Database>> db =
          ParseIndex(bytes, "dmg.kmi", IndexLoadOptions::Verified());
      ASSERT_FALSE(db.ok());
      EXPECT_EQ(db.status().code(), Status::Code::kCorruption);
      EXPECT_CONTAINS(
          db.status().message(),
          "dmg.kmi: checksum mismatch in section " + std::to_string(id));
      db = ParseIndex(bytes, "dmg.kmi");
      if (IsBulk(id, unit)) {
        EXPECT_TRUE(db.ok()) << db.status().ToString();
      } else {
        ++verified_by_default;
        ASSERT_FALSE(db.ok());
        EXPECT_EQ(db.status().code(), Status::Code::kCorruption);
        EXPECT_CONTAINS(
            db.status().message(),
            "dmg.kmi: checksum mismatch in section " + std::to_string(id));
      }
    }
  }
  EXPECT_EQ(verified_by_default,
            3 * (static_cast<int>(SectionCount(index)) - 5));
}

TEST_F(IndexFileTest, FlippedByteInAnySectionIsAChecksumMismatch) {
  ASSERT_EQ(db_->options().index_unit, DatabaseOptions::IndexUnit::kSegments);
  ExpectFlipsCaught(bytes_, DatabaseOptions::IndexUnit::kSegments);
  // The same with intervals as the tree's units.
  DatabaseOptions by_intervals;
  by_intervals.index_unit = DatabaseOptions::IndexUnit::kIntervals;
  std::unique_ptr<Database> db = BuildDatabase(3, by_intervals);
  ASSERT_NE(db, nullptr);
  std::string bytes;
  ASSERT_TRUE(SerializeIndex(*db, &bytes).ok());
  ExpectFlipsCaught(bytes, DatabaseOptions::IndexUnit::kIntervals);
}

// Without verify_checksums a damaged bulk column loads, and searching it
// never crashes or reads out of range: garbage, NaN and infinities in every
// feature, arc sample, interval mean and segment descriptor (the tree's
// units: the votes read the tree's copy instead), and finite garbage in
// the tree's points, give wrong or no hits. (fault_test's
// QueryJsonStaysValidJsonOnNonFiniteDistances runs the same through the
// CLI; the sanitizer build runs this under ASan and UBSan.)
TEST_F(IndexFileTest, DamagedBulkColumnsLoadUnverifiedAndSearchWithoutCrash) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  std::mt19937 rng(7);
  for (int pattern = 0; pattern < 4; ++pattern) {
    SCOPED_TRACE(::testing::Message() << "pattern " << pattern);
    std::string bytes = bytes_;
    for (IndexSection id :
         {IndexSection::kFeatures, IndexSection::kIntervalSamples,
          IndexSection::kIntervalMeans, IndexSection::kSegmentDescriptors,
          IndexSection::kTreePoints}) {
      const uint64_t off = SectionOffset(bytes, id);
      const uint64_t size = SectionSize(bytes, id);
      for (uint64_t at = off; at + 4 <= off + size; at += 4) {
        float v = 0;
        // The tree's points must be finite (KMeansTree::FromArrays): any
        // finite value there.
        const int p = id == IndexSection::kTreePoints ? 4 : pattern;
        switch (p) {
          case 0:
            v = nan;
            break;
          case 1:
            v = (at / 4) % 2 ? inf : -inf;
            break;
          case 2:
            v = (at / 4) % 3 ? 1e30f : nan;
            break;
          case 3: {
            const uint32_t r = static_cast<uint32_t>(rng());
            std::memcpy(&v, &r, 4);  // any bit pattern
            break;
          }
          default:
            v = std::ldexp(static_cast<float>(rng() % 2001) - 1000.0f,
                           static_cast<int>(rng() % 200) - 100);
        }
        Put<float>(&bytes, at, v);
      }
    }
    StatusOr<std::unique_ptr<Database>> verified =
        ParseIndex(bytes, "dmg.kmi", IndexLoadOptions::Verified());
    ASSERT_FALSE(verified.ok());
    EXPECT_CONTAINS(verified.status().message(),
                    "checksum mismatch in section 4");
    StatusOr<std::unique_ptr<Database>> db = ParseIndex(bytes, "dmg.kmi");
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    for (const char* q : kQueries) {
      const AnalyzedMotion query = Analyze(q, db_->options());
      for (SearchMethod method :
           {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
        SearchOptions so;
        so.method = method;
        so.top_k = 6;
        for (const Hit& h : (*db)->Search(query, so, nullptr)) {
          ASSERT_GE(h.motion, 0);
          ASSERT_LT(h.motion, (*db)->num_motions());
          const int frames = (*db)->motion(h.motion).num_frames;
          EXPECT_TRUE(0 <= h.start_frame && h.start_frame <= h.end_frame &&
                      h.end_frame <= frames)
              << h.start_frame << " " << h.end_frame << " of " << frames;
        }
      }
    }
  }
}

// The two-level search's votes read the tree's units' descriptors from the
// tree's own copy (its points): with NaN in every segment descriptor (the
// default units) an unverified load returns exactly the hits of the intact
// index, the oracle.
TEST_F(IndexFileTest, VotesDoNotReadTheUnitDescriptorColumn) {
  ASSERT_EQ(db_->options().index_unit, DatabaseOptions::IndexUnit::kSegments);
  std::string bytes = bytes_;
  const uint64_t off = SectionOffset(bytes, IndexSection::kSegmentDescriptors);
  const uint64_t size = SectionSize(bytes, IndexSection::kSegmentDescriptors);
  for (uint64_t at = off; at + 4 <= off + size; at += 4) {
    Put<float>(&bytes, at, std::numeric_limits<float>::quiet_NaN());
  }
  StatusOr<std::unique_ptr<Database>> damaged = ParseIndex(bytes, "dmg.kmi");
  ASSERT_TRUE(damaged.ok()) << damaged.status().ToString();
  StatusOr<std::unique_ptr<Database>> intact = ParseIndex(bytes_, "ok.kmi");
  ASSERT_TRUE(intact.ok()) << intact.status().ToString();
  for (const char* q : kQueries) {
    SCOPED_TRACE(q);
    const AnalyzedMotion query = Analyze(q, db_->options());
    SearchOptions so;
    so.top_k = 6;
    so.max_candidates = 1;  // the best-voted motion alone: the votes decide
    so.sketch_candidates = 0;
    SearchStats a, b;
    const std::vector<Hit> want = (*intact)->Search(query, so, &a);
    const std::vector<Hit> got = (*damaged)->Search(query, so, &b);
    ASSERT_FALSE(want.empty());
    EXPECT_GT(a.candidate_motions, 0);
    EXPECT_EQ(a.candidate_motions, b.candidate_motions);
    ASSERT_EQ(got.size(), want.size());
    for (size_t k = 0; k < want.size(); ++k) {
      EXPECT_EQ(got[k].motion, want[k].motion) << k;
      EXPECT_EQ(got[k].distance, want[k].distance) << k;
      EXPECT_EQ(got[k].start_frame, want[k].start_frame) << k;
    }
  }
}

TEST_F(IndexFileTest, LoadIndexVerifiesTheBulkColumnsOnlyWhenAsked) {
  std::string bytes = bytes_;
  bytes[SectionOffset(bytes, IndexSection::kIntervalSamples) + 5] ^= 0x40;
  const std::string path = TempDir() + "/bulk_flip.kmi";
  WriteAll(path, bytes);
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(path);
  EXPECT_TRUE(db.ok()) << db.status().ToString();
  db = LoadIndex(path, IndexLoadOptions::Verified());
  ASSERT_FALSE(db.ok());
  EXPECT_CONTAINS(db.status().message(),
                  path + ": checksum mismatch in section 7");
  // serve's load (private copy) always verifies.
  db = LoadIndexCopy(path);
  ASSERT_FALSE(db.ok());
  EXPECT_CONTAINS(db.status().message(), "checksum mismatch in section 7");
  std::remove(path.c_str());
}

// Whether this kernel gives transparent huge pages to memory advised
// MADV_HUGEPAGE (what LoadIndex's read of the whole sections needs).
bool HugePagesOnAdvice() {
  std::ifstream f("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string mode((std::istreambuf_iterator<char>(f)),
                   std::istreambuf_iterator<char>());
  return mode.find("[always]") != std::string::npos ||
         mode.find("[madvise]") != std::string::npos;
}

// The path of the file mapped where `p` lies (/proc/self/maps), "" for
// anonymous memory.
std::string MappingOf(const void* p) {
  const uintptr_t at = reinterpret_cast<uintptr_t>(p);
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    uintptr_t begin = 0, end = 0;
    if (std::sscanf(line.c_str(), "%lx-%lx", &begin, &end) != 2) continue;
    if (at < begin || at >= end) continue;
    const size_t slash = line.find('/');
    return slash == std::string::npos ? "" : line.substr(slash);
  }
  return "(unmapped)";
}

// LoadIndex reads the sections a load or a search reads whole into memory
// of its own (IndexLoadOptions::read_whole_sections): the database is the
// one saved either way (it searches exactly like it and serializes back to
// the file's bytes), and the features and arc samples stay in the mapping
// (/proc/self/maps says where each column lies). The fixture's motions
// eight times over, so that those columns are more than the 64 KiB that
// one read spans between two whole sections.
TEST_F(IndexFileTest, LoadIndexReadsTheWholeSectionsIntoItsOwnMemory) {
  Database big(db_->options());
  for (int copy = 0; copy < 8; ++copy) {
    for (int id = 0; id < db_->num_motions(); ++id) {
      big.Add(db_->info(id), db_->motion(id));
    }
  }
  ASSERT_TRUE(big.BuildIndex().ok());
  std::string bytes;
  ASSERT_TRUE(SerializeIndex(big, &bytes).ok());
  ASSERT_GT(SectionSize(bytes, IndexSection::kIntervalSamples), 64u << 10);
  const std::string path = TempDir() + "/whole.kmi";
  WriteAll(path, bytes);
  IndexLoadOptions mapped_only;
  mapped_only.read_whole_sections = false;
  for (const IndexLoadOptions& load : {IndexLoadOptions(), mapped_only}) {
    SCOPED_TRACE(load.read_whole_sections ? "read" : "mapped");
    StatusOr<std::unique_ptr<Database>> loaded = LoadIndex(path, load);
    ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
    std::string again;
    ASSERT_TRUE(SerializeIndex(**loaded, &again).ok());
    EXPECT_TRUE(again == bytes);
    for (const char* q : kQueries) {
      const AnalyzedMotion query = Analyze(q, db_->options());
      for (SearchMethod method :
           {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
        SearchOptions so;
        so.method = method;
        so.top_k = 6;
        const std::vector<Hit> saved = big.Search(query, so, nullptr);
        const std::vector<Hit> hits = (*loaded)->Search(query, so, nullptr);
        ASSERT_FALSE(saved.empty());
        ASSERT_EQ(hits.size(), saved.size()) << q;
        for (size_t r = 0; r < saved.size(); ++r) {
          EXPECT_EQ(hits[r].motion, saved[r].motion) << q << " rank " << r;
          EXPECT_EQ(hits[r].start_frame, saved[r].start_frame) << q;
          EXPECT_EQ(hits[r].end_frame, saved[r].end_frame) << q;
          EXPECT_EQ(hits[r].distance, saved[r].distance) << q;
        }
      }
    }
    const Database::Columns& c = (*loaded)->columns();
    EXPECT_EQ(MappingOf(c.features.data()), path);
    EXPECT_EQ(MappingOf(c.interval_samples.data()), path);
    const std::string whole =
        load.read_whole_sections && HugePagesOnAdvice() ? "" : path;
    EXPECT_EQ(MappingOf(c.intervals.data()), whole);
    EXPECT_EQ(MappingOf(c.interval_means.data()), whole);
    EXPECT_EQ(MappingOf(c.segments.data()), whole);
    EXPECT_EQ(MappingOf((*loaded)->tree()->points().data()), whole);
    EXPECT_EQ(MappingOf((*loaded)->sketches().data()), whole);
  }
  std::remove(path.c_str());
}

// Through LoadIndex (the whole sections read, the rest mapped), a flipped
// first, middle or last byte of every section outside the bulk columns is
// still a checksum mismatch naming the file and the section, as it is
// through ParseIndex; a flipped bulk byte loads (verify_checksums checks
// those, ExpectFlipsCaught).
TEST_F(IndexFileTest, LoadIndexStillRefusesAFlippedByteInEveryCheckedSection) {
  const std::string path = TempDir() + "/whole_flip.kmi";
  int refused = 0;
  for (uint32_t k = 0; k < SectionCount(bytes_); ++k) {
    const uint32_t id = Get<uint32_t>(bytes_, EntryAt(k));
    const uint64_t off = Get<uint64_t>(bytes_, EntryAt(k) + 8);
    const uint64_t size = Get<uint64_t>(bytes_, EntryAt(k) + 16);
    for (uint64_t at : {off, off + size / 2, off + size - 1}) {
      SCOPED_TRACE(::testing::Message() << "section " << id << " byte " << at);
      std::string bytes = bytes_;
      bytes[at] ^= 0x10;
      WriteAll(path, bytes);
      StatusOr<std::unique_ptr<Database>> db = LoadIndex(path);
      if (IsBulk(id, db_->options().index_unit)) {
        EXPECT_TRUE(db.ok()) << db.status().ToString();
        continue;
      }
      ASSERT_FALSE(db.ok());
      EXPECT_EQ(db.status().code(), Status::Code::kCorruption);
      EXPECT_CONTAINS(
          db.status().message(),
          path + ": checksum mismatch in section " + std::to_string(id));
      ++refused;
    }
  }
  EXPECT_EQ(refused, 3 * (static_cast<int>(SectionCount(bytes_)) - 5));
  std::remove(path.c_str());
}

TEST_F(IndexFileTest, OnlyServesCopyKeepsTheIntervalDerivatives) {
  // A mapped one-shot load transforms candidates per match; serve's copy
  // computes every motion's derivatives once at load.
  const std::string path = TempDir() + "/derivs.kmi";
  WriteAll(path, bytes_);
  StatusOr<std::unique_ptr<Database>> mapped = LoadIndex(path);
  ASSERT_TRUE(mapped.ok()) << mapped.status().ToString();
  EXPECT_FALSE((*mapped)->has_interval_derivs());
  StatusOr<std::unique_ptr<Database>> copy = LoadIndexCopy(path);
  ASSERT_TRUE(copy.ok()) << copy.status().ToString();
  EXPECT_TRUE((*copy)->has_interval_derivs());
  EXPECT_FALSE((*copy)->motion(0).interval_derivs.empty());
  std::remove(path.c_str());
}

TEST_F(IndexFileTest, ServesCopyHoldsEveryByteAndChecksEachHalf) {
  // Both kinds of copy (a memfd, anonymous memory) are filled in two halves
  // at once: the copy serializes back to the file's bytes even after the
  // file is truncated in place, and a flipped byte in any sixteenth of the
  // file is refused.
  ASSERT_GE(bytes_.size(), size_t{8} << 10);
  StatusOr<std::vector<IndexSectionEntry>> table =
      ReadIndexSections(bytes_.data(), bytes_.size(), "t");
  ASSERT_TRUE(table.ok());
  const std::string path = TempDir() + "/halves.kmi";
  for (bool memfd : {true, false}) {
    SCOPED_TRACE(memfd ? "memfd" : "anonymous");
    IndexCopyOptions copy_options;
    copy_options.memfd = memfd;
    WriteAll(path, bytes_);
    StatusOr<std::unique_ptr<Database>> copy =
        LoadIndexCopy(path, copy_options);
    ASSERT_TRUE(copy.ok()) << copy.status().ToString();
    ASSERT_EQ(::truncate(path.c_str(), 0), 0);
    std::string again;
    ASSERT_TRUE(SerializeIndex(**copy, &again).ok());
    EXPECT_TRUE(again == bytes_);
    int refused = 0;
    for (int k = 0; k < 16; ++k) {
      // The first section byte at or after k/16 of the file.
      const size_t want = bytes_.size() * k / 16;
      size_t at = bytes_.size();
      for (const IndexSectionEntry& e : *table) {
        if (e.size == 0 || e.offset + e.size <= want) continue;
        at = std::min<size_t>(at, std::max<size_t>(want, e.offset));
      }
      if (at == bytes_.size()) continue;
      std::string bytes = bytes_;
      bytes[at] ^= 0x10;
      WriteAll(path, bytes);
      StatusOr<std::unique_ptr<Database>> db =
          LoadIndexCopy(path, copy_options);
      ASSERT_FALSE(db.ok()) << "byte " << at << " of " << bytes.size();
      EXPECT_CONTAINS(db.status().message(), "checksum mismatch");
      ++refused;
    }
    EXPECT_GE(refused, 15);
  }
  std::remove(path.c_str());
}

TEST_F(IndexFileTest, ServesCopyInHugePagesEqualsTheOtherKinds) {
  // An index of 2 MiB or more (the writer section made an unknown one of
  // 3 MiB, as below) is copied into 2 MiB transparent huge pages where the
  // kernel gives them, else into a memfd or anonymous memory: each kind
  // loads the same database, and keeps it after the file is truncated.
  std::string bytes = bytes_;
  const size_t pad = size_t{3} << 20;
  const size_t at = bytes.size();
  ASSERT_EQ(at % 64, 0u);
  bytes.append(pad, '\x3c');
  StatusOr<std::vector<IndexSectionEntry>> table =
      ReadIndexSections(bytes_.data(), bytes_.size(), "t");
  ASSERT_TRUE(table.ok());
  size_t writer = table->size();
  for (size_t k = 0; k < table->size(); ++k) {
    if ((*table)[k].id == static_cast<uint32_t>(IndexSection::kWriter)) {
      writer = k;
    }
  }
  ASSERT_LT(writer, table->size());
  const size_t e = EntryAt(writer);
  Put<uint32_t>(&bytes, e, 99);
  Put<uint64_t>(&bytes, e + 8, at);
  Put<uint64_t>(&bytes, e + 16, pad);
  Put<uint32_t>(&bytes, e + 24, Crc32cPortable(bytes.data() + at, pad));
  Put<uint64_t>(&bytes, 16, bytes.size());
  Put<uint32_t>(&bytes, 28,
                Crc32cPortable(bytes.data() + kIndexHeaderSize,
                               table->size() * kIndexSectionEntrySize));
  Put<uint32_t>(&bytes, 60, BitwiseCrc32c(bytes.data(), 60));
  StatusOr<std::unique_ptr<Database>> want =
      ParseIndex(bytes, "big.kmi", IndexLoadOptions::Verified());
  ASSERT_TRUE(want.ok()) << want.status().ToString();
  std::string want_bytes;
  ASSERT_TRUE(SerializeIndex(**want, &want_bytes).ok());
  const std::string path = TempDir() + "/huge.kmi";
  struct Kind {
    const char* name;
    bool huge_pages, memfd;
  };
  for (const Kind& kind :
       {Kind{"huge pages", true, true}, Kind{"memfd", false, true},
        Kind{"anonymous", false, false}}) {
    SCOPED_TRACE(kind.name);
    WriteAll(path, bytes);
    IndexCopyOptions options;
    options.huge_pages = kind.huge_pages;
    options.memfd = kind.memfd;
    StatusOr<std::unique_ptr<Database>> copy = LoadIndexCopy(path, options);
    ASSERT_TRUE(copy.ok()) << copy.status().ToString();
    ASSERT_EQ(::truncate(path.c_str(), 0), 0);
    EXPECT_EQ((*copy)->num_motions(), (*want)->num_motions());
    EXPECT_EQ((*copy)->total_frames(), (*want)->total_frames());
    std::string again;
    ASSERT_TRUE(SerializeIndex(**copy, &again).ok());
    EXPECT_TRUE(again == want_bytes);
  }
  std::remove(path.c_str());
}

TEST_F(IndexFileTest, ParallelChecksumsNameTheFirstDamagedSection) {
  // Over 16 MiB the section CRCs are checked on two threads; the error is
  // still the first damaged section in table order. The writer section
  // (optional) becomes an unknown one (loaders skip unknown ids, CRC
  // included) of 24 MiB at the end of the file.
  std::string bytes = bytes_;
  const size_t pad = size_t{24} << 20;
  const size_t at = bytes.size();  // sections start at multiples of 64
  ASSERT_EQ(at % 64, 0u);
  bytes.append(pad, '\x5a');
  StatusOr<std::vector<IndexSectionEntry>> table =
      ReadIndexSections(bytes_.data(), bytes_.size(), "t");
  ASSERT_TRUE(table.ok());
  size_t writer = table->size();
  for (size_t k = 0; k < table->size(); ++k) {
    if ((*table)[k].id == static_cast<uint32_t>(IndexSection::kWriter)) {
      writer = k;
    }
  }
  ASSERT_LT(writer, table->size());
  const size_t e = EntryAt(writer);
  Put<uint32_t>(&bytes, e, 99);
  Put<uint64_t>(&bytes, e + 8, at);
  Put<uint64_t>(&bytes, e + 16, pad);
  Put<uint32_t>(&bytes, e + 24, Crc32cPortable(bytes.data() + at, pad));
  Put<uint64_t>(&bytes, 16, bytes.size());
  Put<uint32_t>(&bytes, 28,
                Crc32cPortable(bytes.data() + kIndexHeaderSize,
                               table->size() * kIndexSectionEntrySize));
  Put<uint32_t>(&bytes, 60, BitwiseCrc32c(bytes.data(), 60));
  StatusOr<std::unique_ptr<Database>> db =
      ParseIndex(bytes, "big.kmi", IndexLoadOptions::Verified());
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  // Damage the big section (checked alone on one thread) and a later small
  // one: the small one is named only when the big one is whole.
  std::string both = bytes;
  both[at + pad / 2] ^= 1;
  both[SectionOffset(bytes_, IndexSection::kTreePermutation)] ^= 1;
  db = ParseIndex(both, "big.kmi", IndexLoadOptions::Verified());
  ASSERT_FALSE(db.ok());
  EXPECT_CONTAINS(db.status().message(), "checksum mismatch in section 12");
  std::string big = bytes;
  big[at + pad / 2] ^= 1;
  db = ParseIndex(big, "big.kmi", IndexLoadOptions::Verified());
  ASSERT_FALSE(db.ok());
  EXPECT_CONTAINS(db.status().message(), "checksum mismatch in section 99");
}

TEST_F(IndexFileTest, FlippedHeaderOrTableByteIsAChecksumMismatch) {
  for (size_t at : {size_t{13}, size_t{40}, size_t{59}}) {
    std::string bytes = bytes_;
    bytes[at] ^= 0x01;
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "header checksum mismatch");
  }
  for (size_t at : {EntryAt(0), EntryAt(6) + 24, EntryAt(12) + 31}) {
    std::string bytes = bytes_;
    bytes[at] ^= 0x01;
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "section table checksum mismatch");
  }
}

TEST_F(IndexFileTest, ExtraBytesAfterTheFileAreALengthMismatch) {
  const std::string msg = ExpectCorrupt(bytes_ + std::string(5, '\0'));
  EXPECT_CONTAINS(msg, "header says");
  EXPECT_CONTAINS(msg, "trailing bytes");
}

TEST_F(IndexFileTest, HugeHeaderSizeFieldIsRejectedWithoutAllocating) {
  for (uint64_t size :
       {uint64_t{1} << 63, ~uint64_t{0}, uint64_t{bytes_.size() + 64}}) {
    SCOPED_TRACE(size);
    std::string bytes = bytes_;
    Put<uint64_t>(&bytes, 16, size);
    Put<uint32_t>(&bytes, 60, BitwiseCrc32c(bytes.data(), 60));
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "header says");
  }
}

// ---------------------------------------------------------------------------
// Damage behind valid checksums: the loader's own structure checks.

TEST_F(IndexFileTest, ResealingAnUntouchedFileStillParses) {
  std::string bytes = bytes_;
  Reseal(&bytes);
  EXPECT_TRUE(bytes == bytes_);
  EXPECT_TRUE(ParseIndex(bytes, "same.kmi").ok());
}

TEST_F(IndexFileTest, SectionTableOutsideTheFileIsCorruption) {
  for (uint32_t n : {~uint32_t{0}, uint32_t{1} << 28}) {
    std::string bytes = bytes_;
    Put<uint32_t>(&bytes, 24, n);
    Put<uint32_t>(&bytes, 60, BitwiseCrc32c(bytes.data(), 60));
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "outside the file");
  }
}

TEST_F(IndexFileTest, SectionOutsideTheFileOrMisalignedIsCorruption) {
  const size_t e = EntryAt(IndexOf(IndexSection::kFeatures));
  struct Edit {
    size_t at;  // 8 = offset, 16 = size
    uint64_t value;
  };
  for (Edit edit :
       {Edit{8, bytes_.size() + 64}, Edit{8, ~uint64_t{0} & ~uint64_t{63}},
        Edit{8, Get<uint64_t>(bytes_, e + 8) + 4}, Edit{16, ~uint64_t{0}},
        Edit{16, bytes_.size()}, Edit{16, Get<uint64_t>(bytes_, e + 16) + 1},
        Edit{8, 0}}) {
    SCOPED_TRACE(::testing::Message() << edit.at << " = " << edit.value);
    std::string bytes = bytes_;
    Put<uint64_t>(&bytes, e + edit.at, edit.value);
    EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "section 4");
  }
}

TEST_F(IndexFileTest, OverlappingSectionsAreCorruption) {
  // Point the means at the features' bytes (same size or not, they overlap).
  std::string bytes = bytes_;
  Put<uint64_t>(&bytes, EntryAt(IndexOf(IndexSection::kIntervalMeans)) + 8,
                SectionOffset(bytes_, IndexSection::kFeatures));
  EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "overlap");
}

TEST_F(IndexFileTest, MissingDuplicateOrMistypedSectionsAreCorruption) {
  const size_t e = EntryAt(IndexOf(IndexSection::kSegments));
  std::string missing = bytes_;
  Put<uint32_t>(&missing, e, 99);  // an unknown id instead: segments missing
  EXPECT_CONTAINS(ExpectCorruptResealed(missing), "'segments' is missing");
  std::string twice = bytes_;
  Put<uint32_t>(&twice, e, static_cast<uint32_t>(IndexSection::kFeatures));
  EXPECT_CONTAINS(ExpectCorruptResealed(twice), "appears twice");
  std::string typed = bytes_;
  Put<uint32_t>(&typed, e + 4, 4);
  EXPECT_CONTAINS(ExpectCorruptResealed(typed), "4-byte elements, expected 8");
}

// Section 14 holds the writing build's version; files written before it
// existed (13 sections) load, and say "" for the writer.
TEST_F(IndexFileTest, WriterSectionNamesTheBuildThatWroteTheFile) {
  const std::string expected = std::string("kinematch ") + KinematchVersion();
  const uint64_t off = SectionOffset(bytes_, IndexSection::kWriter);
  const uint64_t size = SectionSize(bytes_, IndexSection::kWriter);
  EXPECT_EQ(bytes_.substr(off, size), expected);  // read directly
  StatusOr<std::string> w = ReadIndexWriter(bytes_.data(), bytes_.size(), "i");
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_EQ(*w, expected);
  EXPECT_EQ(std::string(KinematchVersion()).find_first_not_of("0123456789."),
            std::string::npos)
      << KinematchVersion();
}

TEST_F(IndexFileTest, FileWithoutTheWriterSectionStillLoads) {
  std::string old = bytes_;
  // Sections 1-13 only, as format 4 was written (the optional ones after
  // the writer are dropped with it).
  Put<uint32_t>(&old, 24, IndexOf(IndexSection::kWriter));
  Reseal(&old);
  StatusOr<std::unique_ptr<Database>> db = ParseIndex(old, "old.kmi");
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  EXPECT_EQ((*db)->num_motions(), db_->num_motions());
  StatusOr<std::string> w = ReadIndexWriter(old.data(), old.size(), "old.kmi");
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_EQ(*w, "");
}

// Section 16 holds every motion's clip sketch (core/clip_sketch.h), read
// back as the built database computed them; a file without it loads with
// none, and searches without the sketch route.
TEST_F(IndexFileTest, ClipSketchesRoundTripAndAreOptional) {
  const uint32_t n = SectionCount(bytes_);
  const size_t e = EntryAt(n - 1);
  ASSERT_EQ(Get<uint32_t>(bytes_, e),
            static_cast<uint32_t>(IndexSection::kClipSketches));
  EXPECT_EQ(Get<uint32_t>(bytes_, e + 4), 4u);
  ASSERT_EQ(Get<uint64_t>(bytes_, e + 16), 4 * db_->sketches().size());
  const uint64_t off = Get<uint64_t>(bytes_, e + 8);
  for (size_t k = 0; k < db_->sketches().size(); ++k) {
    ASSERT_EQ(Get<float>(bytes_, off + 4 * k), db_->sketches()[k]) << k;
  }
  StatusOr<std::unique_ptr<Database>> loaded = ParseIndex(bytes_, "s.kmi");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  ASSERT_EQ((*loaded)->sketches().size(), db_->sketches().size());
  EXPECT_TRUE(std::equal(db_->sketches().begin(), db_->sketches().end(),
                         (*loaded)->sketches().begin()));
  // Without the section (as written before it): no sketches, same search
  // as the built database's without the route.
  std::string old = bytes_;
  Put<uint32_t>(&old, 24, n - 1);
  Reseal(&old);
  loaded = ParseIndex(old, "old.kmi");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_TRUE((*loaded)->sketches().empty());
  SearchOptions no_route;
  no_route.sketch_candidates = 0;
  const std::vector<Hit> a =
      (*loaded)->Search((*loaded)->motion(2), SearchOptions(), nullptr);
  const std::vector<Hit> b = db_->Search(db_->motion(2), no_route, nullptr);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k].motion, b[k].motion);
}

// IndexLoadOptions::sketch_bound false: the sketches load, their bound is
// not built, and every search scores each clip's sketch instead; without a
// read budget that sends the same candidates, so the same hits as the
// database loaded with its bound (and as the built one).
TEST_F(IndexFileTest, LoadingWithoutTheSketchBoundSearchesTheSame) {
  StatusOr<std::unique_ptr<Database>> with = ParseIndex(bytes_, "b.kmi");
  ASSERT_TRUE(with.ok()) << with.status().ToString();
  IndexLoadOptions load;
  load.sketch_bound = false;
  StatusOr<std::unique_ptr<Database>> without =
      ParseIndex(bytes_, "nb.kmi", load);
  ASSERT_TRUE(without.ok()) << without.status().ToString();
  ASSERT_NE((*with)->sketch_bound(), nullptr);
  EXPECT_EQ((*without)->sketch_bound(), nullptr);
  ASSERT_EQ((*without)->sketches().size(), db_->sketches().size());
  for (const char* q : kQueries) {
    const AnalyzedMotion query = Analyze(q, db_->options());
    for (MatchMode mode : {MatchMode::kAuto, MatchMode::kClip}) {
      SCOPED_TRACE(q);
      SearchOptions so;
      so.match_mode = mode;
      so.top_k = 6;
      SearchStats bound_stats, scan_stats;
      SearchScratch a, b;
      ExpectSameHits((*with)->Search(ViewOf(query), so, &a, &bound_stats),
                     (*without)->Search(ViewOf(query), so, &b, &scan_stats));
      // The scan scored every clip in full; the bound never more.
      EXPECT_GE(scan_stats.cells, bound_stats.cells);
    }
  }
}

TEST_F(IndexFileTest, DamagedClipSketchesAreCorruption) {
  const uint32_t n = SectionCount(bytes_);
  const uint64_t off = Get<uint64_t>(bytes_, EntryAt(n - 1) + 8);
  std::string flipped = bytes_;
  flipped[off + 5] ^= 0x20;
  EXPECT_CONTAINS(ExpectCorrupt(flipped), "checksum mismatch in section 16");
  // A section of the wrong size, resealed: named.
  std::string cut = bytes_;
  Put<uint64_t>(&cut, EntryAt(n - 1) + 16,
                Get<uint64_t>(cut, EntryAt(n - 1) + 16) - 4);
  EXPECT_CONTAINS(ExpectCorruptResealed(cut), "clip sketches hold");
}

// Section 17 holds the hub correction's radii (core/hubness.h), read back
// as written; a file without it loads with none (hits rank by distance); a
// damaged one is Corruption naming it.
TEST_F(IndexFileTest, NeighbourRadiiRoundTripAndAreOptional) {
  StatusOr<std::unique_ptr<Database>> db = ParseIndex(bytes_, "r.kmi");
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  EXPECT_FALSE((*db)->has_neighbour_radii());  // the fixture has none
  std::vector<float> radii(2 * (*db)->num_motions());
  for (size_t k = 0; k < radii.size(); ++k) radii[k] = 0.01f * (k + 1);
  ASSERT_TRUE((*db)->SetNeighbourRadii(radii).ok());
  std::string with;
  ASSERT_TRUE(SerializeIndex(**db, &with).ok());
  const uint32_t n = SectionCount(with);
  ASSERT_EQ(n, SectionCount(bytes_) + 1);
  const size_t e = EntryAt(n - 1);
  ASSERT_EQ(Get<uint32_t>(with, e),
            static_cast<uint32_t>(IndexSection::kNeighbourRadii));
  EXPECT_EQ(Get<uint32_t>(with, e + 4), 4u);
  ASSERT_EQ(Get<uint64_t>(with, e + 16), 4 * radii.size());
  const uint64_t off = Get<uint64_t>(with, e + 8);
  for (size_t k = 0; k < radii.size(); ++k) {
    ASSERT_EQ(Get<float>(with, off + 4 * k), radii[k]) << k;
  }
  StatusOr<std::unique_ptr<Database>> loaded = ParseIndex(with, "r.kmi");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ((*loaded)->neighbour_radii(), radii);
  // Searches score with them: the same hits and scores as the database
  // they were set on.
  const std::vector<Hit> a =
      (*loaded)->Search((*loaded)->motion(1), SearchOptions(), nullptr);
  const std::vector<Hit> b =
      (*db)->Search((*db)->motion(1), SearchOptions(), nullptr);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].motion, b[k].motion);
    EXPECT_EQ(a[k].score, b[k].score);
    // The correction is applied (the first hit is the query itself, at 0).
    if (a[k].distance > 0) {
      EXPECT_LT(a[k].score, a[k].distance);
    }
  }
  // Damaged: a flipped byte, a negative radius, one motion's radii short.
  std::string flipped = with;
  flipped[off + 2] ^= 0x08;
  EXPECT_CONTAINS(ExpectCorrupt(flipped), "checksum mismatch in section 17");
  std::string negative = with;
  Put<float>(&negative, off + 4 * 3, -1.0f);
  EXPECT_CONTAINS(ExpectCorruptResealed(negative), "section 'neighbour radii'");
  std::string cut = with;
  Put<uint64_t>(&cut, e + 16, Get<uint64_t>(cut, e + 16) - 8);
  EXPECT_CONTAINS(ExpectCorruptResealed(cut), "neighbour radii hold");
}

TEST_F(IndexFileTest, DamagedWriterSectionIsCorruption) {
  const uint64_t off = SectionOffset(bytes_, IndexSection::kWriter);
  std::string flipped = bytes_;
  flipped[off] ^= 0x10;
  StatusOr<std::string> w =
      ReadIndexWriter(flipped.data(), flipped.size(), "dmg.kmi");
  ASSERT_FALSE(w.ok());
  EXPECT_CONTAINS(w.status().message(), "checksum mismatch in section 14");
  std::string control = bytes_;
  control[off] = '\n';
  Reseal(&control);
  w = ReadIndexWriter(control.data(), control.size(), "dmg.kmi");
  ASSERT_FALSE(w.ok());
  EXPECT_CONTAINS(w.status().message(), "not printable");
}

TEST_F(IndexFileTest, MotionRowsThatDoNotFollowAreCorruption) {
  for (int64_t v : {int64_t{-1}, int64_t{1}, int64_t{1} << 40}) {
    std::string bytes = bytes_;
    Put<int64_t>(&bytes, Record(1) + kRecFrameBegin, v);
    EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "do not follow");
  }
  std::string bytes = bytes_;
  Put<int32_t>(&bytes, Record(1) + kRecIntervalBegin, 0);
  EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "do not follow");
}

TEST_F(IndexFileTest, HugeOrNegativeCountsAreCorruptionNotAnAllocation) {
  for (size_t field : {kRecFrames, kRecIntervals, kRecSegments}) {
    for (int32_t n : {-1, INT32_MAX, INT32_MIN, 100000}) {
      SCOPED_TRACE(::testing::Message() << "field " << field << " = " << n);
      std::string bytes = bytes_;
      Put<int32_t>(&bytes, Record(0) + field, n);
      const std::string msg = ExpectCorruptResealed(bytes);
      EXPECT_CONTAINS(msg, db_->info(0).name);
    }
  }
}

TEST_F(IndexFileTest, OneMotionFewerOrMoreIsCorruption) {
  // Drop the last record: the columns then hold rows no motion owns.
  std::string fewer = bytes_;
  const size_t e = EntryAt(IndexOf(IndexSection::kMotions));
  Put<uint64_t>(&fewer, e + 16, Get<uint64_t>(bytes_, e + 16) - 64);
  EXPECT_CONTAINS(ExpectCorruptResealed(fewer), "column holds");
  // One frame more in the last motion: past the end of the features.
  std::string more = bytes_;
  const int last = db_->num_motions() - 1;
  Put<int32_t>(&more, Record(last) + kRecFrames,
               db_->motion(last).num_frames + 1);
  EXPECT_CONTAINS(ExpectCorruptResealed(more), "past the end");
}

TEST_F(IndexFileTest, IntervalOutsideItsFramesOrOutOfOrderIsCorruption) {
  const int frames = db_->motion(0).num_frames;
  const size_t iv = SectionOffset(bytes_, IndexSection::kIntervals);
  struct Edit {
    size_t at;
    int32_t value;
  };
  // [0] = first start, [4] = first end, [8] = second start.
  for (Edit e : {Edit{iv + 4, frames + 1}, Edit{iv, -1},
                 Edit{iv + 4, db_->motion(0).intervals[0].start},
                 Edit{iv + 4, INT32_MAX}, Edit{iv + 8, 0}}) {
    SCOPED_TRACE(::testing::Message() << e.at - iv << " = " << e.value);
    std::string bytes = bytes_;
    Put<int32_t>(&bytes, e.at, e.value);
    EXPECT_CONTAINS(ExpectCorruptResealed(bytes),
                    "outside its frames or out of order");
  }
}

TEST_F(IndexFileTest, SegmentOutsideItsFramesIsCorruption) {
  const size_t sg = SectionOffset(bytes_, IndexSection::kSegments);
  for (int32_t v : {-1, db_->motion(0).num_frames + 1, INT32_MAX}) {
    std::string bytes = bytes_;
    Put<int32_t>(&bytes, sg + 4, v);
    EXPECT_CONTAINS(ExpectCorruptResealed(bytes),
                    "segment 0 is outside its frames");
  }
}

TEST_F(IndexFileTest, NameOutsideTheStringsIsCorruption) {
  for (uint64_t off : {~uint64_t{0}, uint64_t{1} << 40}) {
    std::string bytes = bytes_;
    Put<uint64_t>(&bytes, Record(1) + kRecStrings, off);
    EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "outside the strings");
  }
  std::string bytes = bytes_;
  Put<uint32_t>(&bytes, Record(0) + kRecNameSize, ~uint32_t{0});
  EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "outside the strings");
}

TEST_F(IndexFileTest, BadSourceRateIsCorruption) {
  for (double fps : {0.0, -120.0, std::numeric_limits<double>::quiet_NaN()}) {
    std::string bytes = bytes_;
    Put<double>(&bytes, Record(0) + kRecSourceFps, fps);
    EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "source frame count or rate");
  }
}

// The yaw-rate channel's fields are the last of the options section
// (index_file.cc): turn_seconds (f64), turn_weight (f32), then
// turn_rate_cap (f64). A value written there is the one loaded; a file
// written before a field (its options section shorter by it) reads it as
// the channel its motions were analysed with: no cap, and before the turn
// fields the per-frame rate at weight 1.
TEST_F(IndexFileTest, TurnOptionsRoundTripAndAnOlderFileReadsThemOff) {
  const size_t at = SectionOffset(bytes_, IndexSection::kOptions);
  const size_t size = SectionSize(bytes_, IndexSection::kOptions);
  const NormalizeOptions& saved = db_->options().normalize;
  ASSERT_EQ(Get<double>(bytes_, at + size - 8), saved.turn_rate_cap);
  ASSERT_EQ(Get<float>(bytes_, at + size - 12), saved.turn_weight);
  ASSERT_EQ(Get<double>(bytes_, at + size - 20), saved.turn_seconds);
  {
    std::string bytes = bytes_;
    Put<double>(&bytes, at + size - 8, 5.5);
    Reseal(&bytes);
    StatusOr<std::unique_ptr<Database>> db = ParseIndex(bytes, "cap.kmi");
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    EXPECT_EQ((*db)->options().normalize.turn_rate_cap, 5.5);
    EXPECT_EQ((*db)->options().normalize.turn_weight, saved.turn_weight);
  }
  const size_t entry = EntryAt(IndexOf(IndexSection::kOptions));
  // The options section cut by `cut` bytes (a file from before its last
  // fields), loaded: its normaliser's options.
  auto load_cut = [&](uint64_t cut, NormalizeOptions* o) {
    std::string old = bytes_;
    Put<uint64_t>(&old, entry + 16, size - cut);
    Reseal(&old);
    StatusOr<std::unique_ptr<Database>> db = ParseIndex(old, "old.kmi");
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    *o = (*db)->options().normalize;
  };
  NormalizeOptions o;
  load_cut(8, &o);  // before turn_rate_cap
  EXPECT_EQ(o.turn_rate_cap, 0.0);
  EXPECT_EQ(o.turn_seconds, saved.turn_seconds);
  EXPECT_EQ(o.turn_weight, saved.turn_weight);
  load_cut(20, &o);  // before turn_seconds and turn_weight
  EXPECT_EQ(o.turn_rate_cap, 0.0);
  EXPECT_EQ(o.turn_seconds, 0.0);
  EXPECT_EQ(o.turn_weight, 1.0f);
  {
    std::string bad = bytes_;  // a negative cap is corruption
    Put<double>(&bad, at + size - 8, -1.0);
    EXPECT_CONTAINS(ExpectCorruptResealed(bad), "turn_rate_cap");
  }
}

TEST_F(IndexFileTest, UnknownFeatureSetIsCorruption) {
  std::string bytes = bytes_;
  Put<int32_t>(&bytes, SectionOffset(bytes_, IndexSection::kOptions), 99);
  EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "feature set");
}

TEST_F(IndexFileTest, InvalidOptionsAreCorruption) {
  std::string bytes = bytes_;
  Put<double>(&bytes, SectionOffset(bytes_, IndexSection::kOptions) + 4,
              -30.0);  // fps
  EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "options");
}

TEST_F(IndexFileTest, TreeWhosePermutationIsNotOneIsCorruption) {
  const size_t at = SectionOffset(bytes_, IndexSection::kTreePermutation);
  ASSERT_EQ(SectionSize(bytes_, IndexSection::kTreePermutation),
            4u * db_->total_segments());
  for (int32_t id : {-1, db_->total_segments(), INT32_MAX}) {
    SCOPED_TRACE(id);
    std::string bytes = bytes_;
    Put<int32_t>(&bytes, at, id);
    EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "permutation");
  }
  std::string bytes = bytes_;  // a repeated id
  Put<int32_t>(&bytes, at, Get<int32_t>(bytes_, at + 4));
  EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "permutation");
}

TEST_F(IndexFileTest, NonFiniteTreePointIsCorruption) {
  std::string bytes = bytes_;
  Put<float>(&bytes, SectionOffset(bytes_, IndexSection::kTreePoints),
             std::numeric_limits<float>::quiet_NaN());
  EXPECT_CONTAINS(ExpectCorruptResealed(bytes), "non-finite");
}

TEST_F(IndexFileTest, TreeOfOtherDimensionOrSizeIsCorruption) {
  // One unit fewer in the tree than the motions have.
  std::string bytes = bytes_;
  const size_t pe = EntryAt(IndexOf(IndexSection::kTreePermutation));
  Put<uint64_t>(&bytes, pe + 16, Get<uint64_t>(bytes_, pe + 16) - 4);
  ExpectCorruptResealed(bytes);
  // Centroids that are not nodes x dims.
  std::string cent = bytes_;
  const size_t ce = EntryAt(IndexOf(IndexSection::kTreeCentroids));
  Put<uint64_t>(&cent, ce + 16, Get<uint64_t>(bytes_, ce + 16) - 4);
  ExpectCorruptResealed(cent);
}

TEST_F(IndexFileTest, EveryTruncatedResealedFileFailsCleanly) {
  // Cut the file at many points and re-seal what is left: each cut must fail
  // in the structure checks (never crash, never succeed).
  for (int i = 1; i < 64; ++i) {
    const size_t keep = kHeader + (bytes_.size() - kHeader) * i / 64;
    SCOPED_TRACE(keep);
    ExpectCorruptResealed(bytes_.substr(0, keep));
  }
}

// ---------------------------------------------------------------------------
// Atomic writes.

std::vector<std::string> Entries(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

TEST_F(IndexFileTest, SaveLeavesOnlyTheTargetBehind) {
  const std::string dir = TempDir() + "/atomic";
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(SaveIndex(*db_, dir + "/db.kmi").ok());
  EXPECT_EQ(Entries(dir), std::vector<std::string>{"db.kmi"});
  EXPECT_TRUE(ReadAll(dir + "/db.kmi") == bytes_);
}

TEST_F(IndexFileTest, SavingOverAnIndexReplacesItWhole) {
  const std::string dir = TempDir() + "/replace";
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/db.kmi";
  ASSERT_TRUE(SaveIndex(*db_, path).ok());
  std::unique_ptr<Database> small = BuildDatabase(1);
  ASSERT_NE(small, nullptr);
  std::string small_bytes;
  ASSERT_TRUE(SerializeIndex(*small, &small_bytes).ok());
  ASSERT_LT(small_bytes.size(), bytes_.size());
  ASSERT_TRUE(SaveIndex(*small, path).ok());
  EXPECT_TRUE(ReadAll(path) == small_bytes);  // no tail of the old file
  EXPECT_EQ(Entries(dir), std::vector<std::string>{"db.kmi"});
  StatusOr<std::unique_ptr<Database>> loaded = LoadIndex(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ((*loaded)->num_motions(), 1);
}

TEST_F(IndexFileTest, SavingIntoAMissingFolderIsAnIoErrorAndWritesNothing) {
  const std::string dir = TempDir() + "/no-such-folder";
  const std::string path = dir + "/db.kmi";
  Status s = SaveIndex(*db_, path);
  EXPECT_EQ(s.code(), Status::Code::kIoError) << s.ToString();
  EXPECT_CONTAINS(s.message(), dir);
  EXPECT_FALSE(std::filesystem::exists(dir));
}

// ---------------------------------------------------------------------------
// CRC-32C.

TEST(Crc32c, MatchesTheStandardCheckValues) {
  // RFC 3720 B.4 and the usual check string.
  EXPECT_EQ(Crc32c("123456789", 9), 0xE3069283u);
  const std::string zeros(32, '\0'), ones(32, '\xff');
  EXPECT_EQ(Crc32c(zeros.data(), 32), 0x8A9136AAu);
  EXPECT_EQ(Crc32c(ones.data(), 32), 0x62A8AB43u);
  EXPECT_EQ(Crc32c("", 0), 0u);
  const char* fox = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(Crc32c(fox, std::strlen(fox)), 0x22620404u);
}

TEST(Crc32c, FastAndPortableEqualTheBitwiseOracle) {
  // Every length 0..200 at every alignment 0..7, then some long buffers.
  std::mt19937 rng(7);
  std::string buf(1 << 16, '\0');
  for (char& c : buf) c = static_cast<char>(rng());
  for (size_t align = 0; align < 8; ++align) {
    for (size_t n = 0; n <= 200; ++n) {
      const char* p = buf.data() + align;
      const uint32_t want = BitwiseCrc32c(p, n);
      ASSERT_EQ(Crc32c(p, n), want) << "align " << align << " length " << n;
      ASSERT_EQ(Crc32cPortable(p, n), want)
          << "align " << align << " length " << n;
    }
  }
  for (size_t n :
       {size_t{4096}, size_t{12289}, size_t{65000}, buf.size() - 3}) {
    EXPECT_EQ(Crc32c(buf.data() + 3, n), BitwiseCrc32c(buf.data() + 3, n)) << n;
  }
}

}  // namespace
}  // namespace kinematch
