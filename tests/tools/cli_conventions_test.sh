#!/usr/bin/env bash
# ctest cli_conventions (README.md, "Command-line conventions"): every
# predrecon-* executable of the build exits 0 on --help with its usage on
# stdout, exits 0 on --version printing "<name> <version> (git <rev>)", and
# answers an unknown flag with a message on stderr, nothing on stdout and a
# non-zero exit.
#
#   cli_conventions_test.sh VERSION BIN_DIR EXECUTABLE...
# The executables are the ones CMake knows (PREDRECON_EXECUTABLES); any other
# predrecon-* file in BIN_DIR is checked too.
set -uo pipefail
version=$1 bin_dir=$2
shift 2
declare -A seen
tools=()
missing=()
for t in "$@"; do [[ -x "$t" && -f "$t" ]] || missing+=("$t"); done
if ((${#missing[@]})); then
  echo "FAIL: not built (or being relinked): ${missing[*]}"; exit 1
fi
for t in "$@" "$bin_dir"/predrecon-*; do
  [[ -x "$t" && -f "$t" ]] || continue
  name=$(basename "$t")
  [[ -n "${seen[$name]:-}" ]] && continue
  seen[$name]=1
  tools+=("$t")
done
if ((${#tools[@]} == 0)); then
  echo "FAIL: no predrecon-* executable given or in $bin_dir"; exit 1
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Run from the scratch folder: a tool that wrongly went on past its flags
# (predrecon-bench-missions, say, would rewrite docs/ in the working
# folder) writes there, not into a checkout.
cd "$work" || exit 1
fail=0
for t in "${tools[@]}"; do
  name=$(basename "$t")
  problems=()
  # LibTorch's OpenMP threads must not spin while the tools start (docs/spm.md).
  OMP_WAIT_POLICY=PASSIVE timeout 60 "$t" --help >"$work/o" 2>"$work/e"; rc=$?
  [[ $rc -eq 0 ]] || problems+=("--help exited $rc")
  grep -q "$name" "$work/o" || problems+=("--help printed no usage naming $name on stdout")
  grep -q -- "Flags from" "$work/o" || problems+=("--help listed no flags")
  OMP_WAIT_POLICY=PASSIVE timeout 60 "$t" --version >"$work/o" 2>"$work/e"; rc=$?
  [[ $rc -eq 0 ]] || problems+=("--version exited $rc")
  version_line=$(head -n 1 "$work/o")
  grep -Eq "^$name $version \(git [0-9a-f]+|^$name $version \(git unknown" "$work/o" ||
    problems+=("--version printed '$(head -c 100 "$work/o")', not '$name $version (git REV)'")
  OMP_WAIT_POLICY=PASSIVE timeout 60 "$t" --no_such_flag_for_the_test >"$work/o" 2>"$work/e"; rc=$?
  [[ $rc -ne 0 ]] || problems+=("an unknown flag exited 0")
  [[ -s "$work/e" ]] || problems+=("an unknown flag gave no message on stderr")
  [[ -s "$work/o" ]] && problems+=("an unknown flag printed on stdout: $(head -c 100 "$work/o")")
  if ((${#problems[@]})); then
    fail=1
    printf 'FAIL %s:' "$name"; printf ' %s;' "${problems[@]}"; echo
  else
    echo "ok   $name: --help exit 0; --version '$version_line'; unknown flag exit $rc: $(head -n 1 "$work/e" | head -c 100)"
  fi
done
echo "${#tools[@]} executables checked"
exit $fail
