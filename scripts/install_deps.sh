#!/usr/bin/env bash
# Installs the Debian 12 packages predrecon builds and runs with (see
# ../shared/design/ARCHITECTURE.md, "Dependencies"). Idempotent: packages that
# are already installed are skipped, and when nothing is missing the script
# neither touches the network nor needs root.
#
#   scripts/install_deps.sh            install what is missing
#   scripts/install_deps.sh --check    list what is missing; exit 1 if anything is
#   scripts/install_deps.sh --with=GROUP[,GROUP...]
#                                      also optional groups, installed only when asked:
#                                      colmap  Debian's COLMAP 3.8 (CPU; the colmap_triangulation test)
#                                      ros     ROS 1 from Debian (roscpp, messages, tf2, rosbag; issue 16)
#                                      clang   clang and libFuzzer (`make fuzz`)
#                                      prometheus  Prometheus 2.42 (the prometheus_scrape test)
#                                      haproxy HAProxy 2.6 (the drone-affinity proxy, deploy/haproxy/; its test)
#   scripts/install_deps.sh --fuzz     the same as --with=clang
# --check and --with/--fuzz combine (--check --with=colmap lists what that
# would install).
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake pkg-config ccache ninja-build git
  # RPC and API (protobuf-compiler-grpc also ships grpc_python_plugin)
  libgrpc++-dev libgrpc-dev protobuf-compiler protobuf-compiler-grpc libprotobuf-dev grpc-proto
  # the Python client (python/, docs/python.md) and its test
  python3-grpcio python3-protobuf
  # the Kubernetes manifest check (tests/deploy/kubernetes_manifest_test.py)
  python3-yaml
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
# Optional: COLMAP 3.8 (CPU only; about 8 MB to download and 31 MB installed
# next to the default packages), for scripts/colmap_sparse.sh and the
# colmap_triangulation test, which skips without it.
COLMAP_PACKAGES=(colmap)
# Optional: ROS 1 (Noetic-era packages from Debian) for the ROS bridge and
# bag tools of issue 16 (docs/onboard.md): roscore, roscpp, the standard messages, tf2, rosbag
# (its record, which the ros_bridge_mission test uses to write a bag).
ROS_PACKAGES=(ros-core-dev libtf2-ros-dev librosbag-dev python3-rosbag)
# Optional: Prometheus (19 MB to download, 96 MB installed) for the
# prometheus_scrape test of --metrics_listen (docs/ops.md), which skips without it.
PROMETHEUS_PACKAGES=(prometheus)
# Optional: HAProxy 2.6 (about 2 MB) for the drone-affinity proxy in front of
# planner replicas (deploy/haproxy/, docs/deploy.md) and the planner_affinity
# test, which skips without it.
HAPROXY_PACKAGES=(haproxy)

add_group() {
  case "$1" in
    colmap) PACKAGES+=("${COLMAP_PACKAGES[@]}") ;;
    ros) PACKAGES+=("${ROS_PACKAGES[@]}") ;;
    clang|fuzz) PACKAGES+=("${FUZZ_PACKAGES[@]}") ;;
    prometheus) PACKAGES+=("${PROMETHEUS_PACKAGES[@]}") ;;
    haproxy) PACKAGES+=("${HAPROXY_PACKAGES[@]}") ;;
    *) echo "install_deps.sh: unknown group '$1' (groups: colmap, ros, clang, prometheus, haproxy)" >&2; exit 2 ;;
  esac
}

check=0
for a in "$@"; do
  case "$a" in
    --check) check=1 ;;
    --fuzz) add_group clang ;;
    --with=*)
      IFS=, read -r -a groups <<<"${a#--with=}"
      ((${#groups[@]})) || { echo "install_deps.sh: --with= needs a group (colmap, ros, clang, prometheus, haproxy)" >&2; exit 2; }
      for g in "${groups[@]}"; do add_group "$g"; done ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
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
