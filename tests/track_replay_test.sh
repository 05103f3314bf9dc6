#!/usr/bin/env bash
# sar track on a replay: record the seed's scenario on the simulated rig (--record), replay it
# through a rig whose depth driver is `replay`, and get the same states and poses frame by frame
# (the replay is bit-exact and the tracker deterministic); the moved part is tracked at the end.
# Usage: track_replay_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$sar" track --rig sim --move --frames 45 --cache "$work/cache" --record "$work/recording" >"$work/sim.txt"
# The default rig with its depth sensor replaced by the recording.
/usr/bin/python3 "$src/tests/make_replay_rig.py" "$src/content/sim/rig.yaml" "$work/recording" "$work/replay_rig.yaml"
"$sar" track --rig "$work/replay_rig.yaml" --mesh "$src/content/demo/gearbox_housing.glb" --frames 45 \
  --cache "$work/cache" >"$work/replay.txt"
# Frame, time, state and pose columns (no part name, no truth column, no timing).
strip() { grep -E '^ +[0-9]+ ' "$1" | sed -E 's/  \(truth:[^)]*\)//; s/ +[0-9.]+ ms$//' | awk '{$4=""; print}'; }
if ! diff <(strip "$work/sim.txt") <(strip "$work/replay.txt") >"$work/diff.txt"; then
  echo "FAIL: the replay tracked differently from the live run"; head -20 "$work/diff.txt"; exit 1
fi
tail -1 "$work/replay.txt"
strip "$work/replay.txt" | tail -1 | grep -q " tracking " || { echo "FAIL: the moved part is not tracked at the end"; exit 1; }
echo "PASS: replay matches the live run, $(strip "$work/replay.txt" | grep -c -E ' (tracking|searching) +x') frames with a pose"
