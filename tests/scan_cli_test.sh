#!/usr/bin/env bash
# sar scan as a user runs it, on the simulated rig: a turntable scan (recorded), its replay, a scan
# whose part is taken away half-way (incomplete: scan.partial.*, exit 3) and one with no part at all.
# Usage: scan_cli_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }

# 1. A turntable scan, 60 frames a turn, recorded.
"$sar" scan --rig sim --frames 60 --out "$work/full" --record "$work/recording" >"$work/full.txt" 2>&1 ||
  { cat "$work/full.txt"; fail "the turntable scan exited $?"; }
for f in scan.glb scan.ply scan.png tsdf.ply outline.glb report.yaml; do
  [[ -s $work/full/$f ]] || fail "no $f"
done
grep -q '^complete: true' "$work/full/report.yaml" || fail "the full scan is not complete"
grep -q '^watertight: true' "$work/full/report.yaml" || fail "the mesh is not watertight"
grep -q '^registered: 61' "$work/full/report.yaml" || fail "not every frame registered"
grep 'against the true mesh' "$work/full.txt"

# 2. Its replay: a rig whose depth driver is the recording (no empty-scene frames this time).
/usr/bin/python3 "$src/tests/make_replay_rig.py" "$src/content/sim/rig.yaml" "$work/recording" "$work/replay_rig.yaml"
"$sar" scan --rig "$work/replay_rig.yaml" --out "$work/replay" >"$work/replay.txt" 2>&1 ||
  { cat "$work/replay.txt"; fail "the replayed scan exited $?"; }
grep -q '^complete: true' "$work/replay/report.yaml" || fail "the replayed scan is not complete"
grep -q '^registered: 61' "$work/replay/report.yaml" || fail "the replay did not register every frame"

# 3. The part taken away at frame 30: tracking lost, the result marked partial.
set +e
"$sar" scan --rig sim --frames 60 --take-away 30 --no-color --out "$work/lost" >"$work/lost.txt" 2>&1
rc=$?
set -e
[[ $rc -eq 3 ]] || { cat "$work/lost.txt"; fail "a scan that lost tracking exited $rc, not 3"; }
[[ -s $work/lost/scan.partial.glb && ! -e $work/lost/scan.glb ]] || fail "the partial scan is not named partial"
grep -q '^complete: false' "$work/lost/report.yaml" || fail "the partial scan's report says complete"
grep -q 'INCOMPLETE: tracking lost at frame' "$work/lost.txt" || fail "no clear message: $(tail -3 "$work/lost.txt")"

# 4. No part in view at all: a clear error, exit 1.
set +e
"$sar" scan --rig sim --frames 60 --take-away 0 --no-color --out "$work/none" >"$work/none.txt" 2>&1
rc=$?
set -e
[[ $rc -eq 1 ]] || fail "a scan of nothing exited $rc"
grep -q 'no part in view' "$work/none.txt" || fail "no clear message: $(tail -3 "$work/none.txt")"

echo "PASS: sar scan: $(grep -h 'against the true mesh' "$work/full.txt" | sed 's/^sar scan: //'); replay registered every frame; lost and empty scans refused"
