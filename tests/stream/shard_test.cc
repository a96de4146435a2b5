// tests/stream/shard_test.cc: stream/shard.h's session hashing and shard
// specs, and three shards behind two proxies (stream/proxy.h) against one
// unsharded service on the same frames.
#include "stream/shard.h"

#include <gtest/gtest.h>

#include <map>
#include <set>
#include <string>
#include <vector>

#include "stream/match_publisher.h"
#include "stream/proxy.h"
#include "tests/stream/loopback_test_util.h"

namespace kinematch {
namespace {

using ::kinematch::testing::BuildDatabase;
using ::kinematch::testing::Collector;
using ::kinematch::testing::EncodeFrame;
using ::kinematch::testing::kBow;
using ::kinematch::testing::kKick;
using ::kinematch::testing::kPunch;
using ::kinematch::testing::kWalk;
using ::kinematch::testing::Load;
using ::kinematch::testing::LoopbackOptions;
using ::kinematch::testing::WaitFor;

// ---------------------------------------------------------------------------
// Shards.

TEST(Shard, Fnv1a64MatchesPublishedVectors) {
  // Test vectors of the FNV reference (isthe.com/chongo/tech/comp/fnv).
  EXPECT_EQ(Fnv1a64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(Fnv1a64("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(Fnv1a64("foobar"), 0x85944171f73967e8ULL);
  EXPECT_EQ(ShardOf("bench0", 3), 2);  // the example in shard.h
}

TEST(Shard, SpecParsesAndRejects) {
  ShardSpec s;
  std::string e;
  ASSERT_TRUE(ShardSpec::Parse("2/3", &s, &e));
  EXPECT_EQ(s.index, 2);
  EXPECT_EQ(s.count, 3);
  EXPECT_EQ(s.ToString(), "2/3");
  for (const char* bad :
       {"3/3", "-1/3", "1", "/3", "1/", "1/0", "a/b", "1/3x", "0/5000", ""}) {
    EXPECT_FALSE(ShardSpec::Parse(bad, &s, &e)) << bad;
    EXPECT_FALSE(e.empty());
  }
  // Every session belongs to exactly one shard.
  for (int n = 1; n <= 5; ++n) {
    for (int k = 0; k < 50; ++k) {
      const std::string name = "s" + std::to_string(k);
      int owners = 0;
      for (int i = 0; i < n; ++i) owners += ShardSpec{i, n}.Owns(name);
      EXPECT_EQ(owners, 1);
      EXPECT_TRUE((ShardSpec{ShardOf(name, n), n}.Owns(name)));
    }
  }
}

// ---------------------------------------------------------------------------
// 24 sessions, 3 shards behind a frames proxy and a matches proxy, and one
// unsharded service on the same frames: every session is served by exactly
// the shard its hash names, and the MatchSets equal the single service's.

TEST(Sharding, ThreeShardsBehindProxiesServeEachSessionOnceAsOneServiceWould) {
  std::shared_ptr<Database> db = BuildDatabase({kKick, kWalk, kPunch, kBow});
  Proxy frames_proxy, matches_proxy;
  ProxyOptions po;
  po.frontend = po.backend = "tcp://127.0.0.1:*";
  ASSERT_TRUE(frames_proxy.Start(po).ok());
  ASSERT_TRUE(matches_proxy.Start(po).ok());

  constexpr int kShards = 3, kSessions = 24;
  std::vector<std::unique_ptr<Service>> shards;
  for (int i = 0; i < kShards; ++i) {
    ServiceOptions o = LoopbackOptions();
    o.frames.endpoint = frames_proxy.backend_endpoint();
    o.frames.connect = true;
    o.matches.endpoint = matches_proxy.frontend_endpoint();
    o.matches.connect = true;
    o.match_rate_hz = 0;  // MatchSets on interval closes (and the drain)
    o.shard = {i, kShards};
    shards.push_back(std::make_unique<Service>(db, o));
    ASSERT_TRUE(shards.back()->Start().ok());
  }
  ServiceOptions single_o = LoopbackOptions();
  single_o.frames.endpoint = frames_proxy.backend_endpoint();
  single_o.frames.connect = true;
  single_o.match_rate_hz = 0;
  Service single(db, single_o);
  ASSERT_TRUE(single.Start().ok());

  Collector sharded(matches_proxy.backend_endpoint());
  Collector reference(single.matches_endpoint());
  // Subscriptions reached both proxies (an XPUB passes a topic's first
  // subscription only, so each counts 1); then give the rest time to land.
  ASSERT_TRUE(WaitFor([&] {
    return frames_proxy.Counters().backend.in_messages >= 1 &&
           matches_proxy.Counters().backend.in_messages >= 1;
  }));
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));

  const std::vector<Motion> clips = {Load(kKick), Load(kWalk), Load(kPunch),
                                     Load(kBow)};
  FramePublisher pub;
  PublisherOptions pp;
  pp.endpoint = frames_proxy.frontend_endpoint();
  pp.connect = true;
  pp.nodrop = true;
  pp.sndhwm = 100000;
  ASSERT_TRUE(pub.Open(pp).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // slow joiner
  WireEncoder enc;
  constexpr int kFrames = 90;
  std::map<int, std::set<std::string>> by_shard;
  std::map<int, uint64_t> frames_by_shard;
  for (int s = 0; s < kSessions; ++s) {
    const std::string name = "venue" + std::to_string(s);
    by_shard[ShardOf(name, kShards)].insert(name);
    frames_by_shard[ShardOf(name, kShards)] += kFrames;
  }
  for (int f = 0; f < kFrames; ++f) {
    for (int s = 0; s < kSessions; ++s) {
      const std::string name = "venue" + std::to_string(s);
      const Motion& m = clips[s % clips.size()];
      ASSERT_TRUE(pub.Publish(FrameTopic(name),
                              EncodeFrame(&enc, m, name, f + s, f + 1), true));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const uint64_t total = static_cast<uint64_t>(kSessions) * kFrames;
  auto received = [](const Service& s) {
    const ServiceStats st = s.Snapshot();
    return st.ingest.messages + st.frames_other_shard;
  };
  ASSERT_TRUE(WaitFor([&] {
    for (auto& s : shards)
      if (received(*s) < total) return false;
    return received(single) >= total;
  })) << "frames did not all arrive";
  for (auto& s : shards) s->Stop();  // drains: a final MatchSet each
  single.Stop();
  sharded.StopWhenQuiet();
  reference.StopWhenQuiet();
  EXPECT_EQ(sharded.bad(), 0);

  // Each shard served exactly its hash's sessions, every frame of them.
  uint64_t published = 0;
  for (int i = 0; i < kShards; ++i) {
    const ServiceStats st = shards[i]->Snapshot();
    EXPECT_EQ(st.ingest.sessions_created, by_shard[i].size()) << "shard " << i;
    EXPECT_EQ(st.ingest.frames_accepted, frames_by_shard[i]) << "shard " << i;
    EXPECT_EQ(st.frames_other_shard, total - frames_by_shard[i]);
    EXPECT_EQ(st.ingest.dropped_total(), 0u);
    published += st.matches_published;
  }
  EXPECT_EQ(single.Snapshot().ingest.frames_accepted, total);

  // Every session got MatchSets, as many as the shards published in all.
  const std::vector<MatchSetData> got = sharded.sets();
  EXPECT_EQ(got.size(), published);
  std::set<std::string> sessions;
  std::map<std::pair<std::string, uint64_t>, const MatchSetData*> ref;
  for (const MatchSetData& m : got) sessions.insert(m.session);
  EXPECT_EQ(sessions.size(), static_cast<size_t>(kSessions));
  const std::vector<MatchSetData> want = reference.sets();
  for (const MatchSetData& m : want) ref[{m.session, m.seq}] = &m;
  // Same window (session, newest seq) -> same hits as the single service.
  int compared = 0;
  for (const MatchSetData& m : got) {
    auto it = ref.find({m.session, m.seq});
    if (it == ref.end()) continue;
    ++compared;
    ASSERT_EQ(m.matches.size(), it->second->matches.size());
    for (size_t k = 0; k < m.matches.size(); ++k) {
      EXPECT_EQ(m.matches[k].motion, it->second->matches[k].motion);
      EXPECT_EQ(m.matches[k].start_frame, it->second->matches[k].start_frame);
      EXPECT_FLOAT_EQ(m.matches[k].distance, it->second->matches[k].distance);
    }
  }
  // Coalescing under load moves some windows, but every session's last
  // window (frame kFrames, by an interval close or the drain) is in both.
  EXPECT_GE(compared, kSessions) << compared << " of " << got.size();
  frames_proxy.Stop();
  matches_proxy.Stop();
}

}  // namespace
}  // namespace kinematch
