// tests/stream/service_test.cc: replay -> serve -> watch over loopback TCP
// (ephemeral ports) finds the replayed motion of the bundled data.
#include "stream/service.h"

#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <thread>
#include <zmq.hpp>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/replayer.h"
#include "tests/stream/stream_test_util.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

const char kDir[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/";
const char* const kFiles[] = {
    "dataset-1_kick_normal_001.bvh",  "dataset-1_punch_normal_001.bvh",
    "dataset-1_walk_normal_001.bvh",  "dataset-1_run_normal_001.bvh",
    "dataset-1_bow_normal_001.bvh",   "dataset-1_dash_normal_001.bvh",
    "dataset-1_slash_normal_001.bvh", "dataset-1_byebye_normal_001.bvh",
};

Motion Load(const std::string& relative) {
  return testing::LoadDataMotion(relative);
}

std::unique_ptr<Database> BuildSmallDatabase() {
  return testing::IndexOfFiles(kDir, {std::begin(kFiles), std::end(kFiles)});
}

// Receives MatchSets until one second after the replay finished (or 30 s),
// handing each decoded set to `on_set`.
template <typename OnSet>
void WatchUntilReplayDone(MatchSubscriber* watcher, const ReplayStats& replay,
                          OnSet&& on_set) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(30);
  auto done_at = deadline;
  bool replay_done = false;
  while (std::chrono::steady_clock::now() < deadline) {
    std::string_view topic, payload;
    if (watcher->Receive(&topic, &payload) ==
        MatchSubscriber::Result::kMessage) {
      MatchSetData set;
      ASSERT_TRUE(DecodeMatchSet(payload.data(), payload.size(), &set).ok());
      on_set(topic, set);
    }
    if (!replay_done && replay.files == 1) {
      replay_done = true;
      done_at = std::chrono::steady_clock::now() + std::chrono::seconds(1);
    }
    if (replay_done && std::chrono::steady_clock::now() > done_at) break;
  }
}

// The motion ranked first most often.
std::string MostFrequent(const std::map<std::string, int>& counts) {
  std::string best;
  int best_n = 0;
  for (const auto& kv : counts) {
    if (kv.second > best_n) best = kv.first, best_n = kv.second;
  }
  return best;
}

TEST(Service, ReplayServeWatchFindsTheReplayedMotion) {
  std::unique_ptr<Database> db = BuildSmallDatabase();
  ASSERT_TRUE(db->has_index());

  ServiceOptions options;
  options.frames.endpoint = "tcp://127.0.0.1:*";
  options.matches.endpoint = "tcp://127.0.0.1:*";
  options.matches.sndhwm = 4;  // a stuck client overflows quickly
  options.search.top_k = 3;
  options.match_rate_hz = 4;
  options.log = false;
  Service service(db.get(), options);
  ASSERT_TRUE(service.Start().ok());

  // The watcher, plus a stuck client that never reads.
  MatchSubscriber watcher;
  SubscriberOptions w;
  w.endpoint = service.matches_endpoint();
  w.connect = true;
  w.topics = {"match.e2e"};
  w.poll_timeout_ms = 50;
  ASSERT_TRUE(watcher.Open(w).ok());
  MatchSubscriber stuck;
  SubscriberOptions st = w;
  st.rcvhwm = 1;
  st.topics = {"match."};
  ASSERT_TRUE(stuck.Open(st).ok());

  // The replayer, connecting its PUB to the service's SUB.
  const Motion kick = Load(std::string(kDir) + kFiles[0]);
  ASSERT_GT(kick.num_frames, 30);
  FramePublisher frames;
  PublisherOptions p;
  p.endpoint = service.frames_endpoint();
  p.connect = true;
  p.nodrop = true;
  ASSERT_TRUE(frames.Open(p).ok());
  ReplayOptions r;
  r.session = "e2e";
  r.rate = 4.0;
  r.start_delay_seconds = 0.5;  // slow joiner
  ReplayStats replay_stats;
  Status replay_status;
  std::thread replay([&] {
    replay_status = Replay({kick}, r, &frames, nullptr, &replay_stats);
  });

  std::map<std::string, int> top1;
  int sets = 0;
  uint64_t last_seq = 0;
  WatchUntilReplayDone(&watcher, replay_stats,
                       [&](std::string_view topic, const MatchSetData& set) {
                         EXPECT_EQ(topic, "match.e2e");
                         EXPECT_EQ(set.session, "e2e");
                         EXPECT_LE(set.window_first_seq, set.seq);
                         EXPECT_GE(set.seq, last_seq);
                         last_seq = set.seq;
                         ++sets;
                         if (!set.matches.empty())
                           ++top1[set.matches[0].motion];
                         for (size_t i = 1; i < set.matches.size(); ++i) {
                           EXPECT_LE(set.matches[i - 1].distance,
                                     set.matches[i].distance);
                         }
                       });
  replay.join();
  ASSERT_TRUE(replay_status.ok()) << replay_status.ToString();
  EXPECT_EQ(replay_stats.frames_sent, static_cast<uint64_t>(kick.num_frames));

  // Ingest kept up with every frame despite the stuck client.
  for (int i = 0; i < 100; ++i) {
    if (service.Snapshot().ingest.frames_accepted >= replay_stats.frames_sent)
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  service.Stop();
  const ServiceStats stats = service.Snapshot();
  EXPECT_EQ(stats.ingest.frames_accepted, replay_stats.frames_sent);
  EXPECT_EQ(stats.ingest.dropped_total(), 0u);
  EXPECT_GT(stats.matches_published, 0u);
  EXPECT_GT(stats.latency.count(), 0u);

  ASSERT_GT(sets, 0);
  EXPECT_EQ(MostFrequent(top1), kFiles[0]) << sets << " match sets";
}

TEST(Service, BadInputOnTheWireDoesNotStopOtherSessions) {
  std::unique_ptr<Database> db = BuildSmallDatabase();
  ServiceOptions options;
  options.frames.endpoint = "tcp://127.0.0.1:*";
  options.matches.endpoint = "tcp://127.0.0.1:*";
  options.log = false;
  Service service(db.get(), options);
  ASSERT_TRUE(service.Start().ok());
  FramePublisher pub;
  PublisherOptions p;
  p.endpoint = service.frames_endpoint();
  p.connect = true;
  p.nodrop = true;
  ASSERT_TRUE(pub.Open(p).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // slow joiner
  const Motion m = Load(std::string(kDir) + kFiles[2]);
  WireEncoder enc;
  FrameData d;
  d.session = "ok";
  d.fps = static_cast<float>(m.fps);
  d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
  const int n = std::min(m.num_frames, 60);
  for (int f = 0; f < n; ++f) {
    d.seq = f + 1;
    d.skeleton = f == 0 ? &m.skeleton : nullptr;
    d.positions = m.frame(f);
    ASSERT_TRUE(pub.Publish("frame.ok", enc.EncodeFrame(d), true));
    ASSERT_TRUE(pub.Publish("frame.junk", "garbage", true));
    ASSERT_TRUE(pub.Publish("hello", "world", true));
  }
  uint64_t accepted = 0;
  for (int i = 0; i < 200 && accepted < static_cast<uint64_t>(n); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    accepted = service.Snapshot().ingest.frames_accepted;
  }
  service.Stop();
  const ServiceStats s = service.Snapshot();
  EXPECT_EQ(s.ingest.frames_accepted, static_cast<uint64_t>(n));
  EXPECT_EQ(s.ingest.drops[static_cast<int>(DropReason::kUndecodable)],
            static_cast<uint64_t>(n));
  EXPECT_EQ(s.ingest.drops[static_cast<int>(DropReason::kUnknownTopic)],
            static_cast<uint64_t>(n));
}

// Two XSUB/XPUB proxies (frames, matches) on their own context, as a site
// would run in front of several services; both bound on ephemeral ports.
class Proxies {
 public:
  Proxies() {
    for (int i = 0; i < 2; ++i) {
      xsub_[i] = zmq::socket_t(ctx_, zmq::socket_type::xsub);
      xpub_[i] = zmq::socket_t(ctx_, zmq::socket_type::xpub);
      xsub_[i].bind("tcp://127.0.0.1:*");
      xpub_[i].bind("tcp://127.0.0.1:*");
      in_[i] = xsub_[i].get(zmq::sockopt::last_endpoint);
      out_[i] = xpub_[i].get(zmq::sockopt::last_endpoint);
    }
    for (int i = 0; i < 2; ++i) {
      threads_[i] = std::thread([this, i] {
        try {
          zmq::proxy(xsub_[i], xpub_[i]);
        } catch (const zmq::error_t&) {
          // ETERM: the context was shut down.
        }
      });
    }
  }
  ~Proxies() {
    ctx_.shutdown();
    for (std::thread& t : threads_) t.join();
    for (int i = 0; i < 2; ++i) {
      xsub_[i].close();
      xpub_[i].close();
    }
  }
  // Publishers connect to in(), subscribers to out(); 0 frames, 1 matches.
  const std::string& in(int i) const { return in_[i]; }
  const std::string& out(int i) const { return out_[i]; }

 private:
  zmq::context_t ctx_;
  zmq::socket_t xsub_[2], xpub_[2];
  std::string in_[2], out_[2];
  std::thread threads_[2];
};

TEST(Service, ConnectsThroughXsubXpubProxies) {
  std::unique_ptr<Database> db = BuildSmallDatabase();
  ASSERT_TRUE(db->has_index());
  Proxies proxies;

  ServiceOptions options;
  options.frames.endpoint = proxies.out(0);  // SUB -> frames proxy's XPUB
  options.frames.connect = true;
  options.matches.endpoint = proxies.in(1);  // PUB -> matches proxy's XSUB
  options.matches.connect = true;
  options.search.top_k = 3;
  options.match_rate_hz = 4;
  options.log = false;
  Service service(db.get(), options);
  ASSERT_TRUE(service.Start().ok());

  MatchSubscriber watcher;
  SubscriberOptions w;
  w.endpoint = proxies.out(1);
  w.connect = true;
  w.topics = {"match.proxied"};
  w.poll_timeout_ms = 50;
  ASSERT_TRUE(watcher.Open(w).ok());

  const Motion kick = Load(std::string(kDir) + kFiles[0]);
  FramePublisher frames;
  PublisherOptions p;
  p.endpoint = proxies.in(0);
  p.connect = true;
  ASSERT_TRUE(frames.Open(p).ok());
  ReplayOptions r;
  r.session = "proxied";
  r.rate = 4.0;
  r.start_delay_seconds = 1.0;  // subscriptions travel through two hops
  ReplayStats replay_stats;
  Status replay_status;
  std::thread replay([&] {
    replay_status = Replay({kick}, r, &frames, nullptr, &replay_stats);
  });

  std::map<std::string, int> top1;
  WatchUntilReplayDone(&watcher, replay_stats,
                       [&](std::string_view, const MatchSetData& set) {
                         EXPECT_EQ(set.session, "proxied");
                         if (!set.matches.empty())
                           ++top1[set.matches[0].motion];
                       });
  replay.join();
  service.Stop();
  ASSERT_TRUE(replay_status.ok()) << replay_status.ToString();
  EXPECT_GT(service.Snapshot().ingest.frames_accepted, 0u);
  ASSERT_FALSE(top1.empty()) << "no MatchSet came through the proxies";
  EXPECT_EQ(MostFrequent(top1), kFiles[0]);
}

}  // namespace
}  // namespace kinematch
