// tests/stream/lockstep_test.cc: frames of several sessions published in
// the same instant, as one capture system sends every actor's frame (the
// service analyses and matches them on several workers at once): none is
// dropped, every session gets its MatchSets, and each session's last
// MatchSet equals an independent oracle, the same frames analysed and
// searched sequentially on one thread. No timing is asserted.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/wire/wire_codec.h"
#include "core/live_analyzer.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/service.h"
#include "tests/stream/stream_test_util.h"

namespace kinematch {
namespace {

const char kDir[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/";
const std::vector<std::string> kFiles = {
    "dataset-1_kick_normal_001.bvh",  "dataset-1_punch_normal_001.bvh",
    "dataset-1_walk_normal_001.bvh",  "dataset-1_run_normal_001.bvh",
    "dataset-1_bow_normal_001.bvh",   "dataset-1_dash_normal_001.bvh",
    "dataset-1_slash_normal_001.bvh", "dataset-1_byebye_normal_001.bvh",
};

// Frames per session: a few seconds, so intervals close and windows fill
// (short clips loop).
constexpr int kFrames = 150;
constexpr double kWindowSeconds = 4.0;

// The capture time session s stamps on frame seq (any distinct value
// works: the MatchSet must echo the one of its newest frame).
uint64_t CaptureTime(int s, uint64_t seq) {
  return 1000000 + seq * 1000 + static_cast<uint64_t>(s);
}

struct Received {
  std::vector<MatchSetData> sets;  // in arrival order
};

// Hits of the window after the first `frames` frames of `body`, analysed
// one frame at a time on this thread: what the service must publish last.
std::vector<Hit> Oracle(const Database& db, const ServiceOptions& options,
                        const BodyMotion& body, double fps, int frames) {
  LiveAnalyzerOptions lo;
  lo.analysis = db.options();
  lo.window_seconds = kWindowSeconds;
  LiveAnalyzer analyzer(lo, fps);
  for (int f = 0; f < frames; ++f) {
    const int looped = f % body.num_frames;
    analyzer.AddFrame(body.positions.data() +
                      static_cast<size_t>(looped) * kBodyJointCount * 3);
  }
  AnalyzedMotion window;
  const int min_frames = std::max<int>(
      1, static_cast<int>(std::lround(options.min_window_seconds *
                                      db.options().normalize.fps)));
  EXPECT_TRUE(analyzer.BuildWindow(&window, min_frames));
  return db.Search(ViewOf(window), options.search, nullptr, nullptr);
}

// `sessions` sessions (session s plays kFiles[s % 8]) in lock step through a
// service of `workers` workers (-1: none, ingest matches), periodic
// MatchSets at `rate` Hz and interval closes delayed by up to
// `interval_spread` s. *sets_per_session (if not null): each session's
// MatchSets.
void RunLockStep(
    int sessions, int workers, double rate = 4, double interval_spread = 0,
    std::vector<size_t>* sets_per_session = nullptr,
    double min_window_seconds = ServiceOptions().min_window_seconds,
    std::vector<uint64_t>* first_seqs = nullptr) {
  std::unique_ptr<Database> db = testing::IndexOfFiles(kDir, kFiles);
  ASSERT_TRUE(db->has_index());
  std::vector<Motion> motions;
  std::vector<BodyMotion> bodies;
  for (int s = 0; s < sessions; ++s) {
    const std::string& file = kFiles[s % kFiles.size()];
    motions.push_back(testing::LoadDataMotion(std::string(kDir) + file));
    ASSERT_GT(motions.back().num_frames, 0) << file;
    StatusOr<std::vector<int>> map = MapToBody(motions.back().skeleton);
    ASSERT_TRUE(map.ok());
    bodies.push_back(ExtractBody(motions.back(), *map));
  }

  ServiceOptions options;
  options.frames.endpoint = "tcp://127.0.0.1:*";
  options.matches.endpoint = "tcp://127.0.0.1:*";
  options.matches.nodrop = true;
  options.matches.sndhwm = 100000;
  options.sessions.analyzer.window_seconds = kWindowSeconds;
  options.search.top_k = 3;
  // The oracle is the window's search; the whole-take answer has its own
  // oracle (tests/stream/live_matcher_test.cc "ClipAnswer...").
  options.window.clip_ratio = 0;
  options.match_rate_hz = rate;
  options.interval_spread_seconds = interval_spread;
  options.min_window_seconds = min_window_seconds;
  options.workers = workers;   // > 1: several tasks of an instant at once
  options.drain_seconds = 30;  // generous: a loaded machine
  options.log = false;
  Service service(db.get(), options);
  ASSERT_TRUE(service.Start().ok());
  EXPECT_EQ(service.workers(), workers);

  MatchSubscriber sub;
  SubscriberOptions so;
  so.endpoint = service.matches_endpoint();
  so.connect = true;
  so.topics = {"match.", "status.probe"};
  so.poll_timeout_ms = 20;
  ASSERT_TRUE(sub.Open(so).ok());
  FramePublisher pub;
  PublisherOptions po;
  po.endpoint = service.frames_endpoint();
  po.connect = true;
  po.nodrop = true;
  po.sndhwm = 100000;
  ASSERT_TRUE(pub.Open(po).ok());

  // Both directions connected: a status request (a frame without
  // positions) is answered on status.probe.
  WireEncoder enc;
  bool answered = false;
  const auto connect_deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!answered && std::chrono::steady_clock::now() < connect_deadline) {
    FrameData probe;
    probe.session = "probe";
    pub.Publish(FrameTopic("probe"), enc.EncodeFrame(probe));
    for (int i = 0; i < 10 && !answered; ++i) {
      std::string_view topic, payload;
      answered =
          sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage &&
          topic == "status.probe";
    }
  }
  ASSERT_TRUE(answered) << "no reply to a status request";

  std::map<std::string, Received> received;
  std::atomic<bool> stop{false};
  std::thread receiver([&] {
    for (;;) {
      std::string_view topic, payload;
      if (sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage) {
        if (topic.rfind("match.", 0) != 0) continue;
        MatchSetData set;
        ASSERT_TRUE(DecodeMatchSet(payload.data(), payload.size(), &set).ok());
        received[set.session].sets.push_back(std::move(set));
      } else if (stop.load()) {
        return;
      }
    }
  });

  // Lock step: frame k of every session back to back, then the next
  // instant (a short pause, so periodic MatchSets fall due meanwhile).
  std::vector<std::string> names;
  for (int s = 0; s < sessions; ++s)
    names.push_back("actor" + std::to_string(s));
  uint64_t sent = 0;
  for (int k = 0; k < kFrames; ++k) {
    for (int s = 0; s < sessions; ++s) {
      FrameData d;
      d.session = names[s];
      d.seq = static_cast<uint64_t>(k + 1);
      d.capture_time_us = CaptureTime(s, d.seq);
      d.fps = motions[s].fps;
      d.skeleton = k == 0 ? &motions[s].skeleton : nullptr;
      // Short clips loop (the oracle plays the same frames).
      d.positions = motions[s].frame(k % motions[s].num_frames);
      d.num_positions = static_cast<size_t>(motions[s].num_joints()) * 3;
      ASSERT_TRUE(pub.Publish(FrameTopic(names[s]), enc.EncodeFrame(d)));
      ++sent;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  // Every frame in (bounded wait), then Stop(): the drain publishes each
  // session's MatchSet on its newest frame.
  for (int i = 0; i < 1500; ++i) {
    if (service.Snapshot().ingest.frames_accepted >= sent) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  service.Stop();
  // What the publisher sent has arrived once the socket stays quiet.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  stop.store(true);
  receiver.join();

  const ServiceStats stats = service.Snapshot();
  EXPECT_EQ(stats.ingest.frames_accepted, sent);
  EXPECT_EQ(stats.ingest.dropped_total(), 0u);
  EXPECT_EQ(stats.matches_dropped, 0u);
  EXPECT_GT(stats.ingest.intervals_closed, 0u);
  // Every accepted frame analysed exactly once: by ingest (its session
  // idle) or by a worker's task (it arrived while the session was busy).
  EXPECT_EQ(stats.ingest_frames_analyzed + stats.frames_analyzed, sent);
  uint64_t sets = 0;
  for (int s = 0; s < sessions; ++s) {
    SCOPED_TRACE(names[s]);
    const std::vector<MatchSetData>& got = received[names[s]].sets;
    ASSERT_FALSE(got.empty());
    sets += got.size();
    if (sets_per_session != nullptr) sets_per_session->push_back(got.size());
    if (first_seqs != nullptr) first_seqs->push_back(got.front().seq);
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].capture_time_us, CaptureTime(s, got[i].seq));
      EXPECT_LE(got[i].window_first_seq, got[i].seq);
      // The window's seqs are consecutive up to its newest frame: its
      // frames were analysed in order, none lost or repeated.
      EXPECT_EQ(got[i].window_first_seq + got[i].window_frames - 1, got[i].seq);
      if (i > 0) {
        EXPECT_GT(got[i].seq, got[i - 1].seq);  // one at a time
      }
    }
    // The last one is on the newest frame, and is what one thread
    // analysing the same frames in order finds.
    const MatchSetData& last = got.back();
    EXPECT_EQ(last.seq, static_cast<uint64_t>(kFrames));
    const std::vector<Hit> want =
        Oracle(*db, options, bodies[s], motions[s].fps, kFrames);
    ASSERT_EQ(last.matches.size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) {
      EXPECT_EQ(last.matches[i].motion, db->info(want[i].motion).name);
      EXPECT_EQ(last.matches[i].start_frame,
                static_cast<uint32_t>(std::max(0, want[i].start_frame)));
      // Equal up to float rounding (the service's reused window and search
      // scratch may sum in another order).
      EXPECT_NEAR(last.matches[i].distance, want[i].distance,
                  1e-4 * std::max(1.0f, want[i].distance));
    }
  }
  EXPECT_EQ(stats.matches_published, sets);
}

TEST(LockStep, FramesOfOneInstantAllGetTheirMatchSets) {
  RunLockStep(/*sessions=*/6, /*workers=*/3);
}

// More sessions than workers: most of an instant's frames are analysed by
// ingest, MatchSets queue for the one worker.
TEST(LockStep, ManySessionsOneWorkerLoseNoFrameAndKeepOrder) {
  RunLockStep(/*sessions=*/16, /*workers=*/1);
}

// Interval closes only (no periodic MatchSets): without a spread every
// session is matched during the stream, not only by the drain. With a
// 10 s spread the six sessions' delays are their golden-ratio phases x 10 s
// of their own frame clock: 0, 6.2, 2.4, 8.5, 4.7 and 0.9 s. The stream is
// 150 frames at 30 Hz = 5 s and no interval closes before the 0.5 s
// minimum window, so the three of 4.7 s and more get only the drain's
// MatchSet on their newest frame (which still equals the oracle), and the
// other three are matched during the stream (intervals close at least every
// 1/3 s), however the machine's timing goes.
TEST(LockStep, IntervalSpreadDelaysIntervalCloseMatchSets) {
  std::vector<size_t> now, spread;
  RunLockStep(/*sessions=*/6, /*workers=*/1, /*rate=*/0, /*spread=*/0, &now);
  ASSERT_EQ(now.size(), 6u);
  for (size_t n : now) EXPECT_GT(n, 1u);
  RunLockStep(/*sessions=*/6, /*workers=*/1, /*rate=*/0, /*spread=*/10,
              &spread);
  ASSERT_EQ(spread.size(), 6u);
  int only_final = 0;
  for (size_t n : spread) only_final += n == 1 ? 1 : 0;
  EXPECT_EQ(only_final, 3);
}

// A 1.5 s minimum window: every session's first interval closes (at most
// 1/3 s) before its window is long enough, and all six reach the minimum on
// frames that a one-thread analyser finds. A close pending from before then
// waits for its spread again, counted from that frame: session k's first
// MatchSet (no periodic ones) is phase_k x 0.2 s x fps frames later, the
// phases the golden-ratio offsets k x 0.618 mod 1 (without that, every
// session started in the same instant would search in the same instant).
TEST(LockStep, IntervalSpreadAlsoSpreadsTheFirstMatchSetAtTheMinimumWindow) {
  constexpr double kMinWindow = 1.5, kSpread = 0.2;
  std::vector<uint64_t> first;
  RunLockStep(/*sessions=*/6, /*workers=*/1, /*rate=*/0, kSpread, nullptr,
              kMinWindow, &first);
  ASSERT_EQ(first.size(), 6u);
  std::unique_ptr<Database> db = testing::IndexOfFiles(kDir, kFiles);
  int pending = 0;
  for (int s = 0; s < 6; ++s) {
    SCOPED_TRACE(kFiles[s]);
    const Motion m = testing::LoadDataMotion(std::string(kDir) + kFiles[s]);
    StatusOr<std::vector<int>> map = MapToBody(m.skeleton);
    ASSERT_TRUE(map.ok());
    const BodyMotion body = ExtractBody(m, *map);
    LiveAnalyzerOptions lo;
    lo.analysis = db->options();
    lo.window_seconds = kWindowSeconds;
    LiveAnalyzer analyzer(lo, m.fps);
    const int min_frames =
        static_cast<int>(std::lround(kMinWindow * db->options().normalize.fps));
    // The first seq whose window is long enough, and whether an interval
    // had closed before it.
    uint64_t reach = 0;
    bool closed_before = false;
    AnalyzedMotion window;
    for (int f = 0; f < kFrames && reach == 0; ++f) {
      const int looped = f % body.num_frames;
      closed_before = analyzer.intervals_closed() > 0;
      analyzer.AddFrame(body.positions.data() +
                        static_cast<size_t>(looped) * kBodyJointCount * 3);
      if (analyzer.BuildWindow(&window, min_frames)) {
        reach = static_cast<uint64_t>(f + 1);
      }
    }
    ASSERT_GT(reach, 0u);
    if (!closed_before) continue;
    ++pending;
    const double phase = std::fmod(s * 0.6180339887, 1.0);
    const uint64_t wait =
        static_cast<uint64_t>(std::ceil(phase * kSpread * m.fps - 1e-9));
    EXPECT_EQ(first[s], reach + wait) << "phase " << phase;
  }
  EXPECT_GE(pending, 4);
}

// No workers: ingest analyses, matches and publishes every session, and the
// drain's final MatchSets too.
TEST(LockStep, NoWorkersIngestMatchesEverySession) {
  RunLockStep(/*sessions=*/16, /*workers=*/-1);
}

}  // namespace
}  // namespace kinematch
