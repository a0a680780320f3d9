#!/usr/bin/env bash
# Installs the Debian packages tamr builds and tests with. Idempotent and silent when all is there.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config
  libopenblas-dev liblapacke-dev
  libcli11-dev libfmt-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  zlib1g-dev libtiff-dev libhdf5-dev libzstd-dev libxxhash-dev libzfp-dev libpng-dev
  libepoxy-dev libegl-mesa0 libgl1-mesa-dri
  libglfw3-dev libimgui-dev libglx-mesa0 xvfb xauth
  clang-14 libclang-rt-14-dev
  python3-dev python3-pybind11 pybind11-dev python3-numpy python3-pytest
  openmpi-bin libopenmpi-dev
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "tamr setup: installing ${missing[*]}" >&2
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "tamr setup: need root or sudo to install ${missing[*]}" >&2; exit 1; }
  sudo_cmd=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
log=$(mktemp)
if ! { "${sudo_cmd[@]}" apt-get update -qq && \
       "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"; } >"$log" 2>&1; then
  cat "$log" >&2
  echo "tamr setup: apt-get failed (log above)" >&2
  rm -f "$log"
  exit 1
fi
rm -f "$log"
