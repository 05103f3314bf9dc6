#include "sar/session/rig_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "sar/core/error.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/rig/projector_view.h"
#include "sar/scene/scene_renderer.h"
#include "sar/session/runtime.h"
#include "sar/touch/touch.h"

namespace sar::session {

std::string RigCheckReport::Summary() const {
  std::ostringstream os;
  os.precision(3);
  os << "sar rig check: " << depth_frames << " depth frames, " << projector_frames << " projector frames in "
     << duration_s << " s; ended by " << (stopped_by.empty() ? "-" : stopped_by) << "\n";
  int never = 0;
  for (const ButtonResult& b : buttons) {
    os << "  " << b.name << ": " << b.presses << (b.presses == 1 ? " press" : " presses") << ", at most "
       << b.max_points << " points";
    if (b.presses == 0) ++never, os << (b.max_points == 0 ? " (never touched)" : " (touched, never pressed)");
    os << "\n";
  }
  if (!buttons.empty()) {
    os << "  " << (buttons.size() - never) << " of " << buttons.size() << " buttons pressed\n";
  }
  return os.str();
}

RigCheckReport RunRigCheck(const rig::Rig& rig, const RigCheckOptions& o) {
  if (!rig.calibrated) {
    throw InputError({rig.source, 0, 0, "calibration"},
                     "the rig is not calibrated yet: the check shows where the calibration puts the bench "
                     "(docs/calibration.md)");
  }
  SAR_CHECK_MSG(o.render_fps > 0 && o.max_s >= 0, "rig check options");
  const bool sim = rig.depth.driver == "sim";
  std::unique_ptr<gfx::Platform> platform =
      o.window ? devices::OpenProjectorWindow(rig, "sar rig check") : gfx::CreatePlatform();
  const View projector = rig::ProjectorView(rig);
  const View depth_view = rig::DepthView(rig);
  lesson::BenchCheckComposer composer(projector, &depth_view, o.picture);
  SceneRenderer renderer(*platform);

  std::ofstream csv;
  std::unique_ptr<devices::BenchCamera> camera;
  if (!o.out_dir.empty()) {
    std::filesystem::create_directories(o.out_dir);
    csv.open(o.out_dir + "/touch.csv");
    if (!csv) throw InputError({o.out_dir + "/touch.csv", 0, 0, ""}, "cannot write the touch log");
    csv << "t_s,button,state,points,guard_points,covered,tip_outside_mm,pad_x_mm,pad_y_mm,progress\n";
    camera = devices::OpenBenchCamera(rig, *platform, o.operator_script);  // nullptr on a real bench
  }

  devices::DepthSourceOptions so;
  so.script = o.operator_script;
  so.pace_real_time = !o.simulated_clock;
  std::unique_ptr<FrameSource> source = devices::OpenDepthSource(rig, so);
  touch::TouchDetector detector(rig.depth.intrinsics, rig.depth.workbench_from_device, RigTouchOptions(rig));
  std::vector<touch::Region> regions;
  for (const lesson::CheckButton& b : o.buttons) {
    touch::Region r;
    r.name = b.name;
    r.kind = b.strip ? touch::Region::Kind::kStrip : touch::Region::Kind::kButton;
    r.workbench_from_region = b.workbench_from_button;
    r.size_m = b.size_m;
    regions.push_back(r);
  }
  detector.SetRegions(regions);

  std::vector<lesson::CheckButton> shown = o.buttons;
  RigCheckReport report;
  for (const lesson::CheckButton& b : o.buttons) report.buttons.push_back({b.name, 0, 0, {}});
  const double script_end = sim && !o.operator_script.hand.empty() ? o.operator_script.hand.back().t_s + 1.0 : -1;
  std::map<std::string, std::pair<std::string, bool>> last;  // button -> (state, covered) printed
  for (const lesson::CheckButton& b : o.buttons) last[b.name] = {"idle", false};
  double start_t = -1, next_render = 0, t = 0;
  bool learnt = false, first_shown = false;
  int press_shots = 0;  // frames shown of the first press (1: it has come, 2: written)
  const auto say = [&](double at, const std::string& line) {
    if (o.progress) std::printf("[%6.2f s] %s\n", at, line.c_str());
  };
  if (o.progress) {
    std::printf("sar rig check: %zu buttons; learning the empty bench first (keep hands away)\n", o.buttons.size());
  }
  while (true) {
    if (o.stop_request) {
      const std::string why = o.stop_request();
      if (!why.empty()) {
        report.stopped_by = why;
        break;
      }
    }
    std::optional<DepthFrame> frame;
    try {
      frame = source->NextDepth();
    } catch (const std::exception& e) {  // an unplugged sensor: the check ends with what it has
      report.stopped_by = std::string("the depth sensor failed: ") + e.what();
      report.failed = true;
      break;
    }
    if (!frame) {
      report.stopped_by = "the end of the depth sensor's frames";
      break;
    }
    ++report.depth_frames;
    t = frame->timestamp_s;
    if (start_t < 0) start_t = t, next_render = t;
    if (o.max_s > 0 && t - start_t >= o.max_s) {
      report.stopped_by = "--max-s";
      break;
    }
    if (script_end > 0 && t >= script_end) {
      report.stopped_by = "the end of the operator's script";
      break;
    }
    std::string status;
    if (!learnt) {
      learnt = detector.LearnBackground(*frame);
      status = learnt ? "" : "learning the empty bench: keep hands away";
      if (learnt)
        say(t - start_t, "background learnt; touch each button (Esc or Q on the projector, or Ctrl-C, ends it)");
    } else {
      const std::vector<touch::TouchEvent> events = detector.Process(*frame);
      for (const touch::TouchEvent& e : events) {
        for (size_t i = 0; i < o.buttons.size(); ++i) {
          if (o.buttons[i].name != e.region || e.kind != touch::TouchEvent::Kind::kPress) continue;
          ++report.buttons[i].presses;
          ++shown[i].presses;
          report.buttons[i].press_centroids.push_back(e.centroid);
          if (press_shots == 0) press_shots = 1;
          const Eigen::Vector3d off =
              o.buttons[i].workbench_from_button.Inverse() * e.centroid;  // in the button's frame
          std::ostringstream line;
          line.precision(3);
          const touch::RegionReport& rep = detector.reports().at(e.region);
          line << e.region << "  PRESSED  (" << rep.points << " points, their centre " << std::lround(1000 * off.x())
               << ", " << std::lround(1000 * off.y()) << " mm from the button's";
          if (rep.pad) {
            const Eigen::Vector3d pad = o.buttons[i].workbench_from_button.Inverse() * *rep.pad;
            line << "; the fingertip's pad " << std::lround(1000 * pad.x()) << ", " << std::lround(1000 * pad.y())
                 << " mm";
          }
          line << ")";
          say(t - start_t, line.str());
        }
      }
      for (size_t i = 0; i < o.buttons.size(); ++i) {
        const touch::RegionReport& r = detector.reports().at(o.buttons[i].name);
        lesson::CheckButton& b = shown[i];
        b.state = touch::ToString(r.state);
        b.points = r.points;
        b.progress = r.progress;
        b.covered = r.covered;
        report.buttons[i].max_points = std::max(report.buttons[i].max_points, r.points);
        auto& [state, covered] = last[b.name];
        if (b.strip && b.state == "fired" && state != b.state) {  // a strip's touch: where along it
          ++report.buttons[i].presses;
          ++b.presses;
          if (r.centroid) report.buttons[i].press_centroids.push_back(*r.centroid);
          std::ostringstream line;
          line << b.name << "  TOUCHED  (" << r.points << " points, at " << std::lround(100 * r.fraction.value_or(0))
               << " % of its length)";
          say(t - start_t, line.str());
        }
        if (state != b.state || covered != b.covered) {
          if (b.state != "fired") {  // a press is printed above
            std::ostringstream line;
            line << b.name << "  " << b.state << "  " << r.points << " points";
            if (r.covered) line << ", covered (" << r.guard_points << " points around it: a palm, an arm or a part)";
            if (r.tip_outside_m > 0) line << ", fingertip " << std::lround(1000 * r.tip_outside_m) << " mm outside";
            say(t - start_t, line.str());
          }
          state = b.state;
          covered = b.covered;
        }
        if (csv.is_open() && (r.points > 0 || r.state != touch::RegionState::kIdle || r.covered)) {
          csv << t - start_t << "," << b.name << "," << b.state << "," << r.points << "," << r.guard_points << ","
              << (r.covered ? 1 : 0) << "," << 1000 * r.tip_outside_m << ",";
          if (r.pad) {  // in the button's frame; empty when too few readings tell
            const Eigen::Vector3d pad = o.buttons[i].workbench_from_button.Inverse() * *r.pad;
            csv << 1000 * pad.x() << "," << 1000 * pad.y();
          } else {
            csv << ",";
          }
          csv << "," << r.progress << "\n";
        }
      }
    }

    if (t + 1e-9 < next_render) continue;
    next_render = std::max(next_render + 1.0 / o.render_fps, t);  // a slow frame does not bring a burst
    platform->MakeCurrent();
    gfx::RenderTarget& target = renderer.Draw(composer.Compose(shown, status), projector);
    ++report.projector_frames;
    if (o.window) {
      int fw = 0, fh = 0;
      platform->FramebufferSize(&fw, &fh);
      target.BlitToWindow(fw, fh);
      platform->SwapBuffers();
      platform->PollEvents();
      if (platform->ShouldClose()) {
        report.stopped_by = "the quit key (or the window closed)";
        break;
      }
    }
    if (!o.out_dir.empty() && learnt && !first_shown) {  // the bench as it is checked, before any touch
      first_shown = true;
      const Image frame_image = target.Read();
      SavePng(o.out_dir + "/projector.png", frame_image);
      if (camera) SavePng(o.out_dir + "/camera.png", camera->Capture(frame_image, t, 0));
    } else if (!o.out_dir.empty() && press_shots == 1) {  // and as the first press shows on it
      press_shots = 2;
      const Image frame_image = target.Read();
      SavePng(o.out_dir + "/projector_first_press.png", frame_image);
      if (camera) SavePng(o.out_dir + "/camera_first_press.png", camera->Capture(frame_image, t, 1));
    }
  }
  report.duration_s = start_t < 0 ? 0 : t - start_t;
  return report;
}

}  // namespace sar::session
