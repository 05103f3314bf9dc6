// Makes the demo content in content/demo/: the part meshes (modelled here, so license-clean) and
// the demo projector's calibration file. Run it after changing this file:
//   build/release/apps/sar/make_demo_content --out content/demo
#include <CLI/CLI.hpp>
#include <iostream>

#include "sar/assets/primitives.h"
#include "sar/camera/calibration_file.h"
#include "sar/camera/gl_projection.h"

namespace {

using Eigen::Affine3f;
using Eigen::Vector3f;
using Eigen::Vector4f;

// A gearbox housing, 120 x 80 x 40 mm with a bearing boss and four bolt heads; origin at the
// centre of its base, z up, so it stands on the bench at z = 0.
sar::Mesh GearboxHousing() {
  const Vector4f metal(0.62f, 0.64f, 0.68f, 1.0f), dark(0.35f, 0.36f, 0.40f, 1.0f);
  std::vector<sar::MeshPrimitive> parts;
  parts.push_back(sar::Colored(sar::Transformed(sar::MakeBox({0.12f, 0.08f, 0.04f}),
                                                Affine3f(Eigen::Translation3f(0, 0, 0.02f))), metal));
  parts.push_back(sar::Colored(sar::Transformed(sar::MakeCylinder(0.022f, 0.03f, 64),
                                                Affine3f(Eigen::Translation3f(0.02f, 0, 0.055f))), metal));
  for (float x : {-0.05f, 0.05f}) {
    for (float y : {-0.03f, 0.03f}) {
      parts.push_back(sar::Colored(sar::Transformed(sar::MakeCylinder(0.005f, 0.006f, 6),
                                                    Affine3f(Eigen::Translation3f(x, y, 0.043f))), dark));
    }
  }
  return sar::MakeMesh(std::move(parts), Vector4f::Ones(), "cast aluminium");
}

// A work-area frame to project onto the bench: 300 x 220 mm, 4 mm wide strips, flat on z = 0.
sar::Mesh WorkAreaFrame() {
  const float w = 0.30f, h = 0.22f, t = 0.004f;
  std::vector<sar::MeshPrimitive> strips;
  for (float sy : {-1.0f, 1.0f}) {
    strips.push_back(sar::Transformed(sar::MakeQuad(w + t, t), Affine3f(Eigen::Translation3f(0, sy * h / 2, 0))));
  }
  for (float sx : {-1.0f, 1.0f}) {
    strips.push_back(sar::Transformed(sar::MakeQuad(t, h - t), Affine3f(Eigen::Translation3f(sx * w / 2, 0, 0))));
  }
  return sar::MakeMesh(std::move(strips), Vector4f::Ones(), "projected light");
}

// The demo projector: 1280 x 800, principal point near the bottom edge (as real projectors have
// it), mild barrel distortion, hanging 1.02 m above the bench and tilted towards it.
sar::CalibrationFile DemoProjector() {
  sar::DeviceCalibration p;
  p.name = "projector";
  p.intrinsics.width = 1280;
  p.intrinsics.height = 800;
  p.intrinsics.fx = 1520.0;
  p.intrinsics.fy = 1512.0;
  p.intrinsics.cx = 641.3;
  p.intrinsics.cy = 786.2;
  p.intrinsics.distortion = {-0.03, 0.012, 0.0004, -0.0003, 0.0};
  p.workbench_from_device = sar::LookAt({0.0, -0.42, 1.02}, {0.0, 0.0, 0.0}, {0.0, 1.0, 0.0});
  return {{p}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Makes the demo content (part meshes, demo projector calibration)"};
  std::string out = "content/demo";
  app.add_option("--out", out, "Folder to write into")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  sar::SaveGlb(out + "/gearbox_housing.glb", GearboxHousing());
  sar::SaveGlb(out + "/work_area_frame.glb", WorkAreaFrame());
  sar::SaveCalibrationFile(out + "/projector.yml", DemoProjector());
  std::cout << "wrote gearbox_housing.glb, work_area_frame.glb and projector.yml in " << out << "\n";
  return 0;
}
