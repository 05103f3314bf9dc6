#include "sar/session/outline_check.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include "sar/core/options.h"
#include "sar/gfx/platform.h"
#include "sar/rig/projector_view.h"
#include "sar/scene/scene_renderer.h"

namespace sar::session {

const OptionTable<OutlineCheckOptions>& OutlineCheckOptions::Table() {
  using O = OutlineCheckOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("every_s", &O::every_s, Range::AtLeast(0))
                                          .Add("flood", &O::flood, Range::Between(0.05, 0.95))
                                          .Add("search_mm", &O::search_mm, Range::Between(0.5, 100))
                                          .Add("min_pixels", &O::min_pixels, Range::AtLeast(1))
                                          .Add("min_matched", &O::min_matched, Range::Between(0, 1));
  return table;
}
bool OutlineCheckOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void OutlineCheckOptions::Check() const { Table().Check(*this); }

struct OutlineCheck::Impl {
  OutlineCheckOptions o;
  View projector, camera;
  SceneRenderer projector_renderer, camera_renderer;  // one each: their targets keep their sizes
  Impl(const rig::Rig& rig, gfx::Platform& platform, const OutlineCheckOptions& options)
      : o(options),
        projector(rig::ProjectorView(rig)),
        camera{rig.camera.intrinsics, rig.camera.workbench_from_device.Inverse(), {0.05, 5.0}},
        projector_renderer(platform),
        camera_renderer(platform) {}
};

OutlineCheck::OutlineCheck(const rig::Rig& rig, gfx::Platform& platform, OutlineCheckOptions options) {
  options.Check();
  impl_ = std::make_unique<Impl>(rig, platform, options);
}

OutlineCheck::~OutlineCheck() = default;

namespace {

cv::Mat Channel(const Image& img, int c) {
  cv::Mat rgba(img.height, img.width, CV_8UC4, const_cast<uint8_t*>(img.rgba.data())), out;
  cv::extractChannel(rgba, out, c);
  return out;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

OutlineReading OutlineCheck::Measure(const CaptureFn& capture,
                                     const std::shared_ptr<const Mesh>& mesh,
                                     double scale,
                                     const Pose& workbench_from_part) {
  Impl& m = *impl_;
  OutlineReading r;
  // The projector's two frames: the flood, and the flood with the outline's green added.
  Scene outline;
  SceneObject part;
  part.name = "checked part";
  part.mesh = mesh;
  part.workbench_from_object = workbench_from_part;
  part.scale = scale;
  part.style.shading = gfx::Shading::kOutline;
  part.style.color = {0, 1, 0, 1};
  part.style.use_vertex_colors = false;
  part.style.use_textures = false;
  outline.objects.push_back(part);
  const Image lines = m.projector_renderer.Render(outline, m.projector);
  // Three projector pixels wide (the renderer's lines are one): the camera sees it clearly, and
  // its centre line is the outline's.
  cv::Mat line_green = Channel(lines, 1);
  cv::dilate(line_green, line_green, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  const auto grey = static_cast<uint8_t>(std::lround(255 * m.o.flood));
  Image flood(lines.width, lines.height), lit(lines.width, lines.height);
  for (size_t i = 0; i < flood.rgba.size(); i += 4) {
    flood.rgba[i] = flood.rgba[i + 1] = flood.rgba[i + 2] = grey;
    flood.rgba[i + 3] = lit.rgba[i + 3] = 255;
    lit.rgba[i] = lit.rgba[i + 2] = grey;
    lit.rgba[i + 1] = std::max(grey, line_green.data[i / 4]);
  }
  const Image flood_shot = capture(flood), lit_shot = capture(lit);

  // Where the part should be in the camera (the believed pose): its silhouette, grown by the
  // search distance for the edges and by 2 px for the outline's light on its rim.
  Scene fill = outline;
  fill.objects[0].style.shading = gfx::Shading::kUnlit;
  fill.objects[0].style.color = {1, 1, 1, 1};
  const Image silhouette = m.camera_renderer.Render(fill, m.camera);
  const Eigen::Vector3d centre_in_camera =
      m.camera.camera_from_workbench * (workbench_from_part * (scale * mesh->Bounds().center().cast<double>()));
  if (centre_in_camera.z() <= 0) {
    r.reason = "the part is behind the camera";
    return r;
  }
  r.mm_per_px = 1000.0 * centre_in_camera.z() / m.camera.intrinsics.fx;
  const double search_px = m.o.search_mm / r.mm_per_px;
  cv::Mat on_part = Channel(silhouette, 0) > 127, near_part;
  cv::dilate(on_part, near_part, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
  cv::Mat edge_zone;
  const int grow = 2 * static_cast<int>(std::ceil(search_px)) + 1;
  cv::dilate(on_part, edge_zone, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(grow, grow)));

  // The work is done around the part alone, at kUp times the camera's resolution: a distance in
  // whole pixels (0.8 mm on the demo rig) is too coarse for an error of a millimetre.
  constexpr int kUp = 4;
  const cv::Rect roi = cv::boundingRect(edge_zone);
  if (roi.area() == 0) {
    r.reason = "the part is not in the camera's view";
    return r;
  }
  auto up = [&](const cv::Mat& image, int interpolation) {
    cv::Mat out;
    cv::resize(image(roi), out, cv::Size(), kUp, kUp, interpolation);
    return out;
  };
  // The outline's light: the green the second frame added, above a third of its brightest.
  cv::Mat g0, g1, added;
  Channel(flood_shot, 1).convertTo(g0, CV_32F);
  Channel(lit_shot, 1).convertTo(g1, CV_32F);
  cv::Mat added_up = up(g1 - g0, cv::INTER_LINEAR), near_up = up(near_part, cv::INTER_NEAREST);
  double most = 0;
  cv::minMaxLoc(added_up, nullptr, &most, nullptr, nullptr, near_up);
  if (most < 12) {
    r.reason = "no outline light seen on the part";
    return r;
  }
  cv::Mat light = (added_up > std::max(12.0, most / 3)) & near_up, centre;
  cv::ximgproc::thinning(light, centre, cv::ximgproc::THINNING_GUOHALL);

  // The part's edges in the flood's shot: Canny on its grey, near where the part should be.
  cv::Mat gray, edges;
  cv::Mat rgba(flood_shot.height, flood_shot.width, CV_8UC4, const_cast<uint8_t*>(flood_shot.rgba.data()));
  cv::cvtColor(rgba, gray, cv::COLOR_RGBA2GRAY);
  cv::Mat gray_up = up(gray, cv::INTER_CUBIC);
  cv::GaussianBlur(gray_up, gray_up, cv::Size(0, 0), 1.0 * kUp);
  cv::Canny(gray_up, edges, 15.0 / kUp, 45.0 / kUp, 3, true);
  edges &= up(edge_zone, cv::INTER_NEAREST);
  cv::Mat distance;
  cv::distanceTransform(edges == 0, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);

  std::vector<double> matched_mm;
  for (int y = 0; y < centre.rows; ++y) {
    for (int x = 0; x < centre.cols; ++x) {
      if (!centre.at<uint8_t>(y, x)) continue;
      const float d = distance.at<float>(y, x) / kUp;
      r.centre_line.emplace_back(roi.x + (x + 0.5f) / kUp - 0.5f, roi.y + (y + 0.5f) / kUp - 0.5f);
      r.distance_px.push_back(d);
      if (d <= search_px) matched_mm.push_back(d * r.mm_per_px);
    }
  }
  r.pixels = static_cast<int>(r.centre_line.size());
  if (r.pixels < m.o.min_pixels) {
    r.reason = "the outline is seen on the part at " + std::to_string(r.pixels) + " pixels only";
    return r;
  }
  r.matched = static_cast<double>(matched_mm.size()) / r.pixels;
  if (!matched_mm.empty()) {
    r.median_mm = Quantile(matched_mm, 0.5);
    r.p95_mm = Quantile(matched_mm, 0.95);
    r.max_mm = *std::max_element(matched_mm.begin(), matched_mm.end());
  }
  if (r.matched < m.o.min_matched) {
    r.reason = "the outline lies more than " + std::to_string(m.o.search_mm) + " mm from the part's edges";
    return r;
  }
  r.valid = true;
  return r;
}

}  // namespace sar::session
