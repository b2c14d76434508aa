#!/usr/bin/env bash
# Installs every Debian package geneatlas needs (idempotent) and builds it in Release.
# Usage: ./scripts/setup.sh [build-dir]   (default: build)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${1:-build}

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libopencv-dev libsqlite3-dev sqlite3 zlib1g-dev libfmt-dev
  nlohmann-json3-dev libcli11-dev libcpp-httplib-dev libssl-dev
  libgtest-dev libgmock-dev libbenchmark-dev libosd-dev libcgal-dev
  libopenmpi-dev openmpi-bin  # ingest under MPI (docs/cluster.md)
  elastix  # only for bench/fit/fit_vs_elastix (run time)
  chromium nodejs $(command -v npm > /dev/null || echo npm)  # the browser test (tests/server/browser)
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build_dir" --parallel "$(nproc)"
echo "setup: built $build_dir/geneatlas"
