// tools/plot/plot.cc: see plot.h.
#include "tools/plot/plot.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "tools/cli/flags.h"

namespace kinematch::tools::plot {

namespace {

using svg::Attr;
using svg::Document;
using svg::Num;

bool WriteFile(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return false;
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  f.close();
  return static_cast<bool>(f);
}

const char* SideColor(int b) {
  const char* name = BodyJointName(b);
  if (name[0] == 'l' && name[1] == '_') return "#2b6cb0";
  if (name[0] == 'r' && name[1] == '_') return "#c53030";
  return "#3a3a3a";
}

}  // namespace

int WriteSvgOrFail(const std::string& path, const Document& doc) {
  if (!WriteFile(path, doc.Finish())) {
    std::fprintf(stderr, "error: cannot write %s: %s\n", path.c_str(),
                 std::strerror(errno));
    return kExitBadInput;
  }
  return kExitOk;
}

std::string Basename(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

std::string Ellipsize(const std::string& s, size_t max_chars) {
  if (s.size() <= max_chars) return s;
  return "..." + s.substr(s.size() - (max_chars - 3));
}

// ---------------------------------------------------------------------------
// Stick figures.

float GroundY(const BodyMotion& body) {
  float g = std::numeric_limits<float>::infinity();
  for (size_t i = 1; i < body.positions.size(); i += 3) {
    g = std::min(g, body.positions[i]);
  }
  return std::isfinite(g) ? g : 0.0f;
}

Pose PoseFromBody(const BodyMotion& body, int frame, float ground_y) {
  frame = std::clamp(frame, 0, body.num_frames - 1);
  const Eigen::Vector3f pelvis = body.joint(frame, kPelvis);
  Eigen::Vector3f left =
      (body.joint(frame, kLHip) - body.joint(frame, kRHip)) +
      (body.joint(frame, kLShoulder) - body.joint(frame, kRShoulder));
  left.y() = 0;
  if (left.norm() < 1e-6f) left = Eigen::Vector3f::UnitX();
  left.normalize();
  // left x up: a body facing +Z has its left on +X.
  const Eigen::Vector3f forward(-left.z(), 0, left.x());
  Pose pose;
  for (int b = 0; b < kBodyJointCount; ++b) {
    const Eigen::Vector3f d = body.joint(frame, b) - pelvis;
    pose.p[b] = Eigen::Vector3f(
        d.dot(left), body.joint(frame, b).y() - ground_y, d.dot(forward));
    pose.valid[b] = true;
  }
  return pose;
}

Pose PoseFromFeatures(const MotionView& seq, FeatureSet set, float root_weight,
                      int frame) {
  frame = std::clamp(frame, 0, seq.num_frames - 1);
  const float* f = seq.feature(frame);
  const float height = root_weight > 0
                           ? f[seq.dims - kRootChannels] / root_weight + 0.06f
                           : 0.55f;
  Pose pose;
  pose.p[kPelvis] = Eigen::Vector3f(0, height, 0);
  pose.valid[kPelvis] = true;
  const std::vector<int>& joints = FeatureJoints(set);
  for (size_t i = 0; i < joints.size(); ++i) {
    pose.p[joints[i]] =
        Eigen::Vector3f(f[3 * i], f[3 * i + 1] + height, f[3 * i + 2]);
    pose.valid[joints[i]] = true;
  }
  return pose;
}

void DrawPose(Document* doc, const Pose& pose, double cx, double base_y,
              double scale, double size, View view) {
  const double a = view == View::kSide    ? 0.0
                   : view == View::kFront ? M_PI / 2
                                          : 0.62;  // ~35 degrees
  const double sa = std::sin(a), ca = std::cos(a);
  auto sx = [&](const Eigen::Vector3f& p) {
    return cx + scale * (p.x() * sa + p.z() * ca);
  };
  auto sy = [&](const Eigen::Vector3f& p) { return base_y - scale * p.y(); };
  // Toward the viewer: (screen right) x up.
  auto depth = [&](const Eigen::Vector3f& p) {
    return -ca * p.x() + sa * p.z();
  };
  struct Bone {
    int a, b;
    double depth;
  };
  std::vector<Bone> bones;
  for (int b = 1; b < kBodyJointCount; ++b) {
    if (!pose.valid[b]) continue;
    int p = BodyJointParent(b);
    while (p >= 0 && !pose.valid[p]) p = BodyJointParent(p);
    if (p < 0) continue;
    bones.push_back({p, b, depth(0.5f * (pose.p[p] + pose.p[b]))});
  }
  std::sort(bones.begin(), bones.end(),
            [](const Bone& x, const Bone& y) { return x.depth < y.depth; });
  const double width = std::max(1.2, 0.022 * size * scale);
  // Ground shadow.
  doc->Raw(
      "<ellipse cx=\"" +
      Num(cx + scale * (pose.p[kPelvis].x() * sa + pose.p[kPelvis].z() * ca)) +
      "\" cy=\"" + Num(base_y) + "\" rx=\"" + Num(0.22 * size * scale) +
      "\" ry=\"" + Num(0.035 * size * scale) +
      "\" fill=\"#000000\" fill-opacity=\"0.08\"/>\n");
  for (const Bone& bone : bones) {
    const bool far = bone.depth < -0.02 * size;
    doc->Line(sx(pose.p[bone.a]), sy(pose.p[bone.a]), sx(pose.p[bone.b]),
              sy(pose.p[bone.b]),
              Attr("stroke", SideColor(bone.b)) + Attr("stroke-width", width) +
                  " stroke-linecap=\"round\"" +
                  (far ? " stroke-opacity=\"0.5\"" : ""));
  }
  for (int b = 0; b < kBodyJointCount; ++b) {
    if (!pose.valid[b] || b == kHead) continue;
    doc->Circle(sx(pose.p[b]), sy(pose.p[b]), width * 0.75,
                Attr("fill", SideColor(b)));
  }
  if (pose.valid[kHead]) {
    doc->Circle(sx(pose.p[kHead]), sy(pose.p[kHead]), 0.06 * size * scale,
                " fill=\"#ffffff\" stroke=\"#3a3a3a\"" +
                    Attr("stroke-width", width * 0.8));
  }
}

std::vector<int> SpreadFrames(int n, int count) {
  std::vector<int> out;
  if (count <= 0 || n <= 0) return out;
  if (count == 1) return {n / 2};
  for (int i = 0; i < count; ++i) {
    out.push_back(static_cast<int>(
        std::lround(static_cast<double>(i) * (n - 1) / (count - 1))));
  }
  return out;
}

void TimeAxis(Document* doc, double x0, double x1, double y, double t1,
              const std::string& label) {
  doc->Line(x0, y, x1, y, Attr("stroke", kInk));
  for (double t : svg::NiceTicks(0, t1, 10)) {
    const double x = x0 + (x1 - x0) * t / t1;
    doc->Line(x, y, x, y + 5, Attr("stroke", kInk));
    doc->Text(x, y + 18, svg::TickLabel(t),
              " text-anchor=\"middle\" font-size=\"11\"" + Attr("fill", kInk));
  }
  doc->Text((x0 + x1) / 2, y + 36, label,
            " text-anchor=\"middle\" font-size=\"12\"" + Attr("fill", kInk));
}

int ReportLoadError(const Status& s) {
  std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
  return kExitBadInput;
}

void DrawSeriesLegend(svg::Document* doc, double x, double top,
                      const std::string& title,
                      const std::vector<LegendEntry>& entries, bool markers) {
  doc->Text(x, top + 4, title,
            " font-size=\"12\" font-weight=\"bold\"" + svg::Attr("fill", kInk));
  for (size_t i = 0; i < entries.size(); ++i) {
    const double y = top + 24 + 20 * i;
    const char* color = svg::Palette(static_cast<int>(i));
    doc->Line(x, y, x + 22, y,
              svg::Attr("stroke", color) + " stroke-width=\"2.2\"");
    if (markers) {
      doc->Circle(x + 11, y, 3.6,
                  " fill=\"#ffffff\"" + svg::Attr("stroke", color) +
                      " stroke-width=\"2\"");
    }
    doc->Text(x + 30, y + 4,
              entries[i].name + "  (" + std::to_string(entries[i].points) + ")",
              " font-size=\"12\"" + svg::Attr("fill", kInk));
  }
}

}  // namespace kinematch::tools::plot
