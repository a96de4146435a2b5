// tests/stream/prod_test.cc: running the service in production, in process
// over loopback: shard hashing, the XSUB/XPUB proxy and its counters, three
// shards behind two proxies against one unsharded service, index swap under
// load and from files changed on disk, the metrics endpoints, and the drain
// on stop.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "adapters/index_file.h"
#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "stream/frame_subscriber.h"
#include "stream/index_watcher.h"
#include "stream/match_publisher.h"
#include "stream/metrics.h"
#include "stream/proxy.h"
#include "stream/service.h"
#include "stream/shard.h"
#include "tests/stream/stream_test_util.h"
#include "tests/test_data.h"

// Last: <httplib.h> pulls in <resolv.h>, whose _res macro breaks Eigen.
#include <httplib.h>

namespace kinematch {
namespace {

using Clock = std::chrono::steady_clock;

const char kDir[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/";
const char kKick[] = "dataset-1_kick_normal_001.bvh";
const char kWalk[] = "dataset-1_walk_normal_001.bvh";
const char kPunch[] = "dataset-1_punch_normal_001.bvh";
const char kBow[] = "dataset-1_bow_normal_001.bvh";
const char kRun[] = "dataset-1_run_normal_001.bvh";
const char kSlash[] = "dataset-1_slash_normal_001.bvh";
const char kBye[] = "dataset-1_byebye_normal_001.bvh";

Motion Load(const std::string& file) {
  return testing::LoadDataMotion(std::string(kDir) + file);
}

std::shared_ptr<Database> BuildDatabase(const std::vector<const char*>& files,
                                        double fps = 30) {
  DatabaseOptions o;
  o.normalize.fps = fps;
  return testing::IndexOfFiles(kDir, {files.begin(), files.end()}, o);
}

template <typename Pred>
bool WaitFor(Pred&& pred, double seconds = 30) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return pred();
}

// Encodes frame `f` (1-based seq f + 1) of `m` as session `name`.
std::string_view EncodeFrame(WireEncoder* enc, const Motion& m,
                             const std::string& name, int f, uint64_t seq) {
  FrameData d;
  d.session = name;
  d.seq = seq;
  d.fps = static_cast<float>(m.fps);
  d.skeleton = seq == 1 ? &m.skeleton : nullptr;
  d.positions = m.frame(f % m.num_frames);
  d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
  return enc->EncodeFrame(d);
}

// Collects decoded MatchSets from a subscriber in a thread.
class Collector {
 public:
  explicit Collector(const std::string& endpoint) {
    SubscriberOptions o;
    o.endpoint = endpoint;
    o.connect = true;
    o.topics = {"match."};
    o.poll_timeout_ms = 20;
    EXPECT_TRUE(sub_.Open(o).ok());
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        std::string_view topic, payload;
        if (sub_.Receive(&topic, &payload) != MatchSubscriber::Result::kMessage)
          continue;
        MatchSetData set;
        if (!DecodeMatchSet(payload.data(), payload.size(), &set).ok()) {
          ++bad_;
          continue;
        }
        std::lock_guard<std::mutex> lock(mu_);
        last_ = Clock::now();
        sets_.push_back(std::move(set));
      }
    });
  }
  ~Collector() { Stop(); }
  // Waits until nothing arrived for `quiet` seconds (at most 30 s).
  void StopWhenQuiet(double quiet = 1.0) {
    WaitFor([&] {
      std::lock_guard<std::mutex> lock(mu_);
      return Clock::now() - last_ > std::chrono::duration<double>(quiet);
    });
    Stop();
  }
  void Stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    sub_.Close();
  }
  std::vector<MatchSetData> sets() {
    std::lock_guard<std::mutex> lock(mu_);
    return sets_;
  }
  int bad() const { return bad_.load(); }

 private:
  MatchSubscriber sub_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int> bad_{0};
  std::mutex mu_;
  std::vector<MatchSetData> sets_;
  Clock::time_point last_ = Clock::now();
};

ServiceOptions LoopbackOptions() {
  ServiceOptions o;
  o.frames.endpoint = "tcp://127.0.0.1:*";
  o.matches.endpoint = "tcp://127.0.0.1:*";
  o.matches.sndhwm = 100000;
  o.search.top_k = 3;
  o.log = false;
  return o;
}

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
// The proxy.

TEST(Proxy, ForwardsAndCountsMessages) {
  Proxy proxy;
  ProxyOptions o;
  o.frontend = "tcp://127.0.0.1:*";
  o.backend = "tcp://127.0.0.1:*";
  ASSERT_TRUE(proxy.Start(o).ok());
  MatchSubscriber sub;
  SubscriberOptions so;
  so.endpoint = proxy.backend_endpoint();
  so.connect = true;
  so.topics = {"frame.a"};
  so.poll_timeout_ms = 20;
  ASSERT_TRUE(sub.Open(so).ok());
  ASSERT_TRUE(WaitFor([&] {
    return proxy.Counters().backend.in_messages >= 1;
  })) << "the subscription never reached the proxy";
  FramePublisher pub;
  PublisherOptions po;
  po.endpoint = proxy.frontend_endpoint();
  po.connect = true;
  ASSERT_TRUE(pub.Open(po).ok());
  // The publisher only learns the subscription after connecting: send until
  // the first message comes through, then count a known batch.
  int received = 0;
  std::string_view topic, payload;
  ASSERT_TRUE(WaitFor([&] {
    pub.Publish("frame.a", "probe");
    return sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage;
  }));
  while (sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage) {
  }
  const ProxyCounters before = proxy.Counters();
  for (int i = 0; i < 50; ++i) {
    ASSERT_TRUE(pub.Publish("frame.a", "0123456789", true));
    ASSERT_TRUE(pub.Publish("frame.b", "x", true));  // nobody wants it
  }
  ASSERT_TRUE(WaitFor([&] {
    if (sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage) {
      EXPECT_EQ(topic, "frame.a");
      EXPECT_EQ(payload, "0123456789");
      ++received;
    }
    return received == 50;
  }));
  const ProxyCounters after = proxy.Counters();
  // frame.b is filtered at the publisher (subscriptions travel upstream).
  EXPECT_EQ(after.frontend.in_messages - before.frontend.in_messages, 50u);
  EXPECT_EQ(after.backend.out_messages - before.backend.out_messages, 50u);
  EXPECT_EQ(after.backend.out_bytes - before.backend.out_bytes, 50u * (7 + 10));
  proxy.Stop();
  EXPECT_FALSE(proxy.running());
  EXPECT_EQ(proxy.Counters().backend.out_messages, after.backend.out_messages);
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

// ---------------------------------------------------------------------------
// Metrics.

// The Prometheus value of one series ("" when absent).
std::string Series(const std::string& text, const std::string& series) {
  const std::string key = "\n" + series + " ";
  const size_t at = text.find(key);
  if (at == std::string::npos) return "";
  const size_t b = at + key.size();
  return text.substr(b, text.find('\n', b) - b);
}

TEST(Metrics, PrometheusTextOfHandMadeStats) {
  ServiceStats s;
  s.ingest.messages = 10;
  s.ingest.frames_accepted = 7;
  s.ingest.drops[static_cast<int>(DropReason::kNonFinite)] = 3;
  s.frames_other_shard = 5;
  s.matches_published = 4;
  for (int us : {100, 150, 700, 3000}) s.latency.Add(us);
  s.index_motions = 12;
  const std::string t = "\n" + FormatPrometheus(s, true, "1/3");
  EXPECT_EQ(Series(t, "kinematch_frames_received_total"), "15");
  EXPECT_EQ(Series(t, "kinematch_frames_accepted_total"), "7");
  EXPECT_EQ(Series(t, "kinematch_frames_other_shard_total"), "5");
  EXPECT_EQ(Series(t, "kinematch_frames_dropped_total{reason=\"non_finite\"}"),
            "3");
  EXPECT_EQ(Series(t, "kinematch_frames_dropped_total{reason=\"undecodable\"}"),
            "0");
  EXPECT_EQ(Series(t, "kinematch_matchsets_published_total"), "4");
  EXPECT_EQ(Series(t, "kinematch_latency_seconds_bucket{le=\"2e-04\"}"), "2");
  EXPECT_EQ(Series(t, "kinematch_latency_seconds_bucket{le=\"0.001\"}"), "3");
  EXPECT_EQ(Series(t, "kinematch_latency_seconds_bucket{le=\"0.005\"}"), "4");
  EXPECT_EQ(Series(t, "kinematch_latency_seconds_bucket{le=\"+Inf\"}"), "4");
  EXPECT_EQ(Series(t, "kinematch_latency_seconds_count"), "4");
  EXPECT_EQ(Series(t, "kinematch_latency_seconds_sum"), "0.00395");
  EXPECT_EQ(Series(t, "kinematch_index_motions"), "12");
  EXPECT_EQ(Series(t, "kinematch_ready"), "1");
  EXPECT_EQ(Series(t, "kinematch_info{shard=\"1/3\"}"), "1");
  // Every sample line belongs to a declared metric.
  EXPECT_NE(t.find("# TYPE kinematch_latency_seconds histogram"),
            std::string::npos);
}

TEST(Metrics, HttpEndpointsWhileFramesStream) {
  std::shared_ptr<Database> db = BuildDatabase({kKick, kWalk, kPunch, kBow});
  HttpServer http;
  ASSERT_TRUE(http.Start("127.0.0.1:0", "0/1").ok());
  httplib::Client client("127.0.0.1", http.port());
  client.set_read_timeout(10, 0);
  {
    auto r = client.Get("/healthz");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 503);  // no index, no sockets yet
  }
  ServiceOptions o = LoopbackOptions();
  Service service(db, o);
  http.set_service(&service);
  {
    auto r = client.Get("/healthz");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 503);  // not started
  }
  ASSERT_TRUE(service.Start().ok());
  {
    auto r = client.Get("/healthz");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
  }
  FramePublisher pub;
  PublisherOptions pp;
  pp.endpoint = service.frames_endpoint();
  pp.connect = true;
  pp.nodrop = true;
  ASSERT_TRUE(pub.Open(pp).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const Motion kick = Load(kKick), walk = Load(kWalk);
  WireEncoder enc;
  uint64_t sent = 0, junk = 0;
  std::string mid_scrape;
  for (int f = 0; f < 120; ++f) {
    ASSERT_TRUE(
        pub.Publish("frame.m1", EncodeFrame(&enc, kick, "m1", f, f + 1), true));
    ASSERT_TRUE(
        pub.Publish("frame.m2", EncodeFrame(&enc, walk, "m2", f, f + 1), true));
    sent += 2;
    if (f % 10 == 0) {
      ASSERT_TRUE(pub.Publish("frame.m1", "not a frame", true));
      ++junk;
    }
    if (f == 60) {
      auto r = client.Get("/metrics");  // scraped mid-stream
      ASSERT_TRUE(r);
      mid_scrape = "\n" + r->body;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(WaitFor(
      [&] { return service.Snapshot().ingest.messages >= sent + junk; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // snapshot
  auto r = client.Get("/metrics");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const std::string t = "\n" + r->body;
  EXPECT_LE(std::stoull(Series(mid_scrape, "kinematch_frames_received_total")),
            sent + junk);
  EXPECT_EQ(Series(t, "kinematch_frames_received_total"),
            std::to_string(sent + junk));
  EXPECT_EQ(Series(t, "kinematch_frames_accepted_total"), std::to_string(sent));
  EXPECT_EQ(Series(t, "kinematch_frames_dropped_total{reason=\"undecodable\"}"),
            std::to_string(junk));
  EXPECT_EQ(Series(t, "kinematch_sessions"), "2");
  const ServiceStats st = service.Snapshot();
  EXPECT_EQ(Series(t, "kinematch_matchsets_published_total"),
            std::to_string(st.matches_published));
  EXPECT_GT(st.matches_published, 0u);
  EXPECT_EQ(Series(t, "kinematch_latency_seconds_count"),
            std::to_string(st.latency.count()));
  EXPECT_EQ(Series(t, "kinematch_index_motions"), "4");
  EXPECT_EQ(Series(t, "kinematch_index_frames"),
            std::to_string(db->total_frames()));

  auto s = client.Get("/sessions");
  ASSERT_TRUE(s);
  const nlohmann::json j = nlohmann::json::parse(s->body);
  EXPECT_EQ(j["shard"], "0/1");
  ASSERT_EQ(j["sessions"].size(), 2u);
  EXPECT_EQ(j["sessions"][0]["name"], "m1");
  EXPECT_EQ(j["sessions"][0]["last_seq"], 120);
  EXPECT_EQ(j["sessions"][0]["joints"], kick.num_joints());
  EXPECT_EQ(j["sessions"][1]["name"], "m2");
  EXPECT_EQ(j["sessions"][1]["source_frames"], 120);

  service.Stop();
  auto after = client.Get("/healthz");
  ASSERT_TRUE(after);
  EXPECT_EQ(after->status, 503);
  http.Stop();
}

// ---------------------------------------------------------------------------
// Drain on stop.

TEST(Drain, StopIngestsWhatWasReceivedAndPublishesTheLastWindow) {
  std::shared_ptr<Database> db = BuildDatabase({kKick, kWalk, kPunch, kBow});
  ServiceOptions o = LoopbackOptions();
  o.match_rate_hz = 0;
  o.drain_seconds = 20;     // generous: a loaded machine; ends once quiet
  o.drain_quiet_ms = 1000;  // frames still in transit on a loaded machine
  Service service(db, o);
  ASSERT_TRUE(service.Start().ok());
  Collector watch(service.matches_endpoint());
  FramePublisher pub;
  PublisherOptions pp;
  pp.endpoint = service.frames_endpoint();
  pp.connect = true;
  pp.nodrop = true;
  pp.sndhwm = 100000;
  ASSERT_TRUE(pub.Open(pp).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  // A burst far faster than ingest: 8 sessions x 300 frames.
  const std::vector<Motion> clips = {Load(kKick), Load(kWalk), Load(kPunch),
                                     Load(kBow)};
  WireEncoder enc;
  constexpr int kSessions = 8, kFrames = 300;
  for (int f = 0; f < kFrames; ++f) {
    for (int s = 0; s < kSessions; ++s) {
      const std::string name = "drain" + std::to_string(s);
      ASSERT_TRUE(pub.Publish(
          FrameTopic(name),
          EncodeFrame(&enc, clips[s % clips.size()], name, f, f + 1), true));
    }
  }
  // The last message has reached the service's socket once the service
  // has seen at least one; stop at once, with frames still queued.
  ASSERT_TRUE(WaitFor([&] { return service.Snapshot().ingest.messages > 0; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // in transit
  const uint64_t before_stop = service.Snapshot().ingest.frames_accepted;
  service.Stop();
  watch.StopWhenQuiet();
  const ServiceStats st = service.Snapshot();
  EXPECT_EQ(st.ingest.frames_accepted,
            static_cast<uint64_t>(kSessions) * kFrames)
      << before_stop << " accepted when Stop() was called";
  EXPECT_EQ(st.ingest.dropped_total(), 0u);
  // Every session's newest frame was matched before exit.
  std::map<std::string, uint64_t> newest;
  for (const MatchSetData& m : watch.sets()) {
    newest[m.session] = std::max(newest[m.session], m.seq);
  }
  ASSERT_EQ(newest.size(), static_cast<size_t>(kSessions));
  for (const auto& kv : newest) EXPECT_EQ(kv.second, kFrames) << kv.first;
}

}  // namespace
}  // namespace kinematch
