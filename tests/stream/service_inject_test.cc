// tests/stream/service_inject_test.cc: the in-process door of the service
// (Service::Inject, ServiceOptions::local_sink), as the WebSocket gateway
// uses it. Oracles: the service's own ZeroMQ match PUB, read by a plain
// subscriber (the sink must see exactly what it publishes, message by
// message), and the replayed file's own name (the top match).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "stream/frame_subscriber.h"
#include "stream/replayer.h"
#include "stream/service.h"
#include "tests/stream/stream_test_util.h"

namespace kinematch {
namespace {

const char kDir[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/";
const char* const kFiles[] = {
    "dataset-1_kick_normal_001.bvh", "dataset-1_walk_normal_001.bvh",
    "dataset-1_bow_normal_001.bvh", "dataset-1_punch_normal_001.bvh"};

using Messages = std::map<std::string, std::vector<std::string>>;  // by topic

TEST(ServiceInject, FramesGoInAndTheSinkSeesWhatThePubSends) {
  std::unique_ptr<Database> db =
      testing::IndexOfFiles(kDir, {std::begin(kFiles), std::end(kFiles)});
  ASSERT_TRUE(db->has_index());
  std::mutex mu;
  Messages sunk;
  ServiceOptions options;
  options.frames.endpoint = "tcp://127.0.0.1:*";
  options.matches.endpoint = "tcp://127.0.0.1:*";
  options.search.top_k = 3;
  options.match_rate_hz = 4;
  options.log = false;
  options.local_sink = [&](std::string_view topic, std::string_view payload) {
    std::lock_guard<std::mutex> lock(mu);
    sunk[std::string(topic)].emplace_back(payload);
  };
  Service service(db.get(), options);
  WireEncoder encoder;
  const Motion kick = testing::LoadDataMotion(std::string(kDir) + kFiles[0]);
  ASSERT_GT(kick.num_frames, 60);
  FrameSource source(&kick, "in1", 1, 0);
  FrameData f;
  ASSERT_TRUE(source.Next(&f));
  // Not running yet: refused.
  EXPECT_FALSE(service.Inject("frame.in1", encoder.EncodeFrame(f)));

  ASSERT_TRUE(service.Start().ok());
  MatchSubscriber watcher;
  SubscriberOptions w;
  w.endpoint = service.matches_endpoint();
  w.connect = true;
  w.topics = {"match.", "status.", "event."};
  w.poll_timeout_ms = 50;
  ASSERT_TRUE(watcher.Open(w).ok());
  Messages watched;
  std::atomic<bool> done{false};
  std::thread reader([&] {  // until the service stopped and all is read
    for (;;) {
      std::string_view topic, payload;
      const auto r = watcher.Receive(&topic, &payload);
      if (r == MatchSubscriber::Result::kMessage) {
        watched[std::string(topic)].emplace_back(payload);
      } else if (r == MatchSubscriber::Result::kClosed || done.load()) {
        break;
      }
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // slow joiner

  // The file at 4x its rate, frame by frame, the first (with its skeleton)
  // included; and one frame of a session that never sent its skeleton.
  source = FrameSource(&kick, "in1", 1, 0);
  int frames = 0;
  const auto period =
      std::chrono::microseconds(static_cast<int64_t>(1e6 / (4 * kick.fps)));
  auto next = std::chrono::steady_clock::now();
  while (source.Next(&f)) {
    ASSERT_TRUE(service.Inject("frame.in1", encoder.EncodeFrame(f)));
    ++frames;
    next += period;
    std::this_thread::sleep_until(next);
  }
  FrameSource bad(&kick, "bad1", 1, 0);
  ASSERT_TRUE(bad.Next(&f));
  f.skeleton = nullptr;
  ASSERT_TRUE(service.Inject("frame.bad1", encoder.EncodeFrame(f)));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  service.Stop();
  // Stopped: refused again.
  EXPECT_FALSE(service.Inject("frame.in1", encoder.EncodeFrame(f)));
  done.store(true);
  reader.join();

  const ServiceStats stats = service.Snapshot();
  EXPECT_EQ(stats.ingest.frames_accepted, static_cast<uint64_t>(frames));
  EXPECT_EQ(stats.ingest.dropped_total(), 1u);  // bad1's frame

  // The sink saw every message the PUB sent, in the same order per topic
  // (the subscriber may only miss what came after it was closed).
  std::lock_guard<std::mutex> lock(mu);
  ASSERT_FALSE(watched["match.in1"].empty());
  for (const auto& [topic, got] : watched) {
    const std::vector<std::string>& all = sunk[topic];
    ASSERT_LE(got.size(), all.size()) << topic;
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i], all[i]) << topic << " #" << i;
    }
  }
  // Every MatchSet of in1 names the session and a window of its frames; the
  // file itself is first most often.
  std::map<std::string, int> top1;
  for (const std::string& payload : sunk["match.in1"]) {
    MatchSetData set;
    ASSERT_TRUE(DecodeMatchSet(payload.data(), payload.size(), &set).ok());
    EXPECT_EQ(set.session, "in1");
    EXPECT_LE(set.seq, static_cast<uint64_t>(frames));
    if (!set.matches.empty()) ++top1[set.matches[0].motion];
  }
  std::string best;
  for (const auto& [motion, n] : top1) {
    if (best.empty() || n > top1[best]) best = motion;
  }
  EXPECT_EQ(best, kFiles[0]);
  // bad1's drop reached the sink as a SessionStatus.
  ASSERT_FALSE(sunk["status.bad1"].empty());
  SessionStatusData status;
  const std::string& s = sunk["status.bad1"].front();
  ASSERT_TRUE(DecodeSessionStatus(s.data(), s.size(), &status).ok());
  EXPECT_EQ(status.session, "bad1");
  EXPECT_GT(status.frames_dropped, 0u);
}

}  // namespace
}  // namespace kinematch
