// tools/eval/performance.cc
#include "tools/eval/performance.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <unordered_map>
#include <zmq.hpp>

#include "adapters/index_file.h"
#include "adapters/joint_map.h"
#include "adapters/wire/wire_codec.h"
#include "core/confidence.h"
#include "core/live_analyzer.h"
#include "core/recognizer.h"
#include "stream/live_matcher.h"
#include "stream/service.h"
#include "stream/shard.h"
#include "tools/cli/common.h"
#include "tools/cli/live_flags.h"
#include "tools/cli/processes.h"
#include "tools/cli/prometheus.h"
#include "tools/cli/search_flags.h"
#include "tools/cli/stats.h"
#include "tools/eval/eval.h"

extern char** environ;

namespace kinematch::tools {

namespace {

// Frames of `m` resampled to hz (linear in time; the first frame kept).
Motion ResampleMotion(const Motion& m, double hz) {
  if (std::abs(m.fps - hz) < 1e-9 || m.num_frames < 2) {
    Motion out = m;
    out.fps = hz;
    return out;
  }
  Motion out;
  out.skeleton = m.skeleton;
  out.fps = hz;
  const int nj = m.num_joints();
  const double last = (m.num_frames - 1) / m.fps;
  out.num_frames = static_cast<int>(std::floor(last * hz + 1e-9)) + 1;
  out.positions.resize(static_cast<size_t>(out.num_frames) * nj * 3);
  for (int f = 0; f < out.num_frames; ++f) {
    const double t = f / hz * m.fps;
    const int a = std::min(static_cast<int>(std::floor(t)), m.num_frames - 1);
    const int b = std::min(a + 1, m.num_frames - 1);
    const float w = static_cast<float>(t - a);
    const float* pa = m.frame(a);
    const float* pb = m.frame(b);
    float* o = out.positions.data() + static_cast<size_t>(f) * nj * 3;
    for (int i = 0; i < nj * 3; ++i) o[i] = pa[i] + w * (pb[i] - pa[i]);
  }
  return out;
}

using Item = SourcedFile;

// One performer's performance: its clips (items), its index and streams.
struct Fold {
  std::string source, performer;
  std::vector<int> queries;  // item indices, in performance order
  std::vector<int> library;  // item indices
  std::string index_path;
  PerformanceStream performance;
  std::vector<Motion> singles;  // each clip alone, at hz
  std::vector<std::string> single_labels;
};

Status CollectItems(const PerformanceConfig& config, std::vector<Item>* items) {
  if (Status s = CollectSourcedFiles(
          config.root,
          [&](const char* source) {
            return config.sources.find(source) != std::string::npos;
          },
          items);
      !s.ok()) {
    return s;
  }
  if (items->empty()) {
    return Status::NotFound("no performance files under " + config.root);
  }
  if (!std::filesystem::exists((*items)[0].input.path)) {
    return Status::NotFound((*items)[0].input.path +
                            " is missing: unpack the archives first");
  }
  return Status::Ok();
}

std::vector<Fold> MakeFolds(const PerformanceConfig& config,
                            const std::vector<Item>& items) {
  std::vector<Fold> folds;
  for (const std::string source : {kHdm05, kBandai2}) {
    std::set<std::string> performers;
    for (const Item& it : items) {
      if (it.source == source) performers.insert(it.performer);
    }
    int taken = 0;
    for (const std::string& p : performers) {
      if (config.performers > 0 && taken >= config.performers) break;
      ++taken;
      Fold f;
      f.source = source;
      f.performer = p;
      std::set<std::string> contents;  // bandai2: first take per content
      for (size_t i = 0; i < items.size(); ++i) {
        const Item& it = items[i];
        if (it.source != source) continue;
        if (it.performer != p) {
          f.library.push_back(static_cast<int>(i));
        } else if (source == kHdm05 || contents.insert(it.input.label).second) {
          f.queries.push_back(static_cast<int>(i));
        }
      }
      std::mt19937 rng(static_cast<uint32_t>(config.seed ^ Fnv1a64(p)));
      std::shuffle(f.queries.begin(), f.queries.end(), rng);
      if (config.clips > 0 &&
          static_cast<int>(f.queries.size()) > config.clips) {
        f.queries.resize(config.clips);
      }
      // The name carries the heading-rate cap: an index written before
      // the cap reads as uncapped (adapters/index_file.cc), so a capped run
      // must not reuse it, nor an uncapped one overwrite it.
      std::string cap;
      if (config.options.normalize.turn_rate_cap > 0) {
        char buffer[32];
        std::snprintf(buffer, sizeof(buffer), "-cap%g",
                      config.options.normalize.turn_rate_cap);
        cap = buffer;
      }
      f.index_path = config.index_dir + "/" + source + "-" + p + cap + ".kmi";
      folds.push_back(std::move(f));
    }
  }
  return folds;
}

// Builds, calibrates and saves every fold index not yet in index_dir, from
// one analysis of the items they need (as `kinematch build` does: radii with
// the offline defaults, then the confidence calibration).
Status BuildIndexes(const PerformanceConfig& config,
                    const std::vector<Item>& items,
                    const std::vector<Fold>& folds) {
  std::vector<const Fold*> missing;
  for (const Fold& f : folds) {
    if (!std::filesystem::exists(f.index_path)) missing.push_back(&f);
  }
  if (missing.empty()) return Status::Ok();
  std::filesystem::create_directories(config.index_dir);
  std::set<int> needed;
  for (const Fold* f : missing)
    needed.insert(f->library.begin(), f->library.end());
  std::vector<InputFile> inputs;
  std::vector<int> order(needed.begin(), needed.end());
  for (int i : order) inputs.push_back(items[i].input);
  BuildReport report;
  std::fprintf(stderr, "analysing %zu library files\n", inputs.size());
  StatusOr<std::unique_ptr<Database>> whole =
      BuildDatabase(inputs, config.options, 120, config.threads,
                    PrintAnalysisProgress, &report);
  if (!whole.ok()) return whole.status();
  std::map<std::string, int> by_name;
  for (int id = 0; id < (*whole)->num_motions(); ++id) {
    by_name[(*whole)->info(id).name] = id;
  }
  for (const Fold* f : missing) {
    Database db(config.options);
    for (int i : f->library) {
      auto it = by_name.find(items[i].input.name);
      if (it == by_name.end()) continue;
      db.Add((*whole)->info(it->second), (*whole)->motion(it->second));
    }
    if (Status s = db.BuildIndex(); !s.ok()) return s;
    if (Status s = AddNeighbourRadii(&db, SearchOptions(), config.threads);
        !s.ok()) {
      std::fprintf(stderr, "warning: no neighbour radii: %s\n",
                   s.ToString().c_str());
    }
    CalibrationOptions co;
    co.threads = std::max(1, config.threads);
    StatusOr<ConfidenceCalibration> cal = CalibrateConfidence(db, co);
    if (!cal.ok()) return cal.status();
    db.SetCalibration(
        std::make_shared<const ConfidenceCalibration>(std::move(*cal)));
    const std::string tmp = f->index_path + ".tmp";
    if (Status s = SaveIndex(db, tmp); !s.ok()) return s;
    std::filesystem::rename(tmp, f->index_path);
    std::fprintf(stderr, "index %s: %d motions\n", f->index_path.c_str(),
                 db.num_motions());
  }
  return Status::Ok();
}

// One session's frames: which motion and frame it sends at each tick.
struct Lane {
  int fold = 0;
  bool single = false;
  // Per tick: (session index into names, frame); session -1 = nothing.
  std::vector<std::pair<int, int>> ticks;
};

struct Session {
  std::string name;
  int fold = 0;
  bool single = false;
  const Motion* motion = nullptr;
  std::vector<ClipSpan> spans;
  std::string source;
};

// The MatchSets whose clip answer won (LastMatch::kClipWon) in a replay:
// the top hit's confidence at the clip search's penalty (the choice) and as
// published (rescored at the window's with clip_rescore), against the
// service's min_confidence (kDefaultMinConfidence where it is 0).
struct ClipWins {
  uint64_t won = 0;
  uint64_t choice_kept = 0;     // choice confidence >= min_confidence
  uint64_t published_kept = 0;  // published confidence >= min_confidence
  uint64_t crossed = 0;         // kept at the choice, not as published
  uint64_t missing = 0;         // published hits the rescore did not find
  uint64_t dropped = 0;         // ... and dropped for scoring below the top
  double choice_sum = 0, published_sum = 0, ratio_sum = 0;  // conf, score
  // One MatchSet the clip answer won, judged at `min` (serve's
  // --min-confidence, or "nothing close" where it is off).
  void Add(const LastMatch& lm, double min) {
    const bool choice = lm.clip_confidence >= min;
    const bool published = lm.published_confidence >= min;
    ++won;
    choice_kept += choice;
    published_kept += published;
    crossed += choice && !published;
    missing += lm.rescore_missing;
    dropped += lm.rescore_dropped;
    choice_sum += lm.clip_confidence;
    published_sum += lm.published_confidence;
    if (lm.clip_score > 0) ratio_sum += lm.published_score / lm.clip_score;
  }
  void Merge(const ClipWins& o) {
    won += o.won;
    choice_kept += o.choice_kept;
    published_kept += o.published_kept;
    crossed += o.crossed;
    missing += o.missing;
    dropped += o.dropped;
    choice_sum += o.choice_sum;
    published_sum += o.published_sum;
    ratio_sum += o.ratio_sum;
  }
};

struct RunFigures {
  std::map<std::string, PerformanceScore> perf, single;  // by source
  uint64_t match_requests = 0, searches = 0, events = 0;
  ClipWins clip_wins;  // the replays' (in-process only)
  std::vector<double> search_p50, search_p99, latency_p99, search_mean;
};

// The sessions of a run, one lane per performer (and, with config.single,
// one lane playing that performer's clips one by one as fresh sessions).
void BuildSessions(const PerformanceConfig& config, std::vector<Fold>* folds,
                   std::vector<Session>* sessions_out,
                   std::vector<Lane>* lanes_out) {
  std::vector<Session>& sessions = *sessions_out;
  std::vector<Lane>& lanes = *lanes_out;
  for (size_t fi = 0; fi < folds->size(); ++fi) {
    Fold& f = (*folds)[fi];
    Session s;
    s.name = f.source + "-" + f.performer;
    s.fold = static_cast<int>(fi);
    s.motion = &f.performance.motion;
    s.spans = f.performance.spans;
    s.source = f.source;
    Lane lane;
    lane.fold = s.fold;
    const int id = static_cast<int>(sessions.size());
    for (int k = 0; k < s.motion->num_frames; ++k)
      lane.ticks.push_back({id, k});
    sessions.push_back(s);
    lanes.push_back(std::move(lane));
    if (!config.single) continue;
    Lane solo;
    solo.fold = s.fold;
    solo.single = true;
    for (size_t c = 0; c < f.singles.size(); ++c) {
      Session one;
      one.name = s.name + "-single-" + std::to_string(c);
      one.fold = s.fold;
      one.single = true;
      one.motion = &f.singles[c];
      one.spans = {ClipSpan{f.performance.spans[c].name, f.single_labels[c], 0,
                            one.motion->num_frames}};
      one.source = f.source;
      const int oid = static_cast<int>(sessions.size());
      for (int k = 0; k < one.motion->num_frames; ++k)
        solo.ticks.push_back({oid, k});
      // A quarter second of nothing between plays.
      for (int k = 0; k < config.hz / 4; ++k) solo.ticks.push_back({-1, 0});
      sessions.push_back(std::move(one));
    }
    lanes.push_back(std::move(solo));
  }
}

// Sends every lane's frames in lock step at config.hz: frame k of every
// lane leaves at tick k, stamped with the tick's capture time.
void SendLanes(const PerformanceConfig& config,
               const std::vector<Session>& sessions,
               const std::vector<Lane>& lanes,
               std::vector<zmq::socket_t>* pubs_out) {
  std::vector<zmq::socket_t>& pubs = *pubs_out;
  size_t ticks = 0;
  for (const Lane& l : lanes) ticks = std::max(ticks, l.ticks.size());
  WireEncoder enc;
  std::vector<std::string> topics;
  for (const Session& s : sessions) topics.push_back(FrameTopic(s.name));
  const int64_t period_us = static_cast<int64_t>(1e6 / config.hz);
  const int64_t t0 = MonotonicMicros();
  const int skeleton_every = static_cast<int>(config.hz);
  for (size_t k = 0; k < ticks; ++k) {
    const int64_t at = t0 + static_cast<int64_t>(k) * period_us;
    const int64_t now = MonotonicMicros();
    if (at > now)
      std::this_thread::sleep_for(std::chrono::microseconds(at - now));
    const uint64_t capture = static_cast<uint64_t>(MonotonicMicros());
    for (const Lane& l : lanes) {
      if (k >= l.ticks.size() || l.ticks[k].first < 0) continue;
      const Session& s = sessions[l.ticks[k].first];
      const int f = l.ticks[k].second;
      FrameData d;
      d.session = s.name;
      d.seq = static_cast<uint64_t>(f + 1);
      d.capture_time_us = capture;
      d.fps = static_cast<float>(config.hz);
      d.skeleton = f % skeleton_every == 0 ? &s.motion->skeleton : nullptr;
      d.positions = s.motion->frame(f);
      d.num_positions = static_cast<size_t>(s.motion->num_joints()) * 3;
      const std::string_view bytes = enc.EncodeFrame(d);
      zmq::socket_t& pub = pubs[s.fold];
      pub.send(zmq::buffer(topics[l.ticks[k].first]), zmq::send_flags::sndmore);
      pub.send(zmq::buffer(bytes.data(), bytes.size()), zmq::send_flags::none);
    }
  }
  const double late_s = (MonotonicMicros() - t0) / 1e6 - ticks / config.hz;
  if (late_s > 1) {
    std::fprintf(stderr, "warning: sending ran %.1f s late\n", late_s);
  }
}

// The serve flags of a run: its own, then the run's extra ones.
std::vector<std::string> ServeArgs(const std::vector<std::string>& extra) {
  std::vector<std::string> args = {"--stats-every", "0", "--idle-timeout",
                                   "600"};
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

// Each serve's counters from its /metrics into *fig (the search quantiles
// are per MatchSet: all the windows it searched), then stops it.
void ReadServeStats(std::vector<std::unique_ptr<ServeProcess>>* serves,
                    RunFigures* fig) {
  for (auto& s : *serves) {
    std::map<std::string, double> m = s->Metrics();
    fig->match_requests +=
        static_cast<uint64_t>(m["kinematch_match_requests_total"]);
    fig->searches += static_cast<uint64_t>(m["kinematch_searches_total"]);
    if (m["kinematch_search_seconds_count"] > 0) {
      fig->search_p50.push_back(
          1e6 * HistogramQuantile(m, "kinematch_search_seconds", 0.5));
      fig->search_p99.push_back(
          1e6 * HistogramQuantile(m, "kinematch_search_seconds", 0.99));
      fig->search_mean.push_back(1e6 * m["kinematch_search_seconds_sum"] /
                                 m["kinematch_search_seconds_count"]);
    }
    if (m["kinematch_latency_seconds_count"] > 0) {
      fig->latency_p99.push_back(
          1e6 * HistogramQuantile(m, "kinematch_latency_seconds", 0.99));
    }
    s->Stop();
  }
}

RunFigures RunOnce(const PerformanceConfig& config, std::vector<Fold>* folds,
                   const std::vector<std::string>& extra, Status* status) {
  RunFigures fig;
  std::vector<std::unique_ptr<ServeProcess>> serves;
  for (const Fold& f : *folds) {
    serves.push_back(std::make_unique<ServeProcess>());
    if (Status s = serves.back()->Start(config.serve_exe, f.index_path,
                                        ServeArgs(extra));
        !s.ok()) {
      *status = s;
      return fig;
    }
  }
  std::vector<Session> sessions;
  std::vector<Lane> lanes;
  BuildSessions(config, folds, &sessions, &lanes);
  std::map<std::string, int> by_name;
  for (size_t i = 0; i < sessions.size(); ++i)
    by_name[sessions[i].name] = static_cast<int>(i);

  zmq::context_t ctx(2);
  std::vector<zmq::socket_t> pubs;
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::rcvhwm, 0);
  sub.set(zmq::sockopt::subscribe, std::string(kMatchTopicPrefix));
  sub.set(zmq::sockopt::subscribe, std::string(kEventTopicPrefix));
  sub.set(zmq::sockopt::rcvtimeo, 100);
  for (auto& s : serves) {
    pubs.emplace_back(ctx, zmq::socket_type::pub);
    pubs.back().set(zmq::sockopt::sndhwm, 0);
    pubs.back().connect(s->frames_endpoint());
    sub.connect(s->matches_endpoint());
  }
  std::vector<std::vector<ReceivedMatch>> got(sessions.size());
  std::vector<std::vector<ReceivedEvent>> got_events(sessions.size());
  std::atomic<bool> stop{false};
  std::thread receiver([&] {
    MatchSetData set;
    RecognitionData ev;
    while (!stop.load()) {
      zmq::message_t topic, payload;
      if (!sub.recv(topic, zmq::recv_flags::none)) continue;
      if (!topic.more() || !sub.recv(payload, zmq::recv_flags::none)) continue;
      const std::string t = topic.to_string();
      if (t.rfind(kMatchTopicPrefix, 0) == 0) {
        if (!DecodeMatchSet(payload.data(), payload.size(), &set).ok())
          continue;
        auto it = by_name.find(set.session);
        if (it == by_name.end()) continue;
        ReceivedMatch r;
        r.seq = set.seq;
        r.window_first_seq = set.window_first_seq;
        r.window_frames = set.window_frames;
        if (!set.matches.empty()) {
          r.label = set.matches[0].label;
          r.confidence = set.matches[0].confidence;
        }
        got[it->second].push_back(r);
      } else if (t.rfind(kEventTopicPrefix, 0) == 0) {
        if (!DecodeRecognition(payload.data(), payload.size(), &ev).ok())
          continue;
        auto it = by_name.find(ev.session);
        if (it == by_name.end()) continue;
        got_events[it->second].push_back(
            ReceivedEvent{ev.state == wire::RecognitionState::Started, ev.label,
                          ev.first_seq, ev.last_seq});
      }
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // joiners

  SendLanes(config, sessions, lanes, &pubs);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  stop = true;
  receiver.join();
  ReadServeStats(&serves, &fig);
  for (size_t i = 0; i < sessions.size(); ++i) {
    const Session& s = sessions[i];
    PerformanceScore sc =
        ScorePerformance(s.spans, got[i], got_events[i], config.hz, !s.single);
    fig.events += got_events[i].size();
    auto& table = s.single ? fig.single : fig.perf;
    table[s.source].Merge(sc);
    table["all"].Merge(sc);
  }
  return fig;
}

// The in-process replay's options from a run's serve flags: the ones that
// decide which windows are searched and how (`serve`'s names and defaults).
struct ReplayOptions {
  ServiceOptions service;
  LiveFlags live;
  SearchFlags search{SearchOptions::Live()};
};

std::string ParseReplayFlags(const std::vector<std::string>& extra,
                             ReplayOptions* r) {
  Flags flags("serve (replayed)", "");
  ServiceOptions& o = r->service;
  // serve's flags that decide the matching (--interval-spread is serve's
  // too, registered apart there)...
  r->live.Register(&flags, &o);
  flags.AddDouble("interval-spread", &o.interval_spread_seconds, "");
  // ... and the replay's own: knobs serve does not have, and
  // --no-clip-rescore (serve's --clip-rescore=false).
  flags.AddInt("label-vote", &o.window.label_vote, "");
  flags.AddFloat("switch-min-spread", &o.window.switch_min_spread, "");
  flags.AddDouble("event-span", &o.recognition.confirm_seconds, "");
  bool no_rescore = false;
  flags.AddBool("no-clip-rescore", &no_rescore, "");
  r->search.Register(&flags,
                     /*tuning=*/true);  // serve's, and the matcher's knobs
  if (flags.Parse(extra) >= 0) return "a run's flags do not parse";
  if (no_rescore) o.window.clip_rescore = false;
  if (std::string e = r->search.ToOptions(&o.search); !e.empty()) return e;
  if (std::string e = r->live.ToOptions(&o); !e.empty()) return e;
  if (std::string e; !o.window.IsValid(&e) || !o.recognition.IsValid(&e)) {
    return e;
  }
  return "";
}

// What the matcher did for one MatchSet (the clip log's diagnosis).
struct MatchDiag {
  LastMatch last;
  std::string window_label, clip_label;
  int64_t anchor_at = 0;  // the session's anchor after it, a source frame
};

MatchDiag DiagOf(const LastMatch& lm, const Database& db,
                 const LiveAnalyzer& live, const LiveMatchState& state) {
  MatchDiag d;
  d.last = lm;
  auto name = [&](int motion) {
    return motion < 0 ? std::string("-") : db.info(motion).label;
  };
  d.window_label = name(lm.window_motion);
  d.clip_label = name(lm.clip_motion);
  d.anchor_at =
      live.SourceFrame(std::min(state.anchor, live.feature_frames() - 1));
  return d;
}

// The motion boundaries that closed since *seen_iv / *seen_seg intervals
// and segments were seen, as (source frame, known at frame f).
void NoteBoundaries(const LiveAnalyzer& live, int f, int* seen_iv,
                    int* seen_seg,
                    std::vector<std::pair<int64_t, int64_t>>* bounds) {
  if (live.intervals_closed() > *seen_iv) {
    *seen_iv = live.intervals_closed();
    bounds->push_back({live.SourceFrame(live.intervals().back().end), f});
  }
  if (live.segments_closed() > *seen_seg) {
    *seen_seg = live.segments_closed();
    bounds->push_back({live.SourceFrame(live.segments().back().end), f});
  }
}

// The switch trials of frame f's MatchSet, feature frames turned into source
// frames, moved from *trace to *trials.
void MoveTrials(const LiveAnalyzer& live, int f,
                std::vector<SwitchTrial>* trace,
                std::vector<std::pair<uint64_t, SwitchTrial>>* trials) {
  for (SwitchTrial t : *trace) {
    t.anchor = static_cast<int>(live.SourceFrame(t.anchor));
    t.start = static_cast<int>(live.SourceFrame(t.start));
    trials->push_back({static_cast<uint64_t>(f), t});
  }
  trace->clear();
}

// The MatchSet the service would publish for `m` and `hits` at frame f
// (seq f + 1), fed to the recogniser (its events into *got).
ReceivedMatch ReceiveMatch(
    const Database& db, const LiveAnalyzer& live, const LiveMatcher::Matched& m,
    const std::vector<Hit>& hits, int f,
    const std::unordered_map<std::string, int>& label_counts,
    Recognizer* recognizer, std::vector<Recognition>* got) {
  ReceivedMatch rm;
  rm.seq = static_cast<uint64_t>(f) + 1;
  const int64_t first = live.SourceFrame(m.start);
  rm.window_first_seq = static_cast<uint64_t>(first) + 1;
  rm.window_frames = static_cast<uint32_t>(live.source_frames() - first);
  rm.spread = m.spread;
  got->clear();
  if (!hits.empty()) {
    rm.label = db.info(hits[0].motion).label;
    rm.confidence = hits[0].confidence;
    for (const Hit& h : hits)
      rm.hits.push_back({db.info(h.motion).label, h.confidence});
    const auto count = label_counts.find(rm.label);
    const Recognizer::Agreement agreement = Recognizer::AgreementOf(
        hits,
        [&db](const Hit& h) -> const std::string& {
          return db.info(h.motion).label;
        },
        count == label_counts.end() ? 0 : count->second);
    recognizer->Observe(rm.label, db.info(hits[0].motion).name, rm.confidence,
                        agreement, m.spread, rm.seq, rm.window_first_seq, got);
  } else {
    recognizer->Observe({}, {}, kConfidenceUnknown, m.spread, rm.seq,
                        rm.window_first_seq, got);
  }
  return rm;
}

// One session replayed as the service runs it, on the stream's frame clock:
// every frame analysed, a MatchSet when an interval closed or a periodic
// slot (every hz / rate frames, the session's golden-ratio phase k) is
// due, the window chosen and searched by a LiveMatcher, the recogniser
// fed. Search time per MatchSet (us) appended to *search_us; with
// `bounds`, every motion boundary (a closed interval's or segment's end, a
// source frame) with the source frame at which it closed.
void ReplaySession(const ReplayOptions& r, const Database& db,
                   const Motion& motion, double hz, uint64_t k,
                   std::vector<ReceivedMatch>* matches,
                   std::vector<ReceivedEvent>* events, uint64_t* searches,
                   std::vector<double>* search_us,
                   std::vector<std::pair<int64_t, int64_t>>* bounds,
                   std::vector<std::pair<uint64_t, SwitchTrial>>* trials,
                   std::vector<MatchDiag>* diags = nullptr,
                   ClipWins* wins = nullptr) {
  const ServiceOptions& o = r.service;
  StatusOr<std::vector<int>> map = MapToBody(motion.skeleton);
  if (!map.ok()) return;
  const BodyMotion body = ExtractBody(motion, *map);
  LiveAnalyzerOptions ao = o.sessions.analyzer;
  ao.analysis = db.options();
  LiveAnalyzer live(ao, hz);
  const int min_window = std::max<int>(
      1, static_cast<int>(
             std::lround(o.min_window_seconds * db.options().normalize.fps)));
  LiveMatcher matcher(o.window, min_window);
  std::vector<SwitchTrial> trace;
  if (trials != nullptr) matcher.set_trace(&trace, true);
  LiveMatchState state;
  RecognizerOptions ro = o.recognition;
  ro.source_fps = hz;  // seq counts the stream's frames
  Recognizer recognizer(ro);
  const std::unordered_map<std::string, int> label_counts = LabelCounts(db);
  AnalyzedMotion window;
  std::vector<Hit> hits;
  std::vector<Recognition> got;
  // The session's golden-ratio phase, as the service gives it: it places
  // the periodic slots and, with the interval spread
  // (ServiceOptions::interval_spread_seconds, on the frame clock), how long
  // a close waits: phase x spread of the stream.
  const double phase = std::fmod(k * 0.6180339887, 1.0);
  const double period = o.match_rate_hz > 0 ? hz / o.match_rate_hz : 0;
  double next = phase * period;
  const double spread_frames = o.interval_spread_seconds * hz;
  double interval_due = 0;
  bool want_interval = false;
  bool short_window = false;  // a due close found the window too short
  auto record = [&](const std::vector<Recognition>& evs) {
    for (const Recognition& e : evs)
      events->push_back({e.started, e.label, e.first_seq, e.last_seq});
  };
  int seen_iv = 0, seen_seg = 0;  // closed intervals / segments seen
  for (int f = 0; f < body.num_frames; ++f) {
    const int closed = live.AddFrame(
        body.positions.data() + static_cast<size_t>(f) * kBodyJointCount * 3);
    if (closed > 0) {
      if (!want_interval) interval_due = f + phase * spread_frames;
      want_interval = true;
    }
    if (bounds != nullptr) NoteBoundaries(live, f, &seen_iv, &seen_seg, bounds);
    const bool periodic = period > 0 && f >= next;
    if (periodic) next += (std::floor((f - next) / period) + 1) * period;
    const bool interval = want_interval && f >= interval_due;
    if (!interval && !periodic) continue;
    if (!live.BuildWindow(&window, min_window)) {
      short_window = short_window || interval;
      continue;
    }
    if (short_window && !periodic) {
      // As the service does: a close pending from before the window reached
      // the minimum waits for its spread again, counted from here.
      short_window = false;
      interval_due = f + phase * spread_frames;
      if (f < interval_due) continue;
    }
    short_window = false;
    want_interval = false;
    if (period > 0 && next < f + period / 2) next += period;
    const auto t0 = std::chrono::steady_clock::now();
    const LiveMatcher::Matched m =
        matcher.Match(live, db, o.search, &state, &window, &hits);
    search_us->push_back(std::chrono::duration<double, std::micro>(
                             std::chrono::steady_clock::now() - t0)
                             .count());
    *searches += m.searches;
    if (trials != nullptr) MoveTrials(live, f, &trace, trials);
    matches->push_back(
        ReceiveMatch(db, live, m, hits, f, label_counts, &recognizer, &got));
    matches->back().route = matcher.last().route;
    matches->back().clip = matcher.last().clip;
    if (wins != nullptr && matcher.last().clip == LastMatch::kClipWon) {
      wins->Add(matcher.last(), o.search.min_confidence > 0
                                    ? o.search.min_confidence
                                    : kDefaultMinConfidence);
    }
    if (diags != nullptr) {
      diags->push_back(DiagOf(matcher.last(), db, live, state));
    }
    record(got);
  }
  got.clear();
  recognizer.Finish(&got);
  record(got);
}

// One line per clip of a performance (PerformanceConfig::clip_log): the
// session, the clip's label and length, the last MatchSet in it (its label,
// whether right, where its window starts from the clip's start and its
// length, seconds), and the timing of its start: the boundary nearest it
// (`bnd`, seconds from the clip's start, and `known`, when it closed), the
// first MatchSet whose window starts in the clip (`switch`, from 0.25 s
// before it) and the first that names it (`onset`). Appended; the error
// analysis of docs/design.md.
void LogClipEnds(const PerformanceConfig& config, const Session& s,
                 const std::vector<ReceivedMatch>& got,
                 const std::vector<std::pair<int64_t, int64_t>>& bounds,
                 const std::vector<MatchDiag>* diags = nullptr) {
  if (config.clip_log.empty()) return;
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  FILE* f = std::fopen(config.clip_log.c_str(), "a");
  if (f == nullptr) return;
  for (const ClipSpan& sp : s.spans) {
    const ReceivedMatch* last = nullptr;
    const MatchDiag* diag = nullptr;
    for (size_t i = 0; i < got.size(); ++i) {
      const ReceivedMatch& r = got[i];
      const int64_t at = static_cast<int64_t>(r.seq) - 1;
      if (at >= sp.begin && at < sp.end) {
        last = &r;
        if (diags != nullptr && i < diags->size()) diag = &(*diags)[i];
      }
    }
    // The boundary nearest the clip's start, where it lies and when it was
    // known; the first MatchSet whose window starts in the clip; the first
    // that names it.
    double b_at = NAN, b_known = NAN, sw = NAN, onset = NAN;
    for (const auto& [b, known] : bounds) {
      if (b < sp.begin - config.hz / 2 || b > sp.begin + config.hz) continue;
      if (std::isnan(b_at) || std::abs(b - sp.begin) < std::abs(b_at)) {
        b_at = static_cast<double>(b - sp.begin);
        b_known = static_cast<double>(known - sp.begin);
      }
    }
    for (const ReceivedMatch& r : got) {
      const int64_t at = static_cast<int64_t>(r.seq) - 1;
      if (at < sp.begin || at >= sp.end) continue;
      const double t = static_cast<double>(at - sp.begin) / config.hz;
      if (std::isnan(sw) && static_cast<int64_t>(r.window_first_seq) - 1 >=
                                sp.begin - config.hz / 4) {
        sw = t;
      }
      if (std::isnan(onset) && r.label == sp.label) onset = t;
    }
    std::fprintf(f, "bnd %.2f known %.2f switch %.2f onset %.2f ",
                 b_at / config.hz, b_known / config.hz, sw, onset);
    std::fprintf(
        f, "%s %s %s len %.2f last %s right %d win_off %.2f win %.2f",
        s.name.c_str(), s.source.c_str(), sp.label.c_str(),
        (sp.end - sp.begin) / config.hz, last ? last->label.c_str() : "-",
        last != nullptr && last->label == sp.label ? 1 : 0,
        last ? (static_cast<double>(last->window_first_seq) - 1 - sp.begin) /
                   config.hz
             : 0.0,
        last ? last->window_frames / config.hz : 0.0);
    if (diag != nullptr) {
      std::fprintf(f,
                   " route %d clip %d wlabel %s wscore %.4f wcover %.2f "
                   "clabel %s cscore %.4f\n",
                   diag->last.route, diag->last.clip,
                   diag->window_label.c_str(), diag->last.window_score,
                   diag->last.window_cover, diag->clip_label.c_str(),
                   diag->last.clip_score);
    } else {
      std::fputc('\n', f);
    }
  }
  std::fclose(f);
}

// The top label of the whole of `motion` searched with `so` (an offline
// query of the clip's frames), and its score.
std::pair<std::string, double> WholeClipTop(const Database& db,
                                            const Motion& motion,
                                            const SearchOptions& so) {
  StatusOr<std::vector<int>> map = MapToBody(motion.skeleton);
  if (!map.ok()) return {"-", 0};
  const AnalyzedMotion q =
      AnalyzeMotion(ExtractBody(motion, *map), db.options());
  SearchScratch scratch;
  SearchStats stats;
  const std::vector<Hit> hits = db.Search(ViewOf(q), so, &scratch, &stats);
  if (hits.empty()) return {"-", 0};
  return {db.info(hits[0].motion).label, hits[0].score};
}

// One line per single-clip play (with the clip log): its last MatchSet as
// LogClipEnds has it, what the matcher did there (route: 0 the anchored
// window, 1 a suffix, 2 the run; clip: LastMatch::Clip; the window search's
// top label, score and cover; the clip search's top label and score; the
// window the clip answer was asked of, seconds), and the whole clip
// searched offline (`query`'s defaults) and with the live preset as a clip
// (kAuto, the clip answer's sketch count) and as a window.
void LogSingleClip(const PerformanceConfig& config, const Session& s,
                   const std::vector<ReceivedMatch>& got,
                   const std::vector<MatchDiag>& diags, const Database& db,
                   const SearchOptions& live) {
  if (config.clip_log.empty() || s.spans.empty() || got.empty()) return;
  SearchOptions offline;
  SearchOptions clip = live;
  clip.match_mode = MatchMode::kAuto;
  clip.sketch_candidates = LiveWindowOptions().clip_sketch_candidates;
  clip.sketch_share = 0;
  clip.sketch_read_max = LiveWindowOptions().clip_sketch_reads;
  SearchOptions window = live;
  window.match_mode = MatchMode::kWindow;
  const auto off = WholeClipTop(db, *s.motion, offline);
  const auto lc = WholeClipTop(db, *s.motion, clip);
  const auto lw = WholeClipTop(db, *s.motion, window);
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  FILE* f = std::fopen(config.clip_log.c_str(), "a");
  if (f == nullptr) return;
  const ClipSpan& sp = s.spans[0];
  const ReceivedMatch& last = got.back();
  const MatchDiag& d = diags.back();
  std::fprintf(
      f,
      "single %s %s %s len %.2f last %s right %d win_off %.2f win %.2f "
      "route %d clip %d wlabel %s wscore %.4f wcover %.2f clabel %s cscore "
      "%.4f cwin %.2f anchor %.2f offline %s %.4f liveclip %s %.4f "
      "livewin %s %.4f\n",
      s.name.c_str(), s.source.c_str(), sp.label.c_str(),
      (sp.end - sp.begin) / config.hz, last.label.c_str(),
      last.label == sp.label ? 1 : 0,
      (static_cast<double>(last.window_first_seq) - 1 - sp.begin) / config.hz,
      last.window_frames / config.hz, d.last.route, d.last.clip,
      d.window_label.c_str(), d.last.window_score, d.last.window_cover,
      d.clip_label.c_str(), d.last.clip_score,
      d.last.clip_frames / db.options().normalize.fps, d.anchor_at / config.hz,
      off.first.c_str(), off.second, lc.first.c_str(), lc.second,
      lw.first.c_str(), lw.second);
  std::fclose(f);
}

// One line per event started (PerformanceConfig::event_log), with the
// truth as ScorePerformance judges it: the clip performed 0.5 s after its
// start, and the category of a wrong one: `late` (the label of the clip
// before that one: the previous motion, named after it ended), `early`
// (the next clip's) or `other`; its length (to its end event, or the
// stream's end) and where it starts from that clip's start, seconds.
void LogEvents(const PerformanceConfig& config, const Session& s,
               const std::vector<ReceivedEvent>& events) {
  if (config.event_log.empty() || s.spans.empty()) return;
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  FILE* f = std::fopen(config.event_log.c_str(), "a");
  if (f == nullptr) return;
  for (size_t i = 0; i < events.size(); ++i) {
    const ReceivedEvent& e = events[i];
    if (!e.started) continue;
    const int64_t at = static_cast<int64_t>(e.first_seq) - 1;
    int c = 0;
    const char* what = EventCategory(s.spans, e, config.hz, &c);
    double length = NAN;
    for (size_t j = i + 1; j < events.size(); ++j) {
      if (!events[j].started && events[j].label == e.label) {
        length = (static_cast<double>(events[j].last_seq) -
                  static_cast<double>(e.first_seq)) /
                 config.hz;
        break;
      }
    }
    std::fprintf(
        f, "%s %s event %s %s clip %s off %.3f len %.3f\n", s.name.c_str(),
        s.source.c_str(), e.label.c_str(), what, s.spans[c].label.c_str(),
        static_cast<double>(at - s.spans[c].begin) / config.hz, length);
  }
  std::fclose(f);
}

// One line per MatchSet of a performance (PerformanceConfig::match_log):
// the session, its seq and window's first seq, spread, route and clip
// outcome, the clip performed at its seq (index and label, "-" past the
// end) and its hits as label:confidence, best first; a header line per
// session lists its clips (index, label, begin and end frames).
void LogMatches(const PerformanceConfig& config, const Session& s,
                const std::vector<ReceivedMatch>& got) {
  if (config.match_log.empty()) return;
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  FILE* f = std::fopen(config.match_log.c_str(), "a");
  if (f == nullptr) return;
  std::fprintf(f, "session %s %s", s.name.c_str(), s.source.c_str());
  for (size_t c = 0; c < s.spans.size(); ++c) {
    std::fprintf(f, " %s:%d:%d", s.spans[c].label.c_str(), s.spans[c].begin,
                 s.spans[c].end);
  }
  std::fprintf(f, "\n");
  for (const ReceivedMatch& r : got) {
    const int64_t at = static_cast<int64_t>(r.seq) - 1;
    int c = -1;
    for (size_t k = 0; k < s.spans.size(); ++k) {
      if (at >= s.spans[k].begin && at < s.spans[k].end)
        c = static_cast<int>(k);
    }
    std::fprintf(f, "m %s %llu %llu %.5f %d %d %d %s", s.name.c_str(),
                 static_cast<unsigned long long>(r.seq),
                 static_cast<unsigned long long>(r.window_first_seq), r.spread,
                 r.route, r.clip, c, c < 0 ? "-" : s.spans[c].label.c_str());
    for (const auto& h : r.hits) {
      std::fprintf(f, " %s:%.4f", h.first.c_str(), h.second);
    }
    std::fprintf(f, "\n");
  }
  std::fclose(f);
}

// One line per suffix the switch test searched (PerformanceConfig::
// switch_log), with the truth: the clip performed now, the clip the
// suffix starts in and how far from that clip's start.
void LogTrials(const PerformanceConfig& config, const Session& s,
               const std::vector<std::pair<uint64_t, SwitchTrial>>& trials) {
  if (config.switch_log.empty() || trials.empty()) return;
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  FILE* f = std::fopen(config.switch_log.c_str(), "a");
  if (f == nullptr) return;
  auto clip_at = [&](int64_t frame) -> int {
    for (size_t c = 0; c < s.spans.size(); ++c) {
      if (frame < s.spans[c].end) return static_cast<int>(c);
    }
    return static_cast<int>(s.spans.size()) - 1;
  };
  for (const auto& [now, t] : trials) {
    const int cn = clip_at(static_cast<int64_t>(now));
    const int cs = clip_at(t.start);
    const int ca = clip_at(t.anchor);
    const double hz = config.hz;
    std::fprintf(
        f,
        "%s %s now %.3f clip %d %s in %.3f anchor_clip %d off %.3f "
        "start_clip %d off %.3f risen %d excl %d passed %d label %s "
        "current %s score %.5f anchored %.5f dist %.5f adist %.5f spread "
        "%.5f aspread %.5f conf %.4f aconf %.4f len %.3f alen %.3f cbegin %.3f "
        "start_t %.3f\n",
        s.name.c_str(), s.source.c_str(), now / hz, cn,
        s.spans[cn].label.c_str(), (now - s.spans[cn].begin) / hz, ca,
        (t.anchor - s.spans[ca].begin) / hz, cs,
        (t.start - s.spans[cs].begin) / hz, t.risen, t.exclusive, t.passed,
        t.label.c_str(), t.current.c_str(), t.score, t.anchored, t.distance,
        t.anchored_distance, t.spread, t.anchored_spread, t.confidence,
        t.anchored_confidence, t.frames / 30.0, t.anchored_frames / 30.0,
        s.spans[cn].begin / hz, t.start / hz);
  }
  std::fclose(f);
}

// The run replayed in this process (PerformanceConfig::inprocess): each
// session on its own, config.threads at a time.
RunFigures ReplayOnce(const PerformanceConfig& config, std::vector<Fold>* folds,
                      const std::vector<std::string>& extra, Status* status) {
  RunFigures fig;
  ReplayOptions r;
  if (std::string e = ParseReplayFlags(extra, &r); !e.empty()) {
    *status = Status::InvalidArgument(e);
    return fig;
  }
  std::vector<std::unique_ptr<Database>> dbs;
  for (const Fold& f : *folds) {
    StatusOr<std::unique_ptr<Database>> db = LoadIndex(f.index_path);
    if (!db.ok()) {
      *status = db.status();
      return fig;
    }
    dbs.push_back(std::move(*db));
  }
  std::vector<Session> sessions;
  std::vector<Lane> lanes;
  BuildSessions(config, folds, &sessions, &lanes);
  const size_t n = sessions.size();
  std::vector<std::vector<ReceivedMatch>> got(n);
  std::vector<std::vector<ReceivedEvent>> got_events(n);
  std::vector<uint64_t> searches(n, 0);
  std::vector<std::vector<double>> times(n);
  std::vector<std::vector<std::pair<int64_t, int64_t>>> bounds(n);
  std::vector<std::vector<std::pair<uint64_t, SwitchTrial>>> trials(n);
  std::vector<std::vector<MatchDiag>> diags(n);
  std::vector<ClipWins> wins(n);
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i; (i = next.fetch_add(1)) < n;) {
      const Session& s = sessions[i];
      ReplaySession(
          r, *dbs[s.fold], *s.motion, config.hz, i, &got[i], &got_events[i],
          &searches[i], &times[i],
          config.clip_log.empty() ? nullptr : &bounds[i],
          config.switch_log.empty() || s.single ? nullptr : &trials[i],
          config.clip_log.empty() ? nullptr : &diags[i], &wins[i]);
      if (s.single) {
        LogSingleClip(config, s, got[i], diags[i], *dbs[s.fold],
                      r.service.search);
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < std::max(1, config.threads); ++t) pool.emplace_back(work);
  for (std::thread& t : pool) t.join();
  std::vector<double> all_times;
  for (size_t i = 0; i < n; ++i) {
    const Session& s = sessions[i];
    PerformanceScore sc =
        ScorePerformance(s.spans, got[i], got_events[i], config.hz, !s.single);
    fig.events += got_events[i].size();
    if (!s.single) LogClipEnds(config, s, got[i], bounds[i], &diags[i]);
    if (!s.single) LogTrials(config, s, trials[i]);
    if (!s.single) LogEvents(config, s, got_events[i]);
    if (!s.single) LogMatches(config, s, got[i]);
    fig.match_requests += got[i].size();
    fig.searches += searches[i];
    fig.clip_wins.Merge(wins[i]);
    all_times.insert(all_times.end(), times[i].begin(), times[i].end());
    auto& table = s.single ? fig.single : fig.perf;
    table[s.source].Merge(sc);
    table["all"].Merge(sc);
  }
  if (!all_times.empty()) {
    double sum = 0;
    for (double t : all_times) sum += t;
    fig.search_mean.push_back(sum / all_times.size());
    fig.search_p50.push_back(Percentile(all_times, 50));
    fig.search_p99.push_back(Percentile(all_times, 99));
  }
  return fig;
}

std::string Seconds(double s) {
  if (!std::isfinite(s)) return "never";
  char b[32];
  std::snprintf(b, sizeof b, "%.2f s", s);
  return b;
}

void PrintRows(const std::string& run, const std::string& play,
               const std::map<std::string, PerformanceScore>& table,
               bool events) {
  for (const std::string source : {kHdm05, kBandai2, "all"}) {
    auto it = table.find(source);
    if (it == table.end()) continue;
    const PerformanceScore& s = it->second;
    std::printf("| %s | %s | %s | %d | %.3f | %.3f (%d) | %s | %s | %.2f s |",
                run.c_str(), play.c_str(), source.c_str(), s.clips,
                s.end_of_clip(), s.second_half_accuracy(), s.second_half,
                Seconds(s.onset_percentile(50)).c_str(),
                Seconds(s.onset_percentile(90)).c_str(),
                s.matchsets ? s.window_seconds_sum / s.matchsets : 0.0);
    if (events) {
      std::printf(" %.3f (%d) | %.3f |", s.precision(), s.events, s.recall());
    } else {
      std::printf(" - | - |");
    }
    std::printf("\n");
  }
}

}  // namespace

void PerformanceScore::Merge(const PerformanceScore& o) {
  clips += o.clips;
  end_right += o.end_right;
  second_half += o.second_half;
  second_half_right += o.second_half_right;
  onsets.insert(onsets.end(), o.onsets.begin(), o.onsets.end());
  events += o.events;
  events_right += o.events_right;
  clips_found += o.clips_found;
  event_delays.insert(event_delays.end(), o.event_delays.begin(),
                      o.event_delays.end());
  matchsets += o.matchsets;
  window_seconds_sum += o.window_seconds_sum;
}

double PerformanceScore::end_of_clip() const {
  return clips ? static_cast<double>(end_right) / clips : NAN;
}
double PerformanceScore::second_half_accuracy() const {
  return second_half ? static_cast<double>(second_half_right) / second_half
                     : NAN;
}
double PerformanceScore::onset_percentile(double p) const {
  return onsets.empty() ? NAN : Percentile(onsets, p);
}
double PerformanceScore::precision() const {
  return events ? static_cast<double>(events_right) / events : NAN;
}
double PerformanceScore::recall() const {
  return clips ? static_cast<double>(clips_found) / clips : NAN;
}

Status BuildPerformance(const std::vector<Motion>& clips,
                        const std::vector<std::string>& names,
                        const std::vector<std::string>& labels, double hz,
                        double blend_seconds, PerformanceStream* out) {
  *out = PerformanceStream();
  if (clips.empty()) return Status::InvalidArgument("no clips");
  const int blend =
      std::max(0, static_cast<int>(std::lround(blend_seconds * hz)));
  Motion& m = out->motion;
  for (size_t c = 0; c < clips.size(); ++c) {
    Motion clip = ResampleMotion(clips[c], hz);
    if (clip.num_frames < 2 * blend + 2) {
      return Status::InvalidArgument(names[c] + " is shorter than two blends");
    }
    if (c == 0) {
      m = std::move(clip);
      out->spans.push_back(ClipSpan{names[c], labels[c], 0, m.num_frames});
      continue;
    }
    if (clip.skeleton.names != m.skeleton.names ||
        clip.skeleton.parents != m.skeleton.parents) {
      return Status::InvalidArgument(names[c] + " has another rig than " +
                                     names[0]);
    }
    const int nj = m.num_joints();
    const int join = m.num_frames - blend;  // first frame of the overlap
    // Move the clip on the floor (x, z; Y up) so its root starts where the
    // performance's root is at the join.
    const float* at = m.frame(join);
    const float dx = at[0] - clip.positions[0];
    const float dz = at[2] - clip.positions[2];
    for (int f = 0; f < clip.num_frames; ++f) {
      float* p = clip.positions.data() + static_cast<size_t>(f) * nj * 3;
      for (int j = 0; j < nj; ++j) {
        p[3 * j] += dx;
        p[3 * j + 2] += dz;
      }
    }
    for (int k = 0; k < blend; ++k) {
      const float w = static_cast<float>(k + 1) / (blend + 1);
      float* p = m.positions.data() + static_cast<size_t>(join + k) * nj * 3;
      const float* q = clip.frame(k);
      for (int i = 0; i < nj * 3; ++i) p[i] += w * (q[i] - p[i]);
    }
    const size_t from = static_cast<size_t>(blend) * nj * 3;
    m.positions.insert(m.positions.end(), clip.positions.begin() + from,
                       clip.positions.end());
    const int boundary = join + blend / 2;
    out->spans.back().end = boundary;
    m.num_frames += clip.num_frames - blend;
    out->spans.push_back(ClipSpan{names[c], labels[c], boundary, m.num_frames});
  }
  return Status::Ok();
}

const char* EventCategory(const std::vector<ClipSpan>& spans,
                          const ReceivedEvent& event, double hz, int* clip) {
  const int n = static_cast<int>(spans.size());
  *clip = 0;
  if (n == 0) return "other";
  const int64_t f = static_cast<int64_t>(event.first_seq) - 1 +
                    static_cast<int64_t>(std::lround(0.5 * hz));
  int c = f < 0 ? 0 : n - 1;  // as ScorePerformance's clip_at
  for (int k = 0; k < n; ++k) {
    if (f >= spans[k].begin && f < spans[k].end) {
      c = k;
      break;
    }
  }
  *clip = c;
  if (event.label == spans[c].label) return "right";
  if (c > 0 && event.label == spans[c - 1].label) return "late";
  if (c + 1 < n && event.label == spans[c + 1].label) return "early";
  return "other";
}

PerformanceScore ScorePerformance(const std::vector<ClipSpan>& spans,
                                  const std::vector<ReceivedMatch>& matches,
                                  const std::vector<ReceivedEvent>& events,
                                  double hz, bool score_events) {
  PerformanceScore s;
  s.clips = static_cast<int>(spans.size());
  auto clip_at = [&](int64_t frame) -> int {
    for (size_t c = 0; c < spans.size(); ++c) {
      if (frame >= spans[c].begin && frame < spans[c].end)
        return static_cast<int>(c);
    }
    return frame < 0 ? 0 : static_cast<int>(spans.size()) - 1;
  };
  const int half_min = static_cast<int>(std::lround(0.5 * hz));
  std::vector<int> last(spans.size(), -1);  // index into matches
  std::vector<double> onset(spans.size(), HUGE_VAL);
  for (size_t i = 0; i < matches.size(); ++i) {
    const ReceivedMatch& r = matches[i];
    const int64_t f = static_cast<int64_t>(r.seq) - 1;
    if (f < 0 || spans.empty() || f >= spans.back().end) continue;
    const int c = clip_at(f);
    const ClipSpan& sp = spans[c];
    const bool right = !r.label.empty() && r.label == sp.label;
    ++s.matchsets;
    s.window_seconds_sum += r.window_frames / hz;
    if (last[c] < 0 || matches[last[c]].seq <= r.seq)
      last[c] = static_cast<int>(i);
    if (right) onset[c] = std::min(onset[c], (f - sp.begin) / hz);
    const int half = std::max((sp.end - sp.begin) / 2, half_min);
    if (f >= sp.begin + half) {
      ++s.second_half;
      if (right) ++s.second_half_right;
    }
  }
  for (size_t c = 0; c < spans.size(); ++c) {
    if (last[c] >= 0 && matches[last[c]].label == spans[c].label) ++s.end_right;
    s.onsets.push_back(onset[c]);
  }
  if (!score_events) return s;
  const int lead = static_cast<int>(std::lround(0.5 * hz));
  std::vector<bool> found(spans.size(), false);
  std::vector<double> delay(spans.size(), 0);
  for (const ReceivedEvent& e : events) {
    if (!e.started) continue;
    ++s.events;
    const int64_t f = static_cast<int64_t>(e.first_seq) - 1;
    if (spans[clip_at(f + lead)].label == e.label) ++s.events_right;
    for (size_t c = 0; c < spans.size(); ++c) {
      if (f >= spans[c].begin - lead && f < spans[c].end &&
          e.label == spans[c].label) {
        if (!found[c]) {
          delay[c] =
              (static_cast<double>(e.last_seq) - 1 - spans[c].begin) / hz;
        }
        found[c] = true;
      }
    }
  }
  for (size_t c = 0; c < spans.size(); ++c) {
    if (!found[c]) continue;
    ++s.clips_found;
    s.event_delays.push_back(delay[c]);
  }
  return s;
}

namespace {

// The replay's tables, one row per run (and source): the MatchSets' and
// events' accuracy, how late the events come, the search cost and, in
// process, the clip answer's wins.
void PrintTables(
    const PerformanceConfig& config,
    const std::vector<std::pair<std::string, RunFigures>>& results) {
  std::printf(
      "\n| serve | play | source | clips | end-of-clip | second-half (sets) | "
      "onset median | onset p90 | mean window | event precision (events) | "
      "event recall |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& [name, fig] : results) {
    PrintRows(name, "performance", fig.perf, true);
    if (config.single) PrintRows(name, "single clips", fig.single, false);
  }
  // How late the events come: a found clip's start to the MatchSet that
  // sent the first Started event that found it (docs/design.md
  // "Recognition events").
  std::printf(
      "\n| serve | source | clips found | event delay median | event delay "
      "p90 |\n|---|---|---|---|---|\n");
  for (const auto& [name, fig] : results) {
    for (const auto& [source, score] : fig.perf) {
      if (score.event_delays.empty()) continue;
      std::printf("| %s | %s | %zu | %s | %s |\n", name.c_str(), source.c_str(),
                  score.event_delays.size(),
                  Seconds(Percentile(score.event_delays, 50)).c_str(),
                  Seconds(Percentile(score.event_delays, 90)).c_str());
    }
  }
  std::printf(
      "\n| serve | MatchSets | searches per MatchSet | search us per "
      "MatchSet p50 / p99 (median over serves) | search us mean | latency "
      "p99 us (max) |\n"
      "|---|---|---|---|---|---|\n");
  for (const auto& [name, fig] : results) {
    double lat = 0;
    for (double v : fig.latency_p99) lat = std::max(lat, v);
    std::printf("| %s | %llu | %.2f | %.0f / %.0f | %.0f | %.0f |\n",
                name.c_str(),
                static_cast<unsigned long long>(fig.match_requests),
                fig.match_requests
                    ? static_cast<double>(fig.searches) / fig.match_requests
                    : 0.0,
                Median(fig.search_p50), Median(fig.search_p99),
                Median(fig.search_mean), lat);
  }
  if (config.inprocess) {
    std::printf(
        "\n| serve | clip answers won | top confidence mean: choice / "
        "published | published / choice score | kept at min confidence: "
        "choice / published | crossed | rescore missing / dropped |\n"
        "|---|---|---|---|---|---|---|\n");
    for (const auto& [name, fig] : results) {
      const ClipWins& w = fig.clip_wins;
      const double n = w.won > 0 ? static_cast<double>(w.won) : 1.0;
      std::printf(
          "| %s | %llu | %.3f / %.3f | %.3f | %llu / %llu | %llu | "
          "%llu / %llu |\n",
          name.c_str(), static_cast<unsigned long long>(w.won),
          w.choice_sum / n, w.published_sum / n, w.ratio_sum / n,
          static_cast<unsigned long long>(w.choice_kept),
          static_cast<unsigned long long>(w.published_kept),
          static_cast<unsigned long long>(w.crossed),
          static_cast<unsigned long long>(w.missing),
          static_cast<unsigned long long>(w.dropped));
    }
  }
}

}  // namespace

Status RunPerformance(const PerformanceConfig& config) {
  std::vector<Item> items;
  if (Status s = CollectItems(config, &items); !s.ok()) return s;
  std::vector<Fold> folds = MakeFolds(config, items);
  if (Status s = BuildIndexes(config, items, folds); !s.ok()) return s;
  for (Fold& f : folds) {
    std::vector<Motion> clips;
    std::vector<std::string> names, labels;
    for (int i : f.queries) {
      StatusOr<LoadedBody> b = LoadBody(items[i].input.path, 120);
      if (!b.ok()) return b.status();
      clips.push_back(std::move(b->motion));
      names.push_back(items[i].input.name);
      labels.push_back(items[i].input.label);
    }
    if (Status s = BuildPerformance(clips, names, labels, config.hz,
                                    config.blend_seconds, &f.performance);
        !s.ok()) {
      return s;
    }
    for (const Motion& c : clips)
      f.singles.push_back(ResampleMotion(c, config.hz));
    f.single_labels = labels;
  }
  int total_clips = 0;
  double seconds = 0;
  for (const Fold& f : folds) {
    total_clips += static_cast<int>(f.queries.size());
    seconds = std::max(seconds, f.performance.motion.num_frames / config.hz);
  }
  std::printf(
      "performance protocol: %zu performances (%s), %d clips, seed %llu, "
      "%.2f s blends, %.0f Hz lock step, longest %.1f s\n",
      folds.size(), config.sources.c_str(), total_clips,
      static_cast<unsigned long long>(config.seed), config.blend_seconds,
      config.hz, seconds);
  std::vector<std::pair<std::string, RunFigures>> results;
  for (size_t r = 0; r < config.runs.size(); ++r) {
    Status st;
    std::fprintf(stderr, "run %s ...\n", config.run_names[r].c_str());
    RunFigures fig = config.inprocess
                         ? ReplayOnce(config, &folds, config.runs[r], &st)
                         : RunOnce(config, &folds, config.runs[r], &st);
    if (!st.ok()) return st;
    results.emplace_back(config.run_names[r], std::move(fig));
  }
  PrintTables(config, results);
  return Status::Ok();
}

void PerformanceFlags::Register(Flags* flags) {
  flags->AddInt("perform-seed", &seed_, "performance: shuffle seed");
  flags->AddInt("perform-clips", &clips_,
                "performance: clips per performance (0 = all)");
  flags->AddInt("perform-performers", &performers_,
                "performance: performers per source (0 = all)");
  flags->AddString("perform-sources", &sources_,
                   "performance: hdm05, bandai2 or both (comma-separated)");
  flags->AddDouble("perform-blend", &blend_, "performance: blend, seconds");
  flags->AddDouble("perform-hz", &hz_, "performance: stream rate, Hz");
  flags->AddBool("perform-no-single", &no_single_,
                 "performance: skip the single-clip plays");
  flags->AddString("perform-runs", &runs_,
                   "performance: NAME=SERVE FLAGS;... one run each");
  flags->AddString("perform-clip-log", &clip_log_,
                   "performance, --perform-inprocess: append each performed "
                   "clip's last MatchSet (label, window) to this file");
  flags->AddString("perform-switch-log", &switch_log_,
                   "performance, --perform-inprocess: append every suffix "
                   "the switch test searched (scores, truth) to this file");
  flags->AddString("perform-event-log", &event_log_,
                   "performance, in-process: append one line per event "
                   "started, with the truth and its category, to FILE");
  flags->AddString("perform-match-log", &match_log_,
                   "performance, in-process: append one line per MatchSet "
                   "of the performances (hits, spread, window, truth) to "
                   "FILE");
  flags->AddBool("perform-inprocess", &inprocess_,
                 "performance: replay each session in this process on the "
                 "stream's frame clock instead of streaming through serve "
                 "(deterministic, faster than real time)");
  flags->AddString("perform-index-dir", &index_dir_,
                   "performance: fold indexes are kept (and reused) here");
}

std::string PerformanceFlags::ToConfig(PerformanceConfig* c) const {
  if (clips_ < 0 || performers_ < 0) return "--perform-clips/-performers >= 0";
  if (!(hz_ >= 10 && hz_ <= 1000)) return "--perform-hz must be in [10, 1000]";
  if (!(blend_ >= 0 && blend_ <= 2)) return "--perform-blend must be in [0, 2]";
  c->seed = static_cast<uint64_t>(seed_);
  c->clips = clips_;
  c->performers = performers_;
  c->sources = sources_;
  c->blend_seconds = blend_;
  c->hz = hz_;
  c->single = !no_single_;
  c->inprocess = inprocess_;
  c->clip_log = clip_log_;
  c->switch_log = switch_log_;
  c->event_log = event_log_;
  c->match_log = match_log_;
  c->index_dir = index_dir_;
  c->runs.clear();
  c->run_names.clear();
  std::stringstream all(runs_);
  std::string run;
  while (std::getline(all, run, ';')) {
    const size_t eq = run.find('=');
    if (eq == std::string::npos || eq == 0) {
      return "--perform-runs: each run is NAME=FLAGS";
    }
    c->run_names.push_back(run.substr(0, eq));
    std::vector<std::string> args;
    std::stringstream words(run.substr(eq + 1));
    for (std::string w; words >> w;) args.push_back(w);
    c->runs.push_back(std::move(args));
  }
  if (c->runs.empty()) return "--perform-runs names no run";
  c->serve_exe = "/proc/self/exe";
  return "";
}

}  // namespace kinematch::tools
