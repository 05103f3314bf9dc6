#pragma once
// CAD files: STEP (AP203, AP214, AP242) and IGES, read through Open CASCADE's XDE readers, which
// keep the assembly tree with its instance names, colours, units and placements. Each part is
// tessellated to a chordal deviation and an angle given in millimetres and degrees; a closed
// solid gives a closed mesh. Results are cached by the file's content and the settings.
//
// Open CASCADE runs in a child process bounded in time: a file it loops or crashes on gives an
// InputError naming the file, never a hung or dead caller. Its types stay in src/cad.cc.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"

namespace sar {

struct CadOptions {
  /// The largest distance allowed between the mesh and the true surface (chordal deviation).
  double deviation_mm = 0.1;
  /// The largest angle between the normals of neighbouring segments along a curve.
  double angle_deg = 15.0;
  /// Metres per unit of the file's numbers, where the CAD tool wrote a wrong unit (a part drawn
  /// in centimetres, saved as millimetres: 0.01). 0: the unit the file says.
  double unit_m = 0.0;
  /// Reading and tessellating stop after this long (Open CASCADE can take very long on a bad file).
  double timeout_s = 120.0;
  /// Where results are kept ("": DefaultCacheDir() + "/cad"); `use_cache` false reads afresh.
  std::string cache_dir;
  bool use_cache = true;
};

/// One node of the assembly tree: an instance of a part (a leaf) or of a sub-assembly.
struct CadNode {
  std::string name;     ///< the instance's name (the product's name where the instance has none)
  std::string product;  ///< the name of the part or sub-assembly it is an instance of
  int parent = -1;      ///< index into CadAssembly::nodes; -1 for a top-level shape
  std::vector<int> children;
  Eigen::Isometry3d parent_from_node = Eigen::Isometry3d::Identity();    ///< metres
  Eigen::Isometry3d assembly_from_node = Eigen::Isometry3d::Identity();  ///< metres
  int shape = -1;  ///< leaves: index into CadAssembly::shapes (instances of one part share it)
  bool has_color = false;
  Eigen::Vector4f color = Eigen::Vector4f(0.7f, 0.7f, 0.72f, 1.0f);  ///< the instance's or its part's colour
};

/// The tessellation of one part, in the part's own frame, metres.
struct CadShape {
  std::string product;
  Mesh mesh;  ///< one primitive per colour; per-face vertices (normals of the true surface)
  int solids = 0;
  int faces = 0;
  bool closed = false;  ///< every edge of the welded mesh has two triangles
  /// The largest distance measured between the mesh and the true surface (triangle middles and
  /// edge midpoints against the surface there), mm; within CadOptions::deviation_mm.
  double deviation_mm = 0;
};

struct CadAssembly {
  std::string source;  ///< the file
  std::string format;  ///< "STEP" or "IGES"
  std::string unit;    ///< the length unit the file says ("millimetre", "inch", ...)
  double unit_m = 0;   ///< metres per unit of the file's numbers, as used (the file's or CadOptions::unit_m)
  std::vector<CadNode> nodes;
  std::vector<CadShape> shapes;
  std::vector<std::string> warnings;
  double read_s = 0;  ///< reading and transferring the file (on a cache hit: the first time's)
  double mesh_s = 0;  ///< tessellating
  bool from_cache = false;

  /// The leaves (part instances) in the tree's order, depth first.
  std::vector<int> Leaves() const;
  /// The node's path from the top: "gearbox/shaft_assy/bearing_2".
  std::string Path(int node) const;
  size_t TriangleCount() const;
  /// Every part instance in the assembly frame: one mesh, metres (materials keep the colours).
  Mesh Flatten() const;
  /// One part instance in its own frame (its shape's mesh, with its instance colour).
  Mesh PartMesh(int node) const;
};

/// Whether `path` names a file LoadCad reads (.step .stp .p21 .iges .igs, any case).
bool IsCadFile(const std::string& path);

/// Reads and tessellates a STEP or IGES file. Throws InputError naming the file when it is
/// missing, empty, truncated or not STEP/IGES, holds no surface, is implausibly sized for its
/// unit (under 0.1 mm or over 20 m across: almost always a wrong unit, see CadOptions::unit_m),
/// or takes longer than the timeout.
CadAssembly LoadCad(const std::string& path, const CadOptions& options = {});

/// The length unit's name for `unit_m` ("mm", "cm", "m", "in", "ft") or the number of metres.
std::string CadUnitName(double unit_m);
/// Metres per unit for a name: mm, cm, dm, m, in (inch), ft (foot), um. 0 for an unknown name.
double CadUnitMetres(const std::string& name);

}  // namespace sar
