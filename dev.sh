#!/usr/bin/env bash
# The two quick-start commands, and a few helpers. Each one installs what is missing and builds first.
#   ./dev.sh demo    the main job: the demo lesson's teaching session on the simulated rig
#   ./dev.sh test    run the whole test suite (what CI runs)
#   ./dev.sh build   only install and build
#   ./dev.sh lint    clang-format (every source) and clang-tidy (.clang-tidy's checks) over the code
#   ./dev.sh bench   run the benchmarks
# Environment: BUILD_DIR (default build/release), CI=true turns warnings into errors.
set -euo pipefail
cd "$(dirname "$0")"
cmd=${1:-demo}
shift || true

./setup.sh
build_dir=${BUILD_DIR:-build/release}
werror=OFF
[[ ${CI:-} == true ]] && werror=ON
if [[ ! -f $build_dir/CMakeCache.txt ]]; then
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSAR_WERROR=$werror >/dev/null
else
  cmake "$build_dir" -DSAR_WERROR=$werror >/dev/null
fi
cmake --build "$build_dir" -j"$(nproc)"

case $cmd in
  build) ;;
  demo)
    # A fresh session each time (the log of the last run is kept beside it).
    mkdir -p out/teach
    [[ -f out/teach/session.jsonl ]] && mv out/teach/session.jsonl out/teach/session.previous.jsonl
    "$build_dir/apps/sar/sar" teach content/demo/lesson.yaml --rig sim --mistakes content/demo/mistakes.yaml \
      --out out/teach "$@"
    ;;
  test)
    ctest --test-dir "$build_dir" --output-on-failure -j"$(nproc)" "$@"
    ;;
  lint)
    tests/check_format.sh .
    tests/check_tidy.sh . "$build_dir"
    ;;
  bench)
    "$build_dir/tests/render_bench" "$@"
    "$build_dir/tests/sim_bench" "$@"
    "$build_dir/tests/calib_bench" "$@"
    "$build_dir/tests/tracking_bench"
    "$build_dir/tests/scan_bench"
    ;;
  *)
    echo "usage: ./dev.sh demo|test|build|lint|bench" >&2
    exit 2
    ;;
esac
