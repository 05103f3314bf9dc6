#!/usr/bin/python3
"""Writes a copy of a rig file whose depth sensor is a recording (driver: replay, uri: FOLDER),
with its relative paths made absolute, believing the recording's calibration.yml when it has one. Usage: make_replay_rig.py RIG_YAML RECORDING OUT_YAML"""
import os
import re
import sys

rig_dir = os.path.dirname(os.path.abspath(sys.argv[1]))
out, in_depth = [], False
for line in open(sys.argv[1]).read().split("\n"):
    if line and not line.startswith(" "):
        in_depth = line.startswith("depth:")
    if line.startswith("calibration:") and os.path.exists(os.path.join(sys.argv[2], "calibration.yml")):
        line = "calibration: " + os.path.join(sys.argv[2], "calibration.yml")  # what the recording believed
    if in_depth and line.strip().startswith("driver:"):
        line = "  driver: replay\n  uri: " + sys.argv[2]
    elif in_depth and line.strip().startswith("uri:"):
        continue
    line = re.sub(r"(: +)(\.\./\S+)", lambda m: m.group(1) + os.path.normpath(os.path.join(rig_dir, m.group(2))), line)
    out.append(line)
open(sys.argv[3], "w").write("\n".join(out))
