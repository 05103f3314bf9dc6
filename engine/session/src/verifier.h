#pragma once
// The runtime's judge of a step's evidence (docs/verification.md; lesson::Evidence): the depth
// frames of the last settle time, pooled, checked for each part the step asks for at its place
// (tracking::PlacementCheck), the hand in a bin's zone for a pick. Private to the session module:
// tracking types stay out of its public headers.

#include <deque>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "sar/lesson/lesson.h"
#include "sar/rig/rig.h"
#include "sar/sensing/frames.h"
#include "sar/session/session.h"
#include "sar/tracking/placement.h"

namespace sar::session {

using Verdict = EvidenceVerdict;

class StepVerifier {
 public:
  /// Prepares the models of the lesson's parts with meshes (cached in `cache_dir`).
  StepVerifier(const lesson::Lesson& lesson, const rig::Rig& rig, const std::string& cache_dir);

  /// A depth frame of the current step: kept for pooling, and every `every` frames the step's
  /// evidence is checked. `poses`: the tracked parts' poses (the assembly's base); the others
  /// stand where the lesson says. Returns true with a new verdict in *out.
  bool Add(const DepthFrame& frame, int step, const std::map<std::string, Pose>& poses, Verdict* out);
  /// The step has changed: the frames of the last one are dropped; a confirmed part stays where
  /// it was found (it is now part of the assembly).
  void OnStepChange();
  void Confirmed(const Verdict& v);
  /// The bins the hand has entered at this step since the last call (those a pick asks for, and
  /// those the step's parts come from): each once a step.
  std::vector<std::string> TakePicks();

 private:
  Verdict Judge(const lesson::Evidence& e, const std::map<std::string, Pose>& poses, bool search);
  Pose WhereItGoes(const lesson::Evidence& e, const std::map<std::string, Pose>& poses) const;

  const lesson::Lesson& lesson_;
  tracking::PlacementCheck check_;
  rig::Rig rig_;
  std::map<std::string, tracking::PlacementCandidate> models_;  ///< the lesson's parts with meshes
  std::map<std::string, Pose> assembled_;                       ///< parts confirmed in place, where they were found
  std::deque<DepthFrame> frames_;
  int step_ = -1;
  int since_check_ = 0;
  int held_ = 0;  ///< checks in a row whose evidence held
  double last_search_s_ = -1e9;
  std::map<std::string, tracking::PlacementReading> last_;  ///< per part: the last reading that found one
  std::map<std::string, bool> picked_;
  std::vector<std::string> new_picks_;
  std::map<std::string, std::vector<float>> bin_base_;  ///< per bin, per ray: the height at the step's first frame ///<
                                                        ///< bins the hand entered at this step
  std::vector<const lesson::Evidence*> step_parts_;     ///< the step's parts at a pose
  std::vector<std::pair<size_t, Eigen::Vector3f>> rays_;  ///< every other pixel each way: index, ray (z = 1)
};

}  // namespace sar::session
