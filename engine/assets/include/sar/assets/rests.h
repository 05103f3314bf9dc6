#pragma once
// The ways a rigid part can lie on a flat bench: the recognizer's rests (which way up a part in a
// bin may lie), the scanner's choice of how to turn a part over between two passes, and the
// twin's operator setting it down (docs/scanning.md, "Two passes").
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "sar/assets/mesh.h"

namespace sar {

struct BenchRest {
  Eigen::Vector3d down;  ///< the direction in the part's frame that points down, onto the bench
  double share = 0;      ///< of all directions, the share that roll down into this rest
};

/// The ways a part whose surface is `points` and whose centre of mass is `centre` can lie on a
/// flat bench: the down directions (3000 spread evenly over the sphere) in which the height of
/// the centre over the bench is least, each against all directions within 8 degrees, with the
/// share of all directions that roll down into it (how often a dropped part lands so) at least
/// `min_share`, most likely first.
std::vector<BenchRest> BenchRests(const std::vector<Eigen::Vector3f>& points,
                                  const Eigen::Vector3d& centre,
                                  double min_share = 0.03);

/// `down` (a rest's, within 8 degrees of it) settled onto the face the part stands on: the normal
/// of the plane fitted to the points near the lowest along it, the window closing from the 8
/// degrees' rise across the part to 1 mm, while those span a face; else `down` as it is (a part
/// on an edge or a point).
Eigen::Vector3d SettledDown(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& down);

/// The least turn that lays a part with `down` (its frame) pointing along -z; when `down` is
/// nearer up than level, half a turn about x first (upside down as TurnedOver turns it).
Eigen::Quaterniond LaidWithDown(const Eigen::Vector3d& down);

/// The centroid of the volume a closed triangle mesh bounds (signed tetrahedra); the mean of its
/// vertices when it bounds none.
Eigen::Vector3d VolumeCentroid(const MeshPrimitive& mesh);

}  // namespace sar
