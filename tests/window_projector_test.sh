#!/usr/bin/env bash
# The window projector (issue #14), on a virtual monitor: run under `xvfb-run` with a screen of the
# twin projector's size (1280x800). `sar rig init` lists the monitor; `sar teach` on a rig whose
# projector is `driver: window` goes fullscreen on it; a grab of the X screen (xwd) matches the
# step as `sar author preview` renders it headless, pixel for pixel at the monitor's size; SIGINT
# ends the unit cleanly; so does `sar rig check`. `sar calibrate capture` shows its patterns there and the twin's camera
# sees them, and the calibration is good; so is the same capture read through OpenCV's driver
# from a recorded stream. A monitor of another size is refused, not stretched onto.
# Usage: window_projector_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
[ -n "${DISPLAY:-}" ] || { echo "FAIL: no DISPLAY (run it under xvfb-run)"; exit 1; }

"$sar" rig init --list >"$work/list.txt" 2>&1 || { cat "$work/list.txt"; echo "FAIL: rig init --list"; exit 1; }
cat "$work/list.txt"
grep -qE "^  0  .* 1280x800 " "$work/list.txt" || { echo "FAIL: the virtual monitor is not listed"; exit 1; }

# The twin, with its projector as a window on monitor 0: the demo's optics as the rig file states
# them (no `calibration: auto`, which is for a fully simulated rig).
sed -e '/^calibration: auto/d' -e "s#\.\./demo/#$src/content/demo/#g" \
  -e '/^projector:/,/^camera:/ s/^  driver: sim/  driver: window\n  monitor: 0/' \
  "$src/content/sim/rig.yaml" >"$work/rig_window.yaml"
grep -q "driver: window" "$work/rig_window.yaml" || { echo "FAIL: the window rig was not written"; exit 1; }

# The demo lesson without its video clips: a still step, so that the screen and the headless
# render can be compared pixel for pixel whenever the grab is taken.
cp -r "$src/content/demo" "$work/lesson"
sed -i '/^    video: /d' "$work/lesson/lesson.yaml"
lesson="$work/lesson/lesson.yaml"
"$sar" author preview "$lesson" --rig "$work/rig_window.yaml" --step housing --out "$work/preview" >/dev/null

# Grabs the X screen into $work/NAME.xwd every half second, up to 30 s, until it matches the
# headless render REFERENCE (97 % of lit pixels); prints the last comparison. 0 on a match.
grab_until_match() {
  local name=$1 reference=$2 found=1
  for _ in $(seq 1 60); do
    sleep 0.5
    xwd -root -silent -out "$work/$name.xwd"
    if python3 "$src/tests/compare_screen.py" "$work/$name.xwd" "$reference" 0.97 >"$work/${name}_compare.txt" 2>&1; then
      found=0
      break
    fi
  done
  cat "$work/${name}_compare.txt"
  return $found
}

log="$work/session.jsonl"
"$sar" teach "$lesson" --rig "$work/rig_window.yaml" --no-operator --no-tracking \
  --camera-fps 0 --log "$log" --out "$work/teach" >"$work/teach.txt" 2>&1 &
pid=$!
for _ in $(seq 1 300); do
  grep -q '"event":"step_entered"' "$log" 2>/dev/null && break
  sleep 0.1
done
# The screen, grabbed until it shows the step alone: for its first 20 depth frames the session
# learns the empty bench and says so in the status panel (longer on a loaded machine).
matched=0
grab_until_match screen "$work/preview/step_01_housing.png" && matched=1
kill -INT $pid
rc=0; wait $pid || rc=$?
cat "$work/teach.txt"
[ "$matched" = 1 ] || { echo "FAIL: the screen never showed the step as the headless render does"; exit 1; }
[ "$rc" = 3 ] || { echo "FAIL: SIGINT ended the session with $rc, not 3"; exit 1; }
grep '"event":"session_stopped"' "$log" | grep -q '"aborted":true' || { echo "FAIL: the log is not marked aborted"; exit 1; }

# Calibration through the window: the patterns go fullscreen to the monitor, the twin's camera
# sees what the window shows (its framebuffer, read back), and the calibration is as good as the
# headless one (docs/calibration.md: projector RMS about 0.1 px).
"$sar" calibrate capture --rig "$work/rig_window.yaml" -o "$work/capture" --poses 5 >"$work/capture.txt" 2>&1 ||
  { cat "$work/capture.txt"; echo "FAIL: capture through the window"; exit 1; }
"$sar" calibrate run "$work/capture" >"$work/calibrate.txt" 2>&1 || { cat "$work/calibrate.txt"; echo "FAIL: calibrate"; exit 1; }
cat "$work/calibrate.txt" | head -2
rms=$(sed -n 's/.*projector RMS \([0-9.]*\) px.*/\1/p' "$work/calibrate.txt")
python3 -c "import sys; sys.exit(0 if float('$rms') < 0.3 else 1)" ||
  { echo "FAIL: projector RMS $rms px through the window"; exit 1; }

# The same capture with the camera read through OpenCV's own driver (camera.driver: opencv) from a
# recorded stream: the twin's camera images of that capture as an image sequence, two frames per
# pattern as a live camera gives them to the capture (the first, exposed while the pattern
# changed, is dropped). The capture keeps what it reads: the same images, the same calibration.
python3 - "$work/capture" "$work/stream" <<'PY'
import os, shutil, sys
src, dst = sys.argv[1], sys.argv[2]
os.makedirs(dst)
n = 0
for pose in sorted(p for p in os.listdir(src) if p.startswith("pose_")):
    for pattern in sorted(f for f in os.listdir(os.path.join(src, pose)) if f.startswith("pattern_")):
        for _ in range(2):
            shutil.copy(os.path.join(src, pose, pattern), os.path.join(dst, "%06d.png" % n))
            n += 1
print("stream: %d frames" % n)
PY
sed -e '/^camera:/,/^depth:/ s/^  driver: sim/  driver: opencv\n  uri: stream\/%06d.png/' \
  "$work/rig_window.yaml" >"$work/rig_stream.yaml"
grep -q "driver: opencv" "$work/rig_stream.yaml" || { echo "FAIL: the stream rig was not written"; exit 1; }
printf '\n\n\n\n\n' | "$sar" calibrate capture --rig "$work/rig_stream.yaml" -o "$work/capture_stream" --poses 5 \
  --settle-ms 0 --first-board -0.12,0.175,0 >"$work/capture_stream.txt" 2>&1 ||
  { cat "$work/capture_stream.txt"; echo "FAIL: capture from the recorded stream"; exit 1; }
for f in "$work"/capture/pose_*/pattern_*.png; do
  rel=${f#"$work/capture/"}
  cmp -s "$f" "$work/capture_stream/$rel" || { echo "FAIL: $rel differs through OpenCV's driver"; exit 1; }
done
"$sar" calibrate run "$work/capture_stream" >"$work/calibrate_stream.txt" 2>&1 ||
  { cat "$work/calibrate_stream.txt"; echo "FAIL: calibrate the stream's capture"; exit 1; }
rms_stream=$(sed -n 's/.*projector RMS \([0-9.]*\) px.*/\1/p' "$work/calibrate_stream.txt")
[ "$rms_stream" = "$rms" ] || { echo "FAIL: projector RMS $rms_stream px from the stream, $rms px from the twin"; exit 1; }
echo "capture through OpenCV's driver from a recorded stream: the same images, projector RMS $rms_stream px"

# The bench check through the window: fullscreen as its headless render, and SIGINT ends it.
"$sar" rig check --rig "$work/rig_window.yaml" --headless --no-operator --max-s 2 -o "$work/check" \
  >"$work/check_headless.txt" 2>&1 || { cat "$work/check_headless.txt"; echo "FAIL: rig check headless"; exit 1; }
"$sar" rig check --rig "$work/rig_window.yaml" --no-operator --max-s 300 >"$work/check.txt" 2>&1 &  # SIGINT ends it
pid=$!
matched=0
grab_until_match check "$work/check/projector.png" && matched=1
kill -INT $pid
rc=0; wait $pid || rc=$?
cat "$work/check.txt"
[ "$matched" = 1 ] || { echo "FAIL: the screen never showed the bench check as the headless render does"; exit 1; }
[ "$rc" = 0 ] || { echo "FAIL: SIGINT ended the bench check with $rc, not 0"; exit 1; }
grep -q "ended by interrupted (SIGINT)" "$work/check.txt" || { echo "FAIL: the check does not say SIGINT ended it"; exit 1; }

# A rig whose projector is not the monitor's size is refused with the reason.
python3 - "$work/rig_window.yaml" "$work/rig_small.yaml" <<'PY'
import sys
text = open(sys.argv[1]).read()
# Inline optics at half the size in place of the calibration file's.
text = text.replace("  calibration: " , "  # calibration: ", 1)
text = text.replace("  monitor: 0\n", "  monitor: 0\n  width: 640\n  height: 400\n  fx: 760\n  fy: 760\n  cx: 320\n  cy: 390\n"
                    "  look_at: {eye: [0.0, -0.2, 1.1], target: [0.0, 0.3, 0.0], up: [0, 1, 0]}\n", 1)
open(sys.argv[2], "w").write(text)
PY
if "$sar" teach "$lesson" --rig "$work/rig_small.yaml" --no-operator --max-s 2 \
  --log "$work/small.jsonl" --out "$work/small" >"$work/small.txt" 2>&1; then
  echo "FAIL: a 640x400 projector ran on a 1280x800 monitor"; exit 1
fi
cat "$work/small.txt"
grep -q "images would be stretched" "$work/small.txt" || { echo "FAIL: no reason given"; exit 1; }
echo "PASS: window projector"
