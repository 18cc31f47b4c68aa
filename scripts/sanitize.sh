#!/usr/bin/env bash
# `make test-asan` / `make test-tsan`: the whole tree built with a sanitizer
# into its own folder, then every ctest test run there (docs/reliability.md,
# "Sanitizers").
#
#   scripts/sanitize.sh asan|tsan [--jobs=N] [--build-only] [ctest arguments...]
#
#   asan   AddressSanitizer + UndefinedBehaviorSanitizer (and LeakSanitizer),
#          into build-asan/
#   tsan   ThreadSanitizer, into build-tsan/; the suppressions in
#          scripts/tsan.supp name the uninstrumented system libraries (gRPC,
#          abseil, protobuf) whose own synchronisation TSan cannot see
#
# Any finding aborts the test that made it (halt_on_error), so a passing run
# is a clean run. Optimised (-O1) with line tables; ctest timeouts scaled by 5
# (PREDRECON_TIMEOUT_SCALE). Extra arguments go to ctest (e.g. -R server_test).
set -euo pipefail
cd "$(dirname "$0")/.."

KIND=${1:-}
shift || true
JOBS=$(nproc)
BUILD_ONLY=0
CTEST_ARGS=()
for a in "$@"; do
  case "$a" in
    --jobs=*) JOBS=${a#--jobs=} ;;
    --build-only) BUILD_ONLY=1 ;;
    *) CTEST_ARGS+=("$a") ;;
  esac
done

case "$KIND" in
  asan) DIR=build-asan; SANITIZE=address,undefined ;;
  tsan) DIR=build-tsan; SANITIZE=thread ;;
  *) echo "usage: scripts/sanitize.sh asan|tsan [--jobs=N] [--build-only] [ctest arguments...]" >&2; exit 2 ;;
esac

bash scripts/install_deps.sh
if [ ! -f "$DIR/CMakeCache.txt" ]; then
  gen=$(command -v ninja >/dev/null 2>&1 && echo Ninja || echo "Unix Makefiles")
  cmake -S . -B "$DIR" -G "$gen" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
    -DPREDRECON_SANITIZE="$SANITIZE"
fi
# Findings abort; reports name the source line. (Set before the build too: it
# runs each test binary to list its tests.)
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
export LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
# ignore_noninstrumented_modules: the memory accesses that interceptors see
# (memcpy, memmove, ...) are checked only when our instrumented code makes the
# call, not from inside Debian's uninstrumented libraries (gRPC, Abseil,
# libstdc++), whose ordering TSan cannot see.
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:ignore_noninstrumented_modules=1:suppressions=$PWD/scripts/tsan.supp${TSAN_OPTIONS:+:$TSAN_OPTIONS}"
echo "[sanitize] building $DIR ($SANITIZE, $JOBS jobs)"
cmake --build "$DIR" -j "$JOBS"
[ "$BUILD_ONLY" = 1 ] && exit 0

echo "[sanitize] testing $DIR"
cd "$DIR"
ctest --output-on-failure -j "$JOBS" "${CTEST_ARGS[@]}"
