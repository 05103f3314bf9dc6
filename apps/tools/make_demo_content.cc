// Makes the demo content in content/demo/: the part meshes (modelled here, so license-clean) and
// the demo projector's calibration file. Run it after changing this file:
//   build/release/apps/tools/make_demo_content --out content/demo
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <filesystem>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "sar/assets/image.h"
#include "sar/assets/primitives.h"
#include "sar/camera/calibration_file.h"
#include "sar/camera/gl_projection.h"
#include "sar/gfx/platform.h"
#include "sar/scene/scene_renderer.h"

namespace {

using Eigen::Affine3f;
using Eigen::Vector3f;
using Eigen::Vector4f;

// A gearbox housing, 120 x 80 x 40 mm with a bearing boss and four bolt heads; origin at the
// centre of its base, z up, so it stands on the bench at z = 0.
sar::Mesh GearboxHousing() {
  const Vector4f metal(0.62f, 0.64f, 0.68f, 1.0f), dark(0.35f, 0.36f, 0.40f, 1.0f);
  std::vector<sar::MeshPrimitive> parts;
  parts.push_back(sar::Colored(
      sar::Transformed(sar::MakeBox({0.12f, 0.08f, 0.04f}), Affine3f(Eigen::Translation3f(0, 0, 0.02f))), metal));
  parts.push_back(sar::Colored(
      sar::Transformed(sar::MakeCylinder(0.022f, 0.03f, 64), Affine3f(Eigen::Translation3f(0.02f, 0, 0.055f))), metal));
  for (float x : {-0.05f, 0.05f}) {
    for (float y : {-0.03f, 0.03f}) {
      parts.push_back(sar::Colored(
          sar::Transformed(sar::MakeCylinder(0.005f, 0.006f, 6), Affine3f(Eigen::Translation3f(x, y, 0.043f))), dark));
    }
  }
  return sar::MakeMesh(std::move(parts), Vector4f::Ones(), "cast aluminium");
}

// The parts that go on the housing, each with its origin where it sits in the housing's frame
// when assembled (so the assembly is the parts at the identity pose). Millimetre sizes in comments.
const Vector4f kSteel(0.72f, 0.73f, 0.76f, 1.0f), kBrass(0.78f, 0.62f, 0.30f, 1.0f), kBlack(0.2f, 0.2f, 0.22f, 1.0f);
const Eigen::Vector3f kBoss(0.02f, 0.0f, 0.07f);  // top centre of the housing's bearing boss

Affine3f At(float x, float y, float z) { return Affine3f(Eigen::Translation3f(x, y, z)); }

// Bearing: 28 mm outer diameter, 12 mm high, on top of the boss.
sar::Mesh Bearing() {
  std::vector<sar::MeshPrimitive> p;
  p.push_back(sar::Colored(
      sar::Transformed(sar::MakeCylinder(0.014f, 0.012f, 48), At(kBoss.x(), kBoss.y(), kBoss.z() + 0.006f)), kSteel));
  return sar::MakeMesh(std::move(p), Vector4f::Ones(), "bearing steel");
}

// Shaft with its gear: 12 mm shaft, 70 mm long; gear 60 mm across with 20 teeth, 10 mm thick.
sar::Mesh ShaftWithGear() {
  std::vector<sar::MeshPrimitive> p;
  p.push_back(sar::Colored(
      sar::Transformed(sar::MakeCylinder(0.006f, 0.07f, 32), At(kBoss.x(), kBoss.y(), kBoss.z() + 0.035f)), kSteel));
  const float gear_z = kBoss.z() + 0.024f;
  p.push_back(
      sar::Colored(sar::Transformed(sar::MakeCylinder(0.026f, 0.010f, 60), At(kBoss.x(), kBoss.y(), gear_z)), kBrass));
  for (int i = 0; i < 20; ++i) {
    const float a = static_cast<float>(2 * M_PI * i / 20);
    Affine3f t = At(kBoss.x() + 0.028f * std::cos(a), kBoss.y() + 0.028f * std::sin(a), gear_z);
    t.rotate(Eigen::AngleAxisf(a, Eigen::Vector3f::UnitZ()));
    p.push_back(sar::Colored(sar::Transformed(sar::MakeBox({0.006f, 0.005f, 0.010f}), t), kBrass));
  }
  return sar::MakeMesh(std::move(p), Vector4f::Ones(), "shaft and gear");
}

// Cover: a 76 x 76 x 5 mm plate over the gear, on four 20 mm posts, with the breather (a boss
// 16 mm across, 8 mm high) off the middle towards +y: the cover goes on one way only.
sar::Mesh Cover() {
  std::vector<sar::MeshPrimitive> p;
  const float top = kBoss.z() + 0.045f;
  p.push_back(sar::Colored(
      sar::Transformed(sar::MakeBox({0.076f, 0.076f, 0.005f}), At(kBoss.x(), kBoss.y(), top - 0.0025f)), kBlack));
  p.push_back(sar::Colored(
      sar::Transformed(sar::MakeCylinder(0.008f, 0.008f, 32), At(kBoss.x(), kBoss.y() + 0.022f, top + 0.004f)),
      kBlack));
  for (float sx : {-1.0f, 1.0f}) {
    for (float sy : {-1.0f, 1.0f}) {
      p.push_back(sar::Colored(sar::Transformed(sar::MakeCylinder(0.004f, 0.040f, 16),
                                                At(kBoss.x() + sx * 0.032f, kBoss.y() + sy * 0.032f, top - 0.025f)),
                               kBlack));
    }
  }
  return sar::MakeMesh(std::move(p), Vector4f::Ones(), "cover");
}

// Four M5 bolts with hexagon heads (8 mm across, 4 mm high) at the cover's corners.
sar::Mesh Bolts() {
  std::vector<sar::MeshPrimitive> p;
  const float top = kBoss.z() + 0.045f;
  for (float sx : {-1.0f, 1.0f}) {
    for (float sy : {-1.0f, 1.0f}) {
      p.push_back(sar::Colored(sar::Transformed(sar::MakeCylinder(0.0046f, 0.004f, 6),
                                                At(kBoss.x() + sx * 0.032f, kBoss.y() + sy * 0.032f, top + 0.002f)),
                               kSteel));
    }
  }
  return sar::MakeMesh(std::move(p), Vector4f::Ones(), "bolts");
}

// Two loose parts that are not the gearbox's, for the bench the recognizer is measured on
// (docs/recognition.md): each with its origin at the middle of its footprint, standing on z = 0.
// An M12 x 60 hexagon bolt standing on its head: 18 mm across the flats, 7.5 mm high.
sar::Mesh Bolt() {
  std::vector<sar::MeshPrimitive> p;
  p.push_back(sar::Colored(sar::Transformed(sar::MakeCylinder(0.0104f, 0.0075f, 6), At(0, 0, 0.00375f)), kSteel));
  p.push_back(
      sar::Colored(sar::Transformed(sar::MakeCylinder(0.006f, 0.060f, 24), At(0, 0, 0.0075f + 0.030f)), kSteel));
  return sar::MakeMesh(std::move(p), Vector4f::Ones(), "bolt M12x60");
}

// An angle bracket of 4 mm plate, 40 mm wide, its legs 60 mm (on the bench) and 30 mm (up), with
// a gusset 8 mm wide off the middle. Its legs differ by half: with legs of 45 and 40 mm the
// recognizer's bench (docs/recognition.md) read one leg for the other in half of the views.
sar::Mesh Bracket() {
  std::vector<sar::MeshPrimitive> p;
  const Vector4f zinc(0.66f, 0.68f, 0.62f, 1.0f);
  p.push_back(sar::Colored(sar::Transformed(sar::MakeBox({0.040f, 0.060f, 0.004f}), At(0, 0, 0.002f)), zinc));
  p.push_back(sar::Colored(sar::Transformed(sar::MakeBox({0.040f, 0.004f, 0.030f}), At(0, 0.028f, 0.015f)), zinc));
  p.push_back(sar::Colored(sar::Transformed(sar::MakeBox({0.004f, 0.016f, 0.016f}), At(0.010f, 0.018f, 0.012f)), zinc));
  return sar::MakeMesh(std::move(p), Vector4f::Ones(), "angle bracket");
}

sar::Mesh Merge(const std::vector<sar::Mesh>& meshes) {
  std::vector<sar::MeshPrimitive> all;
  for (const sar::Mesh& m : meshes) {
    for (const sar::MeshPrimitive& p : m.primitives) all.push_back(p);
  }
  return sar::MakeMesh(std::move(all), Vector4f::Ones(), "gearbox GB-20");
}

// A view of the bench from the front and above, looking at the housing's origin.
sar::View ProductView(int width, int height, const Eigen::Vector3d& target, double distance) {
  sar::View v;
  v.intrinsics.width = width;
  v.intrinsics.height = height;
  v.intrinsics.fx = v.intrinsics.fy = 1.6 * width;
  v.intrinsics.cx = width / 2.0 - 0.5;
  v.intrinsics.cy = height / 2.0 - 0.5;
  const Eigen::Vector3d eye = target + distance * Eigen::Vector3d(0.55, -0.75, 0.62).normalized();
  v.camera_from_workbench = sar::LookAt(eye, target, {0, 0, 1}).Inverse();
  v.clip = {0.02, 5.0};
  return v;
}

sar::SceneObject Lit(std::shared_ptr<const sar::Mesh> mesh, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  sar::SceneObject o;
  o.mesh = std::move(mesh);
  o.workbench_from_object = sar::Pose(Eigen::Quaterniond::Identity(), offset);
  o.style.shading = sar::gfx::Shading::kLit;
  o.style.ambient = 0.35f;
  return o;
}

// Part pictures for the lesson's image panel, and the assembly animation for its video panel:
// 10 s at 10 fps, 2 s per part descending into place (housing, bearing, shaft, cover, bolts).
void RenderLessonMedia(const std::string& out, const std::vector<std::pair<std::string, sar::Mesh>>& parts) {
  auto platform = sar::gfx::CreatePlatform();
  sar::SceneRenderer renderer(*platform);
  // Black: the projector shows no light there, so only the part shows on the bench.
  const Eigen::Vector4f background(0.0f, 0.0f, 0.0f, 1.0f);
  std::filesystem::create_directories(out + "/images");
  std::filesystem::create_directories(out + "/video");
  std::vector<std::shared_ptr<const sar::Mesh>> meshes;
  for (const auto& [name, mesh] : parts) {
    meshes.push_back(std::make_shared<const sar::Mesh>(mesh));
    const Eigen::AlignedBox3f b = mesh.Bounds();
    sar::Scene scene;
    scene.background = background;
    scene.objects.push_back(Lit(meshes.back()));
    const sar::View view = ProductView(320, 240, b.center().cast<double>(), 3.2 * b.sizes().norm() + 0.05);
    sar::SavePng(out + "/images/" + name + ".png", renderer.Render(scene, view));
  }
  const int fps = 10, width = 320, height = 200;
  cv::VideoWriter writer(out + "/video/assembly.avi",
                         cv::CAP_FFMPEG,
                         cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                         fps,
                         cv::Size(width, height));
  if (!writer.isOpened()) throw std::runtime_error("cannot write " + out + "/video/assembly.avi");
  writer.set(cv::VIDEOWRITER_PROP_QUALITY, 70);
  const sar::View view = ProductView(width, height, {0.02, 0.0, 0.06}, 0.42);
  for (int f = 0; f < 10 * fps; ++f) {
    const double t = static_cast<double>(f) / fps;
    const int stage = static_cast<int>(t / 2.0);              // part `stage` is moving into place
    const double s = std::min(1.0, std::fmod(t, 2.0) / 1.5);  // 1.5 s of motion, then rest
    const double ease = s * s * (3 - 2 * s);
    sar::Scene scene;
    scene.background = background;
    for (int i = 0; i < static_cast<int>(meshes.size()) && i <= stage; ++i) {
      const double lift = i == stage ? 0.12 * (1 - ease) : 0.0;
      scene.objects.push_back(Lit(meshes[i], {0, 0, lift}));
    }
    const sar::Image img = renderer.Render(scene, view);
    cv::Mat rgba(img.height, img.width, CV_8UC4, const_cast<uint8_t*>(img.rgba.data())), bgr;
    cv::cvtColor(rgba, bgr, cv::COLOR_RGBA2BGR);
    writer.write(bgr);
  }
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
  // The demo lesson's parts (content/demo/lesson.yaml) and the finished product.
  std::filesystem::create_directories(out + "/parts");
  const std::vector<std::pair<std::string, sar::Mesh>> parts = {{"housing", GearboxHousing()},
                                                                {"bearing", Bearing()},
                                                                {"shaft", ShaftWithGear()},
                                                                {"cover", Cover()},
                                                                {"bolts", Bolts()}};
  std::vector<sar::Mesh> all;
  for (const auto& [name, mesh] : parts) {
    if (name != "housing") sar::SaveGlb(out + "/parts/" + name + ".glb", mesh);
    all.push_back(mesh);
  }
  sar::SaveGlb(out + "/parts/gearbox_assembled.glb", Merge(all));
  sar::SaveGlb(out + "/parts/bolt.glb", Bolt());
  sar::SaveGlb(out + "/parts/bracket.glb", Bracket());
  RenderLessonMedia(out, parts);
  std::cout << "wrote the part meshes, projector.yml, images/ and video/assembly.avi in " << out << "\n";
  return 0;
}
