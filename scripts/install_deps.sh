#!/usr/bin/env bash
# Installs the Debian 12 packages predrecon builds and runs with (see
# ../shared/design/ARCHITECTURE.md, "Dependencies"). Idempotent: packages that
# are already installed are skipped, and when nothing is missing the script
# neither touches the network nor needs root.
#
#   scripts/install_deps.sh            install what is missing
#   scripts/install_deps.sh --check    list what is missing; exit 1 if anything is
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake pkg-config ccache ninja-build git
  # RPC and API
  libgrpc++-dev libgrpc-dev protobuf-compiler protobuf-compiler-grpc libprotobuf-dev grpc-proto
  # base libraries
  libabsl-dev libeigen3-dev zlib1g-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # geometry, vision, learning (later components)
  libpcl-dev libopencv-dev libembree-dev libqhull-dev liboctomap-dev
  libtorch-dev
  # LibTorch falls back to reference BLAS (about 27x slower) without this one.
  libopenblas0-pthread
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ "${1:-}" == "--check" ]]; then
  if ((${#missing[@]})); then
    echo "missing: ${missing[*]}"
    exit 1
  fi
  echo "all ${#PACKAGES[@]} packages installed"
  exit 0
fi

if ((${#missing[@]} == 0)); then
  echo "[deps] all ${#PACKAGES[@]} system packages present"
  exit 0
fi

echo "[deps] installing ${#missing[@]} missing packages: ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null; then SUDO="sudo"; else
    echo "[deps] error: not root and no sudo; install as root: apt-get install ${missing[*]}" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "[deps] done"
