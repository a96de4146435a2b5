// Evaluation only: `kinematch eval` and `kinematch bench` grow benchmark
// databases with it; build, query and serve never call it.
// core/variants.h: documented synthetic variants of real motions, used to
// grow a benchmark database past the real data (the paper's "variants" of
// CMU, §7.2). Each variant is a plain BodyMotion; its name is the source
// name plus a suffix: "<name>#mirror", "<name>#speed0.8".
//
//   MirrorLeftRight: reflection in the body's sagittal plane as captured:
//     X is negated in every frame and every l_/r_ joint pair is swapped, so
//     a left-hand raise becomes a right-hand raise (a proper mirror image:
//     bone lengths and heights are unchanged, handedness flips).
//   ResampleSpeed: the motion played `factor` times as fast, at the same
//     frame rate: output frame i samples the source at time i * factor
//     (linear interpolation between neighbouring frames); the output has
//     floor((n - 1) / factor) + 1 frames, so the last sample never
//     extrapolates. factor 0.8 = slower (more frames), 1.25 = faster.
//
// The names are how a benchmark database tells a file's variants apart;
// search itself excludes motions by id (SearchOptions::exclude_motions).
//
// Thread safety: pure functions (MotionsOfFile reads a built database).

#ifndef KINEMATCH_CORE_VARIANTS_H_
#define KINEMATCH_CORE_VARIANTS_H_

#include <string>
#include <vector>

#include "core/motion.h"

namespace kinematch {

class Database;

// The body joint whose left/right counterpart `j` is (itself for the
// pelvis, spine, neck and head).
int MirrorBodyJoint(int j);

BodyMotion MirrorLeftRight(const BodyMotion& motion);

// REQUIRES: factor > 0.
BodyMotion ResampleSpeed(const BodyMotion& motion, double factor);

// "#mirror", "#speed0.8" (factor printed with %g).
std::string MirrorSuffix();
std::string SpeedSuffix(double factor);

// The file a motion name belongs to: the name up to its first '#' (a
// variant "<name>#mirror" belongs to <name>; a plain name to itself).
std::string VariantBase(const std::string& name);

// True when `name` is `file` itself or, with `variants`, one of its
// variants: "<file>#..." (any suffix after a '#' right behind file).
bool IsNameOfFile(const std::string& name, const std::string& file,
                  bool variants);

// The ids of db's motions named by IsNameOfFile(name, file, variants),
// ascending: what a leave-one-out query of `file` excludes
// (SearchOptions::exclude_motions). Scans every motion's name.
std::vector<int> MotionsOfFile(const Database& db, const std::string& file,
                               bool variants);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_VARIANTS_H_
