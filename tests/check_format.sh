#!/usr/bin/env bash
# check_format.sh [SOURCE_DIR]: every C++ source that git tracks is formatted as .clang-format
# says (clang-format 14). Prints the files that are not, and how to fix them.
set -euo pipefail
cd "${1:-.}"
mapfile -t files < <(git ls-files '*.cc' '*.h')
bad=()
for f in "${files[@]}"; do
  clang-format --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if ((${#bad[@]})); then
  printf 'not formatted: %s\n' "${bad[@]}"
  echo "check_format: ${#bad[@]} of ${#files[@]} files need clang-format; run: git ls-files '*.cc' '*.h' | xargs clang-format -i"
  exit 1
fi
echo "check_format: ${#files[@]} files formatted"
