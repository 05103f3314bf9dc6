#!/usr/bin/env bash
# check_tidy.sh SOURCE_DIR BUILD_DIR: clang-tidy with the checks in .clang-tidy over every
# library and program source (not the tests), from BUILD_DIR's compile_commands.json. Fails on any
# finding. Takes a few minutes on 2 cores: parsing PCL's and OpenCV's headers dominates.
set -euo pipefail
src=$(cd "$1" && pwd)
build=$(cd "$2" && pwd)
cd "$src"
mapfile -t files < <(git ls-files 'engine/*/src/*.cc' 'calib/src/*.cc' 'apps/sar/*.cc' | grep -v '_test\.cc$')
log=$(mktemp)
# GCC's warning flags that clang does not know are not findings.
if ! printf '%s\n' "${files[@]}" | xargs -P "$(nproc)" -n 4 clang-tidy -p "$build" --quiet \
    --extra-arg=-Wno-unknown-warning-option >"$log" 2>&1; then
  grep -E "(warning|error):" "$log" | sort -u || cat "$log"
  echo "check_tidy: clang-tidy found problems in ${#files[@]} files (checks: .clang-tidy)"
  rm -f "$log"
  exit 1
fi
rm -f "$log"
echo "check_tidy: ${#files[@]} files pass the checks in .clang-tidy"
