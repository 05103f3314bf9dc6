#!/usr/bin/env bash
# `sar author preview --watch`: change one step's text and only that step is rendered again.
# Usage: author_watch_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
cp -r "$src/content/demo" "$work/lesson"
log="$work/log.txt"
"$sar" author preview "$work/lesson/lesson.yaml" --out "$work/out" --watch --watch-for 60 >"$log" 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null || true' EXIT
for _ in $(seq 1 120); do grep -q contact_sheet "$log" && break; sleep 0.5; done
grep -q contact_sheet "$log" || { echo "no first preview"; cat "$log"; exit 1; }
sleep 1
sed -i 's/Put the cover over the gear/Put the black cover over the gear/' "$work/lesson/lesson.yaml"
for _ in $(seq 1 120); do [[ $(grep -c step_04_cover "$log") -ge 2 ]] && break; sleep 0.5; done
kill $pid 2>/dev/null || true
cat "$log"
[[ $(grep -c "wrote .*step_04_cover.png" "$log") -eq 2 ]] || { echo "FAIL: the changed step was not re-rendered once"; exit 1; }
[[ $(grep -c "wrote .*step_01_housing.png" "$log") -eq 1 ]] || { echo "FAIL: an unchanged step was re-rendered"; exit 1; }
echo "PASS: only the changed step was re-rendered"
