#include "sar/lesson/top_view.h"

#include <algorithm>
#include <cmath>

#include "bench_geometry.h"
#include "canvas.h"
#include "sar/camera/gl_projection.h"
#include "sar/text/text.h"

namespace sar::lesson {
namespace {

using detail::Corners;
using detail::Label;
using detail::Line;
using detail::Polygon;
using detail::Put;
using detail::Rgb;

// The picture's colours (RGB 0..255).
const Rgb kGrid10 = {34, 34, 34}, kGrid100 = {72, 72, 72};
const Rgb kProjector = {0, 200, 255}, kDepth = {255, 150, 0}, kMark = {255, 40, 40};
const Rgb kAxisX = {255, 70, 70}, kAxisY = {70, 255, 70}, kLabel = {235, 235, 235};

// The virtual camera far above the bench: a pinhole this high sees the bench nearly
// orthographically (a part 0.2 m tall is drawn 1 % larger at its top).
constexpr double kHeightM = 20.0;

}  // namespace

Image RenderTopView(LessonComposer& composer,
                    const Lesson& lesson,
                    const StepState& state,
                    const BenchViews& views,
                    SceneRenderer& renderer,
                    const TopViewOptions& options,
                    TopViewReport* report) {
  SAR_CHECK_MSG(views.projector, "RenderTopView needs the projector's view");
  SAR_CHECK_MSG(state.step >= 0 && state.step < static_cast<int>(lesson.steps.size()), "step " << state.step);
  const Step& step = lesson.steps[state.step];
  constexpr double kFarM = 4.0;  // footprints are cut off this far along a device's axis
  const std::vector<Eigen::Vector2d> lit = BenchFootprint(*views.projector, kFarM);
  const std::vector<Eigen::Vector2d> seen = views.depth
                                                ? BenchFootprint(*views.depth, std::min(kFarM, views.depth->clip.far_m))
                                                : std::vector<Eigen::Vector2d>{};

  // The area shown: the projector's light and everything the lesson places (the depth sensor
  // usually sees much more of the bench plane than matters).
  Eigen::AlignedBox2d box;
  for (const auto& p : lit) box.extend(p);
  box.extend(Eigen::Vector2d::Zero());
  for (const Panel& p : lesson.panels)
    for (const auto& c : Corners(p.placement)) box.extend(c.head<2>());
  for (const Button& b : lesson.buttons)
    for (const auto& c : Corners(b.placement)) box.extend(c.head<2>());
  for (const Part& p : lesson.parts) box.extend(p.workbench_from_part.translation().head<2>());
  for (const Highlight& h : step.highlights)
    for (const auto& c : detail::HighlightPoints(lesson, h)) box.extend(c.head<2>());
  const Eigen::Vector2d margin = Eigen::Vector2d::Constant(options.margin_mm / 1000);
  box = Eigen::AlignedBox2d(box.min() - margin, box.max() + margin)
            .intersection(Eigen::AlignedBox2d(Eigen::Vector2d(-kFarM, -kFarM), Eigen::Vector2d(kFarM, kFarM)));
  const Eigen::Vector2d size_mm = box.sizes() * 1000;
  const double ppm = std::min(options.px_per_mm, options.max_side_px / size_mm.maxCoeff());

  View top;
  top.intrinsics.width = std::max(16, static_cast<int>(std::ceil(size_mm.x() * ppm)));
  top.intrinsics.height = std::max(16, static_cast<int>(std::ceil(size_mm.y() * ppm)));
  top.intrinsics.fx = top.intrinsics.fy = ppm * 1000 * kHeightM;
  top.intrinsics.cx = top.intrinsics.width / 2.0 - 0.5;
  top.intrinsics.cy = top.intrinsics.height / 2.0 - 0.5;
  const Eigen::Vector2d centre = box.center();
  top.camera_from_workbench =
      LookAt({centre.x(), centre.y(), kHeightM}, {centre.x(), centre.y(), 0}, {0, 1, 0}).Inverse();
  top.clip = {kHeightM - 2.0, kHeightM + 0.5};
  auto to_px = [&](const Eigen::Vector3d& p) { return top.intrinsics.Project(top.camera_from_workbench * p); };
  auto to_px2 = [&](const Eigen::Vector2d& p) { return to_px({p.x(), p.y(), 0}); };

  // The parts at their fixture poses, a millimetre low so that content drawn on their surfaces
  // wins the depth test; then the step as the projector would show it.
  Scene scene;
  for (const Part& p : lesson.parts) {
    if (p.mesh.empty()) continue;  // a frame: only its name below
    SceneObject o;
    o.name = "part/" + p.name;
    o.mesh = composer.LoadedMesh(p.mesh);
    o.workbench_from_object = Pose(Eigen::Quaterniond::Identity(), {0, 0, -0.001}) * p.workbench_from_part;
    o.scale = p.scale;
    o.style.shading = gfx::Shading::kLit;
    o.style.color = {0.45f, 0.46f, 0.5f, 1.0f};
    o.style.use_vertex_colors = false;
    scene.objects.push_back(std::move(o));
  }
  for (SceneObject& o : composer.Compose(state).objects) scene.objects.push_back(std::move(o));
  Image img = renderer.Render(scene, top);

  // The grid, under everything drawn: 10 mm and 100 mm lines where the picture is empty.
  const double half_px_mm = 0.5 / ppm;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      uint8_t* d = img.at(x, y);
      if (d[0] > 3 || d[1] > 3 || d[2] > 3) continue;
      const double bx = (centre.x() + (x - top.intrinsics.cx) / ppm / 1000) * 1000;  // mm
      const double by = (centre.y() - (y - top.intrinsics.cy) / ppm / 1000) * 1000;
      auto on = [&](double v, double every) { return std::abs(v - every * std::round(v / every)) < half_px_mm; };
      if (on(bx, 100) || on(by, 100)) {
        Put(img, x, y, kGrid100);
      } else if (ppm >= 0.3 && (on(bx, 10) || on(by, 10))) {
        Put(img, x, y, kGrid10);
      }
    }
  }

  // Coverage: the projector's light and the depth sensor's view on the bench.
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : lit) px.push_back(to_px2(p));
  Polygon(img, px, kProjector, 2);
  px.clear();
  for (const auto& p : seen) px.push_back(to_px2(p));
  Polygon(img, px, kDepth, 2, 6);

  text::Font font(text::DefaultFontPath(false), 14);
  // Every panel and button of the layout, also where nothing is drawn at this step (an empty
  // status panel, a button this step does not show): a dashed outline and its name.
  const Rgb kPlace = {110, 110, 110};
  auto place = [&](const Placement& p, const std::string& name) {
    std::vector<Eigen::Vector2d> c;
    for (const auto& v : Corners(p)) c.push_back(to_px(v));
    Polygon(img, c, kPlace, 1, 4);
    const Eigen::Vector2d top_left = c[3];  // (-x, +y): the top left as the operator reads it
    Label(img, font, name, top_left + Eigen::Vector2d(0, -font.descender() - 3), kPlace);  // above it
  };
  for (const Panel& p : lesson.panels) place(p.placement, std::string(ToString(p.kind)) + " panel");
  for (const Button& b : lesson.buttons) {
    if (std::find(step.buttons.begin(), step.buttons.end(), b.name) == step.buttons.end()) place(b.placement, b.name);
  }

  TopViewReport r;
  r.shown_m = box;
  r.px_per_mm = ppm;
  // What the projector cannot show, or the depth sensor cannot see to press: outlined and named.
  auto mark = [&](const std::vector<Eigen::Vector3d>& points, const std::string& what, const std::string& why) {
    Eigen::AlignedBox2d b;
    for (const auto& p : points) b.extend(to_px(p));
    const Eigen::Vector2d lo = b.min() - Eigen::Vector2d(4, 4), hi = b.max() + Eigen::Vector2d(4, 4);
    Polygon(img, {lo, {hi.x(), lo.y()}, hi, {lo.x(), hi.y()}}, kMark, 2);
    Label(img, font, what + ": " + why, {lo.x(), hi.y() + font.ascender() + 2}, kMark);
    r.marked.push_back(what + ": " + why);
  };
  auto all_seen = [](const View& v, const std::vector<Eigen::Vector3d>& points, double lo = 0, double hi = 1e9) {
    return std::all_of(points.begin(), points.end(), [&](const auto& p) { return Sight(v, p, lo, hi).seen; });
  };
  for (const Panel& p : lesson.panels) {
    if (!all_seen(*views.projector, Corners(p.placement))) {
      mark(Corners(p.placement), "panel '" + p.name + "'", "off the projector's image");
    }
  }
  for (const Button& b : lesson.buttons) {
    if (!all_seen(*views.projector, Corners(b.placement))) {
      mark(Corners(b.placement), "button '" + b.name + "'", "off the projector's image");
    } else if (views.depth &&
               !all_seen(*views.depth, Corners(b.placement), views.depth->clip.near_m, views.depth->clip.far_m)) {
      mark(Corners(b.placement), "button '" + b.name + "'", "outside the depth sensor's view");
    }
  }
  for (size_t i = 0; i < step.highlights.size(); ++i) {
    const auto points = detail::HighlightPoints(lesson, step.highlights[i]);
    if (!all_seen(*views.projector, points)) {
      mark(points, "highlight " + std::to_string(i + 1), "off the projector's image");
    }
  }

  // The workbench axes (100 mm) at the origin, and the parts' names.
  const Eigen::Vector2d o = to_px({0, 0, 0}), ex = to_px({0.1, 0, 0}), ey = to_px({0, 0.1, 0});
  Line(img, o, ex, kAxisX, 3);
  Line(img, o, ey, kAxisY, 3);
  Label(img, font, "x", ex + Eigen::Vector2d(4, 5), kAxisX);
  Label(img, font, "y", ey + Eigen::Vector2d(-4, -6), kAxisY);
  Label(img, font, "origin", o + Eigen::Vector2d(-50, 18), kLabel);
  for (const Part& p : lesson.parts) {
    Label(img, font, p.name, to_px(p.workbench_from_part.translation()) + Eigen::Vector2d(-20, 0), kLabel);
  }

  // The legend, top left.
  int y = font.ascender() + 6;
  auto legend = [&](const std::string& s, const Rgb& c) {
    Line(img, {8, y - 5.0}, {30, y - 5.0}, c, 3);
    Label(img, font, s, {36, static_cast<double>(y)}, kLabel);
    y += font.line_height() + 2;
  };
  Label(img,
        font,
        "step " + std::to_string(state.step + 1) + " '" + step.id + "' from above",
        {8, static_cast<double>(y)},
        kLabel);
  y += font.line_height() + 4;
  legend("projector's light on the bench", kProjector);
  if (views.depth) legend("depth sensor's view of the bench", kDepth);
  legend("grid 10 mm, lines 100 mm", kGrid100);
  if (!r.marked.empty()) legend("cannot be shown or pressed there", kMark);
  if (report) *report = std::move(r);
  return img;
}

}  // namespace sar::lesson
