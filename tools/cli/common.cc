#include "tools/cli/common.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <thread>

#include "adapters/joint_map.h"
#include "adapters/mapped_file.h"
#include "adapters/motion_io.h"
#include "core/hubness.h"
#include "tools/cli/json.h"

namespace kinematch::tools {

namespace fs = std::filesystem;

std::string DefaultDataRoot() {
  const char* env = std::getenv("KINEMATCH_DATA");
  if (env != nullptr && env[0] != '\0') return env;
  // From the checkout root or from build/: ../shared/data.
  for (const char* candidate : {"../shared/data", "../../shared/data"}) {
    std::error_code ec;
    if (fs::is_directory(candidate, ec)) {
      return fs::weakly_canonical(candidate, ec).string();
    }
  }
  return "../shared/data";
}

namespace {

bool IsMotionFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".bvh" || ext == ".amc";
}

// Splits one CSV line (RFC 4180 quotes, no embedded newlines).
std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

Status ReadCsv(const std::string& csv, const std::string& root,
               std::vector<InputFile>* out) {
  // Opened non-blocking and type-checked (a FIFO would block).
  std::string text;
  if (Status st = ReadRegularFile(csv, int64_t{1} << 30, &text); !st.ok()) {
    return st;
  }
  // Lines as views of the text (a long line is refused, not copied).
  size_t pos = 0;
  const auto next_line = [&text, &pos](std::string_view* line) {
    if (pos >= text.size()) return false;
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    *line = std::string_view(text).substr(pos, end - pos);
    pos = end + 1;
    return true;
  };
  std::string_view view;
  if (!next_line(&view)) return Status::Corruption(csv + ": empty CSV");
  std::string line(view);
  const std::vector<std::string> header = SplitCsv(line);
  int path_col = -1, label_col = -1;
  for (int i = 0; i < static_cast<int>(header.size()); ++i) {
    if (header[i] == "path") path_col = i;
    if (header[i] == "label") label_col = i;
  }
  if (path_col < 0) {
    return Status::Corruption(csv + ":1: no `path` column in the header");
  }
  int lineno = 1;
  while (next_line(&view)) {
    ++lineno;
    if (view.empty() || view == "\r") continue;
    // No path is longer than PATH_MAX (4096): a longer line is not a list
    // of files, and would be copied (and echoed) many times over.
    constexpr size_t kMaxLine = 16384;
    if (view.size() > kMaxLine) {
      return Status::Corruption(csv + ":" + std::to_string(lineno) + ": " +
                                std::to_string(view.size()) +
                                "-byte line (at most " +
                                std::to_string(kMaxLine) + ")");
    }
    line.assign(view);
    const std::vector<std::string> cols = SplitCsv(line);
    if (static_cast<int>(cols.size()) <= path_col) {
      return Status::Corruption(csv + ":" + std::to_string(lineno) +
                                ": fewer columns than the header");
    }
    InputFile in;
    in.name = cols[path_col];
    in.path = (fs::path(root) / cols[path_col]).string();
    if (label_col >= 0 && label_col < static_cast<int>(cols.size())) {
      in.label = cols[label_col];
    }
    if (in.label.empty()) in.label = GuessLabel(in.name);
    out->push_back(std::move(in));
  }
  return Status::Ok();
}

}  // namespace

Status CollectInputs(const std::vector<std::string>& args,
                     const std::string& root, std::vector<InputFile>* out) {
  for (const std::string& arg : args) {
    std::error_code ec;
    const fs::path p(arg);
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> found;
      for (fs::recursive_directory_iterator it(p, ec), end; !ec && it != end;
           it.increment(ec)) {
        if (it->is_regular_file(ec) && IsMotionFile(it->path())) {
          found.push_back(it->path().string());
        }
      }
      if (ec) return Status::IoError(arg + ": " + ec.message());
      std::sort(found.begin(), found.end());
      for (const std::string& f : found) {
        out->push_back(InputFile{f, f, GuessLabel(f)});
      }
    } else if (p.extension() == ".csv") {
      Status s = ReadCsv(arg, root, out);
      if (!s.ok()) return s;
    } else if (fs::is_regular_file(p, ec)) {
      out->push_back(InputFile{arg, arg, GuessLabel(arg)});
    } else {
      return Status::NotFound(arg + ": no such file or folder");
    }
  }
  return Status::Ok();
}

namespace {
// The '_'-separated fields of a file's stem.
std::vector<std::string> StemFields(const std::string& path) {
  const std::string stem = fs::path(path).stem().string();
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    const size_t us = stem.find('_', start);
    parts.push_back(stem.substr(start, us - start));
    if (us == std::string::npos) break;
    start = us + 1;
  }
  return parts;
}
bool IsHdm05(const std::vector<std::string>& f) {
  return f.size() >= 5 && f[0] == "HDM";  // HDM_<actor>_<class>_<take>_120
}
bool IsBandai(const std::vector<std::string>& f) {
  return f.size() >= 4 &&
         f[0].rfind("dataset-", 0) == 0;  // dataset-N_<content>_<style>_<id>
}
}  // namespace

std::string GuessLabel(const std::string& path) {
  const std::vector<std::string> f = StemFields(path);
  if (IsHdm05(f)) return f[2];
  if (IsBandai(f)) return f[1];
  return fs::path(path).stem().string();
}

std::string GuessPerformer(const std::string& path) {
  const std::vector<std::string> f = StemFields(path);
  if (IsHdm05(f)) return f[1];
  if (IsBandai(f)) return f[2];
  return "";
}

int CheckAmcFpsFlag(const Flags& flags, double amc_fps) {
  if (SourceFpsInRange(amc_fps)) return -1;
  char buffer[128];
  std::snprintf(buffer, sizeof(buffer), "--amc-fps %g is outside [%g, %g] Hz",
                amc_fps, kMinSourceFps, kMaxSourceFps);
  return flags.UsageError(buffer);
}

StatusOr<LoadedBody> LoadBody(const std::string& path, double amc_fps,
                              int64_t read_frames, const JointMap* joint_map,
                              const ShareFn& share) {
  LoadOptions lo;
  lo.amc_fps = amc_fps;
  lo.read_frames = read_frames;
  lo.bvh.share = share;
  StatusOr<Motion> motion = LoadMotionFile(path, lo);
  if (!motion.ok()) return motion.status();
  if (motion->num_frames < 2) {
    return Status::Corruption(path + ": has " +
                              std::to_string(motion->num_frames) +
                              " frame(s); need at least 2");
  }
  StatusOr<std::vector<int>> mapping = MapToBody(motion->skeleton, joint_map);
  if (!mapping.ok()) return mapping.status().WithPrefix(path);
  LoadedBody out;
  out.body = ExtractBody(*motion, *mapping);
  out.motion = std::move(motion).value();
  return out;
}

Status AddNeighbourRadii(Database* db, const SearchOptions& search,
                         int threads) {
  NeighbourRadiusOptions o;
  o.search = search;
  o.threads = std::max(1, threads);
  StatusOr<std::vector<float>> radii = ComputeNeighbourRadii(*db, o);
  if (!radii.ok()) return radii.status();
  return db->SetNeighbourRadii(std::move(*radii));
}

StatusOr<std::unique_ptr<Database>> BuildDatabase(
    const std::vector<InputFile>& inputs, const DatabaseOptions& options,
    double amc_fps, int threads, const std::function<void(int, int)>& progress,
    BuildReport* report, const JointMap* joint_map) {
  const double t0 = NowSeconds();
  const int n = static_cast<int>(inputs.size());
  struct Result {
    std::optional<AnalyzedMotion> motion;
    MotionInfo info;
    std::string error;
  };
  std::vector<Result> results(n);
  std::atomic<int> done{0};
  std::mutex progress_mu;
  ParallelFor(n, threads, [&](int i) {
    StatusOr<LoadedBody> body = LoadBody(inputs[i].path, amc_fps, 0, joint_map);
    if (!body.ok()) {
      results[i].error = body.status().ToString();
    } else {
      results[i].info.name = inputs[i].name;
      results[i].info.label = inputs[i].label;
      results[i].info.source_fps = body->body.fps;
      results[i].info.source_frames = body->body.num_frames;
      results[i].motion = AnalyzeMotion(body->body, options);
    }
    const int d = done.fetch_add(1) + 1;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mu);
      progress(d, n);
    }
  });

  auto db = std::make_unique<Database>(options);
  for (int i = 0; i < n; ++i) {
    if (results[i].motion) {
      db->Add(std::move(results[i].info), std::move(*results[i].motion));
      ++report->indexed;
    } else {
      report->bad.emplace_back(inputs[i].name, results[i].error);
    }
  }
  if (report->indexed > 0) {
    Status s = db->BuildIndex();
    if (!s.ok()) return s;
  }
  report->seconds = NowSeconds() - t0;
  return db;
}

std::string EndpointError(const std::string& flag,
                          const std::string& endpoint) {
  for (const char* t : {"tcp://", "ipc://", "inproc://"}) {
    if (endpoint.rfind(t, 0) == 0 && endpoint.size() > std::strlen(t)) {
      return "";
    }
  }
  std::string e = "--" + flag + " " + endpoint +
                  " is not a ZeroMQ endpoint: it needs a transport, tcp://, "
                  "ipc:// or inproc://";
  if (endpoint.find("://") == std::string::npos &&
      endpoint.find(':') != std::string::npos) {
    e += " (did you mean tcp://" + endpoint + "?)";
  }
  return e;
}

void FeatureWindow(int start, int end, double source_fps, double fps,
                   int num_frames, int* f0, int* f1) {
  const double k = source_fps > 0 ? fps / source_fps : 1.0;
  const int n = std::max(1, num_frames);
  *f0 = std::clamp(static_cast<int>(std::floor(start * k)), 0, n - 1);
  *f1 = std::clamp(static_cast<int>(std::ceil(end * k)), *f0 + 1, n);
}

std::string HitWindowText(const Hit& h, const MotionInfo& info,
                          const char* dash) {
  const double sfps = info.source_fps > 0 ? info.source_fps : 1;
  char w[192];
  std::snprintf(w, sizeof(w), "frames %d%s%d of %d (%.2f%s%.2f s)",
                h.start_frame, dash, h.end_frame, info.source_frames,
                h.start_frame / sfps, dash, h.end_frame / sfps);
  return w;
}

std::vector<std::string> SplitComma(const std::string& s, bool keep_empty) {
  std::vector<std::string> out;
  if (s.empty()) return out;
  for (size_t start = 0;;) {
    const size_t comma = s.find(',', start);
    std::string item = s.substr(
        start, comma == std::string::npos ? std::string::npos : comma - start);
    if (keep_empty || !item.empty()) out.push_back(std::move(item));
    if (comma == std::string::npos) return out;
    start = comma + 1;
  }
}

std::string JsonString(const std::string& s) { return JsonDump(Json(s)); }

double NowSeconds() {
  return std::chrono::duration<double>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace kinematch::tools
