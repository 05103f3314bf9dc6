// sar outline: the inspection outline of a part's mesh (docs/scanning.md): high-curvature regions
// bright green, the rest very dark blue, as vertex colours in GLB and PLY, with pictures of it
// and of its sharp feature edges (the edge-line mode, as projected).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "commands.h"
#include "sar/assets/image.h"
#include "sar/camera/gl_projection.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/gfx/platform.h"
#include "sar/recon/outline.h"
#include "sar/scene/picture.h"
#include "sar/scene/scene_renderer.h"

namespace sar::app {
namespace {

class OutlineCommand final : public Command {
 public:
  explicit OutlineCommand(CLI::App& app) {
    cli = app.add_subcommand("outline", "Make the inspection outline of a part's mesh (curvature colours, edge lines)");
    cli->footer(
        "Writes OUT/outline.glb and OUT/outline.ply (vertex colours: green where the surface bends more than\n"
        "--threshold, very dark blue elsewhere), OUT/outline_texture.glb (the same as a curvature-ramp texture),\n"
        "OUT/outline.png and outline_texture.png (pictures of both), OUT/edges.png (its sharp feature edges as lines, "
        "as the projector\n"
        "draws them) and OUT/edges.ply (those lines: vertex and edge elements).\n"
        "Example: sar outline content/demo/gearbox_housing.glb --out out/outline");
    cli->add_option("mesh", mesh_, "The part's mesh (glTF, PLY, OBJ, STL, ...)")->required();
    cli->add_option("-o,--out", out_, "Folder to write")->capture_default_str();
    cli->add_option("--scale", scale_, "Mesh units -> metres (0.001 for millimetres)")->capture_default_str();
    cli->add_option("--radius", o_.radius_m, "Curvature neighbourhood, metres")->capture_default_str();
    cli->add_option("--threshold", o_.threshold, "Max principal curvature (0..1) above which a vertex is green")
        ->capture_default_str();
    cli->add_option("--max-edge", o_.max_edge_m, "Subdivide until no edge is longer, metres")->capture_default_str();
  }

  int Run() override {
    Mesh mesh = LoadMesh(mesh_);
    if (scale_ != 1.0) {
      for (MeshPrimitive& p : mesh.primitives) {
        for (auto& v : p.positions) v *= static_cast<float>(scale_);
      }
    }
    const recon::CurvatureMesh out = recon::ComputeOutline(mesh, o_);
    const Mesh coloured = recon::ToMesh(out, mesh_ + " (outline)");
    MakeFolder(out_, "--out");
    SaveGlb(out_ + "/outline.glb", coloured);
    const Mesh textured = recon::ToTexturedMesh(out, o_, mesh_ + " (outline, texture)");
    SaveGlb(out_ + "/outline_texture.glb", textured);
    SavePly(out_ + "/outline.ply", coloured);
    // The edge-line mode as a file: sharp feature edges as line segments (PLY vertex + edge
    // elements, metres), for a projector overlay or another tool.
    const std::vector<Eigen::Vector3f> lines = FeatureEdges(mesh);
    {
      std::ostringstream os;
      os << "ply\nformat ascii 1.0\ncomment sar outline: feature edges of " << mesh_ << "\nelement vertex "
         << lines.size() << "\nproperty float x\nproperty float y\nproperty float z\nelement edge " << lines.size() / 2
         << "\nproperty int vertex1\nproperty int vertex2\nend_header\n";
      os.precision(9);
      for (const auto& v : lines) os << v.x() << " " << v.y() << " " << v.z() << "\n";
      for (size_t i = 0; i + 1 < lines.size(); i += 2) os << i << " " << i + 1 << "\n";
      WriteFileAtomically(out_ + "/edges.ply", os.str());
    }
    const size_t green = static_cast<size_t>(std::count(out.edge.begin(), out.edge.end(), true));
    std::printf("sar outline: %zu vertices, %zu triangles; %zu (%.0f %%) green (max curvature > %.3f within %.1f mm)\n",
                out.mesh.positions.size(),
                out.mesh.indices.size() / 3,
                green,
                100.0 * green / out.mesh.positions.size(),
                o_.threshold,
                1000 * o_.radius_m);
    // Pictures: from the front and above, the part filling the frame.
    auto platform = gfx::CreatePlatform();
    SceneRenderer renderer(*platform);
    const View view = PictureView(coloured.Bounds());
    SaveMeshPicture(renderer, coloured, gfx::Shading::kUnlit, Eigen::Vector4f::Ones(), view, out_ + "/outline.png");
    SaveMeshPicture(
        renderer, textured, gfx::Shading::kUnlit, Eigen::Vector4f::Ones(), view, out_ + "/outline_texture.png");
    SaveMeshPicture(renderer, mesh, gfx::Shading::kOutline, {0.1f, 1.0f, 0.1f, 1.0f}, view, out_ + "/edges.png");
    std::printf("sar outline: %zu feature edges\n", lines.size() / 2);
    std::printf(
        "sar outline: wrote %s/outline.glb, outline_texture.glb, outline.ply, outline.png, outline_texture.png, "
        "edges.png, edges.ply\n",
        out_.c_str());
    return 0;
  }

 private:
  std::string mesh_, out_ = "out/outline";
  double scale_ = 1.0;
  recon::OutlineOptions o_;
};

}  // namespace

std::unique_ptr<Command> AddOutlineCommand(CLI::App& app) { return std::make_unique<OutlineCommand>(app); }

}  // namespace sar::app
