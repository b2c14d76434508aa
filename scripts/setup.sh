#!/usr/bin/env bash
# Installs every Debian package geneatlas needs (idempotent) and builds it in Release.
# Usage: ./scripts/setup.sh [build-dir]   (default: build)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${1:-build}

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libopencv-dev libjpeg-dev libsqlite3-dev sqlite3 zlib1g-dev libfmt-dev
  nlohmann-json3-dev libcli11-dev libcpp-httplib-dev libssl-dev
  libgtest-dev libgmock-dev libbenchmark-dev libosd-dev libcgal-dev
  libopenmpi-dev openmpi-bin  # ingest under MPI (docs/cluster.md)
  elastix  # only for bench/fit/fit_vs_elastix (run time)
  chromium nodejs $(command -v npm > /dev/null || echo npm)  # the browser test (tests/server/browser)
  pybind11-dev python3-dev python3-numpy python3-pytest python3-matplotlib  # the Python module (docs/python.md)
  python3-pandas  # only for its test that pandas.DataFrame reads a table
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
sudo_cmd=""
[ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build_dir" --parallel "$(nproc)"
# The Python module into /usr/local's dist-packages, where Debian's python3 finds it.
$sudo_cmd cmake --install "$build_dir" --component python
echo "setup: built $build_dir/geneatlas and installed the Python module (import geneatlas)"
