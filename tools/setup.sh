#!/usr/bin/env bash
# Installs the Debian packages kinematch builds with (only the missing ones),
# then configures and builds into build/. Sourced by demo.sh and test.sh.
set -euo pipefail
KINEMATCH_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PACKAGES=(cmake g++ make libeigen3-dev libceres-dev libzmq3-dev cppzmq-dev
          libflatbuffers-dev flatbuffers-compiler libspdlog-dev libgtest-dev
          libbenchmark-dev zstd clang-format ccache clang libclang-rt-14-dev)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "Installing missing packages: ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi
JOBS="${KINEMATCH_JOBS:-$(nproc)}"
LAUNCHER=()
command -v ccache >/dev/null && LAUNCHER=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S "$KINEMATCH_ROOT" -B "$KINEMATCH_ROOT/build" -DCMAKE_BUILD_TYPE=Release "${LAUNCHER[@]}" >/dev/null
cmake --build "$KINEMATCH_ROOT/build" -j "$JOBS"
