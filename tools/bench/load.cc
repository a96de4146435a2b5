// tools/bench/load.cc: `kinematch bench load`, index load in process and whole
// `kinematch query` processes.
// --json OUT.jsonl appends one flat JSON object per result row.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "adapters/crc32c.h"
#include "adapters/index_file.h"
#include "adapters/mapped_file.h"
#include "adapters/wire/wire_codec.h"
#include "stream/curve.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/proxy.h"
#include "stream/service.h"
#include "tools/bench/bench.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/search_flags.h"

namespace kinematch::tools {

namespace {

// Wall milliseconds of one child process `argv`, output discarded; < 0 if it
// could not run or failed. *minor_faults (if not null) gets its page faults
// (wait4's rusage).
double SpawnMillis(const std::vector<std::string>& argv,
                   long* minor_faults = nullptr) {
  std::vector<char*> cargv;
  for (const std::string& a : argv)
    cargv.push_back(const_cast<char*>(a.c_str()));
  cargv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  const double t0 = NowSeconds();
  pid_t pid;
  const int rc =
      posix_spawn(&pid, cargv[0], &fa, nullptr, cargv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return -1;
  int status = 0;
  struct rusage usage = {};
  if (wait4(pid, &status, 0, &usage) != pid) return -1;
  const double ms = (NowSeconds() - t0) * 1e3;
  if (minor_faults != nullptr) *minor_faults = usage.ru_minflt;
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? ms : -1;
}

// The first HDM05 (.amc) file of the dev split under root; "" if none.
StatusOr<std::string> DefaultLoadQuery(const std::string& root) {
  std::vector<InputFile> inputs;
  if (Status st = CollectInputs({root + "/splits/dev.csv"}, root, &inputs);
      !st.ok()) {
    return st;
  }
  for (const InputFile& f : inputs) {
    if (f.path.find(".amc") != std::string::npos) return f.path;
  }
  return std::string();
}

// In-process load times of one index file, ms per run.
struct LoadTimes {
  std::vector<double> map_ms, crc_ms, load_ms, verify_ms, copy_ms;
  size_t bytes = 0;
  int64_t frames = 0;
};

// In process, `repeat` times: map (with the page faults), one checksum pass
// over every byte, LoadIndex as `query` runs it (the bulk columns not read)
// and with every checksum (`query --verify`), and serve's private copy.
// False (after an error line) when the index does not load.
bool TimeLoads(const std::string& path, int repeat, LoadTimes* t) {
  auto timed_load = [&](auto load, std::vector<double>* ms) {
    const double t0 = NowSeconds();
    StatusOr<std::unique_ptr<Database>> db = load();
    if (!db.ok()) {
      std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
      return false;
    }
    ms->push_back((NowSeconds() - t0) * 1e3);
    t->frames = (*db)->total_frames();
    return true;
  };
  for (int r = 0; r < repeat; ++r) {
    double t0 = NowSeconds();
    StatusOr<std::shared_ptr<MappedFile>> f = MappedFile::Open(path);
    if (!f.ok()) {
      std::fprintf(stderr, "error: %s\n", f.status().ToString().c_str());
      return false;
    }
    t->map_ms.push_back((NowSeconds() - t0) * 1e3);
    t->bytes = (*f)->size();
    t0 = NowSeconds();
    volatile uint32_t sink = Crc32c((*f)->data(), (*f)->size());
    (void)sink;
    t->crc_ms.push_back((NowSeconds() - t0) * 1e3);
    f->reset();
    if (!timed_load([&] { return LoadIndex(path); }, &t->load_ms) ||
        !timed_load(
            [&] { return LoadIndex(path, IndexLoadOptions::Verified()); },
            &t->verify_ms) ||
        !timed_load([&] { return LoadIndexCopy(path); }, &t->copy_ms)) {
      return false;
    }
  }
  return true;
}

// One whole process and its measurements.
struct ProcessRow {
  std::vector<std::string> argv;
  std::vector<double> ms;
  std::vector<double> faults;
};

// Runs every row once per round, `repeat` rounds (interleaved, so that
// machine noise hits all alike). False (after an error line) when one fails.
bool TimeProcesses(int repeat, std::vector<ProcessRow>* rows) {
  for (int r = 0; r < repeat; ++r) {
    for (ProcessRow& row : *rows) {
      long faults = 0;
      const double ms = SpawnMillis(row.argv, &faults);
      if (ms < 0) {
        std::fprintf(stderr, "error: a process failed (%s %s)\n",
                     row.argv[0].c_str(), row.argv[1].c_str());
        return false;
      }
      row.ms.push_back(ms);
      row.faults.push_back(static_cast<double>(faults));
    }
  }
  return true;
}

// Every `bench load` flag's value.
struct LoadFlags {
  std::string query, range, baseline, baseline_index, root = DefaultDataRoot();
  int repeat = 21, batch = 0;

  void Register(Flags* flags) {
    flags->AddString(
        "query", &query,
        "query file (default: the first HDM05 file of the dev split)");
    flags->AddString("range", &range,
                     "query frames A:B, passed to `query --range`");
    flags->AddString("root", &root, "data root (for the default query)");
    flags->AddInt("repeat", &repeat, "runs per measurement (median)");
    flags->AddInt("batch", &batch,
                  "also time one `query` process of this many queries (the "
                  "query file repeated; 0: no such row)");
    flags->AddString(
        "baseline", &baseline,
        "another kinematch binary to time the same way, interleaved");
    flags->AddString("baseline-index", &baseline_index,
                     "the index the baseline reads (default: --index)");
  }
  // The checks, and the defaults that depend on other flags; an exit code,
  // or -1 when fine.
  int Check(const Flags& flags, const std::string& index) {
    if (index.empty()) return flags.UsageError("--index is required");
    if (repeat < 1) return flags.UsageError("--repeat must be >= 1");
    if (batch < 0 || batch > 10000) {
      return flags.UsageError("--batch must be in [0, 10000]");
    }
    if (query.empty()) {
      StatusOr<std::string> q = DefaultLoadQuery(root);
      if (!q.ok()) {
        std::fprintf(stderr, "error: %s\n", q.status().ToString().c_str());
        return kExitBadInput;
      }
      query = *q;
      if (query.empty()) {
        return flags.UsageError(
            "no HDM05 query in the dev split; give --query");
      }
    }
    if (baseline_index.empty()) baseline_index = index;
    return -1;
  }
};

void PrintLoadTimes(const std::string& index, const LoadTimes& t, int repeat) {
  std::printf(
      "load: %s (%.1f MB, %lld feature frames), CRC-32C %s, median of %d\n",
      index.c_str(), t.bytes / 1e6, static_cast<long long>(t.frames),
      Crc32cIsHardware() ? "SSE4.2" : "tables", repeat);
  std::printf(
      "  in process: map+populate %.2f ms, checksum pass %.2f ms, LoadIndex "
      "%.2f ms, --verify %.2f ms, LoadIndexCopy (serve) %.2f ms = %.2fx "
      "(%.0f ms/GB)\n",
      Median(t.map_ms), Median(t.crc_ms), Median(t.load_ms),
      Median(t.verify_ms), Median(t.copy_ms),
      Median(t.copy_ms) / Median(t.load_ms),
      Median(t.copy_ms) / (t.bytes / 1e9));
}

// The whole processes timed: `kinematch --help` first (the floor every
// command pays: exec, dynamic linking, static initialisers, exit), then
// query, query --verify, the baseline's query (with --baseline) and a batch
// of --batch queries in one process (its row, or rows.size(), in
// *batch_row).
std::vector<ProcessRow> QueryRows(const LoadFlags& f, const std::string& index,
                                  size_t* batch_row) {
  const std::string self = SelfExe();
  auto query_argv = [&](const std::string& bin, const std::string& idx,
                        bool verify) {
    std::vector<std::string> a = {bin, "query", "--index", idx, f.query};
    if (!f.range.empty()) a.insert(a.end(), {"--range", f.range});
    if (verify) a.push_back("--verify");
    return a;
  };
  std::vector<ProcessRow> rows = {{{self, "--help"}, {}, {}},
                                  {query_argv(self, index, false), {}, {}},
                                  {query_argv(self, index, true), {}, {}}};
  if (!f.baseline.empty()) {
    rows.push_back({query_argv(f.baseline, f.baseline_index, false), {}, {}});
  }
  *batch_row = rows.size();
  if (f.batch > 0) {
    std::vector<std::string> a = query_argv(self, index, false);
    a.insert(a.begin() + 5, f.batch - 1, f.query);  // after the first QUERY
    rows.push_back({a, {}, {}});
  }
  return rows;
}

// The process rows' medians and ratios to --help; the batch's time per
// query beyond --help (0 without --batch).
double PrintQueryRows(const LoadFlags& f, const std::vector<ProcessRow>& rows,
                      size_t batch_row) {
  const double help = Median(rows[0].ms);
  std::printf(
      "  processes (query %s%s%s), median wall time, page faults, "
      "ratio to --help:\n",
      f.query.c_str(), f.range.empty() ? "" : " --range ", f.range.c_str());
  const char* names[] = {"kinematch --help", "kinematch query",
                         "kinematch query --verify", "baseline query"};
  for (size_t k = 0; k < rows.size(); ++k) {
    const std::string name =
        k == batch_row ? "query, " + std::to_string(f.batch) + " in one process"
                       : names[k];
    std::printf(
        "    %-26s %7.1f ms %7.0f faults %5.2fx%s\n", name.c_str(),
        Median(rows[k].ms), Median(rows[k].faults), Median(rows[k].ms) / help,
        k == 3 && !f.baseline.empty() ? (" (" + f.baseline + ")").c_str() : "");
  }
  if (f.batch == 0) return 0;
  // What each query adds beyond the process floor: alone, and in a batch.
  const double per_query_batch = (Median(rows[batch_row].ms) - help) / f.batch;
  std::printf(
      "  per query beyond --help: %.2f ms alone, %.2f ms in a batch of %d "
      "(%.1fx)\n",
      Median(rows[1].ms) - help, per_query_batch, f.batch,
      (Median(rows[1].ms) - help) / per_query_batch);
  return per_query_batch;
}

// The machine's 1-minute load average (getloadavg), -1 if unknown.
double LoadAverage() {
  double avg[1] = {-1};
  return getloadavg(avg, 1) == 1 ? avg[0] : -1;
}

}  // namespace

int BenchLoad(BenchContext* ctx) {
  Flags flags(
      "kinematch bench load --index INDEX [options]",
      "Index load time in process, and whole `kinematch query` processes.");
  LoadFlags f;
  f.Register(&flags);
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  if (int rc = f.Check(flags, ctx->index_path); rc >= 0) return rc;
  const double load_before = LoadAverage();

  LoadTimes t;
  if (!TimeLoads(ctx->index_path, f.repeat, &t)) return kExitBadInput;
  PrintLoadTimes(ctx->index_path, t, f.repeat);
  size_t batch_row = 0;
  std::vector<ProcessRow> rows = QueryRows(f, ctx->index_path, &batch_row);
  if (!TimeProcesses(f.repeat, &rows)) return kExitBadInput;
  const double per_query_batch = PrintQueryRows(f, rows, batch_row);
  const double load_after = LoadAverage();
  std::printf("  load average (1 min): %.2f before, %.2f after\n", load_before,
              load_after);

  const double help = Median(rows[0].ms);
  Json row;
  row["workload"] = "load";
  row["index"] = ctx->index_path;
  row["bytes"] = t.bytes;
  row["map_ms"] = JsonFixed(Median(t.map_ms), 3);
  row["crc_ms"] = JsonFixed(Median(t.crc_ms), 3);
  row["load_ms"] = JsonFixed(Median(t.load_ms), 3);
  row["verify_load_ms"] = JsonFixed(Median(t.verify_ms), 3);
  row["help_process_ms"] = JsonFixed(help, 3);
  row["query_process_ms"] = JsonFixed(Median(rows[1].ms), 3);
  row["verify_query_process_ms"] = JsonFixed(Median(rows[2].ms), 3);
  row["query_to_help"] = JsonFixed(Median(rows[1].ms) / help, 3);
  row["help_faults"] = JsonFixed(Median(rows[0].faults), 0);
  row["query_faults"] = JsonFixed(Median(rows[1].faults), 0);
  row["baseline_process_ms"] =
      JsonFixed(!f.baseline.empty() ? Median(rows[3].ms) : 0.0, 3);
  row["batch"] = f.batch;
  row["batch_process_ms"] =
      JsonFixed(f.batch > 0 ? Median(rows[batch_row].ms) : 0.0, 3);
  row["batch_per_query_ms"] = JsonFixed(per_query_batch, 3);
  row["load_average_before"] = JsonFixed(load_before, 2);
  row["load_average_after"] = JsonFixed(load_after, 2);
  WriteJsonLine(ctx, row);
  return kExitOk;
}

// --- split ------------------------------------------------------------------

}  // namespace kinematch::tools
