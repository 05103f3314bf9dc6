#include "sar/lesson/bench_check.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "canvas.h"
#include "flat_object.h"
#include "sar/assets/primitives.h"
#include "sar/core/error.h"
#include "sar/lesson/lesson.h"
#include "sar/scene/view_geometry.h"
#include "sar/text/text.h"

namespace sar::lesson {
namespace {

using detail::Disc;
using detail::Flat;
using detail::Label;
using detail::Line;
using detail::Polygon;
using detail::Rgb;

// The picture's colours: bright enough to see on a grey bench, the axes as everywhere (x red,
// y green), the depth sensor's view orange as in the top view.
const Rgb kGrid = {70, 70, 70}, kGrid50 = {120, 120, 120}, kGrid100 = {200, 200, 200};
const Rgb kAxisX = {255, 60, 60}, kAxisY = {60, 255, 60}, kDepth = {255, 150, 0}, kText = {240, 240, 240};
const Rgb kIdle = {150, 150, 150}, kEntering = {255, 220, 0}, kDwelling = {255, 150, 0};
const Rgb kFired = {60, 255, 60}, kCovered = {255, 40, 40};

constexpr double kLiftM = 0.0003;  // buttons and the status line above the bench picture

// Whether every corner of a `size` rectangle centred at `c` (on the bench) is seen by `view`
// (within its range when `ranged`).
bool Fits(const View& view, const Eigen::Vector2d& c, const Eigen::Vector2d& size, bool ranged = false) {
  for (int sx : {-1, 1})
    for (int sy : {-1, 1}) {
      const Eigen::Vector3d p(c.x() + sx * size.x() / 2, c.y() + sy * size.y() / 2, 0);
      const Sighting s = ranged ? Sight(view, p, view.clip.near_m, view.clip.far_m) : Sight(view, p);
      if (!s.seen) return false;
    }
  return true;
}

// Projector pixels per millimetre on the bench at (x, y).
double PixelsPerMmAt(const View& projector, const Eigen::Vector2d& xy) {
  const auto px = [&](double dx, double dy) {
    return projector.intrinsics.Project(projector.camera_from_workbench * Eigen::Vector3d(xy.x() + dx, xy.y() + dy, 0));
  };
  const Eigen::Vector3d c = projector.camera_from_workbench * Eigen::Vector3d(xy.x(), xy.y(), 0);
  if (c.z() <= 0.01) return 2.0;
  return std::clamp(std::max((px(0.001, 0) - px(0, 0)).norm(), (px(0, 0.001) - px(0, 0)).norm()), 0.2, 20.0);
}

// A quad of `size` (metres) on the bench showing `image`, its top row towards +y.
std::shared_ptr<const Mesh> ImageQuad(const Eigen::Vector2d& size, Image image) {
  Mesh m = MakeMesh(
      {MakeQuad(static_cast<float>(size.x()), static_cast<float>(size.y()))}, Eigen::Vector4f::Ones(), "bench_check");
  m.materials[0].texture = 0;
  m.textures.push_back(std::move(image));
  return std::make_shared<const Mesh>(std::move(m));
}

// The label line below a button, and the least width of what a button draws.
constexpr double kLabelM = 0.009, kMinQuadWidthM = 0.045;

// One row of `n` buttons of side `side_m`, `pitch_m` apart, at the first y from `y_from` (towards
// +y) where all of them lie in both views and what each draws (label included) stays clear of
// `keep_out`; the row's centre is tried from the middle of the common span outwards. Empty when
// none fits within 0.3 m.
std::vector<Eigen::Vector2d> PlaceRow(const View& projector,
                                      const View& depth,
                                      const Eigen::AlignedBox2d& box,
                                      const std::vector<Eigen::AlignedBox2d>& keep_out,
                                      double y_from,
                                      int n,
                                      double side_m,
                                      double pitch_m) {
  const Eigen::Vector2d size(side_m, side_m);
  const Eigen::Vector2d drawn(std::max(side_m, kMinQuadWidthM), side_m + kLabelM);
  const auto clear = [&](const Eigen::Vector2d& c) {
    const Eigen::Vector2d mid = c - Eigen::Vector2d(0, kLabelM / 2);
    const Eigen::AlignedBox2d b(mid - drawn / 2, mid + drawn / 2);
    return std::none_of(keep_out.begin(), keep_out.end(), [&](const auto& k) { return k.intersects(b); });
  };
  const auto usable = [&](const Eigen::Vector2d& c) {
    return Fits(projector, c, size) && Fits(depth, c, size, true) && clear(c);
  };
  for (double y = y_from; y < std::min(box.max().y(), y_from + 0.3); y += 0.005) {
    // Where along this line both reach.
    double lo = 1e9, hi = -1e9;
    for (double x = box.min().x(); x <= box.max().x(); x += 0.002) {
      if (Fits(projector, {x, y}, size) && Fits(depth, {x, y}, size, true)) lo = std::min(lo, x), hi = std::max(hi, x);
    }
    if (hi - lo < (n - 1) * pitch_m) continue;
    const double mid = (lo + hi) / 2;
    for (int k = 0; k <= static_cast<int>((hi - lo) / 0.005); ++k) {
      const double cx = mid + (k % 2 ? 1 : -1) * 0.005 * ((k + 1) / 2);
      std::vector<Eigen::Vector2d> row;
      for (int i = 0; i < n; ++i) row.emplace_back(cx + (i - (n - 1) / 2.0) * pitch_m, y);
      if (std::all_of(row.begin(), row.end(), usable)) return row;
    }
  }
  return {};
}

}  // namespace

std::vector<CheckButton> BenchCheckButtonRows(const View& projector,
                                              const View& depth,
                                              const BenchCheckOptions& options) {
  // Clear of the origin, the axes and their labels.
  const double a = options.axis_mm / 1000;
  const std::vector<Eigen::AlignedBox2d> keep_out = {
      {Eigen::Vector2d(-0.05, -0.025), Eigen::Vector2d(a + 0.03, 0.02)},
      {Eigen::Vector2d(-0.025, -0.025), Eigen::Vector2d(0.025, a + 0.025)},
      {Eigen::Vector2d(-0.01, a - 0.01), Eigen::Vector2d(0.16, a + 0.025)}};
  Eigen::AlignedBox2d box;
  for (const Eigen::Vector2d& p : BenchFootprint(projector, 4.0)) box.extend(p);
  if (box.isEmpty()) return {};
  // The front of the area both reach: the lowest y where a 30 mm button fits in both.
  double front = 1e9;
  for (double y = box.min().y(); y <= box.max().y() && front > 1e8; y += 0.005) {
    for (double x = box.min().x(); x <= box.max().x(); x += 0.005) {
      if (Fits(projector, {x, y}, {0.03, 0.03}) && Fits(depth, {x, y}, {0.03, 0.03}, true)) {
        front = y;
        break;
      }
    }
  }
  if (front > 1e8) return {};
  std::vector<CheckButton> out;
  // Each row at least `behind_m` behind the last one's centre (the first: the front).
  const struct {
    const char* prefix;
    double side_m, pitch_m, behind_m;
  } rows[] = {{"a", 0.030, 0.060, 0.020}, {"b", 0.015, 0.040, 0.050}};
  double from = front;
  for (const auto& r : rows) {
    for (int n = 5; n >= 1; --n) {
      const std::vector<Eigen::Vector2d> row =
          PlaceRow(projector, depth, box, keep_out, from + r.behind_m, n, r.side_m, r.pitch_m);
      if (row.empty()) continue;
      for (size_t i = 0; i < row.size(); ++i) {
        CheckButton b;
        b.name = r.prefix + std::to_string(i + 1);
        b.workbench_from_button = Pose(Eigen::Quaterniond::Identity(), {row[i].x(), row[i].y(), 0});
        b.size_m = {r.side_m, r.side_m};
        out.push_back(b);
      }
      from = row[0].y();
      break;
    }
  }
  return out;
}

std::vector<CheckButton> LessonButtons(const Lesson& lesson) {
  std::vector<CheckButton> out;
  for (const Button& b : lesson.buttons) {
    CheckButton c;
    c.name = b.name;
    c.workbench_from_button = b.placement.workbench_from_panel;
    c.size_m = b.placement.size_mm / 1000;
    c.strip = b.action == ButtonAction::kSeek;
    out.push_back(c);
  }
  return out;
}

struct BenchCheckComposer::Impl {
  View projector;
  BenchCheckOptions options;
  Eigen::AlignedBox2d area;
  double px_per_mm = 2;                 // of the bench picture
  std::shared_ptr<const Mesh> picture;  // the static bench picture
  Eigen::Vector2d picture_centre = {0, 0};
  Eigen::Vector2d status_at = {0, 0};  // centre of the status line
  Eigen::Vector2d status_size = {0.3, 0.012};
  std::map<std::string, std::shared_ptr<const Mesh>> cached;  // key: what a button or status shows
  std::map<int, std::unique_ptr<text::Font>> fonts;

  text::Font& FontOf(double em_mm, double density) {
    const int px = std::clamp(static_cast<int>(std::lround(em_mm * density)), 6, 256);
    auto& f = fonts[px];
    if (!f) f = std::make_unique<text::Font>(text::DefaultFontPath(false), px);
    return *f;
  }

  // The first strip of `size`, centred on the light's middle, that the projector shows whole,
  // searched from the back of the light (+y) towards the front.
  Eigen::Vector2d PlaceStrip(const Eigen::Vector2d& size, double below_y) const {
    const double cx = area.center().x();
    for (double y = below_y - size.y() / 2 - 0.005; y > area.min().y(); y -= 0.003) {
      if (Fits(projector, {cx, y}, size)) return {cx, y};
    }
    return {cx, area.center().y()};
  }

  void DrawPicture(const View* depth) {
    const int w = std::max(8, static_cast<int>(std::ceil(area.sizes().x() * 1000 * px_per_mm)));
    const int h = std::max(8, static_cast<int>(std::ceil(area.sizes().y() * 1000 * px_per_mm)));
    Image img(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) img.at(x, y)[3] = 255;  // black: the projector shows nothing
    const double d = px_per_mm;
    const auto to_px = [&](const Eigen::Vector2d& p) {
      return Eigen::Vector2d((p.x() - area.min().x()) * 1000 * d - 0.5, (area.max().y() - p.y()) * 1000 * d - 0.5);
    };
    const auto width_px = [&](double mm) { return std::max(1.0, mm * d); };

    // The grid: every line at its multiple of grid_mm, brighter every 5th and 10th.
    const double g = options.grid_mm / 1000;
    const auto lines = [&](double lo, double hi, const auto& draw) {
      for (long i = static_cast<long>(std::ceil(lo / g)); i <= static_cast<long>(std::floor(hi / g)); ++i) {
        const Rgb& c = i % 10 == 0 ? kGrid100 : i % 5 == 0 ? kGrid50 : kGrid;
        draw(i * g, c, width_px(i % 10 == 0 ? 1.2 : 0.7));
      }
    };
    lines(area.min().x(), area.max().x(), [&](double x, const Rgb& c, double wpx) {
      Line(img, to_px({x, area.min().y()}), to_px({x, area.max().y()}), c, wpx);
    });
    lines(area.min().y(), area.max().y(), [&](double y, const Rgb& c, double wpx) {
      Line(img, to_px({area.min().x(), y}), to_px({area.max().x(), y}), c, wpx);
    });

    // The depth sensor's view of the bench, dashed.
    text::Font& small = FontOf(7, d);
    if (depth) {
      std::vector<Eigen::Vector2d> px;
      for (const Eigen::Vector2d& p : BenchFootprint(*depth, std::min(4.0, depth->clip.far_m))) px.push_back(to_px(p));
      Polygon(img, px, kDepth, width_px(1.5), 8 * d);
    }

    // Numbers every 10th line (mm), beside the axes.
    const double every = 10 * g;
    for (long i = static_cast<long>(std::ceil(area.min().x() / every)); i * every <= area.max().x(); ++i) {
      if (i == 0) continue;
      Label(img, small, std::to_string(std::lround(i * every * 1000)), to_px({i * every + 0.002, -0.010}), kText);
    }
    for (long i = static_cast<long>(std::ceil(area.min().y() / every)); i * every <= area.max().y(); ++i) {
      if (i == 0) continue;
      Label(img, small, std::to_string(std::lround(i * every * 1000)), to_px({0.003, i * every + 0.002}), kText);
    }

    // The origin and the axes.
    const double a = options.axis_mm / 1000;
    const Eigen::Vector2d o = to_px({0, 0});
    Line(img, o, to_px({a, 0}), kAxisX, width_px(2.0));
    Line(img, o, to_px({0, a}), kAxisY, width_px(2.0));
    for (int s : {-1, 1}) {  // arrow heads
      Line(img, to_px({a, 0}), to_px({a - 0.012, s * 0.006}), kAxisX, width_px(2.0));
      Line(img, to_px({0, a}), to_px({s * 0.006, a - 0.012}), kAxisY, width_px(2.0));
    }
    text::Font& big = FontOf(12, d);
    Label(img, big, "x", to_px({a + 0.006, -0.004}), kAxisX);
    Label(img, big, "y", to_px({-0.004, a + 0.008}), kAxisY);
    Label(img, small, "away from the operator", to_px({0.008, a + 0.002}), kAxisY);
    Disc(img, o, 2.5 * d, kText);
    Label(img, small, "origin", to_px({-0.042, 0.004}), kText);

    // What it is, at the back of the light.
    const Eigen::Vector2d legend_size(0.42, 0.012);
    const Eigen::Vector2d legend_at = PlaceStrip(legend_size, area.max().y());
    std::ostringstream legend;
    legend << "bench check: grid " << options.grid_mm << " mm, numbers in mm";
    if (depth) legend << "; orange: the depth sensor's view";
    Label(img, small, legend.str(), to_px({legend_at.x() - legend_size.x() / 2, legend_at.y() - 0.002}), kText);
    status_at = PlaceStrip(status_size, legend_at.y() - legend_size.y() / 2);
    // The quad is the picture's own size (whole pixels), its top left corner at the area's.
    const Eigen::Vector2d size(w / d / 1000, h / d / 1000);
    picture_centre = {area.min().x() + size.x() / 2, area.max().y() - size.y() / 2};
    picture = ImageQuad(size, std::move(img));
  }

  std::shared_ptr<const Mesh> ButtonMesh(const CheckButton& b, Eigen::Vector2d* quad_size, Eigen::Vector2d* offset) {
    // The button, and a label line below it (the operator's side): its name, points, presses.
    *quad_size = {std::max(b.size_m.x(), kMinQuadWidthM), b.size_m.y() + kLabelM};
    *offset = {0, -kLabelM / 2};
    const Rgb& c = b.covered                                            ? kCovered
                   : b.state == "fired" || b.state == "waiting_release" ? kFired
                   : b.state == "dwelling"                              ? kDwelling
                   : b.state == "entering"                              ? kEntering
                                                                        : kIdle;
    std::ostringstream label;
    label << b.name << "  " << b.points << " pt";
    if (b.presses) label << "  x" << b.presses;
    if (b.covered) label << "  covered";
    const int progress = static_cast<int>(std::lround(10 * b.progress));
    const std::string key = label.str() + "|" + b.state + "|" + std::to_string(progress) + "|" +
                            std::to_string(b.size_m.x()) + "x" + std::to_string(b.size_m.y());
    if (auto it = cached.find(key); it != cached.end()) return it->second;
    if (cached.size() > 2000) cached.clear();  // a long check: drop what old frames showed
    const double d = px_per_mm;
    Image img(std::max(8, static_cast<int>(std::ceil(quad_size->x() * 1000 * d))),
              std::max(8, static_cast<int>(std::ceil(quad_size->y() * 1000 * d))));
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) img.at(x, y)[3] = 255;
    const double bw = b.size_m.x() * 1000 * d, bh = b.size_m.y() * 1000 * d;
    const double x0 = (img.width - bw) / 2, x1 = x0 + bw;
    const Eigen::Vector2d tl(x0, 0), tr(x1 - 1, 0), br(x1 - 1, bh - 1), bl(x0, bh - 1);
    // The dwell fills it from below; a fired button is filled.
    const double fill = b.state == "fired" || b.state == "waiting_release" ? 1.0 : b.progress;
    for (int y = static_cast<int>(bh * (1 - fill)); y < static_cast<int>(bh); ++y)
      for (int x = static_cast<int>(x0); x < static_cast<int>(x1); ++x) detail::Put(img, x, y, c / 2);
    Polygon(img, {tl, tr, br, bl}, c, std::max(1.0, 1.2 * d));
    text::Font& font = FontOf(b.size_m.y() < 0.02 ? 4.5 : 5.5, d);
    const int text_w = text::TextWidth(font, text::DecodeUtf8(label.str()));
    Label(img, font, label.str(), {(img.width - text_w) / 2.0, img.height - font.descender() - 1.0}, c);
    return cached[key] = ImageQuad(*quad_size, std::move(img));
  }

  std::shared_ptr<const Mesh> StatusMesh(const std::string& status) {
    const std::string key = "status|" + status;
    if (auto it = cached.find(key); it != cached.end()) return it->second;
    const double d = px_per_mm;
    Image img(std::max(8, static_cast<int>(std::ceil(status_size.x() * 1000 * d))),
              std::max(8, static_cast<int>(std::ceil(status_size.y() * 1000 * d))));
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) img.at(x, y)[3] = 255;
    text::Font& font = FontOf(6, d);
    Label(img, font, status, {2.0, img.height - font.descender() - 2.0}, kEntering);
    return cached[key] = ImageQuad(status_size, std::move(img));
  }
};

BenchCheckComposer::BenchCheckComposer(const View& projector, const View* depth, BenchCheckOptions options)
    : impl_(std::make_unique<Impl>()) {
  SAR_CHECK_MSG(options.grid_mm > 0 && options.axis_mm > 0 && options.supersample > 0, "bench check options");
  impl_->projector = projector;
  impl_->options = options;
  Eigen::AlignedBox2d box;
  for (const Eigen::Vector2d& p : BenchFootprint(projector, 4.0)) box.extend(p);
  if (box.isEmpty()) {
    throw InputError({"", 0, 0, "projector"}, "the projector's light does not reach the bench plane (z = 0)");
  }
  const Eigen::Vector2d lim = Eigen::Vector2d::Constant(options.max_extent_m);
  impl_->area = box.intersection(Eigen::AlignedBox2d(-lim, lim));
  if (impl_->area.isEmpty()) {
    throw InputError({"", 0, 0, "projector"}, "the projector's light lands farther than max_extent_m from the origin");
  }
  const double ppm = PixelsPerMmAt(projector, impl_->area.center()) * options.supersample;
  impl_->px_per_mm = std::min(ppm, options.max_texture_side / (1000 * impl_->area.sizes().maxCoeff()));
  impl_->DrawPicture(depth);
}

BenchCheckComposer::~BenchCheckComposer() = default;

Eigen::AlignedBox2d BenchCheckComposer::area() const { return impl_->area; }

Scene BenchCheckComposer::Compose(const std::vector<CheckButton>& buttons, const std::string& status) {
  Scene scene;
  const Eigen::Vector2d& c = impl_->picture_centre;
  scene.objects.push_back(
      Flat("bench_check/picture", impl_->picture, Pose(Eigen::Quaterniond::Identity(), {c.x(), c.y(), 0})));
  for (const CheckButton& b : buttons) {
    Eigen::Vector2d size, offset;
    std::shared_ptr<const Mesh> mesh = impl_->ButtonMesh(b, &size, &offset);
    const Pose pose = b.workbench_from_button * Pose(Eigen::Quaterniond::Identity(), {offset.x(), offset.y(), kLiftM});
    scene.objects.push_back(Flat("bench_check/button/" + b.name, mesh, pose));
  }
  if (!status.empty()) {
    const Eigen::Vector2d& s = impl_->status_at;
    scene.objects.push_back(Flat(
        "bench_check/status", impl_->StatusMesh(status), Pose(Eigen::Quaterniond::Identity(), {s.x(), s.y(), kLiftM})));
  }
  return scene;
}

}  // namespace sar::lesson
