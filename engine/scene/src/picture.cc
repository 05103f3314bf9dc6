#include "sar/scene/picture.h"

#include <memory>

#include "sar/assets/image.h"
#include "sar/camera/gl_projection.h"

namespace sar {

View PictureView(const Eigen::AlignedBox3f& b) {
  View view;
  view.intrinsics.width = 960, view.intrinsics.height = 720;
  view.intrinsics.fx = view.intrinsics.fy = 1.6 * 960;
  view.intrinsics.cx = 479.5, view.intrinsics.cy = 359.5;
  const Eigen::Vector3d centre = b.center().cast<double>();
  const double distance = 1.1 * b.sizes().norm() * 1.6 + 0.05;
  const Eigen::Vector3d eye = centre + distance * Eigen::Vector3d(0.55, -0.75, 0.62).normalized();
  view.camera_from_workbench = LookAt(eye, centre, {0, 0, 1}).Inverse();
  view.clip = {0.01, 10.0};
  return view;
}

void SaveMeshPicture(SceneRenderer& renderer,
                     const Mesh& mesh,
                     gfx::Shading shading,
                     const Eigen::Vector4f& color,
                     const View& view,
                     const std::string& path) {
  Scene scene;
  SceneObject obj;
  obj.name = "mesh";
  obj.mesh = std::make_shared<const Mesh>(mesh);
  obj.style.shading = shading;
  obj.style.color = color;
  scene.objects.push_back(obj);
  SavePng(path, renderer.Render(scene, view));
}

}  // namespace sar
