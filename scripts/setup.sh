#!/usr/bin/env bash
# Installs the Debian 12 packages nimbus needs (only those missing), then
# configures and builds it in Release into ./build (or $NIMBUS_BUILD_DIR).
# Run as root, or as a user with sudo. Safe to run again: it only does what
# is left to do.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake ninja-build pkg-config git
  libglm-dev libtinygltf-dev libstb-dev nlohmann-json3-dev libcli11-dev
  libopenimageio-dev libembree-dev libtbb-dev
  libglfw3-dev libimgui-dev libgl-dev libegl-dev libgl1-mesa-dri xvfb xauth
  libnifti2-dev libopenvdb-dev libboost-iostreams-dev mricron-data
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev ffmpeg libgdal-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang-14 libclang-rt-14-dev
  libopenmpi-dev openmpi-bin
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

build="${NIMBUS_BUILD_DIR:-build}"
jobs="$(nproc 2>/dev/null || echo 2)"
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$build" -j "$jobs"
