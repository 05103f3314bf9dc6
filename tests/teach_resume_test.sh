#!/usr/bin/env bash
# Kill `sar teach` mid-lesson (SIGKILL, and a torn last log line as if it died mid-write), run it
# again: it resumes at the step where it stopped, finishes, and every log line is a JSON event.
# Usage: teach_resume_test.sh SAR_BINARY SOURCE_DIR WORK_DIR
set -euo pipefail
sar=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
log="$work/session.jsonl"
run() { "$sar" teach "$src/content/demo/lesson.yaml" --rig sim --out "$work" --render-fps 2 --camera-fps 0 "$@"; }
# (sar itself in the background, not a subshell running it, so that the kill reaches it)
"$sar" teach "$src/content/demo/lesson.yaml" --rig sim --out "$work" --render-fps 2 --camera-fps 0 >"$work/first.txt" 2>&1 &
pid=$!
# Up to 5 minutes: a deadline, not a speed test (under the CI's parallel tests, with software GL,
# the session ran about 4 times slower than its simulated clock and took over a minute to step 3).
for _ in $(seq 1 3000); do grep -q '"event":"step_entered".*"step":"cover"' "$log" 2>/dev/null && break; sleep 0.1; done
kill -9 $pid; wait $pid 2>/dev/null || true
grep -q '"step":"cover"' "$log" || { echo "FAIL: the first run never reached the cover step"; cat "$work/first.txt"; exit 1; }
printf '{"event":"button","t":1' >>"$log"   # torn: no newline, not valid JSON
run >"$work/second.txt" 2>&1
cat "$work/second.txt"
grep -q "resuming at step 4 (cover)" "$work/second.txt" || { echo "FAIL: did not resume at the cover step"; exit 1; }
grep -q "torn last line was cut off" "$work/second.txt" || { echo "FAIL: the torn line was not reported"; exit 1; }
/usr/bin/python3 - "$log" <<'PY'
import json, sys
events = [json.loads(line) for line in open(sys.argv[1])]   # raises on a corrupt line
starts = [e for e in events if e["event"] == "session_start"]
assert len(starts) == 2 and starts[1]["resumed"] and starts[1]["resumed_at"] == "cover", starts
assert events[-1]["event"] == "session_end", events[-1]
second = events[events.index(starts[1]):]
entered = [e["step"] for e in second if e["event"] == "step_entered"]
assert entered[0] == "cover", entered
print("log ok:", len(events), "events; second run entered", entered)
PY
echo "PASS: resumed at the step where it was killed"
