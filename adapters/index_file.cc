#include "adapters/index_file.h"

#include <array>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <type_traits>
#include <unistd.h>
#include <vector>

#include "core/kmeans_tree.h"

namespace kinematch {

namespace {

constexpr char kMagic[8] = {'K', 'M', 'I', 'N', 'D', 'E', 'X', '\0'};
constexpr size_t kHeaderSize = 32;

// --- writing ---------------------------------------------------------------

class Writer {
 public:
  explicit Writer(std::string* out) : out_(out) {}
  template <typename T>
  void Pod(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_->append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void String(const std::string& s) {
    Pod<uint32_t>(static_cast<uint32_t>(s.size()));
    out_->append(s);
  }
  template <typename T>
  void Vector(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    Pod<uint64_t>(v.size());
    out_->append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void Vec3(const Eigen::Vector3f& v) {
    Pod(v.x());
    Pod(v.y());
    Pod(v.z());
  }

 private:
  std::string* out_;
};

// --- reading ---------------------------------------------------------------

// Bounds-checked reader over the payload. Every failure records the byte
// offset and what was being read; later reads are no-ops.
class Reader {
 public:
  Reader(const char* data, size_t size, std::string name)
      : data_(data), size_(size), name_(std::move(name)) {}

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  void Fail(const std::string& what) {
    if (!ok()) return;
    std::ostringstream s;
    s << name_ << ": corrupt index at payload byte " << pos_ << ": " << what;
    error_ = s.str();
  }

  template <typename T>
  T Pod(const char* what) {
    T v{};
    if (!ok()) return v;
    if (size_ - pos_ < sizeof(T)) {
      Fail(std::string("truncated reading ") + what);
      return v;
    }
    std::memcpy(&v, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string String(const char* what) {
    const uint32_t n = Pod<uint32_t>(what);
    if (!ok()) return {};
    if (size_ - pos_ < n) {
      Fail(std::string("string length past the end reading ") + what);
      return {};
    }
    std::string s(data_ + pos_, n);
    pos_ += n;
    return s;
  }
  template <typename T>
  std::vector<T> Vector(const char* what, uint64_t expect = UINT64_MAX) {
    const uint64_t n = Pod<uint64_t>(what);
    if (!ok()) return {};
    if (expect != UINT64_MAX && n != expect) {
      std::ostringstream s;
      s << what << " has " << n << " elements, expected " << expect;
      Fail(s.str());
      return {};
    }
    if (n > (size_ - pos_) / sizeof(T)) {
      Fail(std::string("array length past the end reading ") + what);
      return {};
    }
    std::vector<T> v(n);
    std::memcpy(v.data(), data_ + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return v;
  }
  Eigen::Vector3f Vec3(const char* what) {
    const float x = Pod<float>(what), y = Pod<float>(what), z = Pod<float>(what);
    return Eigen::Vector3f(x, y, z);
  }
  // A count that must fit in the bytes left given a minimum element size.
  uint32_t Count(const char* what, size_t min_element_bytes) {
    const uint32_t n = Pod<uint32_t>(what);
    if (ok() && min_element_bytes > 0 &&
        n > (size_ - pos_) / min_element_bytes) {
      Fail(std::string("count past the end reading ") + what);
      return 0;
    }
    return n;
  }
  bool AtEnd() const { return pos_ == size_; }

 private:
  const char* data_;
  size_t size_;
  size_t pos_ = 0;
  std::string name_;
  std::string error_;
};

void WriteArc(Writer* w, const ArcFeature& a) {
  w->Vec3(a.normal);
  w->Vec3(a.u);
  w->Vec3(a.v);
  w->Vec3(a.center);
  w->Pod(a.radius);
  w->Pod(a.sphere_radius);
  w->Vec3(a.p_start);
  w->Vec3(a.p_end);
  w->Pod(a.theta_start);
  w->Pod(a.theta_end);
  w->Pod(a.rms_error);
  w->Vector(a.knot_frames);
  w->Vector(a.knot_thetas);
}

ArcFeature ReadArc(Reader* r) {
  ArcFeature a;
  a.normal = r->Vec3("arc normal");
  a.u = r->Vec3("arc u");
  a.v = r->Vec3("arc v");
  a.center = r->Vec3("arc centre");
  a.radius = r->Pod<float>("arc radius");
  a.sphere_radius = r->Pod<float>("arc sphere radius");
  a.p_start = r->Vec3("arc p_start");
  a.p_end = r->Vec3("arc p_end");
  a.theta_start = r->Pod<float>("arc theta_start");
  a.theta_end = r->Pod<float>("arc theta_end");
  a.rms_error = r->Pod<float>("arc rms");
  a.knot_frames = r->Vector<int>("arc knot frames");
  a.knot_thetas = r->Vector<float>("arc knot angles", a.knot_frames.size());
  return a;
}

void WriteOptions(Writer* w, const DatabaseOptions& o) {
  w->Pod<int32_t>(static_cast<int32_t>(o.normalize.feature_set));
  w->Pod(o.normalize.fps);
  w->Pod(o.normalize.root_weight);
  w->Pod(o.ki.tau);
  w->Pod<int32_t>(o.ki.min_frames);
  w->Pod<int32_t>(o.ki.max_frames);
  w->Pod<uint8_t>(o.ki.refine_with_lm ? 1 : 0);
  w->Pod(o.segment_range);
  w->Pod(o.segment_min_seconds);
  w->Pod(o.segment_sigma_floor);
  w->Pod<int32_t>(o.tree_branching);
  w->Pod<int32_t>(o.tree_leaf_size);
  w->Pod<int32_t>(static_cast<int32_t>(o.index_unit));
  w->Pod(o.interval_max_seconds);
}

DatabaseOptions ReadOptions(Reader* r) {
  DatabaseOptions o;
  const int32_t set = r->Pod<int32_t>("feature set");
  if (r->ok() && (set < 0 || set > static_cast<int32_t>(FeatureSet::kAll))) {
    r->Fail("unknown feature set " + std::to_string(set));
  }
  o.normalize.feature_set = static_cast<FeatureSet>(set);
  o.normalize.fps = r->Pod<double>("feature fps");
  o.normalize.root_weight = r->Pod<float>("root weight");
  o.ki.tau = r->Pod<double>("tau");
  o.ki.min_frames = r->Pod<int32_t>("KI min frames");
  o.ki.max_frames = r->Pod<int32_t>("KI max frames");
  o.ki.refine_with_lm = r->Pod<uint8_t>("KI refine flag") != 0;
  o.segment_range = r->Pod<double>("segment range");
  o.segment_min_seconds = r->Pod<double>("segment min seconds");
  o.segment_sigma_floor = r->Pod<double>("segment sigma floor");
  o.tree_branching = r->Pod<int32_t>("tree branching");
  o.tree_leaf_size = r->Pod<int32_t>("tree leaf size");
  const int32_t unit = r->Pod<int32_t>("index unit");
  if (r->ok() && unit != 0 && unit != 1) {
    r->Fail("unknown index unit " + std::to_string(unit));
  }
  o.index_unit = static_cast<DatabaseOptions::IndexUnit>(unit);
  o.interval_max_seconds = r->Pod<double>("interval max seconds");
  std::string error;
  if (r->ok() && !o.IsValid(&error)) r->Fail("options: " + error);
  return o;
}

void WriteMotion(Writer* w, const MotionInfo& info, const AnalyzedMotion& m) {
  w->String(info.name);
  w->String(info.label);
  w->Pod(info.source_fps);
  w->Pod<int32_t>(info.source_frames);
  w->Pod(m.seq.fps);
  w->Pod<int32_t>(m.seq.num_frames);
  w->Pod(m.seq.body_size);
  w->Pod(m.seq.source_fps);
  w->Vector(m.seq.features);
  w->Pod<uint32_t>(static_cast<uint32_t>(m.intervals.size()));
  for (const KineticInterval& ki : m.intervals) {
    w->Pod<int32_t>(ki.start);
    w->Pod<int32_t>(ki.end);
    for (const ArcFeature& a : ki.arcs) WriteArc(w, a);
  }
  w->Pod<uint32_t>(static_cast<uint32_t>(m.segments.size()));
  for (const SegmentRange& s : m.segments) {
    w->Pod<int32_t>(s.start);
    w->Pod<int32_t>(s.end);
  }
}

bool ReadMotion(Reader* r, const DatabaseOptions& o, MotionInfo* info,
                AnalyzedMotion* m) {
  info->name = r->String("motion name");
  info->label = r->String("motion label");
  info->source_fps = r->Pod<double>("source fps");
  info->source_frames = r->Pod<int32_t>("source frames");
  m->seq.fps = r->Pod<double>("feature fps");
  m->seq.num_frames = r->Pod<int32_t>("feature frames");
  m->seq.body_size = r->Pod<float>("body size");
  m->seq.source_fps = r->Pod<double>("source fps");
  m->seq.dims = o.normalize.dims();
  m->seq.num_tracks = o.normalize.num_joints();
  if (r->ok() && (m->seq.num_frames < 0 || !(info->source_fps > 0))) {
    r->Fail("motion '" + info->name + "' has bad frame counts or rate");
    return false;
  }
  m->seq.features = r->Vector<float>(
      "features", static_cast<uint64_t>(m->seq.num_frames) * m->seq.dims);
  const size_t arc_min = 23 * sizeof(float) + 2 * sizeof(uint64_t);
  const uint32_t ni =
      r->Count("interval count", 8 + arc_min * m->seq.num_tracks);
  m->intervals.resize(ni);
  for (uint32_t i = 0; i < ni && r->ok(); ++i) {
    KineticInterval& ki = m->intervals[i];
    ki.start = r->Pod<int32_t>("interval start");
    ki.end = r->Pod<int32_t>("interval end");
    if (r->ok() && !(0 <= ki.start && ki.start < ki.end &&
                     ki.end <= m->seq.num_frames)) {
      r->Fail("interval " + std::to_string(i) + " of '" + info->name +
              "' is outside its frames");
    }
    ki.arcs.resize(m->seq.num_tracks);
    for (ArcFeature& a : ki.arcs) a = ReadArc(r);
  }
  const uint32_t ns = r->Count("segment count", 8);
  m->segments.resize(ns);
  for (uint32_t s = 0; s < ns && r->ok(); ++s) {
    m->segments[s].start = r->Pod<int32_t>("segment start");
    m->segments[s].end = r->Pod<int32_t>("segment end");
    if (r->ok() && !(0 <= m->segments[s].start &&
                     m->segments[s].start < m->segments[s].end &&
                     m->segments[s].end <= m->seq.num_frames)) {
      r->Fail("segment " + std::to_string(s) + " of '" + info->name +
              "' is outside its frames");
    }
  }
  if (!r->ok()) return false;
  ComputeSummaries(m);
  return true;
}

}  // namespace

uint32_t Crc32(const void* data, size_t size) {
  // Slicing-by-8 (Intel's method): eight table lookups per 8 bytes, the same
  // values as the bytewise reflected CRC-32 (zlib's crc32). The index is
  // verified whole on every load, so this runs at load time on every byte.
  static const auto tables = [] {
    std::array<std::array<uint32_t, 256>, 8> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[0][i] = c;
    }
    for (uint32_t i = 0; i < 256; ++i) {
      for (int s = 1; s < 8; ++s) {
        t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFF];
      }
    }
    return t;
  }();
  uint32_t crc = 0xFFFFFFFFu;
  const auto* p = static_cast<const unsigned char*>(data);
  while (size >= 8) {
    uint32_t lo, hi;
    std::memcpy(&lo, p, 4);
    std::memcpy(&hi, p + 4, 4);
    lo ^= crc;  // little-endian hosts (x86-64, aarch64)
    crc = tables[7][lo & 0xFF] ^ tables[6][(lo >> 8) & 0xFF] ^
          tables[5][(lo >> 16) & 0xFF] ^ tables[4][lo >> 24] ^
          tables[3][hi & 0xFF] ^ tables[2][(hi >> 8) & 0xFF] ^
          tables[1][(hi >> 16) & 0xFF] ^ tables[0][hi >> 24];
    p += 8;
    size -= 8;
  }
  while (size-- > 0) crc = tables[0][(crc ^ *p++) & 0xFF] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFu;
}

Status SerializeIndex(const Database& db, std::string* out) {
  if (!db.has_index()) return Status::InvalidArgument("database has no index");
  std::string payload;
  Writer w(&payload);
  WriteOptions(&w, db.options());
  w.Pod<uint32_t>(static_cast<uint32_t>(db.num_motions()));
  for (int id = 0; id < db.num_motions(); ++id) {
    WriteMotion(&w, db.info(id), db.motion(id));
  }
  const KMeansTree& tree = *db.tree();
  w.Pod<int32_t>(tree.dim());
  w.Vector(tree.nodes());
  w.Vector(tree.centroids());
  w.Vector(tree.permutation());
  w.Vector(tree.points());

  out->clear();
  out->append(kMagic, sizeof(kMagic));
  Writer h(out);
  h.Pod<uint32_t>(kIndexFormatVersion);
  h.Pod<uint32_t>(0);
  h.Pod<uint64_t>(payload.size());
  h.Pod<uint32_t>(Crc32(payload.data(), payload.size()));
  h.Pod<uint32_t>(0);
  out->append(payload);
  return Status::Ok();
}

StatusOr<std::unique_ptr<Database>> ParseIndex(const std::string& bytes,
                                               const std::string& name) {
  if (bytes.size() < sizeof(kMagic) ||
      std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return Status::Corruption(name + ": not a kinematch index (bad magic)");
  }
  if (bytes.size() < kHeaderSize) {
    return Status::Corruption(name + ": index header truncated (" +
                              std::to_string(bytes.size()) + " of " +
                              std::to_string(kHeaderSize) + " bytes)");
  }
  uint32_t version, flags, crc;
  uint64_t size;
  std::memcpy(&version, bytes.data() + 8, 4);
  std::memcpy(&flags, bytes.data() + 12, 4);
  std::memcpy(&size, bytes.data() + 16, 8);
  std::memcpy(&crc, bytes.data() + 24, 4);
  if (version != kIndexFormatVersion) {
    return Status::NotSupported(name + ": index format version " +
                                std::to_string(version) + ", this build reads " +
                                std::to_string(kIndexFormatVersion) +
                                " (rebuild the index)");
  }
  if (size != bytes.size() - kHeaderSize) {
    return Status::Corruption(
        name + ": index payload is " + std::to_string(bytes.size() - kHeaderSize) +
        " bytes, header says " + std::to_string(size) + " (truncated?)");
  }
  const char* payload = bytes.data() + kHeaderSize;
  if (Crc32(payload, size) != crc) {
    return Status::Corruption(name + ": index checksum mismatch");
  }
  Reader r(payload, size, name);
  const DatabaseOptions options = ReadOptions(&r);
  if (!r.ok()) return Status::Corruption(r.error());
  auto db = std::make_unique<Database>(options);
  const uint32_t n = r.Count("motion count", 40);
  for (uint32_t i = 0; i < n && r.ok(); ++i) {
    MotionInfo info;
    AnalyzedMotion m;
    if (!ReadMotion(&r, options, &info, &m)) break;
    db->Add(std::move(info), std::move(m));
  }
  const int32_t dims = r.Pod<int32_t>("tree dims");
  auto nodes = r.Vector<KMeansTreeNode>("tree nodes");
  auto centroids = r.Vector<float>("tree centroids");
  auto permutation = r.Vector<int>("tree permutation");
  auto points = r.Vector<float>("tree points");
  if (!r.ok()) return Status::Corruption(r.error());
  if (!r.AtEnd()) return Status::Corruption(name + ": trailing bytes in index");
  if (dims != options.normalize.dims()) {
    return Status::Corruption(name + ": tree dimension " + std::to_string(dims) +
                              " does not match the features' " +
                              std::to_string(options.normalize.dims()));
  }
  auto tree = std::make_unique<KMeansTree>();
  Status s = tree->FromArrays(dims, std::move(nodes), std::move(centroids),
                              std::move(permutation), std::move(points));
  if (!s.ok()) return s.WithPrefix(name);
  if (tree->num_points() != db->total_units()) {
    return Status::Corruption(name + ": tree holds " +
                              std::to_string(tree->num_points()) +
                              " units, the motions " +
                              std::to_string(db->total_units()));
  }
  db->SetTree(std::move(tree));
  return db;
}

Status SaveIndex(const Database& db, const std::string& path) {
  std::string bytes;
  Status s = SerializeIndex(db, &bytes);
  if (!s.ok()) return s;
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return Status::IoError(tmp + ": cannot open for writing");
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.flush();
    if (!f) {
      std::remove(tmp.c_str());
      return Status::IoError(tmp + ": write failed");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return Status::IoError(path + ": cannot rename the new index into place");
  }
  return Status::Ok();
}

StatusOr<std::unique_ptr<Database>> LoadIndex(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return Status::NotFound(path + ": cannot open index");
  std::string bytes;
  if (std::fseek(f, 0, SEEK_END) == 0) {
    const long size = std::ftell(f);
    if (size > 0) bytes.resize(static_cast<size_t>(size));
    std::rewind(f);
  }
  const size_t got = bytes.empty() ? 0 : std::fread(bytes.data(), 1, bytes.size(), f);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) return Status::IoError(path + ": read failed");
  bytes.resize(got);
  return ParseIndex(bytes, path);
}

}  // namespace kinematch
