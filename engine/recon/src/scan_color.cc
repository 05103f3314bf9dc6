// The scanner's vertex colours from the colour frames (scan_steps.h).
#include <algorithm>
#include <cmath>

#include "scan_steps.h"

namespace sar::recon::scan {
namespace {

// The colour each view gives a vertex, summed with the weight of how squarely it sees it (w: the
// total weight; 0: unseen).
std::vector<Eigen::Vector4d> SeenColors(const MeshPrimitive& prim,
                                        const std::vector<ColorView>& views,
                                        const PinholeCamera& k,
                                        const ColorCamera& camera) {
  std::vector<Eigen::Vector4d> sum(prim.positions.size(), Eigen::Vector4d::Zero());
  const size_t step = std::max<size_t>(1, views.size() / 24);
  for (size_t c = 0; c < views.size(); c += step) {
    const ColorView& view = views[c];
    const Pose depth_from_object = view.object_from_depth.Inverse();
    const Pose camera_from_object = camera.depth_from_camera.Inverse() * depth_from_object;
    const Image& img = *view.image;
    const PinholeCamera& ck = camera.intrinsics;
    for (size_t v = 0; v < prim.positions.size(); ++v) {
      const Eigen::Vector3d pd = depth_from_object * prim.positions[v].cast<double>();
      if (pd.z() <= 0) continue;
      const Eigen::Vector3d nd = depth_from_object.rotation() * prim.normals[v].cast<double>();
      const double facing = -nd.dot(pd.normalized());
      if (facing < 0.2) continue;
      const Eigen::Vector2d px = k.Project(pd);
      const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
      if (x < 0 || y < 0 || x >= k.width || y >= k.height) continue;
      const uint16_t mm = (*view.part_depth_mm)[static_cast<size_t>(y) * k.width + x];
      if (mm == 0 || std::abs(mm * 0.001 - pd.z()) > 0.006) continue;
      const Eigen::Vector3d pc = camera_from_object * prim.positions[v].cast<double>();
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d q = ck.Project(pc);
      const int qx = static_cast<int>(q.x()), qy = static_cast<int>(q.y());
      if (qx < 0 || qy < 0 || qx >= img.width || qy >= img.height) continue;
      const uint8_t* rgba = img.at(qx, qy);
      sum[v] += facing * Eigen::Vector4d(rgba[0] / 255.0, rgba[1] / 255.0, rgba[2] / 255.0, 1.0);
    }
  }
  return sum;
}

// Unseen vertices (the base, the band the bench crop removed) take their seen neighbours'
// colour, spreading over the mesh a ring at a time (at most `rings`).
void SpreadToUnseen(const MeshPrimitive& prim, std::vector<Eigen::Vector4d>* mean, int rings) {
  for (int ring = 0; ring < rings; ++ring) {
    std::vector<Eigen::Vector4d> grow(mean->size(), Eigen::Vector4d::Zero());
    for (size_t t = 0; t + 2 < prim.indices.size(); t += 3) {
      for (int a = 0; a < 3; ++a) {
        const uint32_t va = prim.indices[t + a];
        if ((*mean)[va].w() > 0) continue;
        for (int b = 1; b < 3; ++b) {
          const uint32_t vb = prim.indices[t + (a + b) % 3];
          if ((*mean)[vb].w() > 0) grow[va] += (*mean)[vb];
        }
      }
    }
    bool any = false;
    for (size_t v = 0; v < mean->size(); ++v) {
      if (grow[v].w() > 0) (*mean)[v] = grow[v] / grow[v].w(), any = true;
    }
    if (!any) break;
  }
}

}  // namespace

void ColorVertices(MeshPrimitive* prim,
                   const std::vector<ColorView>& views,
                   const PinholeCamera& k,
                   const ColorCamera& camera) {
  const std::vector<Eigen::Vector4d> sum = SeenColors(*prim, views, k, camera);
  std::vector<Eigen::Vector4d> mean(sum.size(), Eigen::Vector4d::Zero());
  for (size_t v = 0; v < sum.size(); ++v) {
    if (sum[v].w() > 0) mean[v] = Eigen::Vector4d((sum[v].head<3>() / sum[v].w()).homogeneous());
  }
  SpreadToUnseen(*prim, &mean, 40);
  prim->colors.resize(prim->positions.size());
  for (size_t v = 0; v < sum.size(); ++v) {
    prim->colors[v] =
        mean[v].w() > 0 ? Eigen::Vector4f(mean[v].cast<float>()) : Eigen::Vector4f(0.5f, 0.5f, 0.5f, 1.0f);
  }
}

}  // namespace sar::recon::scan
