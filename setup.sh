#!/usr/bin/env bash
# Installs what is missing (Debian packages, Python virtual environment),
# builds the project, and runs the default case (cases/relaxation-box).
# Idempotent: with nothing changed it takes seconds.
#
#   ./setup.sh             everything, then the default case
#   ./setup.sh --no-case   everything but the case (used by run-tests.sh)
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
# one cache root for every component (builds, unpacked OpenFOAM source)
export BGK_CFDEM_CACHE=${BGK_CFDEM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/bgk-cfdem}
cache=$BGK_CFDEM_CACHE
run_case=1
for arg in "$@"; do
  case "$arg" in
    --no-case) run_case=0 ;;
    *) echo "setup.sh: unknown option '$arg' (expected --no-case)" >&2; exit 2 ;;
  esac
done
say() { printf '[setup] %s\n' "$*"; }
as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

# 1. Debian packages: ours plus those each component lists.
packages="liggghts libliggghts-dev libopenmpi-dev openmpi-bin cmake make g++ python3-venv"
for list in "$root"/*/DEBIAN-PACKAGES; do
  [ -f "$list" ] && packages="$packages $(grep -vE '^\s*(#|$)' "$list" | tr '\n' ' ')"
done
missing=""
for p in $packages; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  say "installing Debian packages:$missing"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
fi

# 2. Python virtual environment with the pinned dependencies.
venv="$root/.venv"
[ -x "$venv/bin/python" ] || { say "creating $venv"; python3 -m venv "$venv"; }
stamp="$venv/.bgk-requirements"
want=$(cat "$root/requirements.lock" "$root/pyproject.toml" "$root"/*/requirements.txt 2>/dev/null | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  say "installing Python packages"
  "$venv/bin/pip" install -q --disable-pip-version-check -r "$root/requirements.lock"
  for req in "$root"/*/requirements.txt; do
    [ -f "$req" ] && "$venv/bin/pip" install -q --disable-pip-version-check -r "$req"
  done
  "$venv/bin/pip" install -q --disable-pip-version-check --no-deps -e "$root"
  echo "$want" > "$stamp"
fi

# 3. liggghts-bgk: the launcher with fix bgk/collision (build cached outside the repo).
# one build tree per checkout, so that two clones never build each other's sources
build="$cache/liggghts-fix-build-$(printf '%s' "$root" | sha1sum | cut -c1-8)"
if [ ! -f "$build/CMakeCache.txt" ]; then
  say "configuring liggghts-fix in $build"
  mkdir -p "$build"
  cmake -S "$root/liggghts-fix" -B "$build" -DCMAKE_BUILD_TYPE=Release > "$build.configure.log" 2>&1 ||
    { cat "$build.configure.log"; exit 1; }
fi
cmake --build "$build" -j 2 > "$build.log" 2>&1 || { cat "$build.log"; exit 1; }
ln -sf "$build/liggghts-bgk" "$venv/bin/liggghts-bgk"

# 4. Other components build themselves (each script is idempotent).
for script in "$root/openfoam-solver/install.sh" "$root/coupling/build.sh"; do
  [ -x "$script" ] && { say "running ${script#$root/}"; "$script"; }
done

say "ready: source .venv/bin/activate, then liggghts-bgk -in <input>"
if [ "$run_case" = 1 ]; then
  say "running the default case cases/relaxation-box"
  "$venv/bin/bgkcfd" run-case "$root/cases/relaxation-box"
fi
