#include "sar/recon/fusion.h"

#include <opencv2/core.hpp>
#include <opencv2/rgbd/volume.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include "sar/core/error.h"

namespace sar::recon {

void FusionOptions::Check() const {
  SAR_CHECK_MSG(voxel_m > 0 && truncation_m > voxel_m && max_weight > 0 && max_depth_m > 0 && !region.isEmpty(),
                "fusion options");
}

struct TsdfFusion::Impl {
  PinholeCamera k;
  FusionOptions o;
  cv::Ptr<cv::kinfu::Volume> volume;
  std::vector<Eigen::Vector3f> rays;
  std::vector<Pose> poses;  ///< of the fused frames
  cv::kinfu::Intr intr;
};

namespace {
cv::Matx44f ToCv(const Pose& p) {
  cv::Matx44f m;
  const Eigen::Matrix4d x = p.Matrix();
  for (int a = 0; a < 4; ++a) {
    for (int b = 0; b < 4; ++b) m(a, b) = static_cast<float>(x(a, b));
  }
  return m;
}
}  // namespace

TsdfFusion::TsdfFusion(const PinholeCamera& k, FusionOptions o) : impl_(std::make_unique<Impl>()) {
  o.Check();
  impl_->k = k, impl_->o = o;
  impl_->intr = cv::kinfu::Intr(static_cast<float>(k.fx), static_cast<float>(k.fy), static_cast<float>(k.cx),
                                static_cast<float>(k.cy));
  // A hash of 16^3-voxel units: only the units near a surface exist.
  impl_->volume = cv::kinfu::makeVolume(cv::kinfu::VolumeType::HASHTSDF, static_cast<float>(o.voxel_m), cv::Matx44f::eye(),
                                        0.25f, static_cast<float>(o.truncation_m), o.max_weight,
                                        static_cast<float>(o.max_depth_m), cv::Vec3i(16, 16, 16));
  impl_->rays.resize(static_cast<size_t>(k.width) * k.height, Eigen::Vector3f::Zero());
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x) {
      if (auto r = k.Undistort(k.NormalizedFromPixel({x, y}))) {
        impl_->rays[static_cast<size_t>(y) * k.width + x] = Eigen::Vector3f(static_cast<float>(r->x()), static_cast<float>(r->y()), 1.0f);
      }
    }
  }
}

TsdfFusion::~TsdfFusion() = default;

int TsdfFusion::Integrate(const DepthFrame& f, const Pose& object_from_depth) {
  Impl& m = *impl_;
  if (f.width != m.k.width || f.height != m.k.height || f.depth_mm.size() != m.rays.size()) {
    throw InputError({"", 0, 0, ""}, "a depth frame of another size than the sensor's (" + std::to_string(f.width) + "x" +
                                         std::to_string(f.height) + ")");
  }
  const auto t0 = std::chrono::steady_clock::now();
  // Segmentation: keep the readings inside the scan region (above the support, around the part).
  const Eigen::Matrix3f r = object_from_depth.RotationMatrix().cast<float>();
  const Eigen::Vector3f t = object_from_depth.translation().cast<float>();
  const Eigen::AlignedBox3f region = m.o.region.cast<float>();
  cv::Mat depth(f.height, f.width, CV_32F, cv::Scalar(0));
  int kept = 0;
  for (size_t i = 0; i < m.rays.size(); ++i) {
    const uint16_t mm = f.depth_mm[i];
    if (mm == 0 || m.rays[i].z() == 0) continue;
    const Eigen::Vector3f p = r * (m.rays[i] * (mm * 0.001f)) + t;
    if (!region.contains(p)) continue;
    depth.at<float>(static_cast<int>(i / f.width), static_cast<int>(i % f.width)) = mm;
    ++kept;
  }
  m.volume->integrate(depth, 1000.0f, ToCv(object_from_depth), m.intr, frames_);
  m.poses.push_back(object_from_depth);
  ++frames_;
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return kept;
}

SurfacePoints TsdfFusion::Raycast(const Pose& object_from_depth) const { return RaycastScaled(object_from_depth, 1.0); }

SurfacePoints TsdfFusion::RaycastScaled(const Pose& object_from_depth, double scale) const {
  const Impl& m = *impl_;
  cv::Mat points, normals;
  const cv::kinfu::Intr scaled(static_cast<float>(m.k.fx * scale), static_cast<float>(m.k.fy * scale),
                               static_cast<float>((m.k.cx + 0.5) * scale - 0.5), static_cast<float>((m.k.cy + 0.5) * scale - 0.5));
  m.volume->raycast(ToCv(object_from_depth), scaled,
                    cv::Size(static_cast<int>(m.k.width * scale), static_cast<int>(m.k.height * scale)), points, normals);
  SurfacePoints s;
  for (int y = 0; y < points.rows; ++y) {
    for (int xx = 0; xx < points.cols; ++xx) {
      const cv::Vec4f p = points.at<cv::Vec4f>(y, xx), n = normals.at<cv::Vec4f>(y, xx);
      const Eigen::Vector3f pe(p[0], p[1], p[2]), ne(n[0], n[1], n[2]);
      if (!pe.allFinite() || !ne.allFinite() || pe.isZero()) continue;
      s.points.push_back(pe);
      s.normals.push_back(ne.normalized());
    }
  }
  return s;
}

SurfacePoints TsdfFusion::Surface() const {
  // The surface as raycast from every pose a frame was fused from, merged one point per voxel
  // (the volume's own fetchPointsNormals gives a surface inflated by about the truncation
  // distance: measured 6 mm on every side of the housing, while its raycasts lie within 0.8 mm
  // (median) of the true mesh).
  std::unordered_map<int64_t, std::pair<Eigen::Vector3f, Eigen::Vector3f>> cells;
  const float inv = static_cast<float>(1.0 / impl_->o.voxel_m);
  // At most 16 of them, evenly spread, at half resolution (a full-resolution raycast costs ~0.6 s
  // on 2 cores; at 0.5 m half-resolution rays are still 1.8 mm apart, about a voxel).
  const size_t step = std::max<size_t>(1, (impl_->poses.size() + 15) / 16);
  for (size_t k = 0; k < impl_->poses.size(); k += step) {
    const Pose& pose = impl_->poses[k];
    const SurfacePoints r = RaycastScaled(pose, 0.5);
    for (size_t i = 0; i < r.points.size(); ++i) {
      const Eigen::Vector3f w = (pose * r.points[i].cast<double>()).cast<float>();
      const Eigen::Vector3f n = (pose.RotationMatrix() * r.normals[i].cast<double>()).cast<float>();
      const Eigen::Vector3f g = w * inv;
      const int64_t key = ((static_cast<int64_t>(std::floor(g.x())) + (1 << 20)) << 42) |
                          ((static_cast<int64_t>(std::floor(g.y())) + (1 << 20)) << 21) |
                          (static_cast<int64_t>(std::floor(g.z())) + (1 << 20));
      cells.try_emplace(key, w, n);
    }
  }
  SurfacePoints s;
  for (const auto& [key, pn] : cells) {
    s.points.push_back(pn.first);
    s.normals.push_back(pn.second);
  }
  return s;
}

}  // namespace sar::recon
