#pragma once
// Checks of a scanned mesh against what the sensor saw and against the true part, shared by the
// scanner's tests and scan_shapes_bench (docs/scanning.md). None of the scanner's code is used:
// the frames' raw readings and the poses given (the twin's true ones, or the scan's) decide.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"

namespace sar::recon {

/// Vertices (frame X) surface invented where a view saw empty space: at least `margin_m` in front
/// of the reading at its pixel and at each of the pixel's neighbours within `half` pixels, in
/// `votes` of the views or more. View k: its pose x_from_depth[k] and its every reading depth[k].
/// `which`, when given, flags those vertices (1).
size_t CountSeenThrough(const std::vector<Eigen::Vector3f>& vertices,
                        const std::vector<Pose>& x_from_depth,
                        const std::vector<std::vector<uint16_t>>& depth,
                        const PinholeCamera& intrinsics,
                        int half,
                        double margin_m = 0.005,
                        int votes = 2,
                        std::vector<uint8_t>* which = nullptr);

/// Of a true surface's samples (`points`, with outward normals, on `mesh`), those a view from
/// outside sees: from 200 directions spread over the sphere, the mesh's triangles drawn into a
/// 0.2 mm height buffer across the direction, a sample facing it (within 75.5 degrees) is seen
/// when no face lies in front of it at its pixel (but for 0.15 mm, and its own face's slope over
/// the pixel). Its inner faces (a cavity's walls no opening shows, the faces where solids of an
/// assembly meet or lie one inside another) are left out. `which`, when given, flags the outer
/// samples (1).
std::vector<Eigen::Vector3f> OuterSamples(const Mesh& mesh,
                                          const std::vector<Eigen::Vector3f>& points,
                                          const std::vector<Eigen::Vector3f>& normals,
                                          std::vector<uint8_t>* which = nullptr);

}  // namespace sar::recon
