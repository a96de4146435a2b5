// kinematch query: rank the database motions of an index against a query file.
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <future>
#include <thread>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "adapters/index_file.h"
#include "core/confidence.h"
#include "core/features.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/search_flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {

// The hits, best first: one JSON object per line (--json) or a table row.
// JSON has no NaN or infinity: such a distance (damaged features that still
// pass the CRC) is written as null, with a warning.
// In a batch (`batch` not null) every JSON line also names its query
// ("query": the path, "query_index": its place, from 0), and the text rows
// follow a "# query I/N: PATH" line.
struct BatchQuery {
  int index = 0, count = 1;
  std::string path;
};
void PrintHits(const Database& db, const std::vector<Hit>& hits, bool json,
               const BatchQuery* batch = nullptr) {
  if (batch != nullptr && !json) {
    std::printf("# query %d/%d: %s (%zu matches)\n", batch->index + 1,
                batch->count, batch->path.c_str(), hits.size());
  }
  int non_finite = 0;
  for (size_t r = 0; r < hits.size(); ++r) {
    const Hit& h = hits[r];
    const MotionInfo& info = db.info(h.motion);
    if (json) {
      non_finite += !std::isfinite(h.distance) + !std::isfinite(h.score);
      Json line = {{"rank", r + 1},
                   {"motion", info.name},
                   {"start", h.start_frame},
                   {"end", h.end_frame},
                   {"distance", JsonNumber(h.distance)},
                   {"label", info.label},
                   // null for an index without a calibration
                   {"confidence", h.confidence >= 0 ? JsonFixed(h.confidence, 4)
                                                    : Json(nullptr)},
                   // what the hits are ranked by (the distance less the hub
                   // correction, core/hubness.h)
                   {"score", JsonNumber(h.score)}};
      if (batch != nullptr) {
        line["query"] = batch->path;
        line["query_index"] = batch->index;
      }
      std::printf("%s\n", JsonDump(line).c_str());
    } else {
      char confidence[16] = "    -";  // no calibration
      if (h.confidence >= 0) {
        std::snprintf(confidence, sizeof(confidence), "%5.3f", h.confidence);
      }
      std::printf("%3zu  %10.5f  %s  %-28s %6d-%-6d %s\n", r + 1, h.distance,
                  confidence, info.label.c_str(), h.start_frame, h.end_frame,
                  info.name.c_str());
    }
  }
  if (non_finite > 0) {
    std::fprintf(stderr,
                 "warning: %d match(es) have a distance that is not a finite "
                 "number (damaged index features?); written as null\n",
                 non_finite);
  }
}

// Every `query` flag's value.
struct QueryFlags {
  std::string index, range, root = DefaultDataRoot();
  SearchFlags search;
  bool json = false, quiet = false, verify = false;
  double amc_fps = kDefaultAmcFps;
  // SearchOptions::match_threads: the hardware threads, at most 4.
  int threads =
      static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 4u));
  JointMapFlag joint_map;
  // Set by Check: --range A:B, or -1, -1.
  int range_a = -1, range_b = -1;

  void Register(Flags* flags) {
    flags->AddString("index", &index, "index file from `kinematch build`");
    flags->AddBool("verify", &verify,
                   "check the CRC-32C of every byte of the index, the bulk "
                   "value columns too (docs/design.md, Start fast)");
    flags->AddBool("json", &json, "one JSON object per match");
    flags->AddBool("quiet", &quiet,
                   "no summary on stderr (errors are still printed)");
    flags->AddString("range", &range,
                     "query frames A:B (source frames, B exclusive), of every "
                     "query");
    flags->AddString("root", &root,
                     "data root that the paths of a CSV of queries are "
                     "relative to");
    search.Register(flags);
    flags->AddInt("threads", &threads,
                  "threads that match each query's candidates, 1 to 64 "
                  "(the same hits whatever the count)");
    flags->AddDouble("amc-fps", &amc_fps, "frame rate of an AMC query");
    joint_map.Register(flags);
  }
  // The flags' own checks, in order, into *so; a usage error's exit code,
  // or -1 when fine.
  int Check(const Flags& flags, SearchOptions* so) {
    if (index.empty()) return flags.UsageError("--index is required");
    if (const int rc = CheckAmcFpsFlag(flags, amc_fps); rc >= 0) return rc;
    if (flags.positional().empty()) {
      return flags.UsageError("a QUERY file expected (or several, or a CSV)");
    }
    if (std::string e = search.ToOptions(so); !e.empty()) {
      return flags.UsageError(e);
    }
    if (threads < 1 || threads > 64) {
      return flags.UsageError("--threads must be in [1, 64]");
    }
    so->match_threads = threads;
    if (!range.empty()) {
      if (std::sscanf(range.c_str(), "%d:%d", &range_a, &range_b) != 2 ||
          range_a < 0 || range_b <= range_a) {
        return flags.UsageError("--range must be A:B with 0 <= A < B");
      }
    }
    return -1;
  }
};

// What the search options ask of the index: a calibration for
// --min-confidence, one joint weight per feature joint. A usage error's
// exit code, or -1.
int CheckIndexFits(const Database& db, const SearchOptions& so,
                   const std::string& index, const Flags& flags) {
  if (so.min_confidence > 0 && db.calibration() == nullptr) {
    return flags.UsageError(
        "--min-confidence: " + index +
        " has no confidence calibration (built before kinematch had one); "
        "rebuild it with `kinematch build`");
  }
  const NormalizeOptions& n = db.options().normalize;
  if (!so.match.joint_weights.empty() &&
      static_cast<int>(so.match.joint_weights.size()) != n.num_joints()) {
    return flags.UsageError(
        "--joint-weights has " + std::to_string(so.match.joint_weights.size()) +
        " values; the index's feature set " + EnumName(n.feature_set) +
        " has " + std::to_string(n.num_joints()) + " joints");
  }
  return -1;
}

// The threads of `lanes` as a ShareFn (core/share.h); empty without lanes.
ShareFn LanesShare(MatchLanes* lanes) {
  if (lanes == nullptr) return {};
  return [lanes](int count, const std::function<void(int)>& item) {
    lanes->Share(count, item);
  };
}

// The query file on the canonical body, cropped to --range (only its first
// B frames are parsed), its frames parsed through `share`. kExitBadInput
// after printing the error, or -1.
int LoadQuery(const std::string& path, const QueryFlags& f,
              const ShareFn& share, BodyMotion* out) {
  StatusOr<LoadedBody> q =
      LoadBody(path, f.amc_fps, f.range_a >= 0 ? f.range_b : 0,
               f.joint_map.get(), share);
  if (!q.ok()) {
    std::fprintf(stderr, "error: %s\n", q.status().ToString().c_str());
    return kExitBadInput;
  }
  *out = std::move(q->body);
  if (f.range_a >= 0) {
    if (f.range_b > out->num_frames) {
      std::fprintf(stderr, "error: --range %s is past the query's %d frames\n",
                   f.range.c_str(), out->num_frames);
      return kExitBadInput;
    }
    // Only the first B frames were read: --range 0:B is the body as it is.
    if (f.range_a > 0 || out->num_frames > f.range_b) {
      *out = CropBody(*out, f.range_a, f.range_b);
    }
  }
  return -1;
}

// "no match" / "nothing close" on stderr, when that is what came back.
// `prefix` ("" or "PATH: ") starts the line.
void PrintWhenNothingClose(const AnalyzedMotion& query,
                           const std::vector<Hit>& hits,
                           const SearchOptions& so, const char* prefix) {
  if (hits.empty()) {
    if (so.min_confidence > 0) {
      std::fprintf(stderr, "%snothing close: no match with confidence >= %g\n",
                   prefix, so.min_confidence);
    } else {
      std::fprintf(stderr,
                   "%sno match (the query has %d intervals, %zu segments)\n",
                   prefix, query.num_intervals(), query.segments.size());
    }
  } else if (hits[0].confidence >= 0 &&
             hits[0].confidence < kDefaultMinConfidence) {
    std::fprintf(stderr,
                 "%snothing close: the best match's confidence %.3f is below "
                 "%g\n",
                 prefix, hits[0].confidence, kDefaultMinConfidence);
  }
}

// ".bvh" or ".amc", in any case.
bool IsMotionFile(const std::string& path) {
  if (path.size() < 4) return false;
  std::string ext = path.substr(path.size() - 4);
  for (char& c : ext) c = static_cast<char>(std::tolower(c));
  return ext == ".bvh" || ext == ".amc";
}

// The query paths: the positional arguments, a CSV (or folder) among them
// expanded in place (tools/cli/common.h CollectInputs). Sets *batch when
// the answer is to say which query each hit is of: more than one query,
// or any CSV or folder. kExitBadInput after printing the error, or -1.
int QueryPaths(const std::vector<std::string>& positional,
               const std::string& root, std::vector<std::string>* paths,
               bool* batch) {
  *batch = positional.size() > 1;
  for (const std::string& arg : positional) {
    if (IsMotionFile(arg)) {
      paths->push_back(arg);  // a file, as given (its error comes on load)
      continue;
    }
    std::vector<InputFile> inputs;
    if (Status st = CollectInputs({arg}, root, &inputs); !st.ok()) {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return kExitBadInput;
    }
    if (inputs.empty()) {
      std::fprintf(stderr, "error: %s names no .bvh or .amc query\n",
                   arg.c_str());
      return kExitBadInput;
    }
    *batch = true;
    for (InputFile& in : inputs) paths->push_back(std::move(in.path));
  }
  return -1;
}

// A one-shot process's heap in transparent huge pages. Where a page fault
// is dear (the paravirtualised VMs this is measured on: 20-30 us a fresh
// 4 KB page, against 0.3-2 us per 4 KB of a 2 MB page; docs/design.md,
// "Start fast"), the few MB a query allocates (the parsed file, its
// features, the motion names, the search's scratch) fault in as a few huge
// pages instead of ~1,000 small ones. glibc's main arena grows by 64 MB at
// once and is never trimmed (address space: untouched, it costs nothing),
// every thread shares it (the index loader's too), blocks up to 32 MB come
// from it rather than from mappings of their own, and from a 2 MB boundary
// on it is advised MADV_HUGEPAGE (THP's common "madvise" mode).
// A no-op where any of that is unavailable (another allocator, THP off,
// a sanitizer build).
// UseHugePageHeap's block (volatile: a store never read, to a variable of
// internal linkage, lets the compiler drop the malloc itself).
void* volatile g_below_boundary = nullptr;
void UseHugePageHeap() {
#if defined(__GLIBC__) && defined(MADV_HUGEPAGE) && \
    !defined(__SANITIZE_ADDRESS__)
  constexpr size_t kReserve = size_t{64} << 20, kHuge = size_t{2} << 20;
  // More than the arena's free top can hold (glibc trims a free top over
  // M_TRIM_THRESHOLD, 128 KiB, before this sets it), so that the block
  // below grows the arena.
  constexpr size_t kMinBelow = size_t{1} << 20;
  mallopt(M_ARENA_MAX, 1);
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, static_cast<int>(kReserve));
  const uintptr_t begin = reinterpret_cast<uintptr_t>(sbrk(0));
  const uintptr_t huge = (begin + kMinBelow + kHuge - 1) & ~(kHuge - 1);
  // One block grows the arena by the reserve and fills it up to the
  // boundary; it is never touched past its header (kept reachable: this is
  // not a leak), so what the query allocates lands in the huge pages.
  // malloc writes only that header and the next chunk's, just below the
  // boundary: a page touched above it before the advice would make its
  // 2 MB small pages for good.
  g_below_boundary = std::malloc(huge - begin - 4096);
  const uintptr_t end = reinterpret_cast<uintptr_t>(sbrk(0));
  if (end <= huge + kHuge) return;  // no growth, or not by sbrk
  madvise(reinterpret_cast<void*>(huge), end - huge, MADV_HUGEPAGE);
#endif
}

// The index, loaded on a thread of its own while the caller parses the
// first query file. Where the caller's scratch has match lanes, the thread
// then serves them (core/match_lanes.h) until this is destroyed: a thread
// already running on the other core, where a new one may start
// milliseconds late (docs/design.md, "Matching on both cores").
class IndexLoader {
 public:
  IndexLoader(const std::string& path, const IndexLoadOptions& options,
              SearchScratch* scratch)
      : scratch_(scratch) {
    thread_ = StartOffCpu([this, path, options] {  // core/match_lanes.h
      db_ = LoadIndex(path, options);
      loaded_.set_value();
      if (scratch_->match_lanes != nullptr) scratch_->match_lanes->Serve();
    });
  }
  IndexLoader(const IndexLoader&) = delete;
  IndexLoader& operator=(const IndexLoader&) = delete;
  ~IndexLoader() {
    if (scratch_->match_lanes != nullptr) scratch_->match_lanes->Stop();
    thread_.join();
  }
  // The loaded index (or why not), once loaded.
  StatusOr<std::unique_ptr<Database>>& Wait() {
    loaded_future_.wait();
    return db_;
  }

 private:
  SearchScratch* scratch_;
  StatusOr<std::unique_ptr<Database>> db_ = Status::IoError("not loaded");
  std::promise<void> loaded_;
  std::future<void> loaded_future_ = loaded_.get_future();
  std::thread thread_;
};

}  // namespace

int RunQuery(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch query --index INDEX [options] QUERY... [--range A:B]",
      "Ranks the database motions most similar to QUERY (a .bvh/.amc file), "
      "best first.\nWith --json, one object per line: "
      "{\"rank\":1,\"motion\":\"...\",\"start\":S,\"end\":E,\"distance\":D,"
      "\n\"label\":\"...\",\"confidence\":C,\"score\":R} (C in [0, 1], higher "
      "= "
      "closer; null for an index built\nwithout a calibration; hits rank by R, "
      "the distance less the hub correction).\nA batch (several QUERY files, "
      "or a CSV with a path column, relative to --root) is searched in one "
      "process:\neach JSON line also has \"query\":\"PATH\",\"query_index\":I "
      "(from 0), each text block starts\n\"# query I/N: PATH\". A query that "
      "does not load is an error line; the others are still\nsearched, and "
      "the exit code is then 1.");
  UseHugePageHeap();
  QueryFlags f;
  f.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (int rc = f.joint_map.Load(); rc >= 0) return rc;
  SearchOptions so;
  if (int rc = f.Check(flags, &so); rc >= 0) return rc;
  std::vector<std::string> paths;
  bool batch = false;
  if (int rc = QueryPaths(flags.positional(), f.root, &paths, &batch);
      rc >= 0) {
    return rc;
  }
  // The index loads (map, checks, the tree) on one thread while this one
  // parses the first query file: neither needs the other, and in a one-shot
  // process they are most of what is not search (docs/design.md, Start
  // fast).
  IndexLoadOptions load;
  load.verify_checksums = f.verify;
  // No sketch bound (IndexLoadOptions::sketch_bound): building it is most
  // of a one-shot query's load, and an offline search without a read
  // budget is no faster with it, with the same candidates either way
  // (docs/design.md, "A query process without the sketch bound").
  load.sketch_bound = so.sketch_read_max > 0;
  // With --threads > 1 the loader then stays, lent to the search as a
  // matching helper (IndexLoader).
  SearchScratch scratch;
  if (so.match_threads > 1) {
    scratch.match_lanes = std::make_unique<MatchLanes>();
  }
  IndexLoader loader(f.index, load, &scratch);
  BodyMotion first;
  // Its frames in chunks on both threads: the loader takes the chunks
  // left once it has loaded (MatchLanes::Share).
  const ShareFn share = LanesShare(scratch.match_lanes.get());
  const int first_rc = LoadQuery(paths[0], f, share, &first);
  StatusOr<std::unique_ptr<Database>>& db = loader.Wait();
  if (!db.ok()) {
    std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
    return kExitBadInput;
  }
  if (int rc = CheckIndexFits(**db, so, f.index, flags); rc >= 0) return rc;
  int exit_code = kExitOk;
  for (size_t q = 0; q < paths.size(); ++q) {
    BodyMotion body;
    const int rc = q == 0 ? first_rc : LoadQuery(paths[q], f, share, &body);
    if (rc >= 0) {
      exit_code = rc;  // the error is printed; the other queries go on
      continue;
    }
    if (q == 0) body = std::move(first);
    const double t0 = NowSeconds();
    // Its arcs fitted on both threads (SegmentKineticIntervals).
    const AnalyzedMotion query =
        AnalyzeMotion(body, (*db)->options(), nullptr, share);
    SearchStats stats;
    const std::vector<Hit> hits =
        (*db)->Search(ViewOf(query), so, &scratch, &stats);
    const double seconds = NowSeconds() - t0;
    const std::string prefix = batch ? paths[q] + ": " : "";
    if (!f.quiet) PrintWhenNothingClose(query, hits, so, prefix.c_str());
    const BatchQuery which{static_cast<int>(q), static_cast<int>(paths.size()),
                           paths[q]};
    PrintHits(**db, hits, f.json, batch ? &which : nullptr);
    if (f.quiet) continue;
    std::fprintf(stderr,
                 "%s%s: %d candidate motions, %lld distance cells, %.2f ms "
                 "(analysis + search)\n",
                 prefix.c_str(), EnumName(so.method), stats.candidate_motions,
                 static_cast<long long>(stats.cells), seconds * 1e3);
  }
  // The index is left to the process's exit: unmapping it here, with the
  // loader's thread still alive on the other CPU, cost 0.3-1 ms of TLB
  // shootdown and frees that the exit does at once, after the threads are
  // gone (docs/design.md, "Start fast"). Not a leak a tool reports: the
  // pointer stays reachable from a static.
  static auto* const kept = new std::vector<Database*>;
  kept->push_back(db->release());
  return exit_code;
}

}  // namespace kinematch::tools
