#!/usr/bin/env bash
# A production run of `sar teach --continuous` on the twin (issue #14): units one after another
# with serials from a counter and from stdin (a barcode scanner), Ctrl-C in the middle of a unit
# (the log marks it aborted), and a run that resumes that unit under its serial. Every log line is
# a JSON event with its UTC time, and `sar report` writes the units, the steps and the page.
# Usage: teach_continuous_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
log="$work/session.jsonl"
args=(teach "$src/content/demo/lesson.yaml" --rig sim --out "$work" --render-fps 2 --camera-fps 0 --no-tracking
  --continuous --operator ana)
run() { "$sar" "${args[@]}" "$@"; }
run --units 2 --serial SN-0099 >"$work/a.txt" 2>&1 || { cat "$work/a.txt"; echo "FAIL: the counted run"; exit 1; }
grep -q "2 units done" "$work/a.txt" || { cat "$work/a.txt"; echo "FAIL: not 2 units"; exit 1; }
# Serials from stdin; Ctrl-C once the third unit reaches its shaft step.
printf 'BC-77\nBC-78\n' >"$work/serials_b.txt"
# (sar itself in the background, not a subshell, so that the signal reaches it)
"$sar" "${args[@]}" --serial-stdin <"$work/serials_b.txt" >"$work/b.txt" 2>&1 &
pid=$!
for _ in $(seq 1 900); do
  [ "$(grep -c '"event":"step_entered".*"step":"shaft"' "$log" 2>/dev/null)" -ge 3 ] && break
  sleep 0.1
done
kill -INT $pid
rc=0; wait $pid || rc=$?
cat "$work/b.txt"
[ "$rc" = 3 ] || { echo "FAIL: Ctrl-C ended the run with $rc, not 3"; exit 1; }
grep -q "marks the unit aborted" "$work/b.txt" || { echo "FAIL: no word of the aborted unit"; exit 1; }
# The next run resumes BC-77 (not reading stdin for it), then builds BC-78, then stdin ends.
printf 'BC-78\n' | run --serial-stdin >"$work/c.txt" 2>&1 || { cat "$work/c.txt"; echo "FAIL: the resuming run"; exit 1; }
cat "$work/c.txt"
grep -q "unit 3 (BC-77), resumed at step" "$work/c.txt" || { echo "FAIL: BC-77 was not resumed"; exit 1; }
# Each unit's frames in its own folder, numbered as in the log; the resumed run's beside the first's.
for d in unit_0001_SN-0099 unit_0002_SN-0100 unit_0003_BC-77 unit_0003_BC-77_run2 unit_0004_BC-78; do
  [ -s "$work/$d/projector.avi" ] || { ls "$work"; echo "FAIL: no $d/projector.avi"; exit 1; }
done
/usr/bin/python3 - "$log" <<'PY'
import json, re, sys
events = [json.loads(line) for line in open(sys.argv[1])]   # raises on a corrupt line
iso = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z$")
assert all(iso.match(e["utc"]) for e in events), "an event without its UTC time"
assert [e["utc"] for e in events] == sorted(e["utc"] for e in events), "UTC times out of order"
starts = [e for e in events if e["event"] == "session_start"]
fresh = [e["serial"] for e in starts if not e["resumed"]]
assert fresh == ["SN-0099", "SN-0100", "BC-77", "BC-78"], fresh
resumed = [e["serial"] for e in starts if e["resumed"]]
assert resumed == ["BC-77"], resumed
assert all(e["operator"] == "ana" and len(e["content_hash"]) == 16 for e in starts), starts
stopped = [e for e in events if e["event"] == "session_stopped"]
assert len(stopped) == 1 and stopped[0]["aborted"] and stopped[0]["reason"] == "interrupted (SIGINT)", stopped
assert sum(e["event"] == "session_end" for e in events) == 4
print("log ok:", len(events), "events; units", fresh, "; resumed", resumed)
PY
# The report: a row per unit, a row per unit and step, and a page with its two plots.
"$sar" report "$log" -o "$work/report" || { echo "FAIL: sar report"; exit 1; }
[ "$(wc -l <"$work/report/units.csv")" = 5 ] || { cat "$work/report/units.csv"; echo "FAIL: units.csv"; exit 1; }
[ "$(wc -l <"$work/report/steps.csv")" = 25 ] || { echo "FAIL: steps.csv"; exit 1; }
grep -q "^3,BC-77,ana,.*,complete,2," "$work/report/units.csv" || { echo "FAIL: BC-77's row"; exit 1; }
[ "$(grep -o '<svg' "$work/report/report.html" | wc -l)" = 2 ] || { echo "FAIL: the page's plots"; exit 1; }
echo "PASS: continuous units with serials, an aborted unit resumed, the report written"
