// python/kinematch_module.cc: the `kinematch` Python module (pybind11).
//
// A thin layer over the library's public headers and the CLI's own helpers
// (tools/cli/common.h), so that Python and `kinematch build` / `query` take
// the same steps and give the same bytes and hits:
//   - load_motion(path)       LoadMotionFile, as `query` reads a file;
//   - Index.build(paths, out) CollectInputs + BuildDatabase + the hub radii
//                             + the confidence calibration + a checked
//                             write, as `kinematch build` does;
//   - Index.load / query      LoadIndex + LoadBody/MapToBody + ExtractBody +
//                             AnalyzeMotion + Database::Search, as
//                             `kinematch query` does;
//   - analyze(...)            AnalyzeMotion's kinetic intervals and Gaussian
//                             segments;
//   - wire.encode_frame / wire.decode: the FlatBuffers codec
//                             (adapters/wire/wire_codec.h).
//
// Errors: every Status that is not OK becomes a Python exception naming the
// problem: FileNotFoundError for a path that does not exist (checked before
// the library opens it), ValueError for malformed input, bad options or a
// rig that does not map (Status::NotFound included: a joint, an ASF), OSError
// for what the OS refused (Status::IoError); nothing aborts the interpreter.
//
// Threads: build, query and analyze release the GIL while they run (numpy
// input is copied first); an Index may be queried from many Python threads
// at once (Database::Search is const; each call has its own scratch).

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "adapters/index_file.h"
#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/version.h"
#include "adapters/wire/wire_codec.h"
#include "core/analysis.h"
#include "core/confidence.h"
#include "core/database.h"
#include "core/features.h"
#include "core/motion.h"
#include "core/search.h"
#include "core/variants.h"
#include "tools/cli/checked_write.h"
#include "tools/cli/common.h"
#include "tools/cli/wire_json.h"

namespace py = pybind11;

namespace kinematch::python {

namespace {

// ---------------------------------------------------------------------------
// Errors

[[noreturn]] void Raise(const Status& s) {
  const std::string text = s.ToString();
  switch (s.code()) {
    case Status::Code::kIoError:
      PyErr_SetString(PyExc_OSError, text.c_str());
      break;
    default:
      PyErr_SetString(PyExc_ValueError, text.c_str());
      break;
  }
  throw py::error_already_set();
}

void Check(const Status& s) {
  if (!s.ok()) Raise(s);
}

[[noreturn]] void ValueError(const std::string& message) {
  throw py::value_error(message);
}

// A path argument: str or os.PathLike (pathlib.Path).
std::string PathOf(const py::handle& h) {
  py::object fs = py::module_::import("os").attr("fspath")(h);
  if (!py::isinstance<py::str>(fs)) {
    throw py::type_error("a path must be str or os.PathLike of str");
  }
  return fs.cast<std::string>();
}

bool IsPath(const py::handle& h) {
  return py::isinstance<py::str>(h) || py::hasattr(h, "__fspath__");
}

// FileNotFoundError (with errno, so `except FileNotFoundError` and
// e.errno both work) when `path` does not exist.
void RequireFile(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) return;
  const int err = errno;
  py::object exc = py::module_::import("builtins")
                       .attr(err == ENOENT ? "FileNotFoundError" : "OSError");
  PyErr_SetObject(exc.ptr(),
                  py::make_tuple(err, std::strerror(err), path).ptr());
  throw py::error_already_set();
}

void CheckAmcFps(double amc_fps) {
  if (!SourceFpsInRange(amc_fps)) {
    char buffer[128];
    std::snprintf(buffer, sizeof(buffer), "amc_fps %g is outside [%g, %g] Hz",
                  amc_fps, kMinSourceFps, kMaxSourceFps);
    ValueError(buffer);
  }
}

// ---------------------------------------------------------------------------
// Motion: a file as read, or positions given from Python.

struct PyMotion {
  Motion motion;
  std::string name;  // the path it was read from, or ""
  // The motion on the canonical body without a user's joint map, made on
  // first use (queries of one Motion map its rig once). A Motion never
  // changes (its frames are a read-only view), so the cache cannot go
  // stale; set with the GIL held.
  mutable std::shared_ptr<const BodyMotion> body;
};

// Checks and copies a frames x joints x 3 array into a Motion.
Motion MotionFromArray(const py::handle& frames_obj, double fps,
                       const std::optional<std::vector<std::string>>& joints,
                       const std::optional<std::vector<int>>& parents) {
  py::array_t<float, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(
        frames_obj);
  } catch (const py::error_already_set&) {
    a = py::array_t<float, py::array::c_style | py::array::forcecast>();
  }
  if (!a) {
    PyErr_Clear();
    ValueError("frames must be a numeric array of shape (frames, joints, 3)");
  }
  if (a.ndim() != 3 || a.shape(2) != 3) {
    std::string shape = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d) {
      shape += (d ? ", " : "") + std::to_string(a.shape(d));
    }
    ValueError("frames must have shape (frames, joints, 3), got " + shape +
               (a.ndim() == 1 ? ",)" : ")"));
  }
  const py::ssize_t nf = a.shape(0), nj = a.shape(1);
  if (nf < 2) {
    ValueError("frames has " + std::to_string(nf) +
               " frame(s); need at least 2");
  }
  if (nj < 1 || nj > kMaxSkeletonJoints) {
    ValueError("frames has " + std::to_string(nj) + " joints; need 1 to " +
               std::to_string(kMaxSkeletonJoints));
  }
  if (!SourceFpsInRange(fps)) {
    char buffer[128];
    std::snprintf(buffer, sizeof(buffer), "fps %g is outside [%g, %g] Hz", fps,
                  kMinSourceFps, kMaxSourceFps);
    ValueError(buffer);
  }
  Motion m;
  m.fps = fps;
  m.num_frames = static_cast<int>(nf);
  if (joints.has_value() != parents.has_value()) {
    ValueError("give both joints and parents, or neither");
  }
  if (joints) {
    m.skeleton.names = *joints;
    m.skeleton.parents = *parents;
  } else if (nj == kBodyJointCount) {
    // The canonical body itself (BodyJointName order).
    for (int b = 0; b < kBodyJointCount; ++b) {
      m.skeleton.names.push_back(BodyJointName(b));
      m.skeleton.parents.push_back(BodyJointParent(b));
    }
  } else {
    ValueError("frames has " + std::to_string(nj) +
               " joints: give joints= (names) and parents= (indices), or "
               "the " +
               std::to_string(kBodyJointCount) +
               " body joints in kinematch.BODY_JOINTS order");
  }
  if (static_cast<py::ssize_t>(m.skeleton.names.size()) != nj ||
      static_cast<py::ssize_t>(m.skeleton.parents.size()) != nj) {
    ValueError("frames has " + std::to_string(nj) + " joints but joints has " +
               std::to_string(m.skeleton.names.size()) + " names and parents " +
               std::to_string(m.skeleton.parents.size()) + " entries");
  }
  for (py::ssize_t j = 0; j < nj; ++j) {
    const int p = m.skeleton.parents[j];
    if (p < -1 || p >= j) {
      ValueError("parents[" + std::to_string(j) + "] = " + std::to_string(p) +
                 ": a parent must come before its child (-1 for a root)");
    }
  }
  m.positions.assign(a.data(), a.data() + nf * nj * 3);
  Check(CheckMotionPositions(m));
  return m;
}

// A read-only numpy view of `data` (n0 x n1 x 3 floats) kept alive by
// `owner`.
py::array ReadOnlyView(const float* data, py::ssize_t n0, py::ssize_t n1,
                       py::handle owner) {
  py::array_t<float> a({n0, n1, py::ssize_t{3}}, data, owner);
  py::detail::array_proxy(a.ptr())->flags &=
      ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return std::move(a);
}

// A user's joint map: None, a path to a CSV/JSON file, or a dict
// {rig joint: body joint}.
std::optional<JointMap> JointMapOf(const py::object& obj) {
  if (obj.is_none()) return std::nullopt;
  if (py::isinstance<py::dict>(obj)) {
    std::string csv;
    for (auto item : obj.cast<py::dict>()) {
      csv += py::str(item.first).cast<std::string>() + "," +
             py::str(item.second).cast<std::string>() + "\n";
    }
    StatusOr<JointMap> m = ParseJointMap(csv, "joint_map");
    Check(m.status());
    return std::move(m).value();
  }
  const std::string path = PathOf(obj);
  RequireFile(path);
  StatusOr<JointMap> m = ReadJointMapFile(path);
  Check(m.status());
  return std::move(m).value();
}

// The body motion of a query: a path (read as `kinematch query` reads it:
// LoadBody), a Motion, or a numpy array of frames.
std::shared_ptr<const BodyMotion> QueryBody(
    const py::object& q, double fps,
    const std::optional<std::vector<std::string>>& joints,
    const std::optional<std::vector<int>>& parents, double amc_fps,
    const JointMap* joint_map, int64_t read_frames) {
  if (IsPath(q)) {
    const std::string path = PathOf(q);
    RequireFile(path);
    CheckAmcFps(amc_fps);
    StatusOr<tools::LoadedBody> body = Status::Corruption("not read");
    {
      py::gil_scoped_release release;
      body = tools::LoadBody(path, amc_fps, read_frames, joint_map);
    }
    Check(body.status());
    return std::make_shared<const BodyMotion>(std::move(body->body));
  }
  const Motion* motion = nullptr;
  const PyMotion* cached = nullptr;
  Motion from_array;
  if (py::isinstance<PyMotion>(q)) {
    cached = &q.cast<const PyMotion&>();
    if (joint_map == nullptr && cached->body != nullptr) return cached->body;
    motion = &cached->motion;
  } else {
    if (!(fps > 0)) {
      ValueError("a query given as an array needs fps= (its frame rate, Hz)");
    }
    from_array = MotionFromArray(q, fps, joints, parents);
    motion = &from_array;
  }
  if (motion->num_frames < 2) {
    ValueError("the query has " + std::to_string(motion->num_frames) +
               " frame(s); need at least 2");
  }
  StatusOr<std::vector<int>> mapping = MapToBody(motion->skeleton, joint_map);
  Check(mapping.status());
  auto body =
      std::make_shared<const BodyMotion>(ExtractBody(*motion, *mapping));
  if (cached != nullptr && joint_map == nullptr) cached->body = body;
  return body;
}

// obj as T, or TypeError naming `what` and the type expected (pybind11's
// own cast_error would surface as RuntimeError).
template <typename T>
T CastOr(const py::handle& obj, const char* what, const char* expected) {
  try {
    return obj.cast<T>();
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(what) + " must be " + expected + ", got " +
                         py::str(py::type::of(obj)).cast<std::string>());
  }
}

// One MotionInfo string of each motion of `db`, by motion id.
std::vector<std::string> EachMotion(const Database& db,
                                    std::string MotionInfo::*field) {
  std::vector<std::string> column;
  for (int k = 0; k < db.num_motions(); ++k) {
    column.push_back(db.info(k).*field);
  }
  return column;
}

// ---------------------------------------------------------------------------
// Options from keyword arguments.

double AsDouble(const py::handle& v, const char* name) {
  try {
    return v.cast<double>();
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(name) + " must be a number");
  }
}
int AsInt(const py::handle& v, const char* name) {
  if (!py::isinstance<py::int_>(v) || py::isinstance<py::bool_>(v)) {
    throw py::type_error(std::string(name) + " must be an int");
  }
  return v.cast<int>();
}
bool AsBool(const py::handle& v, const char* name) {
  if (!py::isinstance<py::bool_>(v)) {
    throw py::type_error(std::string(name) + " must be True or False");
  }
  return v.cast<bool>();
}
std::string AsString(const py::handle& v, const char* name) {
  if (!py::isinstance<py::str>(v)) {
    throw py::type_error(std::string(name) + " must be a str");
  }
  return v.cast<std::string>();
}

// The names below are the CLI's flags with '_' for '-' (`kinematch query
// --help`); SearchOptions' defaults are the CLI's.
constexpr const char* kSearchKeywords =
    "method, top, match, min_confidence, max_leaves, min_leaves, leaf_ratio, "
    "probe_intervals, max_candidates, sketch_candidates, sketch_share, "
    "refine_top, refine_max, refine_share, refine_w_d, w_d, w_i, "
    "joint_weights, hub_weight, clip_ratio, value_weight, warp_penalty, "
    "interval_warp_penalty, level2, corridor_margin, corridor_intervals, "
    "exclude_name, exclude_variants, exclude_label";

// The search keywords that set one number or flag, and the field each sets:
// in SearchOptions, or in its TwoLevelOptions (`match`). The field's type
// says how the value is read: int as AsInt, float as AsDouble, bool as
// AsBool. SetSearchOption's branches take the others.
using SearchField = std::variant<int SearchOptions::*, float SearchOptions::*,
                                 bool SearchOptions::*, int TwoLevelOptions::*,
                                 float TwoLevelOptions::*>;
const std::pair<const char*, SearchField> kSearchFields[] = {
    {"top", &SearchOptions::top_k},
    {"max_leaves", &SearchOptions::max_leaves},
    {"min_leaves", &SearchOptions::min_leaves},
    {"leaf_ratio", &SearchOptions::leaf_ratio},
    {"probe_intervals", &SearchOptions::probe_intervals},
    {"max_candidates", &SearchOptions::max_candidates},
    {"sketch_candidates", &SearchOptions::sketch_candidates},
    {"sketch_share", &SearchOptions::sketch_share},
    {"refine_top", &SearchOptions::refine_top},
    {"refine_max", &SearchOptions::refine_max},
    {"refine_share", &SearchOptions::refine_share},
    {"refine_w_d", &SearchOptions::refine_w_d},
    {"w_d", &TwoLevelOptions::w_d},
    {"w_i", &TwoLevelOptions::w_i},
    {"hub_weight", &SearchOptions::hub_weight},
    {"clip_ratio", &SearchOptions::clip_max_ratio},
    {"value_weight", &TwoLevelOptions::value_weight},
    {"warp_penalty", &TwoLevelOptions::frame_warp_penalty},
    {"interval_warp_penalty", &TwoLevelOptions::interval_warp_penalty},
    {"corridor_margin", &TwoLevelOptions::corridor_margin},
    {"corridor_intervals", &TwoLevelOptions::corridor_intervals},
};

template <typename T>
T AsField(const py::handle& v, const char* k);
template <>
int AsField<int>(const py::handle& v, const char* k) {
  return AsInt(v, k);
}
template <>
float AsField<float>(const py::handle& v, const char* k) {
  return static_cast<float>(AsDouble(v, k));
}
template <>
bool AsField<bool>(const py::handle& v, const char* k) {
  return AsBool(v, k);
}
template <>
double AsField<double>(const py::handle& v, const char* k) {
  return AsDouble(v, k);
}
template <>
std::string AsField<std::string>(const py::handle& v, const char* k) {
  return AsString(v, k);
}

template <typename T>
void SetField(SearchOptions* o, T SearchOptions::*field, const py::handle& v,
              const char* k) {
  o->*field = AsField<T>(v, k);
}
template <typename T>
void SetField(SearchOptions* o, T TwoLevelOptions::*field, const py::handle& v,
              const char* k) {
  o->match.*field = AsField<T>(v, k);
}

void SetSearchOption(SearchOptions* o, const std::string& key,
                     const py::handle& v) {
  const char* k = key.c_str();
  for (const auto& [name, field] : kSearchFields) {
    if (key == name) {
      std::visit([&](auto f) { SetField(o, f, v, k); }, field);
      return;
    }
  }
  if (key == "method") {
    const std::string s = AsString(v, k);
    if (!ParseSearchMethod(s, &o->method)) {
      ValueError("method must be two-level or exhaustive, got '" + s + "'");
    }
  } else if (key == "match") {
    const std::string s = AsString(v, k);
    if (!ParseMatchMode(s, &o->match_mode)) {
      ValueError("match must be clip, window or auto, got '" + s + "'");
    }
  } else if (key == "min_confidence") {
    const double c = AsDouble(v, k);
    if (!(c >= 0 && c <= 1)) ValueError("min_confidence must be in [0, 1]");
    o->min_confidence = static_cast<float>(c);
  } else if (key == "joint_weights") {
    o->match.joint_weights.clear();
    if (!v.is_none()) {
      for (auto w : py::iter(v)) {
        o->match.joint_weights.push_back(
            static_cast<float>(AsDouble(w, "joint_weights[i]")));
      }
    }
  } else if (key == "level2") {
    const std::string s = AsString(v, k);
    if (s == "arcs") {
      o->match.level2 = Level2::kArcs;
    } else if (s == "frames") {
      o->match.level2 = Level2::kFrames;
    } else if (s == "corridor") {
      o->match.level2 = Level2::kCorridor;
    } else {
      ValueError("level2 must be arcs, frames or corridor, got '" + s + "'");
    }
  } else if (key == "exclude_label") {
    o->exclude_label = AsString(v, k);
  } else {
    throw py::type_error("query() got an unexpected keyword argument '" + key +
                         "' (search options: " + kSearchKeywords + ")");
  }
}

// Build options: `kinematch build`'s analysis flags with '_' for '-',
// through the CLI's own AnalysisFlags, so that the defaults and checks are
// the CLI's. Each keyword and the field of *a it sets; the field's type says
// how the value is read (AsField).
using AnalysisField = std::variant<std::string*, double*, float*, int*, bool*>;
std::vector<std::pair<const char*, AnalysisField>> AnalysisFields(
    tools::AnalysisFlags* a) {
  DatabaseOptions& o = a->options;
  return {{"feature_set", &a->feature_set},
          {"tau", &o.ki.tau},
          {"fps", &o.normalize.fps},
          {"segment_range", &o.segmenter.range},
          {"segment_min_seconds", &o.segment_min_seconds},
          {"branching", &o.tree.branching},
          {"leaf_size", &o.tree.leaf_size},
          {"interval_max_seconds", &o.interval_max_seconds},
          {"ki_max_frames", &a->ki_max_frames},
          {"no_lm", &a->no_lm},
          {"turn_seconds", &o.normalize.turn_seconds},
          {"turn_weight", &o.normalize.turn_weight},
          {"turn_rate_cap", &o.normalize.turn_rate_cap},
          {"root_weight", &o.normalize.root_weight}};
}

void SetAnalysisOption(tools::AnalysisFlags* a, const std::string& key,
                       const py::handle& v) {
  const char* k = key.c_str();
  const std::vector<std::pair<const char*, AnalysisField>> fields =
      AnalysisFields(a);
  std::string names;
  for (const auto& [name, field] : fields) {
    if (key == name) {
      std::visit(
          [&](auto* f) {
            *f = AsField<std::remove_pointer_t<decltype(f)>>(v, k);
          },
          field);
      return;
    }
    names += (names.empty() ? "" : ", ") + std::string(name);
  }
  throw py::type_error("unexpected keyword argument '" + key +
                       "' (analysis options: " + names + ")");
}

DatabaseOptions AnalysisOptionsOf(const py::kwargs& kwargs) {
  tools::AnalysisFlags flags;
  for (auto item : kwargs) {
    SetAnalysisOption(&flags, item.first.cast<std::string>(), item.second);
  }
  DatabaseOptions o;
  if (std::string e = flags.ToOptions(&o); !e.empty()) {
    // The CLI's messages name flags (--tau); Python names keywords.
    ValueError(e);
  }
  return o;
}

// ---------------------------------------------------------------------------
// Index

struct PyHit {
  int rank = 0;
  int motion_id = -1;
  std::string motion;
  std::string label;
  int start = 0, end = 0;
  double distance = 0, score = 0;
  std::optional<double> confidence;
  double source_fps = 0;
};

struct QueryStats {
  int candidate_motions = 0;
  int64_t cells = 0;
  int refined = 0;
  double seconds = 0;  // analysis + search, as `kinematch query` reports
};

class PyIndex {
 public:
  PyIndex(std::unique_ptr<Database> db, std::string path)
      : db_(std::move(db)), path_(std::move(path)) {}

  static std::unique_ptr<PyIndex> Load(const py::object& path_obj, bool verify,
                                       bool copy) {
    const std::string path = PathOf(path_obj);
    RequireFile(path);
    StatusOr<std::unique_ptr<Database>> db = Status::Corruption("not read");
    {
      py::gil_scoped_release release;
      if (copy) {
        db = LoadIndexCopy(path);
      } else {
        IndexLoadOptions o;
        o.verify_checksums = verify;
        db = LoadIndex(path, o);
      }
    }
    Check(db.status());
    return std::make_unique<PyIndex>(std::move(db).value(), path);
  }

  static std::unique_ptr<PyIndex> Build(
      const py::object& paths_obj, const py::object& out_obj,
      const py::object& root_obj, double amc_fps, int threads, bool strict,
      const py::object& joint_map_obj, const py::kwargs& kwargs) {
    std::vector<std::string> paths;
    if (IsPath(paths_obj)) {
      paths.push_back(PathOf(paths_obj));
    } else {
      for (auto p : py::iter(paths_obj)) paths.push_back(PathOf(p));
    }
    if (paths.empty()) ValueError("no input paths");
    const std::string out = PathOf(out_obj);
    if (out.empty()) ValueError("out must name the index file to write");
    const std::string root =
        root_obj.is_none() ? tools::DefaultDataRoot() : PathOf(root_obj);
    CheckAmcFps(amc_fps);
    if (threads < 0) ValueError("threads must be >= 0 (0 = every core)");
    if (threads == 0) {
      threads =
          static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    }
    const DatabaseOptions options = AnalysisOptionsOf(kwargs);
    const std::optional<JointMap> joint_map = JointMapOf(joint_map_obj);
    std::vector<tools::InputFile> inputs;
    Check(tools::CollectInputs(paths, root, &inputs));
    if (inputs.empty()) ValueError("no .bvh or .amc files in the given paths");
    tools::BuildReport report;
    StatusOr<std::unique_ptr<Database>> db = Status::Corruption("not read");
    Status radii_status, calibration_status, write_status;
    {
      py::gil_scoped_release release;
      db = tools::BuildDatabase(inputs, options, amc_fps, threads, {}, &report,
                                joint_map ? &*joint_map : nullptr);
      if (db.ok() && report.indexed > 0 && !(strict && !report.bad.empty())) {
        // As `kinematch build`: the radii with the offline defaults, then
        // the calibration (its null scores are hub-corrected), then write.
        radii_status =
            tools::AddNeighbourRadii(db->get(), SearchOptions(), threads);
        CalibrationOptions co;
        co.threads = std::max(1, threads);
        StatusOr<ConfidenceCalibration> cal = CalibrateConfidence(**db, co);
        if (cal.ok()) {
          (*db)->SetCalibration(
              std::make_shared<const ConfidenceCalibration>(std::move(*cal)));
        } else {
          calibration_status = cal.status();
        }
        write_status = tools::WriteCheckedIndex(**db, out);
      }
    }
    Check(db.status());
    std::string bad_text;
    for (const auto& [name, error] : report.bad) bad_text += "\n  " + error;
    if (strict && !report.bad.empty()) {
      ValueError("strict: " + std::to_string(report.bad.size()) +
                 " bad file(s); " + out + " not written:" + bad_text);
    }
    if (report.indexed == 0) {
      ValueError("no file could be indexed (" +
                 std::to_string(report.bad.size()) + " bad):" + bad_text);
    }
    Check(write_status);
    auto index = std::make_unique<PyIndex>(std::move(db).value(), out);
    index->bad_ = report.bad;
    index->build_seconds_ = report.seconds;
    if (!radii_status.ok() || !calibration_status.ok()) {
      std::string w;
      if (!radii_status.ok()) {
        w += "no neighbour radii (hits rank by distance): " +
             radii_status.ToString();
      }
      if (!calibration_status.ok()) {
        w += std::string(w.empty() ? "" : "; ") +
             "no confidence calibration: " + calibration_status.ToString();
      }
      PyErr_WarnEx(PyExc_RuntimeWarning, w.c_str(), 1);
    }
    return index;
  }

  py::object Query(const py::object& q, double fps,
                   const std::optional<std::vector<std::string>>& joints,
                   const std::optional<std::vector<int>>& parents,
                   double amc_fps, const py::object& range_obj,
                   const py::object& joint_map_obj, bool return_stats,
                   const py::kwargs& kwargs) const {
    SearchOptions so;
    // exclude_name (a file, and with exclude_variants its scale variants)
    // becomes the excluded motion ids, as eval computes them.
    std::string exclude_name;
    bool exclude_variants = false;
    for (auto item : kwargs) {
      const std::string key = item.first.cast<std::string>();
      if (key == "exclude_name") {
        exclude_name = AsString(item.second, "exclude_name");
      } else if (key == "exclude_variants") {
        exclude_variants = AsBool(item.second, "exclude_variants");
      } else {
        SetSearchOption(&so, key, item.second);
      }
    }
    if (!exclude_name.empty()) {
      so.exclude_motions = MotionsOfFile(*db_, exclude_name, exclude_variants);
    }
    std::string error;
    if (!so.IsValid(&error)) ValueError(error);
    if (so.min_confidence > 0 && db_->calibration() == nullptr) {
      ValueError("min_confidence: " + path_ +
                 " has no confidence calibration; rebuild it");
    }
    if (!so.match.joint_weights.empty() &&
        static_cast<int>(so.match.joint_weights.size()) !=
            db_->options().normalize.num_joints()) {
      ValueError(
          "joint_weights has " + std::to_string(so.match.joint_weights.size()) +
          " values; the index's feature set " +
          FeatureSetName(db_->options().normalize.feature_set) + " has " +
          std::to_string(db_->options().normalize.num_joints()) + " joints");
    }
    int range_a = -1, range_b = -1;
    if (!range_obj.is_none()) {
      auto r = CastOr<std::pair<int, int>>(range_obj, "range",
                                           "a pair of ints (A, B)");
      range_a = r.first;
      range_b = r.second;
      if (range_a < 0 || range_b <= range_a) {
        ValueError("range must be (A, B) with 0 <= A < B");
      }
    }
    const std::optional<JointMap> joint_map = JointMapOf(joint_map_obj);
    std::shared_ptr<const BodyMotion> body = QueryBody(
        q, fps, joints, parents, amc_fps, joint_map ? &*joint_map : nullptr,
        range_a >= 0 ? range_b : 0);
    if (range_a >= 0) {
      if (range_b > body->num_frames) {
        ValueError("range (" + std::to_string(range_a) + ", " +
                   std::to_string(range_b) + ") is past the query's " +
                   std::to_string(body->num_frames) + " frames");
      }
      body =
          std::make_shared<const BodyMotion>(CropBody(*body, range_a, range_b));
    }
    std::vector<Hit> hits;
    SearchStats stats;
    double seconds = 0;
    {
      py::gil_scoped_release release;
      const auto t0 = std::chrono::steady_clock::now();
      const AnalyzedMotion query = AnalyzeMotion(*body, db_->options());
      hits = db_->Search(query, so, &stats);
      seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
              .count();
    }
    py::list out;
    for (size_t r = 0; r < hits.size(); ++r) {
      const Hit& h = hits[r];
      const MotionInfo& info = db_->info(h.motion);
      PyHit p;
      p.rank = static_cast<int>(r) + 1;
      p.motion_id = h.motion;
      p.motion = info.name;
      p.label = info.label;
      p.start = h.start_frame;
      p.end = h.end_frame;
      p.distance = h.distance;
      p.score = h.score;
      if (h.confidence >= 0) p.confidence = h.confidence;
      p.source_fps = info.source_fps;
      out.append(py::cast(std::move(p)));
    }
    if (!return_stats) return std::move(out);
    QueryStats qs;
    qs.candidate_motions = stats.candidate_motions;
    qs.cells = stats.cells;
    qs.refined = stats.refined;
    qs.seconds = seconds;
    return py::make_tuple(out, qs);
  }

  const Database& db() const { return *db_; }
  const std::string& path() const { return path_; }
  const std::vector<std::pair<std::string, std::string>>& bad() const {
    return bad_;
  }
  double build_seconds() const { return build_seconds_; }

 private:
  std::unique_ptr<const Database> db_;
  std::string path_;
  std::vector<std::pair<std::string, std::string>> bad_;
  double build_seconds_ = 0;
};

py::dict OptionsDict(const DatabaseOptions& o) {
  py::dict d;
  d["feature_set"] = FeatureSetName(o.normalize.feature_set);
  d["fps"] = o.normalize.fps;
  d["tau"] = o.ki.tau;
  d["segment_range"] = o.segmenter.range;
  d["segment_min_seconds"] = o.segment_min_seconds;
  d["interval_max_seconds"] = o.interval_max_seconds;
  d["branching"] = o.tree.branching;
  d["leaf_size"] = o.tree.leaf_size;
  d["no_lm"] = !o.ki.refine_with_lm;
  d["turn_seconds"] = o.normalize.turn_seconds;
  d["turn_weight"] = o.normalize.turn_weight;
  d["turn_rate_cap"] = o.normalize.turn_rate_cap;
  d["root_weight"] = o.normalize.root_weight;
  return d;
}

// ---------------------------------------------------------------------------
// Wire

py::dict SkeletonDict(const wire::Skeleton* s) {
  py::dict d;
  py::list joints, parents;
  if (s->joint_names() != nullptr) {
    for (const flatbuffers::String* n : *s->joint_names()) {
      joints.append(py::str(n->str()));
    }
  }
  if (s->parents() != nullptr) {
    for (int16_t p : *s->parents()) parents.append(p);
  }
  d["joints"] = joints;
  d["parents"] = parents;
  return d;
}

// A flat JSON object (strings, numbers, null) as a dict, in its order.
py::dict DictFromJson(const tools::Json& object) {
  py::dict d;
  for (const auto& item : object.items()) {
    const tools::Json& v = item.value();
    py::str key(item.key());
    if (v.is_string()) {
      d[key] = v.get_ref<const std::string&>();
    } else if (v.is_number_unsigned()) {
      d[key] = v.get<uint64_t>();
    } else if (v.is_number_integer()) {
      d[key] = v.get<int64_t>();
    } else if (v.is_number_float()) {
      d[key] = v.get<double>();
    } else {
      d[key] = py::none();
    }
  }
  return d;
}

py::dict DecodeEnvelope(const py::bytes& data) {
  const std::string_view bytes = data;
  const wire::Envelope* env = nullptr;
  Check(VerifyEnvelope(bytes.data(), bytes.size(), &env));
  py::dict d;
  switch (env->payload_type()) {
    case wire::Payload::Frame: {
      FrameView f;
      Check(DecodeFrame(bytes.data(), bytes.size(), &f));
      d["type"] = "frame";
      d["session"] = py::str(std::string(f.session));
      d["seq"] = f.seq;
      d["capture_time_us"] = f.capture_time_us;
      d["fps"] = f.fps;
      py::array_t<float> pos(static_cast<py::ssize_t>(f.num_positions));
      if (f.num_positions > 0) {
        std::memcpy(pos.mutable_data(), f.positions,
                    f.num_positions * sizeof(float));
      }
      if (f.num_positions % 3 == 0) {
        pos = pos.reshape(
            {static_cast<py::ssize_t>(f.num_positions / 3), py::ssize_t{3}});
      }
      d["positions"] = pos;
      d["skeleton"] = f.skeleton != nullptr
                          ? py::object(SkeletonDict(f.skeleton))
                          : py::object(py::none());
      return d;
    }
    case wire::Payload::MatchSet: {
      MatchSetData m;
      Check(DecodeMatchSet(bytes.data(), bytes.size(), &m));
      d["type"] = "match_set";
      d["session"] = m.session;
      d["seq"] = m.seq;
      d["capture_time_us"] = m.capture_time_us;
      d["window_first_seq"] = m.window_first_seq;
      d["window_frames"] = m.window_frames;
      d["reason"] = m.reason == wire::MatchReason::IntervalClosed
                        ? "interval_closed"
                        : "periodic";
      py::list matches;
      for (const MatchData& x : m.matches) {
        py::dict md;
        md["motion"] = x.motion;
        md["label"] = x.label;
        md["start"] = x.start_frame;
        md["end"] = x.end_frame;
        md["distance"] = x.distance;
        md["confidence"] = x.confidence >= 0
                               ? py::object(py::float_(x.confidence))
                               : py::object(py::none());
        md["fps"] = x.fps;
        matches.append(md);
      }
      d["matches"] = matches;
      return d;
    }
    case wire::Payload::SessionStatus: {
      SessionStatusData s;
      Check(DecodeSessionStatus(bytes.data(), bytes.size(), &s));
      // Its JSON's keys and values (docs/wire.md, "JSON"), but the type.
      d = DictFromJson(tools::SessionStatusJson(s));
      d["type"] = "session_status";
      return d;
    }
    default:
      break;
  }
  // A payload this build does not know (a newer schema's table), or NONE.
  d["type"] = "unknown";
  d["payload_type"] = static_cast<int>(env->payload_type());
  const char* name = wire::EnumNamePayload(env->payload_type());
  d["payload_name"] = name != nullptr && name[0] != '\0'
                          ? py::object(py::str(name))
                          : py::object(py::none());
  return d;
}

py::bytes EncodeFrame(const std::string& session, uint64_t seq, double fps,
                      const py::object& positions, const py::object& skeleton,
                      uint64_t capture_time_us) {
  if (session.empty() || session.size() > kMaxSessionName) {
    ValueError("session must be 1 to " + std::to_string(kMaxSessionName) +
               " bytes, got " + std::to_string(session.size()));
  }
  if (!SourceFpsInRange(fps)) {
    char buffer[128];
    std::snprintf(buffer, sizeof(buffer), "fps %g is outside [%g, %g] Hz", fps,
                  kMinSourceFps, kMaxSourceFps);
    ValueError(buffer);
  }
  auto a =
      py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(
          positions);
  if (!a) {
    PyErr_Clear();
    ValueError("positions must be a numeric array of shape (joints, 3)");
  }
  if (!((a.ndim() == 2 && a.shape(1) == 3) ||
        (a.ndim() == 1 && a.shape(0) % 3 == 0))) {
    ValueError("positions must have shape (joints, 3) or (3 * joints,), got " +
               std::to_string(a.ndim()) + " dimension(s) of " +
               std::to_string(a.size()) + " values");
  }
  const size_t n = static_cast<size_t>(a.size());
  if (n / 3 > static_cast<size_t>(kMaxSkeletonJoints)) {
    ValueError("positions has " + std::to_string(n / 3) + " joints; at most " +
               std::to_string(kMaxSkeletonJoints));
  }
  if (int64_t bad = FindBadPosition(a.data(), n); bad >= 0) {
    ValueError("positions[" + std::to_string(bad / 3) + "][" +
               std::to_string(bad % 3) +
               "] = " + std::to_string(a.data()[bad]) +
               " is not finite or beyond 1e4 m");
  }
  Skeleton sk;
  bool has_skeleton = false;
  if (!skeleton.is_none()) {
    if (py::isinstance<PyMotion>(skeleton)) {
      const Skeleton& s = skeleton.cast<const PyMotion&>().motion.skeleton;
      sk.names = s.names;
      sk.parents = s.parents;
    } else if (py::isinstance<py::dict>(skeleton)) {
      py::dict d = skeleton.cast<py::dict>();
      if (!d.contains("joints") || !d.contains("parents")) {
        ValueError("skeleton must have 'joints' and 'parents'");
      }
      sk.names = CastOr<std::vector<std::string>>(
          d["joints"], "skeleton['joints']", "a list of str");
      sk.parents = CastOr<std::vector<int>>(d["parents"], "skeleton['parents']",
                                            "a list of int");
    } else {
      auto t = CastOr<std::pair<std::vector<std::string>, std::vector<int>>>(
          skeleton, "skeleton",
          "a Motion, {'joints': [...], 'parents': [...]} or (joints, "
          "parents)");
      sk.names = std::move(t.first);
      sk.parents = std::move(t.second);
    }
    if (sk.names.size() != sk.parents.size()) {
      ValueError("skeleton has " + std::to_string(sk.names.size()) +
                 " joints but " + std::to_string(sk.parents.size()) +
                 " parents");
    }
    if (sk.names.size() * 3 != n) {
      ValueError("skeleton has " + std::to_string(sk.names.size()) +
                 " joints but positions has " + std::to_string(n / 3));
    }
    for (size_t j = 0; j < sk.parents.size(); ++j) {
      if (sk.parents[j] < -1 || sk.parents[j] >= static_cast<int>(j)) {
        ValueError("skeleton parents[" + std::to_string(j) +
                   "] = " + std::to_string(sk.parents[j]) +
                   ": a parent must come before its child (-1 for a root)");
      }
    }
    has_skeleton = true;
  }
  FrameData f;
  f.session = session;
  f.seq = seq;
  f.capture_time_us = capture_time_us;
  f.fps = static_cast<float>(fps);
  f.skeleton = has_skeleton ? &sk : nullptr;
  f.positions = a.data();
  f.num_positions = n;
  WireEncoder encoder;
  const std::string_view out = encoder.EncodeFrame(f);
  return py::bytes(out.data(), out.size());
}

}  // namespace

}  // namespace kinematch::python

PYBIND11_MODULE(kinematch, m) {
  using namespace kinematch;
  using namespace kinematch::python;
  m.doc() =
      "kinematch: motion retrieval by kinetic intervals (Python bindings).\n"
      "\n"
      "The same steps as the `kinematch` CLI, in process:\n"
      "  load_motion(path)                 a .bvh/.amc file as numpy frames\n"
      "  Index.build(paths, out, ...)      `kinematch build` (same bytes)\n"
      "  Index.load(path) / Index(path)    an index file\n"
      "  Index.query(q, top=10, ...)       `kinematch query --json` (same "
      "hits)\n"
      "  analyze(q, ...)                   kinetic intervals, Gaussian "
      "segments\n"
      "  wire.encode_frame / wire.decode   the FlatBuffers wire (no flatc)\n"
      "\n"
      "Units: metres, Y up; frames are (frames, joints, 3) float32.\n"
      "Bad input raises FileNotFoundError, ValueError, TypeError or OSError\n"
      "naming the problem. build, query and analyze release the GIL.\n"
      "docs/clients.md has an example.";
  m.attr("__version__") = KinematchVersion();
  {
    py::list names;
    for (int b = 0; b < kBodyJointCount; ++b) names.append(BodyJointName(b));
    m.attr("BODY_JOINTS") = names;
    py::list parents;
    for (int b = 0; b < kBodyJointCount; ++b)
      parents.append(BodyJointParent(b));
    m.attr("BODY_PARENTS") = parents;
  }
  m.attr("DEFAULT_MIN_CONFIDENCE") = kDefaultMinConfidence;

  py::class_<PyMotion>(m, "Motion",
                       "A motion: a skeleton and its joints' global positions "
                       "over time (metres, Y up).\n\n"
                       "Motion(frames, fps, joints=None, parents=None): from a "
                       "(frames, joints, 3) array; joints (names) and parents "
                       "(indices, -1 for the root, each before its child) "
                       "may be left out for the 19 body joints in "
                       "BODY_JOINTS order. load_motion(path) reads a file.")
      .def(py::init([](const py::object& frames, double fps,
                       std::optional<std::vector<std::string>> joints,
                       std::optional<std::vector<int>> parents) {
             PyMotion p;
             p.motion = MotionFromArray(frames, fps, joints, parents);
             return p;
           }),
           py::arg("frames"), py::arg("fps"), py::arg("joints") = py::none(),
           py::arg("parents") = py::none())
      .def_property_readonly(
          "frames",
          [](py::object self) {
            const PyMotion& p = self.cast<const PyMotion&>();
            return ReadOnlyView(p.motion.positions.data(), p.motion.num_frames,
                                p.motion.num_joints(), self);
          },
          "(frames, joints, 3) float32, metres, Y up (a read-only view; "
          "copy it to change it)")
      .def_property_readonly(
          "fps", [](const PyMotion& p) { return p.motion.fps; },
          "frames per second")
      .def_property_readonly(
          "num_frames", [](const PyMotion& p) { return p.motion.num_frames; })
      .def_property_readonly(
          "num_joints", [](const PyMotion& p) { return p.motion.num_joints(); })
      .def_property_readonly(
          "joints", [](const PyMotion& p) { return p.motion.skeleton.names; },
          "joint names, in the file's order")
      .def_property_readonly(
          "parents",
          [](const PyMotion& p) { return p.motion.skeleton.parents; },
          "parent index of each joint (-1 for the root)")
      .def_property_readonly(
          "name", [](const PyMotion& p) { return p.name; },
          "the path it was read from (\"\" for an array)")
      .def(
          "body",
          [](const PyMotion& p, const py::object& joint_map) {
            const std::optional<JointMap> jm = JointMapOf(joint_map);
            StatusOr<std::vector<int>> mapping =
                MapToBody(p.motion.skeleton, jm ? &*jm : nullptr);
            Check(mapping.status());
            BodyMotion b = ExtractBody(p.motion, *mapping);
            PyMotion out;
            out.motion.fps = b.fps;
            out.motion.num_frames = b.num_frames;
            out.motion.positions = std::move(b.positions);
            for (int j = 0; j < kBodyJointCount; ++j) {
              out.motion.skeleton.names.push_back(BodyJointName(j));
              out.motion.skeleton.parents.push_back(BodyJointParent(j));
            }
            out.name = p.name;
            return out;
          },
          py::arg("joint_map") = py::none(),
          "The motion mapped onto the 19 canonical body joints (BODY_JOINTS), "
          "as retrieval sees it (docs/rigs.md). ValueError when the rig "
          "does not map; joint_map: a CSV/JSON file or {rig_joint: "
          "body_joint}.")
      .def("__repr__", [](const PyMotion& p) {
        char buffer[256];
        std::snprintf(buffer, sizeof(buffer),
                      "<kinematch.Motion %d frames x %d joints at %g Hz%s%s>",
                      p.motion.num_frames, p.motion.num_joints(), p.motion.fps,
                      p.name.empty() ? "" : ": ", p.name.c_str());
        return std::string(buffer);
      });

  m.def(
      "load_motion",
      [](const py::object& path_obj, double amc_fps) {
        const std::string path = PathOf(path_obj);
        RequireFile(path);
        CheckAmcFps(amc_fps);
        LoadOptions lo;
        lo.amc_fps = amc_fps;
        StatusOr<Motion> motion = Status::Corruption("not read");
        {
          py::gil_scoped_release release;
          motion = LoadMotionFile(path, lo);
        }
        Check(motion.status());
        PyMotion p;
        p.motion = std::move(motion).value();
        p.name = path;
        return p;
      },
      py::arg("path"), py::arg("amc_fps") = 120.0,
      "load_motion(path, amc_fps=120) -> Motion\n\n"
      "Reads a .bvh or .amc file (an AMC's ASF is found beside it; AMC files "
      "carry no frame rate, so amc_fps gives it). Positions are global, in "
      "metres, Y up. FileNotFoundError for a missing file, ValueError for a "
      "malformed one (naming the line).");

  py::class_<PyHit>(m, "Hit",
                    "One match, as a line of `kinematch query --json`: rank "
                    "(1 = best), motion (the database motion's name as "
                    "built), motion_id, label, start and end (the matched "
                    "window in that motion's source frames, end exclusive), "
                    "distance (per query frame), score (what hits rank by: "
                    "the distance less the hub correction), confidence (0-1, "
                    "higher = closer; None for an index without a "
                    "calibration), source_fps (the motion's frame rate).")
      .def_readonly("rank", &PyHit::rank)
      .def_readonly("motion", &PyHit::motion)
      .def_readonly("motion_id", &PyHit::motion_id)
      .def_readonly("label", &PyHit::label)
      .def_readonly("start", &PyHit::start)
      .def_readonly("end", &PyHit::end)
      .def_readonly("distance", &PyHit::distance)
      .def_readonly("score", &PyHit::score)
      .def_readonly("confidence", &PyHit::confidence)
      .def_readonly("source_fps", &PyHit::source_fps)
      .def(
          "to_dict",
          [](const PyHit& h) {
            py::dict d;
            d["rank"] = h.rank;
            d["motion"] = h.motion;
            d["start"] = h.start;
            d["end"] = h.end;
            d["distance"] = h.distance;
            d["label"] = h.label;
            d["confidence"] = h.confidence;
            d["score"] = h.score;
            return d;
          },
          "The keys of `kinematch query --json` (full precision).")
      .def("__repr__", [](const PyHit& h) {
        char buffer[512];
        std::snprintf(
            buffer, sizeof(buffer),
            "<kinematch.Hit %d: %s [%d, %d) distance %.5f score "
            "%.5f confidence %s label %s>",
            h.rank, h.motion.c_str(), h.start, h.end, h.distance, h.score,
            h.confidence ? std::to_string(*h.confidence).c_str() : "None",
            h.label.c_str());
        return std::string(buffer);
      });

  py::class_<QueryStats>(m, "QueryStats",
                         "What a query cost: candidate_motions, cells "
                         "(distance cells), refined (hits the head "
                         "re-ranked), seconds (analysis + search, measured "
                         "in C++ with the GIL released, as `kinematch query` "
                         "reports).")
      .def_readonly("candidate_motions", &QueryStats::candidate_motions)
      .def_readonly("cells", &QueryStats::cells)
      .def_readonly("refined", &QueryStats::refined)
      .def_readonly("seconds", &QueryStats::seconds);

  py::class_<PyIndex>(
      m, "Index",
      "An index file (`kinematch build`): Index.load(path) or Index(path) "
      "maps it; Index.build(paths, out, ...) writes one. Thread-safe: query "
      "may run from many threads at once.")
      .def(py::init([](const py::object& path, bool verify) {
             return PyIndex::Load(path, verify, false);
           }),
           py::arg("path"), py::arg("verify") = false,
           "Index(path, verify=False): the same as Index.load(path).")
      .def_static("load", &PyIndex::Load, py::arg("path"),
                  py::arg("verify") = false, py::arg("copy") = false,
                  "Index.load(path, verify=False, copy=False) -> Index\n\n"
                  "Maps an index file as `kinematch query` does (structure "
                  "checked, bulk columns read on demand). verify=True also "
                  "checks the CRC-32C of every byte (`query --verify`); "
                  "copy=True reads the file into private memory, verified, "
                  "so that a later change of the file cannot reach the "
                  "index (as `serve` loads). FileNotFoundError, or "
                  "ValueError naming the damage.")
      .def_static(
          "build", &PyIndex::Build, py::arg("paths"), py::kw_only(),
          py::arg("out"), py::arg("root") = py::none(),
          py::arg("amc_fps") = 120.0, py::arg("threads") = 0,
          py::arg("strict") = false, py::arg("joint_map") = py::none(),
          "Index.build(paths, *, out, root=None, amc_fps=120, threads=0, "
          "strict=False, joint_map=None, **analysis) -> Index\n\n"
          "Writes the index `kinematch build --out OUT PATH...` writes, "
          "byte for byte, and returns it loaded. paths: a path or a list of "
          ".bvh/.amc files, folders (searched recursively) or CSV files with "
          "a `path` column (resolved against root, default $KINEMATCH_DATA "
          "or ../shared/data; a `label` column is kept). threads=0: every "
          "core. Bad files are skipped and listed in .bad (strict=True: "
          "ValueError and nothing written). analysis: the CLI's flags with "
          "'_' for '-': feature_set ('F15', 'F30', 'F39', 'all'), tau, fps, "
          "segment_range, segment_min_seconds, branching, leaf_size, "
          "interval_max_seconds, ki_max_frames, no_lm, turn_seconds, "
          "turn_weight, turn_rate_cap, root_weight; defaults as the CLI's. "
          "The GIL is released while it runs.")
      .def("query", &PyIndex::Query, py::arg("q"), py::kw_only(),
           py::arg("fps") = 0.0, py::arg("joints") = py::none(),
           py::arg("parents") = py::none(), py::arg("amc_fps") = 120.0,
           py::arg("range") = py::none(), py::arg("joint_map") = py::none(),
           py::arg("return_stats") = false,
           "query(q, *, top=10, method='two-level', match='auto', "
           "min_confidence=0, fps=0, joints=None, parents=None, amc_fps=120, "
           "range=None, joint_map=None, return_stats=False, **search) -> "
           "list[Hit]\n\n"
           "Ranks the index's motions against q, best first: the hits of "
           "`kinematch query --json` with the same options. q: a path "
           "(.bvh/.amc, read as the CLI reads it), a Motion, or a (frames, "
           "joints, 3) array with fps= (and joints=/parents= unless it holds "
           "the 19 BODY_JOINTS). range=(A, B): source frames A to B "
           "(exclusive). method: 'two-level' or 'exhaustive'; match: 'auto', "
           "'clip' or 'window'; min_confidence drops hits below it "
           "(DEFAULT_MIN_CONFIDENCE is the 'nothing close' threshold). "
           "**search: the CLI's other search flags with '_' for '-' "
           "(max_leaves, max_candidates, refine_top, w_d, w_i, "
           "joint_weights=[...], hub_weight, clip_ratio, ...). With "
           "return_stats, returns (hits, QueryStats). The GIL is released "
           "during analysis and search.")
      .def_property_readonly("path", &PyIndex::path)
      .def_property_readonly(
          "num_motions", [](const PyIndex& i) { return i.db().num_motions(); })
      .def_property_readonly(
          "motions",
          [](const PyIndex& i) {
            return EachMotion(i.db(), &MotionInfo::name);
          },
          "the motions' names, by motion id")
      .def_property_readonly(
          "labels",
          [](const PyIndex& i) {
            return EachMotion(i.db(), &MotionInfo::label);
          },
          "the motions' labels, by motion id")
      .def_property_readonly(
          "total_frames",
          [](const PyIndex& i) { return i.db().total_frames(); },
          "feature frames over every motion")
      .def_property_readonly(
          "has_calibration",
          [](const PyIndex& i) { return i.db().calibration() != nullptr; },
          "whether hits carry a confidence")
      .def_property_readonly(
          "options",
          [](const PyIndex& i) { return OptionsDict(i.db().options()); },
          "the analysis options the index was built with")
      .def_property_readonly(
          "bad", [](const PyIndex& i) { return i.bad(); },
          "after build: (name, error) of each file skipped")
      .def("__len__", [](const PyIndex& i) { return i.db().num_motions(); })
      .def("__repr__", [](const PyIndex& i) {
        return "<kinematch.Index " + std::to_string(i.db().num_motions()) +
               " motions: " + i.path() + ">";
      });

  m.def(
      "build",
      [](const py::object& paths, const py::object& out, const py::object& root,
         double amc_fps, int threads, bool strict, const py::object& joint_map,
         const py::kwargs& kwargs) {
        return PyIndex::Build(paths, out, root, amc_fps, threads, strict,
                              joint_map, kwargs);
      },
      py::arg("paths"), py::arg("out"), py::kw_only(),
      py::arg("root") = py::none(), py::arg("amc_fps") = 120.0,
      py::arg("threads") = 0, py::arg("strict") = false,
      py::arg("joint_map") = py::none(),
      "build(paths, out, **options) -> Index: the same as "
      "Index.build(paths, out=out, **options).");

  m.def(
      "analyze",
      [](const py::object& q, double fps,
         std::optional<std::vector<std::string>> joints,
         std::optional<std::vector<int>> parents, double amc_fps,
         const py::object& joint_map_obj, const py::kwargs& kwargs) {
        const DatabaseOptions options = AnalysisOptionsOf(kwargs);
        const std::optional<JointMap> jm = JointMapOf(joint_map_obj);
        std::shared_ptr<const BodyMotion> body =
            QueryBody(q, fps, joints, parents, amc_fps, jm ? &*jm : nullptr, 0);
        AnalyzedMotion a;
        {
          py::gil_scoped_release release;
          a = AnalyzeMotion(*body, options);
        }
        py::dict d;
        d["fps"] = a.seq.fps;
        d["source_fps"] = body->fps;
        d["num_frames"] = a.seq.num_frames;
        std::vector<std::pair<int, int>> intervals, segments;
        for (const KineticInterval& k : a.intervals) {
          intervals.emplace_back(k.start, k.end);
        }
        for (const FrameRange& s : a.segments) {
          segments.emplace_back(s.start, s.end);
        }
        d["intervals"] = intervals;
        d["segments"] = segments;
        const py::ssize_t dims = a.seq.dims;
        py::array_t<float> features(
            {static_cast<py::ssize_t>(a.seq.num_frames), dims});
        std::memcpy(features.mutable_data(), a.seq.features.data(),
                    a.seq.features.size() * sizeof(float));
        d["features"] = features;
        return d;
      },
      py::arg("q"), py::kw_only(), py::arg("fps") = 0.0,
      py::arg("joints") = py::none(), py::arg("parents") = py::none(),
      py::arg("amc_fps") = 120.0, py::arg("joint_map") = py::none(),
      "analyze(q, *, fps=0, joints=None, parents=None, amc_fps=120, "
      "joint_map=None, **analysis) -> dict\n\n"
      "One motion's analysis (core/analysis.h), as build and query run it: "
      "q as for Index.query; analysis options as for Index.build. Returns "
      "{'fps': feature rate, 'source_fps', 'num_frames': feature frames, "
      "'intervals': [(start, end)] kinetic intervals, 'segments': [(start, "
      "end)] Gaussian segments (feature frames, end exclusive), 'features': "
      "(frames, dims) float32 normalised features}.");

  py::module_ w = m.def_submodule(
      "wire",
      "The FlatBuffers wire (docs/wire.md, adapters/wire/kinematch.fbs): "
      "encode a Frame to send on topic 'frame.<session>', decode what a "
      "service publishes. No flatc or hand-built buffers needed.");
  w.def("encode_frame", &EncodeFrame, py::arg("session"), py::arg("seq"),
        py::arg("fps"), py::arg("positions"), py::arg("skeleton") = py::none(),
        py::arg("capture_time_us") = 0,
        "encode_frame(session, seq, fps, positions, skeleton=None, "
        "capture_time_us=0) -> bytes\n\n"
        "The Envelope{Frame} message for ZeroMQ topic 'frame.' + session "
        "(kinematch.wire.frame_topic). positions: (joints, 3) metres, Y up. "
        "skeleton (send it on a session's first frame and when the rig "
        "changes): a Motion, {'joints': [...], 'parents': [...]} or "
        "(joints, parents). ValueError for NaN or out-of-range positions, "
        "a bad shape, a skeleton that does not fit.");
  w.def("decode", &DecodeEnvelope, py::arg("data"),
        "decode(bytes) -> dict\n\n"
        "Verifies and decodes one Envelope. 'type' is 'frame' (session, seq, "
        "capture_time_us, fps, positions (joints, 3), skeleton or None), "
        "'match_set' (session, seq, capture_time_us, window_first_seq, "
        "window_frames, reason 'periodic'|'interval_closed', matches: "
        "[{motion, label, start, end, distance, confidence (None: unknown), "
        "fps}]), 'session_status' (session, state, reason, detail, seq, "
        "frames_accepted, frames_dropped, suppressed), or 'unknown' "
        "(payload_type, payload_name) for a payload this build does not "
        "read. ValueError for bytes that do not verify.");
  w.def(
      "frame_topic", [](const std::string& s) { return FrameTopic(s); },
      py::arg("session"), "'frame.' + session");
  w.def(
      "match_topic", [](const std::string& s) { return MatchTopic(s); },
      py::arg("session"), "'match.' + session");
  w.def(
      "status_topic", [](const std::string& s) { return StatusTopic(s); },
      py::arg("session"), "'status.' + session");
}
