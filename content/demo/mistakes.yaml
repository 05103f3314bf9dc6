# The scripted operator's planned mistakes in the demo (the main job: ./dev.sh demo runs
# `sar teach content/demo/lesson.yaml --rig sim --mistakes content/demo/mistakes.yaml`).
# Each mistake stays for notice_s seconds and is then put right the way the session asks.
# Reference: docs/verification.md, "Planned mistakes".
version: 1
mistakes:
  # Step 2 asks for the bearing; the operator takes the shaft from the same bin and sets it on
  # the boss. The session names it and lights the bin; the shaft goes back, the bearing on.
  - {step: bearing, kind: wrong_part, part: shaft, notice_s: 3.5}
  # Step 4: the cover goes on a quarter turn wrong (its breather points the wrong way). The
  # outline goes red with an arrow for the turn; the operator lifts it and turns it.
  - {step: cover, kind: turned, deg: 90, notice_s: 3.5}
