#include "adapters/motion_io.h"

#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <vector>

namespace kinematch {
namespace {

std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return ext;
}

// Appends `value` in the shortest form that reads back as the same double.
void AppendNumber(double value, std::string* out) {
  if (value == 0) value = 0;  // no "-0"
  char buffer[32];
  auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  if (ec != std::errc()) {
    out->append("0");
    return;
  }
  out->append(buffer, static_cast<size_t>(end - buffer));
}

Status CheckMotion(const Motion& motion) {
  const Skeleton& sk = motion.skeleton;
  const int n = sk.num_joints();
  if (n == 0) return Status::InvalidArgument("motion has no joints");
  if (static_cast<int>(sk.parents.size()) != n) {
    return Status::InvalidArgument("skeleton parents/names size mismatch");
  }
  if (sk.parents[0] != -1) {
    return Status::InvalidArgument("joint 0 must be the root");
  }
  for (int j = 1; j < n; ++j) {
    if (sk.parents[j] < 0 || sk.parents[j] >= j) {
      return Status::InvalidArgument("joint " + sk.names[j] +
                                     " does not follow its parent (or is a "
                                     "second root)");
    }
  }
  for (const std::string& name : sk.names) {
    if (name.empty() || name.find_first_of(" \t\r\n{}") != std::string::npos) {
      return Status::InvalidArgument("joint name '" + name +
                                     "' cannot be written to BVH");
    }
  }
  if (motion.num_frames < 0 ||
      motion.positions.size() !=
          static_cast<size_t>(motion.num_frames) * n * 3) {
    return Status::InvalidArgument("positions size is not frames x joints x 3");
  }
  if (!(motion.fps > 0)) return Status::InvalidArgument("fps must be > 0");
  return Status::Ok();
}

constexpr double kCmPerMetre = 100.0;

// Rest offsets in metres: the skeleton's, else the first frame's.
std::vector<Eigen::Vector3d> RestOffsets(const Motion& motion) {
  const Skeleton& sk = motion.skeleton;
  const int n = sk.num_joints();
  std::vector<Eigen::Vector3d> offsets(n, Eigen::Vector3d::Zero());
  const bool have_offsets = static_cast<int>(sk.offsets.size()) == n;
  for (int j = 0; j < n; ++j) {
    if (have_offsets) {
      offsets[j] = sk.offsets[j].cast<double>();
    } else if (motion.num_frames > 0) {
      offsets[j] = motion.joint(0, j).cast<double>();
      if (j > 0) offsets[j] -= motion.joint(0, sk.parents[j]).cast<double>();
    }
  }
  return offsets;
}

// Appends the HIERARCHY of a position-only BVH (3 position channels a
// joint, an End Site under each leaf) to *out; returns the joints in the
// order they are written, which is the order of each frame's values.
// Depth-first writing: file order must nest children inside parents, and
// parents[j] < j does not make the index order a depth-first order.
std::vector<int> AppendHierarchy(const Skeleton& sk,
                                 const std::vector<Eigen::Vector3d>& offsets,
                                 std::string* out) {
  const int n = sk.num_joints();
  std::vector<std::vector<int>> children(n);
  for (int j = 1; j < n; ++j) children[sk.parents[j]].push_back(j);
  std::vector<int> file_order;  // joint written k-th
  file_order.reserve(n);
  auto indent = [&](size_t depth) { out->append(depth * 2, ' '); };
  // Opening of joint `j` at `depth`.
  auto open = [&](int j, size_t depth) {
    indent(depth);
    *out += depth == 0 ? "ROOT " : "JOINT ";
    *out += sk.names[j];
    *out += '\n';
    indent(depth);
    *out += "{\n";
    indent(depth + 1);
    *out += "OFFSET";
    for (int k = 0; k < 3; ++k) {
      *out += ' ';
      AppendNumber(offsets[j][k] * kCmPerMetre, out);
    }
    *out += '\n';
    indent(depth + 1);
    *out += "CHANNELS 3 Xposition Yposition Zposition\n";
    if (children[j].empty()) {
      indent(depth + 1);
      *out += "End Site\n";
      indent(depth + 1);
      *out += "{\n";
      indent(depth + 2);
      *out += "OFFSET 0 0 0\n";
      indent(depth + 1);
      *out += "}\n";
    }
    file_order.push_back(j);
  };
  struct Item {
    int joint;
    size_t next_child;
  };
  std::vector<Item> stack;
  stack.push_back({0, 0});
  *out += "HIERARCHY\n";
  open(0, 0);
  while (!stack.empty()) {
    Item& top = stack.back();
    if (top.next_child < children[top.joint].size()) {
      const int child = children[top.joint][top.next_child++];
      open(child, stack.size());
      stack.push_back({child, 0});
    } else {
      stack.pop_back();
      indent(stack.size());
      *out += "}\n";
    }
  }
  return file_order;
}

// Appends the MOTION section: each joint's position relative to its parent
// (the root's relative to its rest offset), in centimetres.
void AppendFrames(const Motion& motion,
                  const std::vector<Eigen::Vector3d>& offsets,
                  const std::vector<int>& file_order, std::string* out) {
  const Skeleton& sk = motion.skeleton;
  *out += "MOTION\nFrames: ";
  *out += std::to_string(motion.num_frames);
  *out += "\nFrame Time: ";
  AppendNumber(1.0 / motion.fps, out);
  *out += '\n';
  for (int f = 0; f < motion.num_frames; ++f) {
    const float* p = motion.frame(f);
    for (size_t k = 0; k < file_order.size(); ++k) {
      const int j = file_order[k];
      const int parent = sk.parents[j];
      for (int c = 0; c < 3; ++c) {
        const double base =
            parent < 0 ? offsets[j][c] : static_cast<double>(p[3 * parent + c]);
        if (k > 0 || c > 0) *out += ' ';
        AppendNumber((static_cast<double>(p[3 * j + c]) - base) * kCmPerMetre,
                     out);
      }
    }
    *out += '\n';
  }
}

// Atomic replace: writes a temporary beside the target, then renames it.
Status WriteFileAtomically(const std::string& path, const std::string& bytes) {
  const std::string temp = path + ".tmp." + std::to_string(::getpid());
  std::FILE* file = std::fopen(temp.c_str(), "wb");
  if (file == nullptr) {
    return Status::IoError(
        temp + ": cannot create: " + std::generic_category().message(errno));
  }
  const size_t written = std::fwrite(bytes.data(), 1, bytes.size(), file);
  const bool flushed = std::fflush(file) == 0;
  const bool closed = std::fclose(file) == 0;
  if (written != bytes.size() || !flushed || !closed) {
    std::remove(temp.c_str());
    return Status::IoError(temp + ": write failed");
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(temp.c_str());
    return Status::IoError(path + ": cannot rename the temporary file: " +
                           std::generic_category().message(err));
  }
  return Status::Ok();
}

}  // namespace

bool LoadOptions::IsValid(std::string* error) const {
  if (read_frames < 0) {
    *error = "read_frames must be >= 0 (0: every frame)";
    return false;
  }
  AmcOptions amc;
  amc.fps = amc_fps;
  if (!amc.IsValid(error)) return false;
  return bvh.IsValid(error);
}

StatusOr<Motion> LoadMotionFile(const std::string& path,
                                const LoadOptions& options) {
  if (std::string e; !options.IsValid(&e)) {
    return Status::InvalidArgument(path + ": " + e);
  }
  const std::string ext = LowerExtension(path);
  if (ext == ".bvh") {
    BvhOptions bvh = options.bvh;
    if (options.read_frames > 0) bvh.read_frames = options.read_frames;
    return ReadBvhFile(path, bvh);
  }
  if (ext == ".amc") {
    AmcOptions amc;
    amc.fps = options.amc_fps;
    amc.read_frames = options.read_frames;
    return ReadAmcFile(path, options.asf_path, amc);
  }
  return Status::NotSupported(path + ": unknown motion file type '" + ext +
                              "' (expected .bvh or .amc)");
}

Status WriteBvhPositions(const Motion& motion, const std::string& path) {
  Status s = CheckMotion(motion);
  if (!s.ok()) return s.WithPrefix(path);
  const int n = motion.skeleton.num_joints();
  const std::vector<Eigen::Vector3d> offsets = RestOffsets(motion);
  std::string out;
  out.reserve(static_cast<size_t>(motion.num_frames) * n * 3 * 12 + n * 128);
  const std::vector<int> file_order =
      AppendHierarchy(motion.skeleton, offsets, &out);
  AppendFrames(motion, offsets, file_order, &out);
  return WriteFileAtomically(path, out);
}

}  // namespace kinematch
