// tests/core/allocation_test.cc: the live path's allocations, counted.
//
// This binary replaces the global operator new with one that counts, per
// thread, while a test has counting switched on (the oracle: every heap
// allocation of the C++ runtime goes through it; Eigen's fixed-size maths
// and the code under test allocate nothing else). Real HDM05 clips drive it.
//
// Asserted (issue: an allocation-free live path):
//   - LiveAnalyzer: 0 allocations on every frame that closes no kinetic
//     interval once warm (Gaussian segment closes included), and a fixed
//     bound on frames that close one;
//   - Database::Search with a reused SearchScratch: 0 allocations after the
//     first search, for both methods;
//   - SessionManager::OnMessage: 0 allocations for a quiet frame of a live
//     session (decode, validation, seq bookkeeping, body extraction and the
//     analyser).

#include <gtest/gtest.h>

#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "core/database.h"
#include "core/live_analyzer.h"
#include "stream/session_manager.h"
#include "tests/core/real_body.h"
#include "tests/test_data.h"

namespace {
thread_local bool g_counting = false;
thread_local long g_allocations = 0;

void* CountedAlloc(std::size_t n) {
  if (g_counting) ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* CountedAlignedAlloc(std::size_t n, std::align_val_t a) {
  if (g_counting) ++g_allocations;
  const std::size_t align = static_cast<std::size_t>(a);
  const std::size_t size =
      (std::max<std::size_t>(n, 1) + align - 1) / align * align;
  if (void* p = std::aligned_alloc(align, size)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(std::size_t n) { return CountedAlloc(n); }
void* operator new[](std::size_t n) { return CountedAlloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return CountedAlloc(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return CountedAlloc(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t a) {
  return CountedAlignedAlloc(n, a);
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return CountedAlignedAlloc(n, a);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}

namespace kinematch {
namespace {

// Allocations made by fn() on this thread.
template <typename Fn>
long CountAllocations(Fn fn) {
  g_allocations = 0;
  g_counting = true;
  fn();
  g_counting = false;
  return g_allocations;
}

TEST(AllocationCounter, SeesAnAllocation) {
  // The oracle itself: a vector that must allocate is counted.
  std::vector<int>* v = nullptr;
  const long n = CountAllocations([&] { v = new std::vector<int>(100); });
  delete v;
  EXPECT_EQ(n, 2);
}

using ::kinematch::testing::LoadBody;

const char* const kClips[] = {
    "hdm05/train/7/HDM_bd_lieDownFloor_001_120.amc",
    "hdm05/train/10/HDM_bd_squat1Reps_001_120.amc",
    "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc",
};

TEST(LiveAllocations, QuietFramesAllocateNothingAndClosesAreBounded) {
  // Three real clips played back to back twice (a 120 Hz stream), through a
  // 4 s window: after the first 8 s, frames that close no interval must not
  // allocate, whatever else happens on them (Gaussian segment closes,
  // window compaction).
  std::vector<BodyMotion> clips;
  for (const char* c : kClips) clips.push_back(LoadBody(c));
  LiveAnalyzerOptions options;
  options.window_seconds = 4.0;
  LiveAnalyzer live(options, 120.0);
  const int warm_frames = 8 * 120;
  const int tracks = options.analysis.normalize.num_joints();
  // Per closed interval: its arc vector and each arc's two knot vectors,
  // plus queue blocks (deques of intervals in the segmenter and analyser).
  const long close_bound = 2 * tracks + 8;
  int frame = 0, quiet = 0, quiet_with_segment = 0, closes = 0;
  long worst_close = 0;
  for (int pass = 0; pass < 2; ++pass) {
    for (const BodyMotion& body : clips) {
      const size_t stride = kBodyJointCount * 3;
      for (int f = 0; f < body.num_frames; ++f, ++frame) {
        const float* x = body.positions.data() + f * stride;
        const int segments_before = live.segments_closed();
        int closed = 0;
        const long n = CountAllocations([&] { closed = live.AddFrame(x); });
        if (frame < warm_frames) continue;
        if (closed == 0) {
          ++quiet;
          quiet_with_segment += live.segments_closed() > segments_before;
          EXPECT_EQ(n, 0) << "frame " << frame << " (quiet)";
        } else {
          ++closes;
          worst_close = std::max(worst_close, n);
          EXPECT_LE(n, close_bound)
              << "frame " << frame << " closed " << closed;
        }
      }
    }
  }
  // The stream exercised every case.
  EXPECT_GT(quiet, 1000);
  EXPECT_GT(quiet_with_segment, 3);
  EXPECT_GT(closes, 20);
  RecordProperty("worst_interval_close_allocations",
                 std::to_string(worst_close));
}

// Adds the HDM05 clip at `path` (under the data root) to *db, analysed with
// `options`.
void AddClip(const char* path, const DatabaseOptions& options, Database* db) {
  const BodyMotion body = LoadBody(path);
  MotionInfo info;
  info.name = path;
  info.source_fps = body.fps;
  info.source_frames = body.num_frames;
  db->Add(info, AnalyzeMotion(body, options));
}

TEST(SearchAllocations, AWarmedSearchAllocatesNothing) {
  // A small real database (four HDM05 clips) and live
  // windows of another clip as queries, both methods.
  DatabaseOptions options;
  Database db(options);
  const char* const files[] = {
      "hdm05/train/10/HDM_bd_squat1Reps_002_120.amc",
      "hdm05/train/6/HDM_bd_kickLFront1Reps_002_120.amc",
      "hdm05/train/7/HDM_bd_lieDownFloor_002_120.amc",
      "hdm05/train/11/HDM_bd_throwBasketball_002_120.amc",
  };
  for (const char* f : files) AddClip(f, options, &db);
  ASSERT_TRUE(db.BuildIndex().ok());
  LiveAnalyzerOptions lo;
  lo.analysis = options;
  lo.window_seconds = 2.0;
  LiveAnalyzer live(lo, 120.0);
  const BodyMotion query = LoadBody(kClips[0]);
  AnalyzedMotion window;
  SearchScratch scratch;
  std::vector<Hit> hits;
  int searched = 0;
  for (SearchMethod method :
       {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
    SearchOptions so = method == SearchMethod::kTwoLevel ? SearchOptions::Live()
                                                         : SearchOptions();
    so.method = method;
    hits.reserve(so.top_k);
    // Pass 0 warms the scratch on the stream's windows; pass 1 plays the
    // clip again (new windows: the analyser carries on) and must not
    // allocate in any search.
    for (int pass = 0; pass < 2; ++pass) {
      for (int f = 0; f < query.num_frames; ++f) {
        live.AddFrame(query.positions.data() + f * kBodyJointCount * 3);
        if (f % 30 != 29 || !live.BuildWindow(&window, 15)) continue;
        const MotionView view = ViewOf(window);
        SearchStats stats;
        const long n = CountAllocations(
            [&] { db.Search(view, so, &scratch, &stats, &hits); });
        ASSERT_FALSE(hits.empty());
        if (pass == 0) continue;
        EXPECT_EQ(n, 0) << "frame " << f << " method " << EnumName(method);
        // The same hits as a search with no scratch.
        const std::vector<Hit> fresh = db.Search(view, so, nullptr, nullptr);
        ASSERT_EQ(hits.size(), fresh.size());
        for (size_t k = 0; k < hits.size(); ++k) {
          EXPECT_EQ(hits[k].motion, fresh[k].motion);
          EXPECT_EQ(hits[k].distance, fresh[k].distance);
        }
        ++searched;
      }
    }
  }
  EXPECT_GT(searched, 6);
}

TEST(SearchAllocations, APreparedScratchsFirstSearchKeepsItsArrays) {
  // Database::PrepareScratch sizes the per-motion arrays as the first
  // two-level search would: that search keeps them (same storage) and finds
  // the hits of a search with no scratch.
  DatabaseOptions options;
  Database db(options);
  const char* const files[] = {
      "hdm05/train/10/HDM_bd_squat1Reps_002_120.amc",
      "hdm05/train/6/HDM_bd_kickLFront1Reps_002_120.amc",
      "hdm05/train/7/HDM_bd_lieDownFloor_002_120.amc",
  };
  for (const char* f : files) AddClip(f, options, &db);
  ASSERT_TRUE(db.BuildIndex().ok());
  SearchScratch scratch;
  db.PrepareScratch(&scratch);
  const size_t n = static_cast<size_t>(db.num_motions());
  ASSERT_EQ(scratch.region_first.size(), n);
  ASSERT_EQ(scratch.region_last.size(), n);
  ASSERT_EQ(scratch.gain.size(), n);
  ASSERT_EQ(scratch.unit_best.size(), n);
  ASSERT_EQ(scratch.unit_stamp.size(), n);
  ASSERT_EQ(scratch.path_of.size(), n);
  const int* first = scratch.region_first.data();
  const float* gain = scratch.gain.data();
  const int* path_of = scratch.path_of.data();
  const BodyMotion query = LoadBody(kClips[0]);
  const AnalyzedMotion analyzed = AnalyzeMotion(query, options);
  const MotionView view = ViewOf(analyzed);
  for (MatchMode mode : {MatchMode::kWindow, MatchMode::kAuto}) {
    SearchOptions so = SearchOptions::Live();
    so.match_mode = mode;
    std::vector<Hit> hits;
    db.Search(view, so, &scratch, nullptr, &hits);
    ASSERT_FALSE(hits.empty());
    EXPECT_EQ(scratch.region_first.data(), first);
    EXPECT_EQ(scratch.gain.data(), gain);
    EXPECT_EQ(scratch.path_of.data(), path_of);
    const std::vector<Hit> fresh = db.Search(view, so, nullptr, nullptr);
    ASSERT_EQ(hits.size(), fresh.size());
    for (size_t k = 0; k < hits.size(); ++k) {
      EXPECT_EQ(hits[k].motion, fresh[k].motion);
      EXPECT_EQ(hits[k].distance, fresh[k].distance);
      EXPECT_EQ(hits[k].start_frame, fresh[k].start_frame);
    }
  }
}

TEST(SessionAllocations, QuietFramesThroughTheSessionManagerAllocateNothing) {
  // A real HDM05 clip as one session's wire frames (the skeleton on the
  // first frame only), encoded beforehand; after 8 s of warm-up, a frame
  // whose analysis closes no interval must not allocate.
  StatusOr<Motion> m = LoadMotionFile(testing::DataPath(kClips[2]));
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  SessionManagerOptions options;
  options.log = false;
  options.analyzer.window_seconds = 4.0;
  SessionManager manager(options);
  WireEncoder encoder;
  const std::string topic = FrameTopic("actor1");
  std::vector<std::string> frames;
  const int n = std::min(m->num_frames, 2000);
  // Enough passes of the clip for 8 s of warm-up and 20 s measured.
  const int passes = std::max(2, (28 * 120 + n - 1) / n);
  for (int pass = 0; pass < passes; ++pass) {
    for (int f = 0; f < n; ++f) {
      FrameData d;
      d.session = "actor1";
      d.seq = static_cast<uint64_t>(pass * n + f + 1);
      d.capture_time_us = d.seq * 8333;
      d.fps = 120;
      d.skeleton = pass == 0 && f == 0 ? &m->skeleton : nullptr;
      d.positions = m->frame(f);
      d.num_positions = static_cast<size_t>(m->num_joints()) * 3;
      frames.emplace_back(encoder.EncodeFrame(d));
    }
  }
  int quiet = 0;
  for (size_t k = 0; k < frames.size(); ++k) {
    IngestResult r;
    const long allocations = CountAllocations([&] {
      r = manager.OnMessage(topic, frames[k].data(), frames[k].size(),
                            static_cast<int64_t>(k) * 8333);
    });
    ASSERT_NE(r.session, nullptr) << "frame " << k << " dropped";
    if (k < 8 * 120 || r.intervals_closed > 0) continue;
    EXPECT_EQ(allocations, 0) << "frame " << k;
    ++quiet;
  }
  EXPECT_GT(quiet, 1000);
}

}  // namespace
}  // namespace kinematch
