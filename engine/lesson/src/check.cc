// Content checks of a lesson: what `sar author check` adds to the structural checks of LoadLesson.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include "bench_geometry.h"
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

using detail::Corners;

// The checks of one lesson, each adding to `problems`.
struct Checker {
  const Lesson& lesson;
  std::vector<Problem>* problems;
  std::map<std::string, Eigen::AlignedBox3f> mesh_bounds = {};  ///< of the meshes that loaded, mesh units

  void error(const SourceLocation& w, const std::string& m) const { problems->push_back({Severity::kError, w, m}); }
  void warn(const SourceLocation& w, const std::string& m) const { problems->push_back({Severity::kWarning, w, m}); }

  // Every mesh, image, video and font decodes.
  void Assets() {
    std::map<std::string, bool> meshes_ok;
    auto check_mesh = [&](const std::string& path, double scale, const SourceLocation& where) {
      if (!meshes_ok.count(path)) {
        try {
          const Mesh m = LoadMesh(path);
          meshes_ok[path] = m.TriangleCount() > 0;
          if (m.TriangleCount() == 0) error(where, "the mesh " + path + " has no faces");
          for (const std::string& w : m.warnings) warn(where, path + ": " + w);
          if (m.TriangleCount() > 0) mesh_bounds[path] = m.Bounds();
        } catch (const InputError& e) {
          meshes_ok[path] = false;
          error(where, e.what());
        }
      }
      // Units: a millimetre mesh read as metres is a thousand times too large.
      if (!mesh_bounds.count(path)) return;
      const double size_m = mesh_bounds.at(path).sizes().maxCoeff() * scale;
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
    for (const Part& p : lesson.parts)
      if (!p.mesh.empty()) check_mesh(p.mesh, p.scale, p.where);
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

  // Warns when points of an item (workbench frame) are not all seen by `view`: "partly" when
  // some are, "not seen" when none is.
  void Sees(const View& view,
            const char* device,
            const std::vector<Eigen::Vector3d>& points,
            const std::string& what,
            const SourceLocation& where,
            double min_m = 0,
            double max_m = 1e9) const {
    const PinholeCamera& k = view.intrinsics;
    int seen = 0;
    std::optional<std::pair<Eigen::Vector3d, Eigen::Vector2d>> first_off;
    for (const Eigen::Vector3d& c : points) {
      const Sighting at = Sight(view, c, min_m, max_m);
      seen += at.seen;
      if (!at.seen && !first_off) first_off.emplace(c, at.pixel);
    }
    if (!first_off) return;
    std::ostringstream os;
    os.precision(3);
    const auto& [c, px] = *first_off;
    os << what << (seen ? " is partly outside " : " is outside ") << device << ": its point (" << c.x() << ", " << c.y()
       << ", " << c.z() << ") m lands at pixel (" << std::lround(px.x()) << ", " << std::lround(px.y()) << ") of "
       << k.width << " x " << k.height;
    if (max_m < 1e9) os << ", range " << min_m << " to " << max_m << " m";
    warn(where, os.str());
  }

  // Panels, buttons, models and highlights land on the projector's image: what is off it is
  // drawn where it can be and warned about, never refused (the author may mean it).
  void OnProjectorImage(const View& view) const {
    constexpr const char* kImage = "the projector's image";
    for (const Panel& p : lesson.panels)
      Sees(view, kImage, Corners(p.placement), "panel '" + p.name + "'", p.placement.where);
    for (const Button& b : lesson.buttons) {
      Sees(view, kImage, Corners(b.placement), "button '" + b.name + "'", b.placement.where);
    }
    for (const Step& s : lesson.steps) {
      for (size_t i = 0; i < s.highlights.size(); ++i) {
        const Highlight& h = s.highlights[i];
        const std::vector<Eigen::Vector3d> points = detail::HighlightPoints(lesson, h);
        Sees(view, kImage, points, "step '" + s.id + "': highlight " + std::to_string(i + 1), h.where);
      }
      for (size_t i = 0; i < s.models.size(); ++i) {
        const Model& m = s.models[i];
        if (!mesh_bounds.count(m.mesh)) continue;
        const Eigen::AlignedBox3f& b = mesh_bounds.at(m.mesh);
        const Pose wb = detail::WorkbenchFrom(lesson, m.relative_to) * m.parent_from_model;
        std::vector<Eigen::Vector3d> points;
        for (int c = 0; c < 8; ++c) {
          const Eigen::Vector3f corner = b.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c));
          points.push_back(wb * (corner.cast<double>() * m.scale));
        }
        Sees(view, kImage, points, "step '" + s.id + "': model " + std::to_string(i + 1), m.where);
      }
    }
  }

  // Buttons lie in the depth sensor's view and range: a press outside it is never seen.
  void InDepthView(const View& view) const {
    for (const Button& b : lesson.buttons) {
      Sees(view,
           "the depth sensor's view (it cannot be pressed there)",
           Corners(b.placement),
           "button '" + b.name + "'",
           b.placement.where,
           view.clip.near_m,
           view.clip.far_m);
    }
  }

  // Without a status panel the operator is not told why content is hidden.
  void StatusPanel() const {
    if (lesson.FindPanel(PanelKind::kStatus)) return;
    warn({lesson.source, 0, 0, "layout.panels"},
         "the layout has no status panel: the operator is not told when a part is lost or a sensor fails "
         "(add {kind: status, ...})");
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

void CheckLesson(const Lesson& lesson, const BenchViews& views, std::vector<Problem>* problems) {
  Checker check{lesson, problems};
  check.Assets();
  check.Buttons();
  check.StatusPanel();
  if (views.depth) check.InDepthView(*views.depth);
  if (!views.projector) return;
  check.OnProjectorImage(*views.projector);
  check.Text(*views.projector);
}

}  // namespace sar::lesson
