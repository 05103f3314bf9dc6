// Content checks of a lesson: what `sar author check` adds to the structural checks of LoadLesson.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "sar/assets/image.h"
#include "sar/assets/mesh.h"
#include "sar/lesson/compose.h"
#include "sar/media/video.h"
#include "sar/text/text.h"

namespace sar::lesson {
namespace {

using Severity = Problem::Severity;

std::string Mm(double v) {
  std::ostringstream os;
  os.precision(3);
  os << v << " mm";
  return os.str();
}

// The four corners of a placement in the workbench frame.
std::vector<Eigen::Vector3d> Corners(const Placement& p) {
  const double hx = p.size_mm.x() / 2000, hy = p.size_mm.y() / 2000;
  std::vector<Eigen::Vector3d> c;
  for (auto [sx, sy] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
    c.push_back(p.workbench_from_panel * Eigen::Vector3d(sx * hx, sy * hy, 0));
  }
  return c;
}

// The checks of one lesson, each adding to `problems`.
struct Checker {
  const Lesson& lesson;
  std::vector<Problem>* problems;

  void error(const SourceLocation& w, const std::string& m) const { problems->push_back({Severity::kError, w, m}); }
  void warn(const SourceLocation& w, const std::string& m) const { problems->push_back({Severity::kWarning, w, m}); }

  // Every mesh, image, video and font decodes.
  void Assets() const {
    std::map<std::string, bool> meshes_ok;
    std::map<std::string, float> mesh_extent;  // the largest side of its bounds, mesh units
    auto check_mesh = [&](const std::string& path, double scale, const SourceLocation& where) {
      if (!meshes_ok.count(path)) {
        try {
          const Mesh m = LoadMesh(path);
          meshes_ok[path] = m.TriangleCount() > 0;
          if (m.TriangleCount() == 0) error(where, "the mesh " + path + " has no faces");
          for (const std::string& w : m.warnings) warn(where, path + ": " + w);
          if (m.TriangleCount() > 0) mesh_extent[path] = m.Bounds().sizes().maxCoeff();
        } catch (const InputError& e) {
          meshes_ok[path] = false;
          error(where, e.what());
        }
      }
      // Units: a millimetre mesh read as metres is a thousand times too large.
      if (!mesh_extent.count(path)) return;
      const double size_m = mesh_extent.at(path) * scale;
      char buf[200];
      if (size_m > 1.5) {
        std::snprintf(buf,
                      sizeof buf,
                      "the mesh is %.3g m across at scale %g: larger than a bench (a mesh in millimetres needs "
                      "scale: 0.001)",
                      size_m,
                      scale);
        warn(where, buf);
      } else if (size_m < 0.002) {
        std::snprintf(
            buf, sizeof buf, "the mesh is %.3g mm across at scale %g: smaller than 2 mm", size_m * 1000, scale);
        warn(where, buf);
      }
    };
    for (const Part& p : lesson.parts) check_mesh(p.mesh, p.scale, p.where);
    for (const Step& s : lesson.steps) {
      for (const Model& m : s.models) check_mesh(m.mesh, m.scale, m.where);
      for (const auto& i : s.images) {
        try {
          const Image img = LoadImage(i.path);
          if (img.width < 8 || img.height < 8)
            warn(i.where, "the image is tiny (" + std::to_string(img.width) + " x " + std::to_string(img.height) + ")");
        } catch (const InputError& e) {
          error(i.where, e.what());
        }
      }
      if (s.video) {
        try {
          const media::VideoInfo info = media::ProbeVideo(s.video->file);
          if (s.video->in_s >= info.duration_s) {
            error(s.video->where,
                  "in_s " + std::to_string(s.video->in_s) + " s is past the end of the clip (" +
                      std::to_string(info.duration_s) + " s)");
          }
          if (s.video->out_s > info.duration_s + 1e-6) {
            error(s.video->where,
                  "out_s " + std::to_string(s.video->out_s) + " s is past the end of the clip (" +
                      std::to_string(info.duration_s) + " s)");
          }
        } catch (const InputError& e) {
          error(s.video->where, e.what());
        }
      }
    }
    for (const std::string& f : {lesson.font, lesson.title_font}) {
      try {
        text::Font font(f, 16);
      } catch (const InputError& e) {
        error({lesson.source, 0, 0, "fonts"}, e.what());
      }
    }
  }

  void Buttons() const {
    // Buttons: large enough to touch, not overlapping (a finger on one must not press another).
    constexpr double kMinButtonMm = 15.0;
    for (size_t i = 0; i < lesson.buttons.size(); ++i) {
      const Button& a = lesson.buttons[i];
      if (std::min(a.placement.size_mm.x(), a.placement.size_mm.y()) < kMinButtonMm) {
        warn(a.placement.where,
             "button '" + a.name + "' is smaller than " + Mm(kMinButtonMm) +
                 ": touches on it are detected less reliably (docs/teaching.md)");
      }
      for (size_t j = i + 1; j < lesson.buttons.size(); ++j) {
        const Button& b = lesson.buttons[j];
        const Eigen::Vector3d d =
            a.placement.workbench_from_panel.translation() - b.placement.workbench_from_panel.translation();
        const Eigen::Vector2d half = (a.placement.size_mm + b.placement.size_mm) / 2000;
        // Conservative for rotated buttons: compares bounding circles when either is rotated.
        const bool axis_aligned =
            a.placement.workbench_from_panel.RotationMatrix().isApprox(Eigen::Matrix3d::Identity(), 1e-9) &&
            b.placement.workbench_from_panel.RotationMatrix().isApprox(Eigen::Matrix3d::Identity(), 1e-9);
        const bool overlap =
            axis_aligned ? std::abs(d.x()) < half.x() && std::abs(d.y()) < half.y()
                         : d.head<2>().norm() < (a.placement.size_mm.norm() + b.placement.size_mm.norm()) / 4000;
        if (overlap) error(b.placement.where, "button '" + b.name + "' overlaps button '" + a.name + "'");
      }
    }
  }

  // Every panel and button lands on the projector's image.
  void OnProjectorImage(const View& view) const {
    const PinholeCamera& k = view.intrinsics;
    auto on_image = [&](const Placement& p, const std::string& what) {
      for (const Eigen::Vector3d& c : Corners(p)) {
        const Eigen::Vector3d in_cam = view.camera_from_workbench * c;
        const Eigen::Vector2d px = in_cam.z() > 0 ? k.Project(in_cam) : Eigen::Vector2d(-1, -1);
        if (in_cam.z() <= 0 || !k.InImage(px)) {
          std::ostringstream os;
          os.precision(3);
          os << what << " is off the projector's image: its corner (" << c.x() << ", " << c.y() << ", " << c.z()
             << ") m lands at pixel (" << std::lround(px.x()) << ", " << std::lround(px.y()) << ") of " << k.width
             << " x " << k.height;
          error(p.where, os.str());
          return;
        }
      }
    };
    for (const Panel& p : lesson.panels) on_image(p.placement, std::string("panel '") + p.name + "'");
    for (const Button& b : lesson.buttons) on_image(b.placement, "button '" + b.name + "'");
  }

  void Text(const View& view) const {
    // Text: legible at the projector's resolution, and fits its panel at every step.
    const Panel* text_panel = lesson.FindPanel(PanelKind::kText);
    if (!text_panel || HasErrors(*problems)) return;
    try {
      LessonComposer composer(lesson, view);
      ComposerOptions defaults;
      bool legibility_reported = false;
      for (size_t i = 0; i < lesson.steps.size(); ++i) {
        const LessonComposer::TextReport r = composer.CheckText(static_cast<int>(i));
        if (!legibility_reported && r.body_em_px < defaults.min_text_px) {
          legibility_reported = true;
          const double need = text_panel->text_mm * defaults.min_text_px / r.body_em_px;
          warn(text_panel->placement.where,
               "text_mm " + Mm(text_panel->text_mm) + " is " + std::to_string(static_cast<int>(r.body_em_px)) +
                   " projector pixels per em here: hard to read; use at least " + Mm(std::ceil(need * 10) / 10));
        }
        if (r.lines_cut > 0) {
          error(lesson.steps[i].where,
                "the text of step '" + lesson.steps[i].id + "' does not fit panel '" + text_panel->name +
                    "': " + std::to_string(r.lines_cut) + " line(s) cut; shorten the text or enlarge the panel");
        }
        if (!r.missing_glyphs.empty()) {
          std::ostringstream os;
          os << "the font has no glyph for";
          for (char32_t cp : r.missing_glyphs) os << " U+" << std::hex << std::uppercase << static_cast<uint32_t>(cp);
          os << " (drawn as boxes); set fonts.text to a font that has them";
          warn(lesson.steps[i].where, os.str());
        }
      }
    } catch (const InputError& e) {
      error(e.where(), e.message());
    }
  }
};

}  // namespace

void CheckLesson(const Lesson& lesson, const View* projector, std::vector<Problem>* problems) {
  const Checker check{lesson, problems};
  check.Assets();
  check.Buttons();
  if (!projector) return;
  check.OnProjectorImage(*projector);
  check.Text(*projector);
}

}  // namespace sar::lesson
