#!/usr/bin/env bash
# Installs the Debian 12 packages predrecon builds and runs with (see
# ../shared/design/ARCHITECTURE.md, "Dependencies"). Idempotent: packages that
# are already installed are skipped, and when nothing is missing the script
# neither touches the network nor needs root.
#
#   scripts/install_deps.sh            install what is missing
#   scripts/install_deps.sh --check    list what is missing; exit 1 if anything is
#   scripts/install_deps.sh --fuzz     also the optional fuzzing group (`make fuzz`)
#                                      (combines with --check)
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

# Optional: clang and libFuzzer for the fuzz targets (fuzz/, scripts/fuzz.sh).
# Not installed by default: `make test` runs a short fuzz pass only where they
# are, so a fresh machine does not pay for the clang build.
FUZZ_PACKAGES=(clang libclang-rt-dev)

check=0
for a in "$@"; do
  case "$a" in
    --check) check=1 ;;
    --fuzz) PACKAGES+=("${FUZZ_PACKAGES[@]}") ;;
    *) echo "install_deps.sh: unknown argument $a" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((check)); then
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
