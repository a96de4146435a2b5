// adapters/joint_map.h: which joint of a rig is each canonical Body joint.
//
// MapToBody finds, for every Body joint (core/motion.h), the index of the
// skeleton joint that plays its part, so that motions of different rigs can
// be compared through ExtractBody.
//
// Two tables are tried in turn; the first that finds all 19 joints wins.
//  1. Acclaim ASF rigs (HDM05, CMU), whose points are bone END points:
//     pelvis = root, lower_back = lowerback, chest = upperback (its end is
//     where the thorax starts, like the Chest joint of BVH rigs; thorax ends
//     at the neck base), neck = lowerneck, head = upperneck (skull base),
//     l_shoulder = lclavicle, l_elbow = lhumerus, l_wrist = lradius,
//     l_hip = lhipjoint, l_knee = lfemur, l_ankle = ltibia, l_toe = lfoot.
//  2. BVH rigs by joint name, compared after normalising: lower case, any
//     prefix up to a ':' dropped ("mixamorig:Hips"), a "CC_Base_" prefix
//     dropped, '_', ' ', '-' and '.' removed; a side is "left"/"l" before or
//     after the base name ("LeftArm", "L_Thigh", "UpperArm_L"). Candidates
//     in order of preference, covering Bandai-Namco, the CMU Reallusion rig,
//     Mixamo and mocapbank:
//       pelvis      hips, hip, pelvis
//       lower_back  spine, waist, lowerback, abdomen, spine1, spine01, chest
//       chest       chest2, spine2, spine02, upperchest, chest, spine1
//       neck        neck, necktwist01, neck1, lowerneck
//       head        head (the skull base in every rig here)
//       shoulder    upperarm, arm, shoulder   (a clavicle is not a shoulder)
//       elbow       forearm, lowerarm, elbow
//       wrist       hand, wrist
//       hip         upleg, upperleg, thigh, hip
//       knee        leg, lowerleg, calf, knee, shin
//       ankle       foot, ankle
//       toe         toebase, toes, toe, ball; a rig without a toe joint
//                   (mocapbank) uses its ankle for the toe: the toe then
//                   carries no information, but it is where the foot ends.
//     Every body joint must get a different skeleton joint (mocapbank's
//     Chest becomes lower_back because Chest2 is its chest).
// Otherwise the result is Status::NotFound listing the missing body joints.
//
// Thread safety: pure function.

#ifndef KINEMATCH_ADAPTERS_JOINT_MAP_H_
#define KINEMATCH_ADAPTERS_JOINT_MAP_H_

#include <string>
#include <vector>

#include "core/motion.h"
#include "core/status.h"

namespace kinematch {

// mapping[b] = skeleton joint index of Body joint b, for all
// kBodyJointCount joints.
StatusOr<std::vector<int>> MapToBody(const Skeleton& skeleton);

// The normalised form used for matching: "mixamorig:LeftArm" -> "leftarm",
// "CC_Base_L_Thigh" -> "lthigh", "UpperArm_L" -> "upperarml".
std::string NormaliseJointName(const std::string& name);

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_JOINT_MAP_H_
