#!/usr/bin/env bash
# Installs every Debian package this project needs. Idempotent: it installs only what is missing
# and says nothing when everything is already there. Needs root (or sudo) only when it installs.
set -euo pipefail

packages=(
  # toolchain
  cmake ninja-build g++ pkg-config python3 git
  # style checks run by .ci/run (./dev.sh lint): clang-format and clang-tidy 14
  clang-format clang-tidy
  # rendering: EGL (headless default), OSMesa (fallback), GLFW (window / projector output)
  libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri libosmesa6 libosmesa6-dev libglfw3-dev
  # maths, files, command line
  libeigen3-dev libglm-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  # assets: glTF, other mesh formats, images
  libtinygltf-dev libassimp-dev libstb-dev
  # vision (calibration, validation, tests against cv::projectPoints)
  libopencv-dev libopencv-contrib-dev
  # lesson text (FreeType, the DejaVu fonts), the lesson schema check (Debian's python3 modules)
  libfreetype-dev fonts-dejavu-core python3-jsonschema python3-yaml
  # fuzzing the lesson parser (the fuzz preset: clang's libFuzzer)
  clang libclang-rt-dev
  # part tracking and scanning: stock PCL from Debian
  libpcl-dev
  # CAD: STEP and IGES through Open CASCADE's XDE readers; occt-misc has the real sample files
  libocct-data-exchange-dev libocct-foundation-dev libocct-modeling-algorithms-dev
  libocct-modeling-data-dev libocct-ocaf-dev occt-misc
  # a real STEP assembly not written here (FreeCAD's E and I ferrite cores), for the CAD demo lesson
  freecad-common
  # sensors: OpenNI2 (Asus Xtion, Kinect v1)
  libopenni2-dev
  # the window-projector test: a virtual monitor (Xvfb) and a screen grab of it (xwd)
  xvfb x11-apps
  # tests and benchmarks; assimp's test models are real files written by other tools
  libgtest-dev libgmock-dev libbenchmark-dev assimp-testmodels
  # the Khronos glTF validator (an npm package, below) runs on node; Open3D is the scan benchmark's peer
  nodejs python3-open3d
  # real photographs of a chessboard (OpenCV's left01..14.jpg) for the camera-calibration test
  opencv-doc
)

# The Khronos glTF validator from the npm registry, into a cache folder (tests/gltf_validate.js).
install_gltf_validator() {
  local dir=${SAR_NPM_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/sar/npm}
  [[ -f $dir/node_modules/gltf-validator/package.json ]] && return 0
  if ! command -v npm >/dev/null; then
    # Debian ships npm apart from nodejs (other builds of nodejs bring their own).
    local sudo=()
    [[ $(id -u) -eq 0 ]] || sudo=(sudo)
    DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends npm >/dev/null 2>&1 || true
  fi
  command -v npm >/dev/null || { echo "setup: warning: no npm: the glTF validator's test will be skipped"; return 0; }
  echo "setup: installing the Khronos glTF validator (npm gltf-validator) into $dir"
  mkdir -p "$dir"
  npm install --prefix "$dir" --no-audit --no-fund --silent gltf-validator@2.0.0-dev.3.10 >/dev/null 2>&1 ||
    echo "setup: warning: the glTF validator could not be installed; its test will be skipped"
}

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  install_gltf_validator
  exit 0
fi

echo "setup: installing ${#missing[@]} missing package(s): ${missing[*]}"
sudo=()
[[ $(id -u) -eq 0 ]] || sudo=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
install_gltf_validator
echo "setup: done"
