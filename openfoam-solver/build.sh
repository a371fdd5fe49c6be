#!/bin/bash
#------------------------------------------------------------------------------
# build.sh OFTREE BUILDROOT -- called by install.sh (run that instead).
#
# Must be a bash *script* (not bash -c): OpenFOAM's etc/bashrc locates itself
# through BASH_SOURCE.  Builds wmake's tools and the lnInclude dirs once, then
# wmake-builds lib/ and solver/ (wmake itself skips up-to-date targets).
#------------------------------------------------------------------------------
set -eo pipefail

ofTree="$1"
buildRoot="$2"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
log() { echo "[openfoam-solver/build] $*"; }

[ -f "$ofTree/etc/bashrc" ] || { echo "no OpenFOAM tree at '$ofTree'" >&2; exit 1; }

# The source tree provides headers + wmake; libraries are Debian's /usr/lib.
set +u
# shellcheck disable=SC1091
source "$ofTree/etc/bashrc" WM_MPLIB=SYSTEMOPENMPI WM_NCOMPPROCS="${WMAKE_JOBS:-2}" \
    > /dev/null 2>&1 || true
set -u
[ -n "${WM_PROJECT_DIR:-}" ] || { echo "sourcing $ofTree/etc/bashrc failed" >&2; exit 1; }

export FOAM_USER_APPBIN="$buildRoot/bin"
export FOAM_USER_LIBBIN="$buildRoot/lib"
mkdir -p "$FOAM_USER_APPBIN" "$FOAM_USER_LIBBIN"

# wmake's helper tools (wmkdepend, dirToString, ...)
if [ ! -x "$WM_PROJECT_DIR/platforms/tools/$WM_ARCH$WM_COMPILER/wmkdepend" ]; then
    log "building wmake tools"
    make -s -C "$WM_DIR/src"
fi

# lnInclude dirs: only the ones Make/options of lib/ and solver/ use.
for d in OpenFOAM OSspecific/POSIX finiteVolume meshTools; do
    if [ ! -f "$WM_PROJECT_DIR/src/$d/lnInclude/.bgk-cfdem-done" ]; then
        log "creating lnInclude for src/$d"
        wmakeLnInclude -u "$WM_PROJECT_DIR/src/$d" > /dev/null
        touch "$WM_PROJECT_DIR/src/$d/lnInclude/.bgk-cfdem-done"
    fi
done

# The package's own library and solver.  wmake writes objects to
# Make/$WM_OPTIONS; that is made a symlink into $buildRoot/obj so the build
# products stay out of the repo (the symlink is git-ignored).
export WM_NCOMPPROCS="${WMAKE_JOBS:-2}"
[ "$WM_NCOMPPROCS" -le 2 ] || WM_NCOMPPROCS=2
for d in lib solver tests/cellLocatorCheck; do
    objDir="$buildRoot/obj/$d"
    mkdir -p "$objDir"
    link="$here/$d/Make/$WM_OPTIONS"
    if [ ! -L "$link" ] || [ "$(readlink "$link")" != "$objDir" ]; then
        rm -rf "$link"
        ln -s "$objDir" "$link"
    fi
    log "wmake $d"
    target=""; [ "$d" = lib ] && target=libso
    if ! (cd "$here/$d" && wmake -s $target) 2>&1 | tee "$objDir.log"; then
        # a header that no longer exists, named by the dependency files of an
        # earlier build: forget those files (wmake makes them again) and retry
        if grep -q "No rule to make target" "$objDir.log"; then
            log "stale dependencies in $objDir: remade"
            find "$objDir" -name '*.dep' -delete
            (cd "$here/$d" && wmake -s $target) || { echo "wmake $d failed" >&2; exit 1; }
        else
            echo "wmake $d failed" >&2; exit 1
        fi
    fi
done

[ -x "$FOAM_USER_APPBIN/bgkParcelFoam" ] || { echo "bgkParcelFoam not built" >&2; exit 1; }
[ -f "$FOAM_USER_LIBBIN/libbgkParcelCoupling.so" ] || { echo "libbgkParcelCoupling not built" >&2; exit 1; }
log "ok: $FOAM_USER_APPBIN/bgkParcelFoam"
