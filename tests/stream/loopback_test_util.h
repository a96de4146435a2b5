// tests/stream/loopback_test_util.h: what the production tests of the
// stream library share (tests/stream/{shard,proxy,index_watcher,metrics,
// service_drain}_test.cc): real Bandai clips and small indexes of them, a
// service on loopback TCP, frames to feed it and a collector of its
// MatchSets.
#ifndef KINEMATCH_TESTS_STREAM_LOOPBACK_TEST_UTIL_H_
#define KINEMATCH_TESTS_STREAM_LOOPBACK_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "stream/frame_subscriber.h"
#include "stream/service.h"
#include "tests/stream/stream_test_util.h"

namespace kinematch::testing {

using Clock = std::chrono::steady_clock;

inline constexpr char kDir[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/";
inline constexpr char kKick[] = "dataset-1_kick_normal_001.bvh";
inline constexpr char kWalk[] = "dataset-1_walk_normal_001.bvh";
inline constexpr char kPunch[] = "dataset-1_punch_normal_001.bvh";
inline constexpr char kBow[] = "dataset-1_bow_normal_001.bvh";
inline constexpr char kRun[] = "dataset-1_run_normal_001.bvh";
inline constexpr char kSlash[] = "dataset-1_slash_normal_001.bvh";
inline constexpr char kBye[] = "dataset-1_byebye_normal_001.bvh";

inline Motion Load(const std::string& file) {
  return LoadDataMotion(std::string(kDir) + file);
}

inline std::shared_ptr<Database> BuildDatabase(
    const std::vector<const char*>& files, double fps = 30) {
  DatabaseOptions o;
  o.normalize.fps = fps;
  return IndexOfFiles(kDir, {files.begin(), files.end()}, o);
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
inline std::string_view EncodeFrame(WireEncoder* enc, const Motion& m,
                                    const std::string& name, int f,
                                    uint64_t seq) {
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

inline ServiceOptions LoopbackOptions() {
  ServiceOptions o;
  o.frames.endpoint = "tcp://127.0.0.1:*";
  o.matches.endpoint = "tcp://127.0.0.1:*";
  o.matches.sndhwm = 100000;
  o.search.top_k = 3;
  o.log = false;
  return o;
}

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_STREAM_LOOPBACK_TEST_UTIL_H_
