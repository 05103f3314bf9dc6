#!/usr/bin/env bash
# `sar calibrate depth` on a replay rig (issue #14): the twin's infrared and depth frames are
# recorded as a live sensor's would be (`--record`), and registering the sensor from the replay
# gives exactly what registering the twin gave. (How close that is to the twin's truth:
# devices/devices_test, Devices.TheDepthSensorIsRegisteredFromAReplayOfItsInfraredAndDepth.)
# Usage: depth_replay_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$sar" calibrate depth "$work/twin.yml" --rig sim --record "$work/recording" >"$work/twin.txt" 2>&1 ||
  { cat "$work/twin.txt"; echo "FAIL: registering the twin"; exit 1; }
cat "$work/twin.txt"
[ -f "$work/recording/ir/000000.png" ] || { echo "FAIL: no infrared frame recorded"; exit 1; }
[ "$(ls "$work/recording/depth" | wc -l)" = 32 ] || { echo "FAIL: not 32 depth frames recorded"; exit 1; }
# The twin's rig with its depth sensor replaced by the recording (the believed optics are the
# rig file's: no `calibration: auto`).
sed -e '/^calibration: auto/d' -e "s#\.\./demo/#$src/content/demo/#g" \
  -e '/^depth:/,/^scene:/ s#^  driver: sim#  driver: replay\n  uri: '"$work/recording"'#' \
  "$src/content/sim/rig.yaml" >"$work/rig_replay.yaml"
grep -q "driver: replay" "$work/rig_replay.yaml" || { echo "FAIL: the replay rig was not written"; exit 1; }
# The twin's first board lies with its origin corner at (-0.12, 0.175) m, not turned.
"$sar" calibrate depth "$work/replay.yml" --rig "$work/rig_replay.yaml" --first-board -0.12,0.175,0 \
  >"$work/replay.txt" 2>&1 || { cat "$work/replay.txt"; echo "FAIL: registering from the replay"; exit 1; }
cat "$work/replay.txt"
a=$(grep "^depth sensor at" "$work/twin.txt"); b=$(grep "^depth sensor at" "$work/replay.txt")
[ -n "$a" ] && [ "$a" = "$b" ] || { echo "FAIL: the replay registered the sensor elsewhere"; exit 1; }
grep -q "sensor" "$work/replay.yml" || { echo "FAIL: no sensor written"; exit 1; }
echo "PASS: depth replay"
