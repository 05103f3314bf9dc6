#include "sar/lesson/compose.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <sstream>

#include "flat_object.h"
#include "sar/assets/primitives.h"
#include "sar/core/options.h"
#include "sar/media/video.h"
#include "sar/text/text.h"

namespace sar::lesson {

const OptionTable<ComposerOptions>& ComposerOptions::Table() {
  using O = ComposerOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("supersample", &O::supersample, Range::Between(1, 4))
                                          .Add("min_text_px", &O::min_text_px, Range::Above(0))
                                          .Add("flash_s", &O::flash_s, Range::AtLeast(0))
                                          .Add("wait_for_video", &O::wait_for_video);
  return table;
}
bool ComposerOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void ComposerOptions::Check() const { Table().Check(*this); }

namespace {

using detail::Flat;

void Fill(Image& img, const Eigen::Vector3f& rgb, int x0, int y0, int x1, int y1, float alpha = 1.0f) {
  x0 = std::clamp(x0, 0, img.width), x1 = std::clamp(x1, 0, img.width);
  y0 = std::clamp(y0, 0, img.height), y1 = std::clamp(y1, 0, img.height);
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      uint8_t* d = img.at(x, y);
      for (int c = 0; c < 3; ++c) d[c] = static_cast<uint8_t>(std::lround(d[c] * (1 - alpha) + 255 * rgb[c] * alpha));
      d[3] = 255;
    }
  }
}

void Frame(Image& img, const Eigen::Vector3f& rgb, int t) {
  Fill(img, rgb, 0, 0, img.width, t);
  Fill(img, rgb, 0, img.height - t, img.width, img.height);
  Fill(img, rgb, 0, 0, t, img.height);
  Fill(img, rgb, img.width - t, 0, img.width, img.height);
}

// Bilinear resampling of `src` into the rectangle (x, y, w, h) of `dst`.
void Blit(const Image& src, Image& dst, int x, int y, int w, int h) {
  if (src.empty() || w <= 0 || h <= 0) return;
  for (int j = 0; j < h; ++j) {
    const int dy = y + j;
    if (dy < 0 || dy >= dst.height) continue;
    const double sy = std::clamp((j + 0.5) * src.height / h - 0.5, 0.0, src.height - 1.0);
    const int y0 = static_cast<int>(sy), y1 = std::min(y0 + 1, src.height - 1);
    const double fy = sy - y0;
    for (int i = 0; i < w; ++i) {
      const int dx = x + i;
      if (dx < 0 || dx >= dst.width) continue;
      const double sx = std::clamp((i + 0.5) * src.width / w - 0.5, 0.0, src.width - 1.0);
      const int x0 = static_cast<int>(sx), x1 = std::min(x0 + 1, src.width - 1);
      const double fx = sx - x0;
      uint8_t* d = dst.at(dx, dy);
      for (int c = 0; c < 4; ++c) {
        const double v = (1 - fy) * ((1 - fx) * src.at(x0, y0)[c] + fx * src.at(x1, y0)[c]) +
                         fy * ((1 - fx) * src.at(x0, y1)[c] + fx * src.at(x1, y1)[c]);
        d[c] = static_cast<uint8_t>(std::lround(v));
      }
    }
  }
}

// Fits an image of aspect w:h into a box, centred.
void BlitFitted(const Image& src, Image& dst, int bx, int by, int bw, int bh) {
  if (src.empty()) return;
  const double s = std::min(static_cast<double>(bw) / src.width, static_cast<double>(bh) / src.height);
  const int w = std::max(1, static_cast<int>(src.width * s)), h = std::max(1, static_cast<int>(src.height * s));
  Blit(src, dst, bx + (bw - w) / 2, by + (bh - h) / 2, w, h);
}

std::shared_ptr<const Mesh> PanelMesh(const Placement& p, Image image) {
  Mesh m = MakeMesh({MakeQuad(static_cast<float>(p.size_mm.x() / 1000), static_cast<float>(p.size_mm.y() / 1000))},
                    Eigen::Vector4f::Ones(),
                    "panel");
  m.materials[0].texture = 0;
  m.textures.push_back(std::move(image));
  return std::make_shared<const Mesh>(std::move(m));
}

// A flat arrow from a to b lying in the plane that holds a->b and is closest to horizontal.
MeshPrimitive MakeArrow(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  const Eigen::Vector3f dir = (b - a).normalized();
  Eigen::Vector3f side = dir.cross(Eigen::Vector3f::UnitZ());
  if (side.norm() < 1e-3) side = Eigen::Vector3f::UnitX();
  side.normalize();
  const float len = (b - a).norm();
  const float head = std::min(0.4f * len, 0.03f), shaft_w = std::max(0.004f, 0.08f * len), head_w = 2.5f * shaft_w;
  const Eigen::Vector3f neck = b - head * dir;
  MeshPrimitive p;
  auto add = [&](const Eigen::Vector3f& v) {
    p.positions.push_back(v);
    p.normals.push_back(side.cross(dir).normalized());
  };
  add(a - side * shaft_w / 2), add(neck - side * shaft_w / 2), add(neck + side * shaft_w / 2),
      add(a + side * shaft_w / 2);
  add(neck - side * head_w / 2), add(b), add(neck + side * head_w / 2);
  p.indices = {0, 1, 2, 0, 2, 3, 4, 5, 6};
  // Both sides visible: the reverse winding too.
  p.indices.insert(p.indices.end(), {2, 1, 0, 3, 2, 0, 6, 5, 4});
  return p;
}

// A flat curved arrow in the horizontal plane through `centre`: an arc of radius `r` from angle
// `a0` to `a1` (radians about +z; counter-clockwise when a1 > a0), its head at a1.
MeshPrimitive MakeTurnArrow(const Eigen::Vector3f& centre, float r, float a0, float a1) {
  const float sweep = a1 - a0, dir = sweep >= 0 ? 1.0f : -1.0f;
  const float w = std::max(0.004f, 0.12f * r), head = std::min(0.4f * std::abs(sweep), 0.022f / r);
  const float neck = a1 - dir * head;
  MeshPrimitive p;
  auto at = [&](float a, float radius) {
    p.positions.push_back(centre + Eigen::Vector3f(radius * std::cos(a), radius * std::sin(a), 0));
    p.normals.push_back(Eigen::Vector3f::UnitZ());
    return static_cast<uint32_t>(p.positions.size() - 1);
  };
  const int n = std::max(4, static_cast<int>(std::ceil(std::abs(neck - a0) / 0.1)));
  for (int i = 0; i < n; ++i) {
    const float b0 = a0 + (neck - a0) * i / n, b1 = a0 + (neck - a0) * (i + 1) / n;
    const uint32_t q0 = at(b0, r - w / 2), q1 = at(b0, r + w / 2), q2 = at(b1, r + w / 2), q3 = at(b1, r - w / 2);
    p.indices.insert(p.indices.end(), {q0, q1, q2, q0, q2, q3});
  }
  const uint32_t h0 = at(neck, r - 1.25f * w), h1 = at(neck, r + 1.25f * w), h2 = at(a1, r);
  p.indices.insert(p.indices.end(), {h0, h1, h2});
  // Both sides visible: the reverse winding too.
  const size_t front = p.indices.size();
  for (size_t i = 0; i < front; i += 3)
    p.indices.insert(p.indices.end(), {p.indices[i + 2], p.indices[i + 1], p.indices[i]});
  return p;
}

std::string CounterText(const std::string& language, int step, int count) {
  const std::string n = std::to_string(step + 1), of = std::to_string(count);
  const std::string lang = language.substr(0, 2);
  if (lang == "de") return "Schritt " + n + " von " + of;
  if (lang == "fr") return "Étape " + n + " sur " + of;
  if (lang == "es") return "Paso " + n + " de " + of;
  if (lang == "pt") return "Passo " + n + " de " + of;
  return "Step " + n + " of " + of;
}

}  // namespace

const char* ToString(BenchProblem::Kind kind) {
  switch (kind) {
    case BenchProblem::Kind::kWrongPart:
      return "wrong_part";
    case BenchProblem::Kind::kTurned:
      return "turned";
    case BenchProblem::Kind::kOffset:
      return "offset";
    case BenchProblem::Kind::kNotSeated:
      return "not_seated";
    case BenchProblem::Kind::kMissing:
      return "missing";
    case BenchProblem::Kind::kUnknown:
      return "unknown";
  }
  return "unknown";
}

struct LessonComposer::Impl {
  const Lesson& lesson;
  View projector;
  ComposerOptions options;
  std::map<std::pair<std::string, int>, std::unique_ptr<text::Font>> fonts;
  std::map<std::string, std::shared_ptr<const Mesh>> meshes;
  std::map<std::string, Image> images;
  std::map<std::string, std::unique_ptr<media::VideoPlayer>> videos;
  std::map<int, std::shared_ptr<const Mesh>> text_panels;  // per step: static
  std::map<int, TextReport> text_reports;
  std::map<std::string, std::shared_ptr<const Mesh>> cached;  // key: content; dynamic items
  Image last_video_frame;
  std::shared_ptr<const Mesh> box_mesh;

  Impl(const Lesson& l, const View& p, const ComposerOptions& o) : lesson(l), projector(p), options(o) {}

  text::Font& GetFont(const std::string& path, int px) {
    px = std::clamp(px, 6, 512);
    auto& f = fonts[{path, px}];
    if (!f) f = std::make_unique<text::Font>(path, px);
    return *f;
  }

  std::shared_ptr<const Mesh> GetMesh(const std::string& path) {
    auto& m = meshes[path];
    if (!m) {
      m = std::make_shared<const Mesh>(LoadMesh(path));
      if (m->TriangleCount() == 0) throw InputError({path, 0, 0, ""}, "the mesh has no faces");
    }
    return m;
  }

  const Image& GetImage(const std::string& path) {
    auto it = images.find(path);
    if (it == images.end()) it = images.emplace(path, LoadImage(path)).first;
    return it->second;
  }

  media::VideoPlayer& GetVideo(const std::string& path) {
    auto& v = videos[path];
    if (!v) v = std::make_unique<media::VideoPlayer>(path);
    return *v;
  }

  double PixelsPerMm(const Placement& p) const {
    const Pose camera_from_panel = projector.camera_from_workbench * p.workbench_from_panel;
    const Eigen::Vector3d c = camera_from_panel * Eigen::Vector3d::Zero();
    if (c.z() <= 0.01) return 2.0;
    const Eigen::Vector2d pc = projector.intrinsics.Project(c);
    const double dx = (projector.intrinsics.Project(camera_from_panel * Eigen::Vector3d(0.001, 0, 0)) - pc).norm();
    const double dy = (projector.intrinsics.Project(camera_from_panel * Eigen::Vector3d(0, 0.001, 0)) - pc).norm();
    return std::clamp(std::max(dx, dy), 0.2, 20.0);
  }

  // A blank panel image at the panel's resolution; `px_per_mm` gets the image's density.
  Image Blank(const Placement& p, const Eigen::Vector3f& background, double* px_per_mm) {
    *px_per_mm = PixelsPerMm(p) * options.supersample;
    const int w = std::clamp(static_cast<int>(std::ceil(p.size_mm.x() * *px_per_mm)), 8, 4096);
    const int h = std::clamp(static_cast<int>(std::ceil(p.size_mm.y() * *px_per_mm)), 8, 4096);
    Image img(w, h);
    Fill(img, background, 0, 0, w, h);
    return img;
  }

  TextReport DrawTextPanel(const Panel& panel, const Step& step, Image* out) {
    double d = 0;
    Image img = Blank(panel.placement, panel.background, &d);
    const int margin = static_cast<int>(0.5 * panel.text_mm * d);
    text::Font& title = GetFont(lesson.title_font, static_cast<int>(std::lround(panel.title_mm * d)));
    text::Font& body = GetFont(lesson.font, static_cast<int>(std::lround(panel.text_mm * d)));
    const Eigen::Vector4f color(panel.color.x(), panel.color.y(), panel.color.z(), 1.0f);
    const text::TextBox title_box{margin, margin, img.width - 2 * margin, img.height - 2 * margin};
    const text::LayoutReport t = text::DrawParagraphs(img, title, step.title, title_box, color, 0.0);
    const int gap = t.used_height + static_cast<int>(0.6 * body.line_height());
    const text::TextBox body_box{margin, margin + gap, img.width - 2 * margin, img.height - 2 * margin - gap};
    TextReport report;
    if (body_box.height > 0) {
      const text::LayoutReport b = text::DrawParagraphs(img, body, step.text, body_box, color, 0.5);
      report.lines = b.lines;
      report.lines_cut = b.lines_cut;
      report.missing_glyphs = b.missing_glyphs;
    } else {
      report.lines_cut = 1;
    }
    report.lines += t.lines;
    report.lines_cut += t.lines_cut;
    for (char32_t cp : t.missing_glyphs) report.missing_glyphs.push_back(cp);
    report.body_em_px = panel.text_mm * d / options.supersample;
    *out = std::move(img);
    return report;
  }

  std::shared_ptr<const Mesh> TextPanel(const Panel& panel, int step) {
    auto& m = text_panels[step];
    if (!m) {
      Image img;
      text_reports[step] = DrawTextPanel(panel, lesson.steps[step], &img);
      m = PanelMesh(panel.placement, std::move(img));
    }
    return m;
  }

  // A small cache for items that change now and then (counter, buttons): rebuilt only when
  // their look changes, and cleared when it grows.
  std::shared_ptr<const Mesh> Cached(const std::string& key, const std::function<std::shared_ptr<const Mesh>()>& make) {
    auto it = cached.find(key);
    if (it != cached.end()) return it->second;
    if (cached.size() > 256) cached.clear();
    return cached[key] = make();
  }

  std::shared_ptr<const Mesh> LabelPanel(const Placement& p,
                                         const std::string& label,
                                         const Eigen::Vector3f& color,
                                         const Eigen::Vector3f& background,
                                         double text_mm) {
    double d = 0;
    Image img = Blank(p, background, &d);
    text::Font& f = GetFont(lesson.font, static_cast<int>(std::lround(text_mm * d)));
    const std::u32string s = text::DecodeUtf8(label);
    const int w = text::TextWidth(f, s);
    const int baseline = (img.height + f.ascender() - f.descender()) / 2;
    text::DrawText(img, f, s, std::max(0, (img.width - w) / 2), baseline, {color.x(), color.y(), color.z(), 1});
    return PanelMesh(p, std::move(img));
  }

  std::shared_ptr<const Mesh> ButtonMesh(const Button& b, const StepState& s) {
    const double progress = s.button_progress.count(b.name) ? std::clamp(s.button_progress.at(b.name), 0.0, 1.0) : 0.0;
    const auto fired = s.button_fired_s.find(b.name);
    const bool flash =
        fired != s.button_fired_s.end() && s.now_s - fired->second >= 0 && s.now_s - fired->second < options.flash_s;
    const bool seek = b.action == ButtonAction::kSeek;
    std::string label = b.label;
    if (b.action == ButtonAction::kPlayPause) label = s.video_playing ? "pause" : "play";
    const double finger = s.seek_finger.count(b.name) ? s.seek_finger.at(b.name) : -1.0;
    // Quantised so the cache sees few distinct looks.
    const int q = static_cast<int>(progress * 20), vf = static_cast<int>(s.video_fraction * 100),
              ff = static_cast<int>(finger * 100);
    const std::string key = "button/" + b.name + "/" + std::to_string(q) + "/" + (flash ? "f" : "") + label + "/" +
                            (seek ? std::to_string(vf) + "/" + std::to_string(ff) : "");
    return Cached(key, [&] {
      double d = 0;
      Image img = Blank(b.placement, {0, 0, 0}, &d);
      const int border = std::max(2, static_cast<int>(std::lround(1.2 * d)));
      if (flash) {
        Fill(img, {1, 1, 1}, 0, 0, img.width, img.height);
      } else if (seek) {
        // The strip: a track along its long side, the clip position, the finger.
        const bool horizontal = img.width >= img.height;
        const int len = horizontal ? img.width : img.height;
        const int pos = static_cast<int>(s.video_fraction * (len - 1));
        if (horizontal) {
          Fill(img, b.color, 0, 0, pos, img.height, 0.35f);
          Fill(img, {1, 1, 1}, pos - border, 0, pos + border, img.height);
        } else {  // bottom = start
          Fill(img, b.color, 0, img.height - pos, img.width, img.height, 0.35f);
          Fill(img, {1, 1, 1}, 0, img.height - pos - border, img.width, img.height - pos + border);
        }
        if (finger >= 0) {
          const int fp = static_cast<int>(finger * (len - 1));
          if (horizontal) {
            Fill(img, {1, 0.8f, 0.1f}, fp - border, 0, fp + border, img.height);
          } else {
            Fill(img, {1, 0.8f, 0.1f}, 0, img.height - fp - border, img.width, img.height - fp + border);
          }
        }
      } else if (progress > 0) {
        // Dwell progress fills the button from the bottom up.
        Fill(img, b.color, 0, static_cast<int>(img.height * (1 - progress)), img.width, img.height, 0.6f);
      }
      Frame(img, flash ? Eigen::Vector3f(1, 1, 1) : b.color, border);
      if (!label.empty()) {
        const double text_mm = std::min(b.placement.size_mm.y() * 0.45,
                                        b.placement.size_mm.x() * 0.8 / std::max<size_t>(1, label.size()) * 1.6);
        text::Font& f = GetFont(lesson.font, std::max(6, static_cast<int>(std::lround(text_mm * d))));
        const std::u32string s32 = text::DecodeUtf8(label);
        const int w = text::TextWidth(f, s32);
        const int baseline = (img.height + f.ascender() - f.descender()) / 2;
        const Eigen::Vector3f c = flash ? Eigen::Vector3f(0, 0, 0) : Eigen::Vector3f(1, 1, 1);
        text::DrawText(img, f, s32, std::max(0, (img.width - w) / 2), baseline, {c.x(), c.y(), c.z(), 1});
      }
      return PanelMesh(b.placement, std::move(img));
    });
  }

  bool Visible(double blink_hz, double now) const { return blink_hz <= 0 || std::fmod(now * blink_hz, 1.0) < 0.5; }

  // workbench_from_parent for content relative to a part; false when that part is lost.
  bool ParentPose(const std::string& part, const StepState& s, Pose* workbench_from_parent) const {
    if (part.empty()) {
      *workbench_from_parent = Pose::Identity();
      return true;
    }
    if (s.parts_lost.count(part)) return false;
    auto it = s.part_poses.find(part);
    *workbench_from_parent = it != s.part_poses.end() ? it->second : lesson.FindPart(part)->workbench_from_part;
    return true;
  }

  Scene Compose(const StepState& s) {
    SAR_CHECK_MSG(s.step >= 0 && s.step < static_cast<int>(lesson.steps.size()), "step " << s.step);
    const Step& step = lesson.steps[s.step];
    Scene scene;
    scene.source = lesson.source;
    for (const Panel& panel : lesson.panels) {
      const Pose& pose = panel.placement.workbench_from_panel;
      switch (panel.kind) {
        case PanelKind::kText:
          scene.objects.push_back(Flat("panel/text", TextPanel(panel, s.step), pose));
          break;
        case PanelKind::kCounter: {
          const std::string label = CounterText(lesson.language, s.step, static_cast<int>(lesson.steps.size()));
          scene.objects.push_back(Flat(
              "panel/counter",
              Cached("counter/" + label,
                     [&] { return LabelPanel(panel.placement, label, panel.color, panel.background, panel.text_mm); }),
              pose));
          break;
        }
        case PanelKind::kStatus:
          if (!s.status.empty()) {
            scene.objects.push_back(
                Flat("panel/status",
                     Cached("status/" + s.status,
                            [&] {
                              return LabelPanel(
                                  panel.placement, s.status, {1.0f, 0.55f, 0.1f}, panel.background, panel.text_mm);
                            }),
                     pose));
          }
          break;
        case PanelKind::kImage:
          if (!step.images.empty()) {
            scene.objects.push_back(
                Flat("panel/image",
                     Cached("images/" + std::to_string(s.step),
                            [&] {
                              double d = 0;
                              Image img = Blank(panel.placement, panel.background, &d);
                              const int n = static_cast<int>(step.images.size()), gap = static_cast<int>(2 * d);
                              const int cell = (img.width - gap * (n - 1)) / n;
                              for (int i = 0; i < n; ++i)
                                BlitFitted(GetImage(step.images[i].path), img, i * (cell + gap), 0, cell, img.height);
                              return PanelMesh(panel.placement, std::move(img));
                            }),
                     pose));
          }
          break;
        case PanelKind::kVideo:
          if (step.video) {
            media::VideoPlayer& v = GetVideo(step.video->file);
            if (options.wait_for_video) {
              last_video_frame = v.FrameAt(s.video_s);
            } else {
              v.TryFrameAt(s.video_s, &last_video_frame);
            }
            double d = 0;
            Image img = Blank(panel.placement, panel.background, &d);
            const int bar = std::max(2, static_cast<int>(1.5 * d));
            BlitFitted(last_video_frame, img, 0, 0, img.width, img.height - 2 * bar);
            Fill(img, {0.3f, 0.3f, 0.3f}, 0, img.height - bar, img.width, img.height);
            Fill(img, {1, 1, 1}, 0, img.height - bar, static_cast<int>(s.video_fraction * img.width), img.height);
            scene.objects.push_back(Flat("panel/video", PanelMesh(panel.placement, std::move(img)), pose));
          }
          break;
      }
    }
    for (const std::string& name : step.buttons) {
      const Button* b = lesson.FindButton(name);
      if (b) scene.objects.push_back(Flat("button/" + name, ButtonMesh(*b, s), b->placement.workbench_from_panel));
    }
    for (size_t i = 0; i < step.models.size(); ++i) {
      const Model& m = step.models[i];
      Pose parent;
      if (!Visible(m.blink_hz, s.now_s) || !ParentPose(m.relative_to, s, &parent)) continue;
      // A part there wrong: its outline where it goes is drawn in red (DrawProblem) instead.
      if (std::any_of(s.problems.begin(), s.problems.end(), [&](const BenchProblem& p) {
            const Part* part = lesson.FindPart(p.part);
            return TargetRedrawn(p) && part && part->mesh == m.mesh;
          }))
        continue;
      SceneObject o = Flat("model/" + std::to_string(i), GetMesh(m.mesh), parent * m.parent_from_model);
      o.scale = m.scale;
      o.style.shading = ParseShading(m.shading, m.where);
      o.style.color = {m.color.x(), m.color.y(), m.color.z(), 1};
      scene.objects.push_back(std::move(o));
    }
    for (size_t i = 0; i < step.highlights.size(); ++i) {
      const Highlight& h = step.highlights[i];
      Pose parent;
      if (!Visible(h.blink_hz, s.now_s) || !ParentPose(h.relative_to, s, &parent)) continue;
      SceneObject o;
      if (h.kind == Highlight::Kind::kBox) {
        // A unit box scaled per axis would scale its edges' widths too; build it at size.
        const Eigen::Vector3f size = (h.size_mm / 1000).cast<float>().cwiseMax(1e-4f);
        const std::string key =
            "box/" + std::to_string(size.x()) + "/" + std::to_string(size.y()) + "/" + std::to_string(size.z());
        o = Flat("highlight/" + std::to_string(i),
                 Cached(key, [&] { return std::make_shared<const Mesh>(MakeMesh({MakeBox(size)})); }),
                 parent * h.parent_from_highlight);
        o.style.shading = gfx::Shading::kOutline;
      } else {
        const std::string key = "arrow/" + std::to_string(s.step) + "/" + std::to_string(i);
        o = Flat("highlight/" + std::to_string(i),
                 Cached(key,
                        [&] {
                          return std::make_shared<const Mesh>(
                              MakeMesh({MakeArrow(h.from.cast<float>(), h.to.cast<float>())}));
                        }),
                 parent);
      }
      o.style.color = {h.color.x(), h.color.y(), h.color.z(), 1};
      scene.objects.push_back(std::move(o));
    }
    for (size_t i = 0; i < s.problems.size(); ++i)
      DrawProblem(s.problems[i], "problem/" + std::to_string(i), s, &scene);
    return scene;
  }

  // A box outline of `size` (metres) centred at `pose`.
  SceneObject BoxOutline(const std::string& name, const Eigen::Vector3f& size, const Pose& pose) {
    const std::string key =
        "box/" + std::to_string(size.x()) + "/" + std::to_string(size.y()) + "/" + std::to_string(size.z());
    SceneObject o =
        Flat(name, Cached(key, [&] { return std::make_shared<const Mesh>(MakeMesh({MakeBox(size)})); }), pose);
    o.style.shading = gfx::Shading::kOutline;
    return o;
  }

  // The step's models that show where `p`'s part goes, drawn in red instead while it is there wrong.
  static bool TargetRedrawn(const BenchProblem& p) {
    return p.kind == BenchProblem::Kind::kTurned || p.kind == BenchProblem::Kind::kOffset;
  }

  void DrawProblem(const BenchProblem& p, const std::string& name, const StepState& s, Scene* scene) {
    using K = BenchProblem::Kind;
    const Part* part = lesson.FindPart(p.part);
    if (!part || part->mesh.empty()) return;
    const Eigen::Vector4f red(1.0f, 0.12f, 0.08f, 1.0f), lit(1.0f, 0.85f, 0.1f, 1.0f);
    const bool on = Visible(2.0, s.now_s);  // lit things blink at 2 Hz
    const std::shared_ptr<const Mesh> mesh = GetMesh(part->mesh);
    const Eigen::AlignedBox3f box(mesh->Bounds().min() * static_cast<float>(part->scale),
                                  mesh->Bounds().max() * static_cast<float>(part->scale));
    const Pose mid(Eigen::Quaterniond::Identity(), box.center().cast<double>());
    auto outline = [&](const std::string& which, const Pose& pose, const Eigen::Vector4f& color) {
      const Part* q = lesson.FindPart(which);
      if (!q || q->mesh.empty()) return;
      SceneObject o = Flat(name + "/outline", GetMesh(q->mesh), pose);
      o.scale = q->scale;
      o.style.shading = gfx::Shading::kOutline;
      o.style.color = color;
      scene->objects.push_back(std::move(o));
    };
    auto place = [&](const Eigen::Vector4f& color) {  // the part's box where it goes, a little larger
      SceneObject o =
          BoxOutline(name + "/place", box.sizes() + Eigen::Vector3f::Constant(0.008f), p.workbench_from_target * mid);
      o.style.color = color;
      scene->objects.push_back(std::move(o));
    };
    auto bin = [&] {
      const Bin* b = p.bin.empty() ? nullptr : lesson.FindBin(p.bin);
      if (!b || !on) return;
      const Eigen::Vector3f size(static_cast<float>(b->placement.size_mm.x() / 1000),
                                 static_cast<float>(b->placement.size_mm.y() / 1000),
                                 static_cast<float>(b->height_mm / 1000));
      SceneObject o = BoxOutline(
          name + "/bin",
          size,
          b->placement.workbench_from_panel * Pose(Eigen::Quaterniond::Identity(), {0, 0, b->height_mm / 2000}));
      o.style.color = lit;
      scene->objects.push_back(std::move(o));
    };
    // Where an arrow goes: just above the part's top where it goes.
    const Eigen::Vector3d centre = p.workbench_from_target * box.center().cast<double>();
    double top = -1e9;
    for (int c = 0; c < 8; ++c)
      top = std::max(
          top,
          (p.workbench_from_target * box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>()).z());
    const Eigen::Vector3f above(
        static_cast<float>(centre.x()), static_cast<float>(centre.y()), static_cast<float>(top + 0.004));
    const float reach = 0.5f * std::max(box.sizes().x(), box.sizes().y());
    auto arrow = [&](MeshPrimitive prim, const std::string& key) {
      SceneObject o = Flat(name + "/arrow",
                           Cached(key, [&] { return std::make_shared<const Mesh>(MakeMesh({std::move(prim)})); }),
                           Pose::Identity());
      o.style.color = red;
      scene->objects.push_back(std::move(o));
    };
    switch (p.kind) {
      case K::kWrongPart:
        outline(p.seen, p.workbench_from_seen, red);
        bin();
        break;
      case K::kTurned: {
        outline(p.part, p.workbench_from_target, red);
        // The turn to make, from where it is to where it goes, drawn round the part's middle.
        const float turn = static_cast<float>(p.turn_deg * M_PI / 180);
        const float a0 = static_cast<float>(M_PI / 2) - turn / 2;
        std::ostringstream key;
        key << "turn/" << above.transpose() << "/" << reach << "/" << p.turn_deg;
        arrow(MakeTurnArrow(above, 1.25f * reach, a0, a0 + turn), key.str());  // round the outside of it
        break;
      }
      case K::kOffset: {
        outline(p.part, p.workbench_from_target, red);
        // From where it is towards where it goes, at least 3 cm long.
        const Eigen::Vector3d seen = p.workbench_from_seen * box.center().cast<double>();
        Eigen::Vector3f d = (centre - seen).cast<float>();
        d.z() = 0;
        if (d.norm() < 1e-4f) break;
        const float len = std::max(d.norm(), 0.03f);
        const Eigen::Vector3f to = above + d.normalized() * (reach + len);
        std::ostringstream key;
        key << "move/" << above.transpose() << "/" << to.transpose();
        arrow(MakeArrow(above + d.normalized() * reach, to), key.str());
        break;
      }
      case K::kNotSeated:
        if (on) place(lit);
        break;
      case K::kMissing:
        if (on) place(lit);
        bin();
        break;
      case K::kUnknown:
        place(red);
        break;
    }
  }
};

LessonComposer::LessonComposer(const Lesson& lesson, const View& projector, ComposerOptions options)
    : impl_((options.Check(), std::make_unique<Impl>(lesson, projector, options))) {
  // Load what every step needs now, so a missing asset shows before the session starts.
  for (const Part& p : lesson.parts)
    if (!p.mesh.empty()) impl_->GetMesh(p.mesh);
  for (const Step& s : lesson.steps) {
    for (const Model& m : s.models) impl_->GetMesh(m.mesh);
    for (const auto& i : s.images) impl_->GetImage(i.path);
  }
}

LessonComposer::~LessonComposer() = default;

Scene LessonComposer::Compose(const StepState& state) { return impl_->Compose(state); }
double LessonComposer::PixelsPerMm(const Placement& p) const { return impl_->PixelsPerMm(p); }
std::shared_ptr<const Mesh> LessonComposer::LoadedMesh(const std::string& path) { return impl_->GetMesh(path); }

LessonComposer::TextReport LessonComposer::CheckText(int step) {
  const Panel* panel = impl_->lesson.FindPanel(PanelKind::kText);
  if (!panel) return {};
  impl_->TextPanel(*panel, step);
  return impl_->text_reports[step];
}

Image ContactSheet(const std::vector<Image>& previews,
                   const std::vector<std::string>& labels,
                   int columns,
                   int thumb_width) {
  SAR_CHECK(!previews.empty() && previews.size() == labels.size() && columns > 0 && thumb_width > 16);
  const double aspect = static_cast<double>(previews[0].height) / previews[0].width;
  const int th = static_cast<int>(thumb_width * aspect), label_h = 28, gap = 8;
  const int rows = (static_cast<int>(previews.size()) + columns - 1) / columns;
  Image sheet(columns * (thumb_width + gap) + gap, rows * (th + label_h + gap) + gap);
  Fill(sheet, {0.12f, 0.12f, 0.12f}, 0, 0, sheet.width, sheet.height);
  text::Font font(text::DefaultFontPath(), 16);
  for (size_t i = 0; i < previews.size(); ++i) {
    const int x = gap + static_cast<int>(i % columns) * (thumb_width + gap);
    const int y = gap + static_cast<int>(i / columns) * (th + label_h + gap);
    text::DrawText(sheet, font, text::DecodeUtf8(labels[i]), x, y + 18, {1, 1, 1, 1});
    Blit(previews[i], sheet, x, y + label_h, thumb_width, th);
  }
  return sheet;
}

}  // namespace sar::lesson
