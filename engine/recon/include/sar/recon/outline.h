#pragma once
// The inspection outline of a part (docs/scanning.md): per-vertex principal curvatures and mean
// curvature of a mesh, its high-curvature regions bright green and the rest very dark blue (what
// the seed made by hand with MeshLab's curvature filter and GIMP), and its sharp feature edges as
// lines for projection. PCL stays in the sources.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::recon {

struct OutlineOptions {
  double radius_m = 0.004;  ///< neighbourhood of the curvature estimate
  double threshold =
      0.08;  ///< max principal curvature (PCA of the neighbours' normals, 0..1) above which a vertex is "edge"
  double max_edge_m = 0.0015;  ///< the mesh is subdivided until no edge is longer (the estimate needs vertices)
  Eigen::Vector4f edge_color{0.1f, 1.0f, 0.1f, 1.0f};     ///< bright green
  Eigen::Vector4f face_color{0.02f, 0.03f, 0.16f, 1.0f};  ///< very dark blue
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<OutlineOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// Per-vertex curvature of a welded, subdivided copy of a mesh.
struct CurvatureMesh {
  MeshPrimitive mesh;         ///< welded and subdivided; colours filled by ColorByCurvature
  std::vector<float> k1, k2;  ///< principal curvatures (k1 >= k2), PCL's estimate
  std::vector<float> mean;    ///< (k1 + k2) / 2
  std::vector<bool> edge;     ///< k1 above the threshold
};

/// Welds the mesh's vertices by position (all primitives, one frame), subdivides it until no edge
/// is longer than `max_edge_m`, and gives area-weighted vertex normals.
MeshPrimitive WeldAndSubdivide(const Mesh& mesh, double max_edge_m);

/// Curvatures and the edge / face classification, with the colours as vertex colours.
CurvatureMesh ComputeOutline(const Mesh& mesh, const OutlineOptions& options);

/// The coloured mesh as a Mesh (one primitive), ready for SaveGlb / SavePly.
Mesh ToMesh(const CurvatureMesh& outline, const std::string& name);

/// The outline as a texture instead of vertex colours: a curvature ramp. Each vertex's u is its
/// max principal curvature over twice the threshold (clamped to 0..1 and mapped onto the texel
/// centres, so the threshold is u = 0.5), and the texture (64 x 4) is very dark blue left of the middle and bright
/// green right of it: viewers draw a crisp boundary inside the triangles, and recolouring the PNG restyles it.
Mesh ToTexturedMesh(const CurvatureMesh& outline, const OutlineOptions& options, const std::string& name);

/// Distance from each point to a mesh's surface: to the nearest of dense area-weighted samples
/// of it (`spacing` apart), along that sample's normal when it is within `spacing` (so the
/// sampling does not add to the distance). For reconstruction accuracy against a true mesh. A
/// point that is not finite is infinitely far; faces with a vertex that is not finite are left out.
std::vector<double> DistancesToMesh(const std::vector<Eigen::Vector3f>& points,
                                    const Mesh& mesh,
                                    double spacing = 0.0005);

/// Area-weighted samples of a mesh's surface with their face normals.
void SampleSurface(const Mesh& mesh,
                   double spacing,
                   std::vector<Eigen::Vector3f>* points,
                   std::vector<Eigen::Vector3f>* normals,
                   uint64_t seed = 1);

}  // namespace sar::recon
