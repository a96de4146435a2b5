// core/variants.cc: mirrored and speed-resampled variants (see variants.h).
#include "core/variants.h"

#include <cmath>
#include <cstdio>
#include <cstring>

#include "core/database.h"

namespace kinematch {

int MirrorBodyJoint(int j) {
  const char* name = BodyJointName(j);
  if (name[0] != 'l' && name[0] != 'r') return j;
  if (name[1] != '_') return j;
  char other[64];
  std::snprintf(other, sizeof(other), "%c%s", name[0] == 'l' ? 'r' : 'l',
                name + 1);
  for (int k = 0; k < kBodyJointCount; ++k) {
    if (std::strcmp(BodyJointName(k), other) == 0) return k;
  }
  return j;
}

BodyMotion MirrorLeftRight(const BodyMotion& motion) {
  int partner[kBodyJointCount];
  for (int j = 0; j < kBodyJointCount; ++j) partner[j] = MirrorBodyJoint(j);
  BodyMotion out;
  out.fps = motion.fps;
  out.num_frames = motion.num_frames;
  out.positions.resize(motion.positions.size());
  for (int f = 0; f < motion.num_frames; ++f) {
    const float* in =
        motion.positions.data() + static_cast<size_t>(f) * kBodyJointCount * 3;
    float* o =
        out.positions.data() + static_cast<size_t>(f) * kBodyJointCount * 3;
    for (int j = 0; j < kBodyJointCount; ++j) {
      const float* p = in + 3 * partner[j];
      o[3 * j + 0] = -p[0];
      o[3 * j + 1] = p[1];
      o[3 * j + 2] = p[2];
    }
  }
  return out;
}

BodyMotion ResampleSpeed(const BodyMotion& motion, double factor) {
  BodyMotion out;
  out.fps = motion.fps;
  const int n = motion.num_frames;
  if (n <= 0 || !(factor > 0)) return out;
  const int m = static_cast<int>(std::floor((n - 1) / factor + 1e-9)) + 1;
  const size_t stride = kBodyJointCount * 3;
  out.num_frames = m;
  out.positions.resize(static_cast<size_t>(m) * stride);
  for (int i = 0; i < m; ++i) {
    const double t = i * factor;
    int a = static_cast<int>(std::floor(t));
    if (a > n - 1) a = n - 1;
    const int b = a + 1 < n ? a + 1 : a;
    const float w = static_cast<float>(t - a);
    const float* pa = motion.positions.data() + a * stride;
    const float* pb = motion.positions.data() + b * stride;
    float* o = out.positions.data() + i * stride;
    for (size_t k = 0; k < stride; ++k) o[k] = pa[k] + w * (pb[k] - pa[k]);
  }
  return out;
}

std::string MirrorSuffix() { return "#mirror"; }

std::string VariantBase(const std::string& name) {
  return name.substr(0, name.find('#'));
}

bool IsNameOfFile(const std::string& name, const std::string& file,
                  bool variants) {
  if (name == file) return true;
  const size_t n = file.size();
  return variants && name.size() > n && name[n] == '#' &&
         name.compare(0, n, file) == 0;
}

std::vector<int> MotionsOfFile(const Database& db, const std::string& file,
                               bool variants) {
  std::vector<int> ids;
  for (int id = 0; id < db.num_motions(); ++id) {
    if (IsNameOfFile(db.info(id).name, file, variants)) ids.push_back(id);
  }
  return ids;
}

std::string SpeedSuffix(double factor) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "#speed%g", factor);
  return buf;
}

}  // namespace kinematch
