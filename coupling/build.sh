#!/usr/bin/env bash
# Build the C++ coupler peer and unit tests; idempotent, fast when nothing changed.
# Usage: coupling/build.sh            (build dir: $BGK_COUPLING_BUILD or ${BGK_CFDEM_CACHE:-~/.cache/bgk-cfdem}/coupling-build-<hash of this folder>)
# Prints the build directory on the last line of stdout.
set -euo pipefail
src="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# one build tree per checkout, so that two clones never build each other's sources
build="${BGK_COUPLING_BUILD:-${BGK_CFDEM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/bgk-cfdem}/coupling-build-$(printf '%s' "$src" | sha1sum | cut -c1-8)}"
mkdir -p "$build"
if [[ ! -f "$build/CMakeCache.txt" ]]; then
  gen=()
  command -v ninja >/dev/null && gen=(-G Ninja)
  cxx="${CXX:-}"
  [[ -z "$cxx" ]] && command -v mpicxx >/dev/null && cxx=mpicxx
  cmake -S "$src" -B "$build" "${gen[@]}" ${cxx:+-DCMAKE_CXX_COMPILER="$cxx"} >&2
fi
cmake --build "$build" -j2 >&2
echo "$build"
