#include "sar/lesson/lesson.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "sar/assets/mesh.h"
#include "sar/core/hash.h"
#include "sar/core/paths.h"
#include "sar/core/yaml.h"
#include "sar/text/text.h"

namespace fs = std::filesystem;

namespace sar::lesson {

std::string Problem::ToString() const {
  const std::string w = where.ToString();
  return (w.empty() ? "" : w + ": ") + (severity == Severity::kError ? "error: " : "warning: ") + message;
}

const char* ToString(PanelKind k) {
  switch (k) {
    case PanelKind::kText:
      return "text";
    case PanelKind::kImage:
      return "image";
    case PanelKind::kVideo:
      return "video";
    case PanelKind::kCounter:
      return "counter";
    case PanelKind::kStatus:
      return "status";
  }
  return "?";
}

const char* ToString(ButtonAction a) {
  switch (a) {
    case ButtonAction::kFirst:
      return "first";
    case ButtonAction::kPrevious:
      return "previous";
    case ButtonAction::kNext:
      return "next";
    case ButtonAction::kLast:
      return "last";
    case ButtonAction::kPlayPause:
      return "play_pause";
    case ButtonAction::kSeek:
      return "seek";
    case ButtonAction::kJump:
      return "jump";
  }
  return "?";
}

int Lesson::StepIndex(const std::string& id) const {
  for (size_t i = 0; i < steps.size(); ++i) {
    if (steps[i].id == id) return static_cast<int>(i);
  }
  return -1;
}
const Panel* Lesson::FindPanel(PanelKind kind) const {
  for (const Panel& p : panels) {
    if (p.kind == kind) return &p;
  }
  return nullptr;
}
const Button* Lesson::FindButton(const std::string& name) const {
  for (const Button& b : buttons) {
    if (b.name == name) return &b;
  }
  return nullptr;
}
const Bin* Lesson::FindBin(const std::string& name) const {
  for (const Bin& b : bins) {
    if (b.name == name) return &b;
  }
  return nullptr;
}

const Part* Lesson::FindPart(const std::string& name) const {
  for (const Part& p : parts) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

std::string ContentHash(const Lesson& lesson) {
  std::vector<std::string> files = {lesson.source, lesson.font, lesson.title_font};
  for (const Part& p : lesson.parts)
    if (!p.mesh.empty()) files.push_back(p.mesh);
  for (const Step& s : lesson.steps) {
    for (const Step::ImageRef& i : s.images) files.push_back(i.path);
    if (s.video) files.push_back(s.video->file);
    for (const Model& m : s.models) files.push_back(m.mesh);
  }
  Fnv1a h;
  std::set<std::string> seen;
  std::error_code ec;
  const auto folder = std::filesystem::weakly_canonical(std::filesystem::absolute(lesson.folder), ec);
  for (const std::string& f : files) {
    if (f.empty() || !seen.insert(f).second) continue;
    // The name as the lesson sees it (inside its folder), so a copied lesson hashes the same.
    const std::string name =
        std::filesystem::weakly_canonical(std::filesystem::absolute(f), ec).lexically_relative(folder).generic_string();
    h.Add(name.starts_with("..") || name.empty() ? std::filesystem::path(f).filename().string() : name);
    h.Add("\0", 1);
    h.AddFile(f);
  }
  return h.Hex();
}

bool HasErrors(const std::vector<Problem>& problems) {
  return std::any_of(
      problems.begin(), problems.end(), [](const Problem& p) { return p.severity == Problem::Severity::kError; });
}

std::string ProblemsToJson(const std::vector<Problem>& problems) {
  nlohmann::json out = nlohmann::json::array();
  for (const Problem& p : problems) {
    out.push_back({{"file", p.where.file},
                   {"line", p.where.line},
                   {"column", p.where.column},
                   {"key", p.where.key},
                   {"severity", p.severity == Problem::Severity::kError ? "error" : "warning"},
                   {"message", p.message}});
  }
  return out.dump(2);
}

std::optional<std::string> ResolveAsset(const std::string& folder, const std::string& relative, std::string* error) {
  auto fail = [&](const std::string& m) -> std::optional<std::string> {
    *error = m;
    return std::nullopt;
  };
  if (relative.empty()) return fail("the path is empty");
  const fs::path rel(relative);
  if (rel.is_absolute() || relative[0] == '~') {
    return fail("'" + relative + "' is absolute: asset paths are relative to the lesson file's folder");
  }
  for (const fs::path& part : rel) {
    if (part == "..") return fail("'" + relative + "' leaves the lesson folder ('..' is not allowed)");
  }
  std::error_code ec;
  const fs::path root = fs::canonical(folder.empty() ? "." : folder, ec);
  const fs::path full = fs::path(folder.empty() ? "." : folder) / rel;
  if (!fs::exists(full, ec)) return fail("'" + relative + "' not found (looked for " + full.string() + ")");
  const fs::path real = fs::canonical(full, ec);
  if (ec) return fail("'" + relative + "' cannot be resolved: " + ec.message());
  // A symbolic link may point out of the folder: compare the real paths.
  const auto mismatch = std::mismatch(root.begin(), root.end(), real.begin(), real.end());
  if (mismatch.first != root.end()) {
    return fail("'" + relative + "' is a link to " + real.string() + ", outside the lesson folder");
  }
  if (!fs::is_regular_file(real, ec)) return fail("'" + relative + "' is not a file");
  return full.lexically_normal().string();
}

namespace {

// Farther than this from the workbench origin, a position in a lesson in metres is taken to be
// one written in millimetres, and warned about.
constexpr double kFarM = 3.0;

using Severity = Problem::Severity;

// Names of steps and buttons: [A-Za-z0-9_-]+ (no std::regex: it recurses per character, and a
// long enough name overflows the stack).
bool IsName(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
}

// A BCP 47-ish language tag: 2-3 lowercase letters, then -subtags of 2-8 letters or digits.
bool IsLanguageTag(const std::string& s) {
  size_t i = 0;
  while (i < s.size() && s[i] >= 'a' && s[i] <= 'z') ++i;
  if (i < 2 || i > 3) return false;
  while (i < s.size()) {
    if (s[i++] != '-') return false;
    size_t n = 0;
    while (i < s.size() && std::isalnum(static_cast<unsigned char>(s[i]))) ++i, ++n;
    if (n < 2 || n > 8) return false;
  }
  return true;
}

// Collects problems while parsing; a bad item is reported and parsing goes on with the next.
struct Parser {
  Lesson& lesson;
  std::vector<Problem>& problems;
  std::set<std::string> all_ids = {};  // ids of every step, also of those that failed to parse

  void Error(const SourceLocation& w, const std::string& m) { problems.push_back({Severity::kError, w, m}); }
  void Warn(const SourceLocation& w, const std::string& m) { problems.push_back({Severity::kWarning, w, m}); }

  // Runs `f`, turning an InputError into a problem. Returns whether it succeeded.
  bool Guard(const std::function<void()>& f) {
    try {
      f();
      return true;
    } catch (const InputError& e) {
      Error(e.where(), e.message());
      return false;
    }
  }

  std::string Asset(const YamlNode& n) {
    std::string error;
    const std::string rel = n.AsString();
    auto resolved = ResolveAsset(lesson.folder, rel, &error);
    if (!resolved) n.Fail(error);
    return *resolved;
  }

  static Eigen::Vector3f Color(const YamlNode& n) {
    const std::vector<double> v = n.AsDoubles(3);
    for (double c : v) {
      if (!(c >= 0 && c <= 1)) n.Fail("colour components are 0..1, got " + std::to_string(c));
    }
    return Eigen::Vector3d(v[0], v[1], v[2]).cast<float>();
  }

  static double Positive(const YamlNode& n, double max) {
    const double v = n.AsDouble();
    if (!(v > 0 && v <= max)) {
      std::ostringstream os;
      os << "must be > 0 and <= " << max << ", got " << v;
      n.Fail(os.str());
    }
    return v;
  }

  static double BlinkHz(const YamlNode& n) {
    auto b = n.Find("blink_hz");
    if (!b) return 0;
    const double v = b->AsDouble();
    if (!(v >= 0 && v <= 5)) b->Fail("blink_hz is 0 (steady) to 5 Hz (faster flicker can trigger seizures)");
    return v;
  }

  // A position in the lesson's units, in metres. In a lesson in metres, a position several metres
  // from the origin is almost always one written in millimetres.
  Eigen::Vector3d Position(const YamlNode& n, const Eigen::Vector3d& v) {
    if (lesson.units_m == 1.0 && v.cwiseAbs().maxCoeff() > kFarM) {
      std::ostringstream os;
      os << "a position " << v.cwiseAbs().maxCoeff()
         << " m from the workbench origin: positions are in metres (a lesson in millimetres says units: mm)";
      Warn(n.Location(), os.str());
    }
    return v * lesson.units_m;
  }
  Eigen::Vector3d Position(const YamlNode& n) { return Position(n, n.AsVector3()); }
  Pose PoseIn(const YamlNode& n) {
    const Pose p = ParsePose(n);
    if (!n.Has("translation")) return p;
    return {p.rotation(), Position(n["translation"], p.translation())};
  }

  // The default scale of a mesh: the lesson's units, except for glTF (metres by its
  // specification) and STEP / IGES (which say their unit; they load in metres).
  double DefaultMeshScale(const std::string& mesh) const { return MeshFileHasUnit(mesh) ? 1.0 : lesson.units_m; }

  // centre: [x, y] or [x, y, z] on the bench with rotation_deg about z, or a full pose.
  Placement ParsePlacement(const YamlNode& n) {
    Placement p;
    p.where = n.Location();
    if (n.Has("pose") && (n.Has("centre") || n.Has("rotation_deg"))) {
      n["pose"].Fail("give either pose or centre (+ rotation_deg), not both");
    }
    if (auto pose = n.Find("pose")) {
      p.workbench_from_panel = PoseIn(*pose);
    } else {
      const YamlNode c = n["centre"];
      const size_t count = c.IsSequence() ? c.Items().size() : 0;
      if (count != 2 && count != 3) c.Fail("expected [x, y] or [x, y, z] in the lesson's units (workbench frame)");
      const std::vector<double> v = c.AsDoubles(count);
      const double rz = n.Get<double>("rotation_deg", 0.0) * M_PI / 180.0;
      p.workbench_from_panel = Pose::FromEulerXyz(0, 0, rz, Position(c, {v[0], v[1], count == 3 ? v[2] : 0.0}));
    }
    const YamlNode s = n["size_mm"];
    const std::vector<double> v = s.AsDoubles(2);
    if (!(v[0] >= 5 && v[1] >= 5 && v[0] <= 2000 && v[1] <= 2000)) s.Fail("sizes are 5 to 2000 mm");
    p.size_mm = {v[0], v[1]};
    return p;
  }

  void ParseMeta(const YamlNode& m) {
    m.CheckKeys({"title", "product", "author", "revision", "language"});
    lesson.title = m["title"].AsString();
    lesson.product = m.Get<std::string>("product", "");
    lesson.author = m.Get<std::string>("author", "");
    lesson.version = m.Get<std::string>("revision", "");
    lesson.language = m.Get<std::string>("language", "en");
    if (!IsLanguageTag(lesson.language)) {
      m["language"].Fail("expected a language tag such as en, de or pt-BR, got '" + lesson.language + "'");
    }
  }

  void ParseLayout(const YamlNode& layout) {
    layout.CheckKeys({"panels", "buttons", "bins"});
    std::set<std::string> names;
    if (auto panels = layout.Find("panels")) {
      for (const YamlNode& n : panels->Items()) {
        Guard([&] {
          n.CheckKeys({"name",
                       "kind",
                       "centre",
                       "rotation_deg",
                       "pose",
                       "size_mm",
                       "text_mm",
                       "title_mm",
                       "color",
                       "background"});
          Panel p;
          const std::string kind = n["kind"].AsChoice("panel kind", {"text", "image", "video", "counter", "status"});
          static const std::map<std::string, PanelKind> kKinds = {{"text", PanelKind::kText},
                                                                  {"image", PanelKind::kImage},
                                                                  {"video", PanelKind::kVideo},
                                                                  {"counter", PanelKind::kCounter},
                                                                  {"status", PanelKind::kStatus}};
          p.kind = kKinds.at(kind);
          p.name = n.Get<std::string>("name", kind);
          if (!names.insert(p.name).second) n["name"].Fail("a second panel named '" + p.name + "'");
          if (lesson.FindPanel(p.kind)) n["kind"].Fail(std::string("a second '") + kind + "' panel: one of each kind");
          p.placement = ParsePlacement(n);
          if (auto t = n.Find("text_mm")) p.text_mm = Positive(*t, 200);
          if (auto t = n.Find("title_mm")) p.title_mm = Positive(*t, 200);
          if (auto c = n.Find("color")) p.color = Color(*c);
          if (auto c = n.Find("background")) p.background = Color(*c);
          lesson.panels.push_back(p);
        });
      }
    }
    if (auto bins = layout.Find("bins")) ParseBins(*bins);
    if (auto buttons = layout.Find("buttons")) {
      for (const YamlNode& n : buttons->Items()) {
        Guard([&] {
          n.CheckKeys({"name", "action", "centre", "rotation_deg", "pose", "size_mm", "label", "color"});
          Button b;
          const std::string action =
              n["action"].AsChoice("action", {"first", "previous", "next", "last", "play_pause", "seek", "jump"});
          static const std::map<std::string, ButtonAction> kActions = {{"first", ButtonAction::kFirst},
                                                                       {"previous", ButtonAction::kPrevious},
                                                                       {"next", ButtonAction::kNext},
                                                                       {"last", ButtonAction::kLast},
                                                                       {"play_pause", ButtonAction::kPlayPause},
                                                                       {"seek", ButtonAction::kSeek},
                                                                       {"jump", ButtonAction::kJump}};
          b.action = kActions.at(action);
          b.name = n.Get<std::string>("name", action);
          if (!IsName(b.name)) n["name"].Fail("names are letters, digits, _ and -");
          if (lesson.FindButton(b.name)) n["name"].Fail("a second button named '" + b.name + "'");
          b.placement = ParsePlacement(n);
          static const std::map<ButtonAction, std::string> kLabels = {{ButtonAction::kFirst, "|<"},
                                                                      {ButtonAction::kPrevious, "<"},
                                                                      {ButtonAction::kNext, ">"},
                                                                      {ButtonAction::kLast, ">|"},
                                                                      {ButtonAction::kPlayPause, "play"},
                                                                      {ButtonAction::kSeek, ""},
                                                                      {ButtonAction::kJump, b.name}};
          b.label = n.Get<std::string>("label", kLabels.at(b.action));
          if (auto c = n.Find("color")) b.color = Color(*c);
          lesson.buttons.push_back(b);
        });
      }
    }
  }

  void ParseBins(const YamlNode& bins) {
    for (const YamlNode& n : bins.Items()) {
      Guard([&] {
        n.CheckKeys({"name", "label", "centre", "rotation_deg", "pose", "size_mm", "height_mm"});
        Bin b;
        b.name = n["name"].AsString();
        if (!IsName(b.name)) n["name"].Fail("names are letters, digits, _ and -");
        if (lesson.FindBin(b.name)) n["name"].Fail("a second bin named '" + b.name + "'");
        b.label = n.Get<std::string>("label", "the bin " + b.name);
        b.placement = ParsePlacement(n);
        if (auto h = n.Find("height_mm")) b.height_mm = Positive(*h, 500);
        lesson.bins.push_back(b);
      });
    }
  }

  void ParseParts(const YamlNode& parts) {
    for (const YamlNode& n : parts.Items()) {
      Guard([&] {
        n.CheckKeys({"name", "mesh", "scale", "workbench_from_part", "track", "tracking", "assembled", "bin"});
        Part p;
        p.where = n.Location();
        p.name = n["name"].AsString();
        if (lesson.FindPart(p.name)) n["name"].Fail("a second part named '" + p.name + "'");
        p.track = n.Get<bool>("track", true);
        // A part that is not tracked may be only a frame on the bench (the fixture's).
        if (p.track || n.Has("mesh")) p.mesh = Asset(n["mesh"]);
        p.scale = n.Has("scale") ? Positive(n["scale"], 100) : DefaultMeshScale(p.mesh);
        if (auto pose = n.Find("workbench_from_part")) p.workbench_from_part = PoseIn(*pose);
        if (auto a = n.Find("assembled")) {
          a->CheckKeys({"relative_to", "pose"});
          if (n.Has("workbench_from_part"))
            a->Fail("give assembled (where it goes on another part) or workbench_from_part, not both");
          if (p.mesh.empty()) a->Fail("a part that is assembled needs its mesh");
          Assembled as;
          as.relative_to = (*a)["relative_to"].AsString();
          const Part* parent = lesson.FindPart(as.relative_to);
          if (!parent) (*a)["relative_to"].Fail("no part named '" + as.relative_to + "' before this one in parts");
          if (auto pose = a->Find("pose")) as.parent_from_part = PoseIn(*pose);
          p.workbench_from_part = parent->workbench_from_part * as.parent_from_part;
          p.assembled = as;
        }
        if (auto b = n.Find("bin")) {
          p.bin = b->AsString();
          if (!lesson.FindBin(p.bin)) b->Fail("no bin named '" + p.bin + "' in layout.bins");
        }
        if (auto t = n.Find("tracking")) {
          if (!t->IsMap()) t->Fail("a map of tracker options (docs/tracking.md, \"Options\")");
          if (!p.track) t->Fail("tracker options on a part with track: false");
          p.tracking = std::make_shared<const YamlNode>(*t);
        }
        lesson.parts.push_back(p);
      });
    }
  }

  std::string RelativeTo(const YamlNode& n) {
    auto r = n.Find("relative_to");
    if (!r) return "";
    const std::string name = r->AsString();
    if (!lesson.FindPart(name)) r->Fail("no part named '" + name + "' in the lesson's parts");
    return name;
  }

  Model ParseModel(const YamlNode& n) {
    n.CheckKeys({"mesh", "relative_to", "pose", "scale", "shading", "color", "blink_hz"});
    Model m;
    m.where = n.Location();
    m.mesh = Asset(n["mesh"]);
    m.relative_to = RelativeTo(n);
    if (auto p = n.Find("pose")) m.parent_from_model = PoseIn(*p);
    if (auto s = n.Find("scale")) {
      m.scale = Positive(*s, 100);
    } else {
      // A part's own mesh keeps the part's units (a millimetre STL part: its scale 0.001): the
      // part it is placed relative to first, else any part with that mesh; other meshes are in
      // the lesson's units.
      const Part* own = m.relative_to.empty() ? nullptr : lesson.FindPart(m.relative_to);
      if (own && own->mesh != m.mesh) own = nullptr;
      for (const Part& p : lesson.parts)
        if (!own && p.mesh == m.mesh) own = &p;
      m.scale = own ? own->scale : DefaultMeshScale(m.mesh);
    }
    if (auto s = n.Find("shading")) {
      m.shading = s->AsChoice("shading", {"unlit", "lit", "wireframe", "outline"});
    }
    if (auto c = n.Find("color")) m.color = Color(*c);
    m.blink_hz = BlinkHz(n);
    return m;
  }

  Highlight ParseHighlight(const YamlNode& n) {
    Highlight h;
    h.where = n.Location();
    const YamlNode kind_node = n["kind"];
    const std::string kind = kind_node.AsString();
    if (kind != "box" && kind != "arrow") {
      const std::string hint = kind == "outline" ? " (an outline is a model with shading: outline)" : "";
      kind_node.Fail(UnknownValueMessage("highlight kind", kind, {"box", "arrow"}) + hint);
    }
    if (kind == "box") {
      n.CheckKeys({"kind", "relative_to", "pose", "size_mm", "color", "blink_hz"});
      h.kind = Highlight::Kind::kBox;
      if (auto p = n.Find("pose")) h.parent_from_highlight = PoseIn(*p);
      const YamlNode s = n["size_mm"];
      const auto v = s.AsDoubles(3);
      if (!(v[0] > 0 && v[1] > 0 && v[2] >= 0)) s.Fail("box sizes must be positive (height may be 0: a flat frame)");
      h.size_mm = {v[0], v[1], v[2]};
    } else if (kind == "arrow") {
      n.CheckKeys({"kind", "relative_to", "from", "to", "color", "blink_hz"});
      h.kind = Highlight::Kind::kArrow;
      h.from = Position(n["from"]);
      h.to = Position(n["to"]);
      if ((h.to - h.from).norm() < 0.005) n["to"].Fail("an arrow must be at least 5 mm long");
    }
    h.relative_to = RelativeTo(n);
    if (auto c = n.Find("color")) h.color = Color(*c);
    h.blink_hz = BlinkHz(n);
    return h;
  }

  size_t ErrorCount() const {
    return static_cast<size_t>(std::count_if(
        problems.begin(), problems.end(), [](const Problem& p) { return p.severity == Severity::kError; }));
  }

  // A step's references to other steps, checked once every id is known.
  struct StepRefs {
    std::string next;
    std::vector<std::pair<std::string, std::string>> jumps;  ///< button, target
  };

  // Parses one step and reports every problem in it, not just the first: each key is checked on
  // its own. The step joins the lesson only when it has none; `refs` gets its references either
  // way, so a `next:` naming no step is reported for a step with other problems too.
  bool ParseStep(const YamlNode& n, std::set<std::string>* ids, StepRefs* refs) {
    const size_t errors_before = ErrorCount();
    Step s;
    s.where = n.Location();
    Guard([&] {
      n.CheckKeys(
          {"id", "title", "text", "images", "video", "models", "highlights", "buttons", "confirm", "next", "jumps"});
    });
    Guard([&] {
      s.id = n["id"].AsString();
      all_ids.insert(s.id);
      if (!IsName(s.id)) n["id"].Fail("step ids are letters, digits, _ and -");
      if (!ids->insert(s.id).second) n["id"].Fail("a second step with id '" + s.id + "'");
    });
    Guard([&] { s.title = n["title"].AsString(); });
    Guard([&] { s.text = n.Get<std::string>("text", ""); });
    if (auto images = n.Find("images")) {
      if (!lesson.FindPanel(PanelKind::kImage)) {
        Guard([&] { images->Fail("the step has images but the layout has no image panel"); });
      }
      Guard([&] {
        for (const YamlNode& i : images->Items()) Guard([&] { s.images.push_back({Asset(i), i.Location()}); });
      });
    }
    if (auto v = n.Find("video")) Guard([&] { s.video = ParseVideo(*v); });
    if (auto models = n.Find("models")) {
      Guard([&] {
        for (const YamlNode& m : models->Items()) Guard([&] { s.models.push_back(ParseModel(m)); });
      });
    }
    if (auto hs = n.Find("highlights")) {
      Guard([&] {
        for (const YamlNode& h : hs->Items()) Guard([&] { s.highlights.push_back(ParseHighlight(h)); });
      });
    }
    Guard([&] { ParseStepButtons(n, &s); });
    Guard([&] { ParseConfirm(n, &s); });
    Guard([&] {
      s.next = n.Get<std::string>("next", "");
      refs->next = s.next;
    });
    if (auto j = n.Find("jumps")) {
      Guard([&] {
        for (const std::string& button : j->Keys()) {
          Guard([&] {
            const Button* b = lesson.FindButton(button);
            if (!b) (*j)[button].Fail("no button named '" + button + "' in layout.buttons");
            if (b->action != ButtonAction::kJump) {
              (*j)[button].Fail("the button '" + button + "' has action " + ToString(b->action) + ", not jump");
            }
            s.jumps[button] = (*j)[button].AsString();
            refs->jumps.emplace_back(button, s.jumps[button]);
            if (std::find(s.buttons.begin(), s.buttons.end(), button) == s.buttons.end()) s.buttons.push_back(button);
          });
        }
      });
    }
    if (ErrorCount() != errors_before) return false;
    lesson.steps.push_back(s);
    return true;
  }

  VideoClip ParseVideo(const YamlNode& v) {
    if (!lesson.FindPanel(PanelKind::kVideo)) v.Fail("the step has a video but the layout has no video panel");
    VideoClip clip;
    clip.where = v.Location();
    if (!v.IsMap()) v.Fail("expected {file: ..., in_s: ..., out_s: ..., loop: ..., autoplay: ...}");
    v.CheckKeys({"file", "in_s", "out_s", "loop", "autoplay"});
    clip.file = Asset(v["file"]);
    clip.in_s = v.Get<double>("in_s", 0.0);
    clip.out_s = v.Get<double>("out_s", -1.0);
    if (clip.in_s < 0) v["in_s"].Fail("in_s must be >= 0");
    if (clip.out_s >= 0 && clip.out_s <= clip.in_s) v["out_s"].Fail("out_s must be after in_s");
    clip.loop = v.Get<bool>("loop", true);
    clip.autoplay = v.Get<bool>("autoplay", true);
    return clip;
  }

  void ParseStepButtons(const YamlNode& n, Step* s) {
    if (auto listed = n.Find("buttons")) {
      for (const YamlNode& name : listed->Items()) {
        Guard([&] {
          const std::string bn = name.AsString();
          if (!lesson.FindButton(bn)) name.Fail("no button named '" + bn + "' in layout.buttons");
          s->buttons.push_back(bn);
        });
      }
      return;
    }
    // Default: navigation, and the video controls when there is a video.
    for (const Button& b : lesson.buttons) {
      const bool video_control = b.action == ButtonAction::kPlayPause || b.action == ButtonAction::kSeek;
      if (b.action == ButtonAction::kJump || (video_control && !s->video && !n.Has("video"))) continue;
      s->buttons.push_back(b.name);
    }
  }

  static double NonNegativeUpTo(const YamlNode& n, double max) {
    const double v = n.AsDouble();
    if (!(v >= 0 && v <= max)) {
      std::ostringstream os;
      os << "must be >= 0 and <= " << max << ", got " << v;
      n.Fail(os.str());
    }
    return v;
  }

  // One kind of evidence (docs/verification.md): {part: P, at: assembled | {relative_to, pose},
  // within_mm, within_deg}, {pick: BIN}, {absent: P}, {all: [...]}, {any: [...]}. The outermost
  // may also say settle_s.
  Evidence ParseEvidence(const YamlNode& n, bool outermost) {
    Evidence e;
    e.where = n.Location();
    if (!n.IsMap()) n.Fail("evidence is a map: {part: ...}, {pick: ...}, {absent: ...}, {all: [...]} or {any: [...]}");
    int kinds = 0;
    for (const char* k : {"part", "pick", "absent", "all", "any"}) kinds += n.Has(k);
    if (kinds != 1) n.Fail("give exactly one of part, pick, absent, all or any");
    auto part_at = [&](const YamlNode& name) {
      e.part = name.AsString();
      const Part* part = lesson.FindPart(e.part);
      if (!part) name.Fail("no part named '" + e.part + "' in the lesson's parts");
      auto at = n.Find("at");
      const bool scalar = at && !at->IsMap() && !at->IsSequence();
      if (!at || (scalar && at->AsString() == "assembled")) {
        if (!part->assembled) {
          (at ? *at : name)
              .Fail("the part '" + e.part +
                    "' has no assembled pose: give it assembled: in parts, or say at: {relative_to: ..., pose: ...}");
        }
        e.relative_to = part->assembled->relative_to;
        e.parent_from_part = part->assembled->parent_from_part;
        return;
      }
      if (!at->IsMap()) at->Fail("at is 'assembled' or {relative_to: PART, pose: {...}}");
      at->CheckKeys({"relative_to", "pose"});
      e.relative_to = (*at)["relative_to"].AsString();
      if (!lesson.FindPart(e.relative_to))
        (*at)["relative_to"].Fail("no part named '" + e.relative_to + "' in the lesson's parts");
      if (e.relative_to == e.part) (*at)["relative_to"].Fail("a part's pose relative to itself");
      if (auto pose = at->Find("pose")) e.parent_from_part = PoseIn(*pose);
    };
    std::vector<std::string> keys;
    if (outermost) keys.push_back("settle_s");
    if (n.Has("part") || n.Has("absent")) {  // a part at its pose, or not there: the same keys
      const char* key = n.Has("part") ? "part" : "absent";
      e.kind = n.Has("part") ? Evidence::Kind::kPart : Evidence::Kind::kAbsent;
      keys.insert(keys.end(), {key, "at", "within_mm", "within_deg"});
      n.CheckKeys(keys);
      part_at(n[key]);
      if (auto w = n.Find("within_mm")) e.within_mm = Positive(*w, 100);
      if (auto w = n.Find("within_deg")) e.within_deg = Positive(*w, 180);
    } else if (auto b = n.Find("pick")) {
      e.kind = Evidence::Kind::kPick;
      keys.push_back("pick");
      n.CheckKeys(keys);
      e.bin = b->AsString();
      if (!lesson.FindBin(e.bin)) b->Fail("no bin named '" + e.bin + "' in layout.bins");
    } else {
      const bool all = n.Has("all");
      e.kind = all ? Evidence::Kind::kAll : Evidence::Kind::kAny;
      keys.push_back(all ? "all" : "any");
      n.CheckKeys(keys);
      const YamlNode list = n[all ? "all" : "any"];
      const auto items = list.Items();
      if (items.empty()) list.Fail("a list of evidence, at least one");
      for (const YamlNode& item : items) e.of.push_back(ParseEvidence(item, false));
    }
    return e;
  }

  void ParseConfirm(const YamlNode& n, Step* s) {
    auto c = n.Find("confirm");
    if (!c) {
      s->confirm.where = s->where;
      if (std::find(s->buttons.begin(), s->buttons.end(), "next") == s->buttons.end()) {
        n.Fail(
            "the step has no 'next' button: give it one or say how it ends with confirm: {button: ...} or "
            "{timer_s: ...}");
      }
      return;
    }
    s->confirm.where = c->Location();
    static const std::vector<std::string> kEvidence = {"part", "pick", "absent", "all", "any"};
    if (std::any_of(kEvidence.begin(), kEvidence.end(), [&](const std::string& k) { return c->Has(k); })) {
      s->confirm.kind = Confirmation::Kind::kEvidence;
      if (auto t = c->Find("settle_s")) s->confirm.settle_s = NonNegativeUpTo(*t, 60);
      s->confirm.evidence = ParseEvidence(*c, true);
      return;
    }
    c->CheckKeys({"button", "timer_s"});
    if (c->Has("button") == c->Has("timer_s"))
      c->Fail("give exactly one of button, timer_s, or evidence (part, pick, absent, all, any)");
    if (auto t = c->Find("timer_s")) {
      s->confirm.kind = Confirmation::Kind::kTimer;
      s->confirm.timer_s = Positive(*t, 3600);
      return;
    }
    s->confirm.button = (*c)["button"].AsString();
    if (!lesson.FindButton(s->confirm.button)) {
      (*c)["button"].Fail("no button named '" + s->confirm.button + "' in layout.buttons");
    }
    if (std::find(s->buttons.begin(), s->buttons.end(), s->confirm.button) == s->buttons.end()) {
      (*c)["button"].Fail("the button '" + s->confirm.button + "' that confirms the step is not among its buttons");
    }
  }
};

}  // namespace

Lesson LoadLesson(const std::string& path, std::vector<Problem>* problems) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const InputError& e) {
    problems->push_back({Severity::kError, e.where(), e.message()});
    Lesson lesson;
    lesson.source = path;
    return lesson;
  }
  return ParseLesson(text, path, problems);
}

Lesson ParseLesson(const std::string& text, const std::string& path, std::vector<Problem>* problems) {
  Lesson lesson;
  lesson.source = path;
  lesson.folder = fs::path(path).parent_path().string();
  if (lesson.folder.empty()) lesson.folder = ".";
  Parser p{lesson, *problems};
  p.Guard([&] {
    const YamlNode root = YamlNode::Parse(text, path);
    if (!root.IsMap()) root.Fail("a lesson is a map with version, meta, layout, parts and steps");
    root.CheckKeys({"version", "meta", "units", "fonts", "layout", "parts", "steps"});
    root.CheckVersion(Lesson::kVersion);
    p.Guard([&] {
      if (auto u = root.Find("units")) lesson.units_m = u->AsChoice("units", {"m", "mm"}) == "mm" ? 0.001 : 1.0;
    });
    p.Guard([&] { p.ParseMeta(root["meta"]); });
    p.Guard([&] {
      lesson.font = text::DefaultFontPath(false);
      lesson.title_font = text::DefaultFontPath(true);
      if (auto f = root.Find("fonts")) {
        f->CheckKeys({"text", "title"});
        if (auto t = f->Find("text")) lesson.font = p.Asset(*t);
        if (auto t = f->Find("title")) lesson.title_font = p.Asset(*t);
      }
    });
    p.Guard([&] { p.ParseLayout(root["layout"]); });
    if (auto parts = root.Find("parts")) p.Guard([&] { p.ParseParts(*parts); });
    const YamlNode steps = root["steps"];
    const auto items = steps.Items();
    if (items.empty()) steps.Fail("a lesson needs at least one step");
    std::set<std::string> ids;
    std::vector<Parser::StepRefs> refs(items.size());
    for (size_t i = 0; i < items.size(); ++i) {
      p.Guard([&] { p.ParseStep(items[i], &ids, &refs[i]); });
    }
    // References between steps (of every step, also of those with other problems), now that
    // every id is known. A step that failed to parse is reported already; jumps to it are not
    // errors of their own.
    for (size_t i = 0; i < items.size(); ++i) {
      const YamlNode& n = items[i];
      if (!refs[i].next.empty() && !p.all_ids.count(refs[i].next)) {
        p.Guard([&] { n["next"].Fail("no step with id '" + refs[i].next + "'"); });
      }
      for (const auto& jump : refs[i].jumps) {
        const std::string& button = jump.first;
        const std::string& target = jump.second;
        if (!p.all_ids.count(target)) p.Guard([&] { n["jumps"][button].Fail("no step with id '" + target + "'"); });
      }
    }
  });
  return lesson;
}

Lesson LoadLessonOrThrow(const std::string& path) {
  std::vector<Problem> problems;
  Lesson lesson = LoadLesson(path, &problems);
  for (const Problem& p : problems) {
    if (p.severity == Severity::kError) throw InputError(p.where, p.message);
  }
  return lesson;
}

}  // namespace sar::lesson
