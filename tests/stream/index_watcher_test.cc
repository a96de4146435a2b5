// tests/stream/index_watcher_test.cc: index swap under load
// (Service::SwapIndex) and from files changed on disk
// (stream/index_watcher.h).
#include "stream/index_watcher.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <set>
#include <string>
#include <thread>

#include "adapters/index_file.h"
#include "stream/match_publisher.h"
#include "tests/stream/loopback_test_util.h"

namespace kinematch {
namespace {

using ::kinematch::testing::BuildDatabase;
using ::kinematch::testing::Collector;
using ::kinematch::testing::EncodeFrame;
using ::kinematch::testing::kBow;
using ::kinematch::testing::kBye;
using ::kinematch::testing::kKick;
using ::kinematch::testing::kPunch;
using ::kinematch::testing::kRun;
using ::kinematch::testing::kSlash;
using ::kinematch::testing::kWalk;
using ::kinematch::testing::Load;
using ::kinematch::testing::LoopbackOptions;
using ::kinematch::testing::WaitFor;

// ---------------------------------------------------------------------------
// Index swap.

TEST(IndexSwap, UnderLoadKeepsSessionsAndFramesAndServesTheNewMotions) {
  std::shared_ptr<Database> a = BuildDatabase({kKick, kWalk, kPunch, kBow});
  std::shared_ptr<Database> b =
      BuildDatabase({kKick, kWalk, kPunch, kBow, kRun, kSlash, kBye});
  ServiceOptions o = LoopbackOptions();
  o.match_rate_hz = 10;
  Service service(a, o);
  ASSERT_TRUE(service.Start().ok());
  Collector watch(service.matches_endpoint());
  FramePublisher pub;
  PublisherOptions pp;
  pp.endpoint = service.frames_endpoint();
  pp.connect = true;
  pp.nodrop = true;
  ASSERT_TRUE(pub.Open(pp).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const std::vector<Motion> clips = {Load(kSlash), Load(kBye), Load(kKick),
                                     Load(kWalk)};
  std::atomic<int> frame{0};
  std::atomic<bool> stop{false};
  uint64_t sent = 0;
  std::thread sender([&] {
    WireEncoder enc;
    // 4 sessions at 60 frames/s each, looping their clips.
    for (int f = 0; !stop.load(); ++f) {
      for (int s = 0; s < 4; ++s) {
        const std::string name = "swap" + std::to_string(s);
        if (pub.Publish(FrameTopic(name),
                        EncodeFrame(&enc, clips[s], name, f, f + 1), true)) {
          ++sent;
        }
      }
      frame.store(f);
      std::this_thread::sleep_for(std::chrono::microseconds(16667));
    }
  });
  ASSERT_TRUE(
      WaitFor([&] { return service.Snapshot().matches_published > 8; }));
  ASSERT_TRUE(service.SwapIndex(b).ok());
  a.reset();  // searches in flight may still hold it; the service does not
  const int swap_frame = frame.load();
  // Run on with the new index for as long as the slash clip lasts.
  WaitFor([&] { return frame.load() > swap_frame + clips[0].num_frames; }, 60);
  stop.store(true);
  sender.join();
  ASSERT_TRUE(
      WaitFor([&] { return service.Snapshot().ingest.messages >= sent; }));
  service.Stop();
  watch.StopWhenQuiet();

  const ServiceStats st = service.Snapshot();
  EXPECT_EQ(st.index_swaps, 1u);
  EXPECT_EQ(st.index_motions, 7u);
  EXPECT_EQ(st.ingest.sessions_created, 4u);
  EXPECT_EQ(st.ingest.sessions_reset, 0u);
  EXPECT_EQ(st.ingest.sessions_expired, 0u);
  EXPECT_EQ(st.ingest.frames_accepted, sent);
  EXPECT_EQ(st.ingest.dropped_total(), 0u);
  EXPECT_EQ(st.ingest.seq_gap_frames, 0u);
  // After the swap, the sessions replaying slash and byebye are matched to
  // those motions, which only the new index has.
  std::map<std::string, std::set<std::string>> top1;
  for (const MatchSetData& m : watch.sets()) {
    if (!m.matches.empty()) top1[m.session].insert(m.matches[0].motion);
  }
  EXPECT_TRUE(top1["swap0"].count(kSlash)) << "slash never ranked first";
  EXPECT_TRUE(top1["swap1"].count(kBye)) << "byebye never ranked first";
}

TEST(IndexSwap, RefusesAnIndexAnalysedDifferently) {
  std::shared_ptr<Database> a = BuildDatabase({kKick, kWalk});
  std::shared_ptr<Database> other = BuildDatabase({kKick, kWalk, kBow}, 60);
  Service service(a, LoopbackOptions());
  const Status st = service.SwapIndex(other);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("feature rate differs"), std::string::npos)
      << st.ToString();
  EXPECT_EQ(service.index(), a);
  EXPECT_EQ(service.Snapshot().index_swaps, 0u);
}

// The watcher on real files: a rename is loaded; truncation, a same-size
// overwrite and garbage keep the index served, which still searches.
TEST(IndexWatcher, RenameReloadsAndInPlaceChangesNeverReachTheServedIndex) {
  const std::string dir = testing::TempDir();
  const std::string path = dir + "/served.kmi";
  std::shared_ptr<Database> a = BuildDatabase({kKick, kWalk, kPunch, kBow});
  std::shared_ptr<Database> b =
      BuildDatabase({kKick, kWalk, kPunch, kBow, kRun, kSlash});
  ASSERT_TRUE(SaveIndex(*a, path).ok());
  ASSERT_TRUE(SaveIndex(*b, dir + "/new.kmi").ok());

  IndexWatcher watcher(path, false);
  StatusOr<std::shared_ptr<const Database>> first = watcher.LoadInitial();
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  Service service(std::move(*first), LoopbackOptions());
  watcher.set_service(&service);
  EXPECT_FALSE(watcher.Poll(true));  // unchanged

  const Motion slash = Load(kSlash);
  StatusOr<std::vector<int>> map = MapToBody(slash.skeleton);
  ASSERT_TRUE(map.ok());
  const AnalyzedMotion query =
      AnalyzeMotion(ExtractBody(slash, *map), a->options());
  auto top1 = [&] {
    std::vector<Hit> hits =
        service.index()->Search(query, SearchOptions(), nullptr);
    return hits.empty() ? std::string()
                        : service.index()->info(hits[0].motion).name;
  };
  const std::string before = top1();
  EXPECT_NE(before, kSlash);

  // build --out renames a new file over the path.
  ASSERT_EQ(std::rename((dir + "/new.kmi").c_str(), path.c_str()), 0);
  EXPECT_TRUE(watcher.Poll(true));
  EXPECT_EQ(service.index()->num_motions(), 6);
  EXPECT_EQ(top1(), kSlash);

  // Same-size overwrite in place: garbage in the middle fails its CRC.
  const std::string good = testing::ReadAll(path);
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(good.size() / 2));
    f.write("garbage!garbage!", 16);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // new mtime
  EXPECT_FALSE(watcher.Poll(true));
  EXPECT_EQ(watcher.failures(), 1u);
  EXPECT_EQ(service.index()->num_motions(), 6);
  EXPECT_EQ(top1(), kSlash);

  // Truncation: a mapped index would fault on the next search; the copy
  // does not notice.
  ASSERT_EQ(::truncate(path.c_str(), 0), 0);
  EXPECT_FALSE(watcher.Poll(true));
  EXPECT_EQ(watcher.failures(), 2u);
  EXPECT_EQ(top1(), kSlash);
  EXPECT_FALSE(watcher.Poll(true));  // the same bad file is not retried
  EXPECT_EQ(watcher.failures(), 2u);

  // A whole other index copied over it in place (same inode) is loaded.
  testing::WriteAll(path, testing::ReadAll(path) + "");
  {
    std::string small_bytes;
    ASSERT_TRUE(SerializeIndex(*a, &small_bytes).ok());
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << small_bytes;
  }
  EXPECT_TRUE(watcher.Poll(true));
  EXPECT_EQ(service.index()->num_motions(), 4);
  EXPECT_EQ(watcher.reloads(), 2u);
}

// The heap is trimmed after every load attempt, and once more when the
// index a reload replaced outlived it (a search held it): then at the first
// Poll after its last holder let go, and only then.
TEST(IndexWatcher, TrimsTheHeapAgainOnceTheReplacedIndexIsGone) {
  const std::string dir = testing::TempDir();
  const std::string path = dir + "/trimmed.kmi";
  std::shared_ptr<Database> a = BuildDatabase({kKick, kWalk});
  ASSERT_TRUE(SaveIndex(*a, path).ok());
  IndexWatcher watcher(path, false);
  StatusOr<std::shared_ptr<const Database>> first = watcher.LoadInitial();
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  Service service(std::move(*first), LoopbackOptions());
  watcher.set_service(&service);

  // Nobody else holds the served index: one trim, nothing pending.
  ASSERT_TRUE(watcher.Reload("test").ok());
  EXPECT_EQ(watcher.heap_trims(), 1u);
  EXPECT_FALSE(watcher.Poll(true));
  EXPECT_EQ(watcher.heap_trims(), 1u);

  // A "search" holds the served index through the next reload (which waits
  // 2 s for it, then leaves it to the holder).
  std::shared_ptr<const Database> held = service.index();
  ASSERT_TRUE(watcher.Reload("test").ok());
  EXPECT_EQ(watcher.heap_trims(), 2u);
  EXPECT_NE(service.index(), held);
  EXPECT_FALSE(watcher.Poll(true));
  EXPECT_EQ(watcher.heap_trims(), 2u);  // still held
  held.reset();
  EXPECT_FALSE(watcher.Poll(true));
  EXPECT_EQ(watcher.heap_trims(), 3u);  // gone: trimmed once
  EXPECT_FALSE(watcher.Poll(true));
  EXPECT_EQ(watcher.heap_trims(), 3u);

  // A failed load attempt trims too (its copy was freed), nothing pending.
  ASSERT_EQ(::truncate(path.c_str(), 0), 0);
  EXPECT_FALSE(watcher.Reload("test").ok());
  EXPECT_EQ(watcher.heap_trims(), 4u);
  EXPECT_FALSE(watcher.Poll(true));
  EXPECT_EQ(watcher.heap_trims(), 4u);
}

TEST(IndexWatcher, TheReplacedIndexIsFreedByTheReloadNotByASearch) {
  // A search that still holds the old index when the swap happens lets go
  // of it 100 ms later; the old index is then freed on the reloading thread
  // (unmapping a large index would stall a worker), before Reload returns.
  const std::string dir = testing::TempDir();
  const std::string path = dir + "/freed.kmi";
  std::shared_ptr<Database> a = BuildDatabase({kKick, kWalk, kPunch, kBow});
  ASSERT_TRUE(SaveIndex(*a, path).ok());
  std::thread::id freed_on;
  std::atomic<bool> freed{false};
  auto first = std::shared_ptr<const Database>(
      a.get(), [&freed_on, &freed, keep = a](const Database*) mutable {
        freed_on = std::this_thread::get_id();
        freed = true;
        keep.reset();
      });
  a.reset();
  Service service(std::move(first), LoopbackOptions());
  IndexWatcher watcher(path, false);
  watcher.set_service(&service);
  std::shared_ptr<const Database> held = service.index();
  std::thread search([&held] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    held.reset();
  });
  ASSERT_TRUE(watcher.Reload("test").ok());
  EXPECT_TRUE(freed.load());
  search.join();
  EXPECT_EQ(freed_on, std::this_thread::get_id());
  EXPECT_EQ(service.index()->num_motions(), 4);
}

}  // namespace
}  // namespace kinematch
