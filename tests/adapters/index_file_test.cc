// Tests for adapters/index_file: the save/load round trip of a database built
// from real files, damage of every kind (each a clear Corruption, never a
// crash or a huge allocation), atomic writes and the CRC-32 check value.
#include "adapters/index_file.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/database.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::TempDir;

// EXPECT that `text` contains `part`, printing both when it does not.
#define EXPECT_CONTAINS(text, part)                                   \
  EXPECT_NE(std::string(text).find(part), std::string::npos)          \
      << "\"" << (text) << "\" does not contain \"" << (part) << "\""

constexpr size_t kHeader = 32;
// Bytes of the options block that opens the payload (see WriteOptions):
// i32 set, f64 fps, f32 root weight, f64 tau, i32 min, i32 max, u8 lm,
// 3 x f64 segment options, 2 x i32 tree options, i32 index unit,
// f64 interval max seconds.
constexpr size_t kOptionsBytes = 4 + 8 + 4 + 8 + 4 + 4 + 1 + 24 + 8 + 4 + 8;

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

std::unique_ptr<Database> BuildDatabase(int num_files) {
  DatabaseOptions options;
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

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)),
                     std::istreambuf_iterator<char>());
}

void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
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

// Recomputes the header's payload size and CRC after an edit, so the
// payload's own bounds checks are what the parser has to rely on.
void Reseal(std::string* bytes) {
  Put<uint64_t>(bytes, 16, bytes->size() - kHeader);
  Put<uint32_t>(bytes, 24, Crc32(bytes->data() + kHeader,
                                 bytes->size() - kHeader));
}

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

  // Payload offset of the first motion's fields (name, label known).
  static size_t FirstMotion() { return kHeader + kOptionsBytes + 4; }
  static size_t FirstFeatureCount() {
    const MotionInfo& info = db_->info(0);
    return FirstMotion() + 4 + info.name.size() + 4 + info.label.size() + 8 +
           4 + 8 + 4 + 4 + 8;
  }
  static size_t FirstIntervalCount() {
    const AnalyzedMotion& m = db_->motion(0);
    return FirstFeatureCount() + 8 + m.seq.features.size() * sizeof(float);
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

  static Database* db_;
  static std::string bytes_;
};

Database* IndexFileTest::db_ = nullptr;
std::string IndexFileTest::bytes_;

// ---------------------------------------------------------------------------
// Round trip.

TEST_F(IndexFileTest, LayoutOffsetsUsedByTheseTestsMatchTheFile) {
  EXPECT_EQ(std::string(bytes_.data(), 8), std::string("KMINDEX\0", 8));
  EXPECT_EQ(Get<uint32_t>(bytes_, 8), kIndexFormatVersion);
  EXPECT_EQ(Get<uint64_t>(bytes_, 16), bytes_.size() - kHeader);
  EXPECT_EQ(Get<uint32_t>(bytes_, kHeader + kOptionsBytes),
            static_cast<uint32_t>(db_->num_motions()));
  EXPECT_EQ(Get<uint64_t>(bytes_, FirstFeatureCount()),
            db_->motion(0).seq.features.size());
  EXPECT_EQ(Get<uint32_t>(bytes_, FirstIntervalCount()),
            static_cast<uint32_t>(db_->motion(0).num_intervals()));
  ASSERT_GT(db_->motion(0).num_intervals(), 0);
  EXPECT_EQ(Get<int32_t>(bytes_, FirstIntervalCount() + 4),
            db_->motion(0).intervals[0].start);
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
    const AnalyzedMotion& x = db_->motion(i);
    const AnalyzedMotion& y = b.motion(i);
    EXPECT_EQ(y.seq.num_frames, x.seq.num_frames);
    EXPECT_EQ(y.seq.dims, x.seq.dims);
    EXPECT_EQ(y.seq.features, x.seq.features);
    EXPECT_EQ(y.seq.body_size, x.seq.body_size);
    ASSERT_EQ(y.num_intervals(), x.num_intervals());
    for (int k = 0; k < x.num_intervals(); ++k) {
      EXPECT_EQ(y.intervals[k].start, x.intervals[k].start);
      EXPECT_EQ(y.intervals[k].end, x.intervals[k].end);
      ASSERT_EQ(y.intervals[k].arcs.size(), x.intervals[k].arcs.size());
      for (size_t a = 0; a < x.intervals[k].arcs.size(); ++a) {
        EXPECT_EQ(y.intervals[k].arcs[a].theta_start,
                  x.intervals[k].arcs[a].theta_start);
        EXPECT_EQ(y.intervals[k].arcs[a].radius, x.intervals[k].arcs[a].radius);
        EXPECT_EQ(y.intervals[k].arcs[a].knot_frames,
                  x.intervals[k].arcs[a].knot_frames);
      }
    }
    EXPECT_EQ(y.interval_means, x.interval_means);
    ASSERT_EQ(y.segments.size(), x.segments.size());
    for (size_t s = 0; s < x.segments.size(); ++s) {
      EXPECT_EQ(y.segments[s].start, x.segments[s].start);
      EXPECT_EQ(y.segments[s].end, x.segments[s].end);
    }
    EXPECT_EQ(y.segment_descriptors, x.segment_descriptors);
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
      const std::vector<Hit> before = db_->Search(query, so, nullptr);
      const std::vector<Hit> after = (*loaded)->Search(query, so, nullptr);
      ASSERT_FALSE(before.empty());
      ASSERT_EQ(after.size(), before.size());
      for (size_t r = 0; r < before.size(); ++r) {
        EXPECT_EQ(after[r].motion, before[r].motion) << "rank " << r;
        EXPECT_EQ(after[r].start_frame, before[r].start_frame) << "rank " << r;
        EXPECT_EQ(after[r].end_frame, before[r].end_frame) << "rank " << r;
        EXPECT_EQ(after[r].distance, before[r].distance) << "rank " << r;
      }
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
  EXPECT_EQ(SerializeIndex(db, &bytes).code(),
            Status::Code::kInvalidArgument);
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

TEST_F(IndexFileTest, ForeignFileHasWrongMagic) {
  const std::string bvh = DataPath(kFiles[4]);
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(bvh);
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), Status::Code::kCorruption);
  EXPECT_CONTAINS(db.status().message(), bvh);
  EXPECT_CONTAINS(db.status().message(), "bad magic");
}

TEST_F(IndexFileTest, OtherFormatVersionIsNotSupported) {
  std::string bytes = bytes_;
  Put<uint32_t>(&bytes, 8, kIndexFormatVersion + 1);
  StatusOr<std::unique_ptr<Database>> db = ParseIndex(bytes, "v2.kmi");
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), Status::Code::kNotSupported);
  EXPECT_CONTAINS(db.status().message(), "v2.kmi");
  EXPECT_CONTAINS(db.status().message(), "version " + std::to_string(kIndexFormatVersion + 1));
}

TEST_F(IndexFileTest, HeaderCutShortSaysTruncated) {
  for (size_t n : {size_t{8}, size_t{12}, size_t{20}, kHeader - 1}) {
    SCOPED_TRACE(n);
    const std::string msg = ExpectCorrupt(bytes_.substr(0, n));
    EXPECT_CONTAINS(msg, "truncated");
  }
}

TEST_F(IndexFileTest, PayloadCutShortSaysTruncated) {
  const size_t payload = bytes_.size() - kHeader;
  for (size_t n : {kHeader, kHeader + 1, kHeader + payload / 2,
                   bytes_.size() - 1}) {
    SCOPED_TRACE(n);
    const std::string msg = ExpectCorrupt(bytes_.substr(0, n));
    EXPECT_CONTAINS(msg, "truncated");
    EXPECT_CONTAINS(msg, std::to_string(payload));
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

TEST_F(IndexFileTest, FlippedPayloadByteIsAChecksumMismatch) {
  for (size_t at : {kHeader, kHeader + (bytes_.size() - kHeader) / 2,
                    bytes_.size() - 1}) {
    SCOPED_TRACE(at);
    std::string bytes = bytes_;
    bytes[at] ^= 0x10;
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "checksum mismatch");
  }
}

TEST_F(IndexFileTest, ExtraBytesAfterThePayloadAreALengthMismatch) {
  std::string bytes = bytes_ + std::string(5, '\0');
  const std::string msg = ExpectCorrupt(bytes);
  EXPECT_CONTAINS(msg, "header says");
}

TEST_F(IndexFileTest, HugeHeaderSizeFieldIsRejectedWithoutAllocating) {
  for (uint64_t size : {uint64_t{1} << 63, ~uint64_t{0},
                        uint64_t{bytes_.size()}}) {
    SCOPED_TRACE(size);
    std::string bytes = bytes_;
    Put<uint64_t>(&bytes, 16, size);
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "header says");
  }
}

// ---------------------------------------------------------------------------
// Damage behind a valid checksum: the payload's own bounds checks.

TEST_F(IndexFileTest, ResealingAnUntouchedPayloadStillParses) {
  std::string bytes = bytes_;
  Reseal(&bytes);
  EXPECT_TRUE(ParseIndex(bytes, "same.kmi").ok());
}

TEST_F(IndexFileTest, HugeIntervalCountIsCorruptionNotAnAllocation) {
  for (uint32_t n : {uint32_t{1} << 31, ~uint32_t{0}, uint32_t{100000}}) {
    SCOPED_TRACE(n);
    std::string bytes = bytes_;
    Put<uint32_t>(&bytes, FirstIntervalCount(), n);
    Reseal(&bytes);
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "interval count");
  }
}

TEST_F(IndexFileTest, HugeMotionCountIsCorruption) {
  for (uint32_t n : {uint32_t{1} << 31, ~uint32_t{0}}) {
    SCOPED_TRACE(n);
    std::string bytes = bytes_;
    Put<uint32_t>(&bytes, kHeader + kOptionsBytes, n);
    Reseal(&bytes);
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "motion count");
  }
}

TEST_F(IndexFileTest, OneMotionMoreThanStoredIsCorruption) {
  std::string bytes = bytes_;
  Put<uint32_t>(&bytes, kHeader + kOptionsBytes,
                static_cast<uint32_t>(db_->num_motions() + 1));
  Reseal(&bytes);
  ExpectCorrupt(bytes);
}

TEST_F(IndexFileTest, OneMotionFewerLeavesTrailingBytes) {
  std::string bytes = bytes_;
  Put<uint32_t>(&bytes, kHeader + kOptionsBytes,
                static_cast<uint32_t>(db_->num_motions() - 1));
  Reseal(&bytes);
  ExpectCorrupt(bytes);
}

TEST_F(IndexFileTest, IntervalOutsideItsFramesIsCorruption) {
  const int frames = db_->motion(0).seq.num_frames;
  const size_t start = FirstIntervalCount() + 4, end = start + 4;
  struct Edit {
    size_t at;
    int32_t value;
  };
  for (Edit e : {Edit{end, frames + 1}, Edit{start, -1},
                 Edit{end, db_->motion(0).intervals[0].start},
                 Edit{end, INT32_MAX}}) {
    SCOPED_TRACE(e.value);
    std::string bytes = bytes_;
    Put<int32_t>(&bytes, e.at, e.value);
    Reseal(&bytes);
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "outside its frames");
  }
}

TEST_F(IndexFileTest, FeatureArrayOfTheWrongLengthIsCorruption) {
  for (uint64_t n : {uint64_t{1} << 62, uint64_t{0},
                     uint64_t{db_->motion(0).seq.features.size() + 1}}) {
    SCOPED_TRACE(n);
    std::string bytes = bytes_;
    Put<uint64_t>(&bytes, FirstFeatureCount(), n);
    Reseal(&bytes);
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "features");
  }
}

TEST_F(IndexFileTest, HugeFrameCountIsCorruption) {
  // Frame count just before the body size and source fps.
  const size_t frames_at = FirstFeatureCount() - 8 - 4 - 4;
  ASSERT_EQ(Get<int32_t>(bytes_, frames_at), db_->motion(0).seq.num_frames);
  for (int32_t n : {-1, INT32_MAX, INT32_MIN}) {
    SCOPED_TRACE(n);
    std::string bytes = bytes_;
    Put<int32_t>(&bytes, frames_at, n);
    Reseal(&bytes);
    ExpectCorrupt(bytes);
  }
}

TEST_F(IndexFileTest, HugeNameLengthIsCorruption) {
  std::string bytes = bytes_;
  Put<uint32_t>(&bytes, FirstMotion(), ~uint32_t{0});
  Reseal(&bytes);
  EXPECT_CONTAINS(ExpectCorrupt(bytes), "motion name");
}

TEST_F(IndexFileTest, UnknownFeatureSetIsCorruption) {
  std::string bytes = bytes_;
  Put<int32_t>(&bytes, kHeader, 99);
  Reseal(&bytes);
  EXPECT_CONTAINS(ExpectCorrupt(bytes), "feature set");
}

TEST_F(IndexFileTest, InvalidOptionsAreCorruption) {
  std::string bytes = bytes_;
  Put<double>(&bytes, kHeader + 4, -30.0);  // feature fps
  Reseal(&bytes);
  EXPECT_CONTAINS(ExpectCorrupt(bytes), "options");
}

// Payload offset of the tree's permutation count (the arrays close the file:
// ..., u64 n + n ints of permutation, u64 n*dims + floats of points).
size_t PermutationCount(const std::string& bytes, const Database& db) {
  const size_t n = static_cast<size_t>(db.total_segments());
  const size_t dims = static_cast<size_t>(db.options().normalize.dims());
  return bytes.size() - (8 + n * dims * 4) - (8 + n * 4);
}

TEST_F(IndexFileTest, TreeWhosePermutationIsNotOneIsCorruption) {
  const size_t at = PermutationCount(bytes_, *db_);
  ASSERT_EQ(Get<uint64_t>(bytes_, at),
            static_cast<uint64_t>(db_->total_segments()));
  for (int32_t id : {-1, db_->total_segments(), INT32_MAX}) {
    SCOPED_TRACE(id);
    std::string bytes = bytes_;
    Put<int32_t>(&bytes, at + 8, id);
    Reseal(&bytes);
    EXPECT_CONTAINS(ExpectCorrupt(bytes), "permutation");
  }
  // A repeated id.
  std::string bytes = bytes_;
  Put<int32_t>(&bytes, at + 8, Get<int32_t>(bytes_, at + 12));
  Reseal(&bytes);
  EXPECT_CONTAINS(ExpectCorrupt(bytes), "permutation");
}

TEST_F(IndexFileTest, NonFiniteTreePointIsCorruption) {
  std::string bytes = bytes_;
  Put<float>(&bytes, bytes.size() - 4, std::numeric_limits<float>::quiet_NaN());
  Reseal(&bytes);
  EXPECT_CONTAINS(ExpectCorrupt(bytes), "non-finite");
}

TEST_F(IndexFileTest, TreeDimensionOtherThanTheFeaturesIsCorruption) {
  // The tree's i32 dims field sits just before the nodes array. Walk back
  // from the permutation over centroids (u64 + nodes * dims floats) and nodes
  // (u64 + 16-byte nodes), trying node counts until both counts agree.
  const size_t dims = static_cast<size_t>(db_->options().normalize.dims());
  const size_t perm = PermutationCount(bytes_, *db_);
  size_t at = 0;
  for (size_t nodes = 1; nodes < 100000; ++nodes) {
    const size_t centroids_at = perm - (8 + nodes * dims * 4);
    if (centroids_at < 8 + nodes * 16 + 4) break;
    const size_t nodes_at = centroids_at - (8 + nodes * 16);
    if (Get<uint64_t>(bytes_, centroids_at) == nodes * dims &&
        Get<uint64_t>(bytes_, nodes_at) == nodes) {
      at = nodes_at - 4;
      break;
    }
  }
  ASSERT_GT(at, 0u);
  ASSERT_EQ(Get<int32_t>(bytes_, at), static_cast<int32_t>(dims));
  std::string bytes = bytes_;
  Put<int32_t>(&bytes, at, static_cast<int32_t>(dims) + 1);
  Reseal(&bytes);
  ExpectCorrupt(bytes);
}

TEST_F(IndexFileTest, TrailingBytesBehindAValidChecksumAreCorruption) {
  std::string bytes = bytes_ + std::string(3, '\x7f');
  Reseal(&bytes);
  EXPECT_CONTAINS(ExpectCorrupt(bytes), "trailing bytes");
}

TEST_F(IndexFileTest, EveryTruncatedResealedPayloadFailsCleanly) {
  // Cut the payload at many points and re-seal it: each cut must fail in the
  // payload reader (never crash, never succeed).
  const size_t payload = bytes_.size() - kHeader;
  for (int i = 0; i < 64; ++i) {
    const size_t keep = payload * i / 64;
    SCOPED_TRACE(keep);
    std::string bytes = bytes_.substr(0, kHeader + keep);
    Reseal(&bytes);
    ExpectCorrupt(bytes);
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
// CRC-32.

TEST(Crc32, MatchesTheStandardCheckValue) {
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
}

TEST(Crc32, EmptyInputIsZero) { EXPECT_EQ(Crc32("", 0), 0u); }

TEST(Crc32, MatchesAKnownString) {
  // zlib.crc32(b"The quick brown fox jumps over the lazy dog").
  const char* s = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(Crc32(s, std::strlen(s)), 0x414FA339u);
}

}  // namespace
}  // namespace kinematch
