#!/usr/bin/env bash
# `sar rig init` (issue #14): the starter rig file is written, loads as written (a lesson is
# checked against it), and is not overwritten without --force. The devices it lists depend on the
# machine; without them it writes placeholders and says why.
# Usage: rig_init_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$sar" rig init -o "$work/bench/rig.yaml" >"$work/init.txt" 2>&1 || { cat "$work/init.txt"; echo "FAIL: init"; exit 1; }
cat "$work/init.txt"
for heading in "Monitors (projector.monitor)" "Cameras (camera.index)" "Depth sensors (depth.uri)"; do
  grep -qF "$heading" "$work/init.txt" || { echo "FAIL: no '$heading'"; exit 1; }
done
grep -q "^  driver: window" "$work/bench/rig.yaml" || { echo "FAIL: no window projector"; exit 1; }
grep -q "placeholder" "$work/bench/rig.yaml" || { echo "FAIL: placeholders not marked"; exit 1; }
"$sar" author check "$src/content/demo/lesson.yaml" --rig "$work/bench/rig.yaml" >"$work/check.txt" 2>&1 ||
  { cat "$work/check.txt"; echo "FAIL: the lesson check does not load the starter rig"; exit 1; }
if "$sar" rig init -o "$work/bench/rig.yaml" >"$work/again.txt" 2>&1; then
  echo "FAIL: an existing rig file was overwritten without --force"; exit 1
fi
grep -q "exists already; give --force" "$work/again.txt" || { cat "$work/again.txt"; echo "FAIL: no reason given"; exit 1; }
echo "PASS: rig init"
