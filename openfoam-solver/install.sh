#!/bin/bash
#------------------------------------------------------------------------------
# install.sh -- build bgkParcelFoam against Debian's OpenFOAM v1912.
#
# Idempotent; does nothing expensive when nothing has changed:
#   1. installs the Debian packages listed in DEBIAN-PACKAGES that dpkg says
#      are missing (apt-get update only if something has to be installed),
#   2. adds a deb-src list as an *extra* file (binary lists are left alone),
#   3. downloads and unpacks the OpenFOAM v1912 Debian source package once into
#      ~/.cache/bgk-cfdem/openfoam-src (headers + wmake; Debian ships neither),
#   4. builds wmake's tools and only the lnInclude dirs the solver needs,
#   5. wmake-builds lib/ (libbgkParcelCoupling.so) and solver/ (bgkParcelFoam)
#      into ~/.cache/bgk-cfdem/openfoam-build/{lib,bin}.
#
# Environment overrides: BGK_CFDEM_CACHE (default ~/.cache/bgk-cfdem),
# WMAKE_JOBS (default 2; never more on the shared 2-core machines).
#------------------------------------------------------------------------------
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cache="${BGK_CFDEM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/bgk-cfdem}"
srcRoot="$cache/openfoam-src"
buildRoot="$cache/openfoam-build"
ofVersion="1912.200626"
log() { echo "[openfoam-solver/install] $*"; }

#-- 1. Debian packages ---------------------------------------------------------
missing=()
while read -r pkg; do
    [ -z "$pkg" ] && continue
    case "$pkg" in \#*) continue ;; esac
    if ! dpkg -s "$pkg" >/dev/null 2>&1 \
       || ! dpkg -s "$pkg" 2>/dev/null | grep -q '^Status: install ok installed'
    then
        missing+=("$pkg")
    fi
done < "$here/DEBIAN-PACKAGES"

if [ "${#missing[@]}" -gt 0 ]; then
    log "installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q
    apt-get install -y -q "${missing[@]}"
fi

#-- 2./3. OpenFOAM source tree (headers + wmake), downloaded and unpacked once
# The source package must be the one the installed binaries were built from.
srcVersion="$(dpkg-query -W -f='${source:Version}' openfoam)"
upstream="${srcVersion%-*}"          # e.g. 1912.200626
case "$upstream" in
    1912.*) ;;
    *) echo "install.sh: expected Debian's OpenFOAM v1912, found openfoam $srcVersion" >&2
       exit 1 ;;
esac
srcList=/etc/apt/sources.list.d/bgk-cfdem-src.sources
ofTree="$srcRoot/OpenFOAM-v1912"

if [ ! -f "$ofTree/etc/bashrc" ]; then
    mkdir -p "$srcRoot"
    tarball="$(ls "$srcRoot"/openfoam_"$upstream".orig.tar.* 2>/dev/null | head -1 || true)"
    if [ -z "$tarball" ]; then
        if [ ! -f "$srcList" ]; then
            # An extra list file: replacing the binary lists would make later
            # installs fail with "no installation candidate".
            log "adding deb-src list $srcList"
            cat > "$srcList" <<'EOF2'
# Added by bgk-cfdem openfoam-solver/install.sh: source packages (headers, wmake)
Types: deb-src
URIs: http://deb.debian.org/debian
Suites: bookworm
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF2
            apt-get update -q
        fi
        log "downloading openfoam source $srcVersion into $srcRoot"
        if ! (cd "$srcRoot" && apt-get source --download-only -q "openfoam=$srcVersion"); then
            apt-get update -q
            (cd "$srcRoot" && apt-get source --download-only -q "openfoam=$srcVersion")
        fi
        tarball="$(ls "$srcRoot"/openfoam_"$upstream".orig.tar.* | head -1)"
    fi
    log "unpacking $tarball"
    tmpTree="$srcRoot/unpack.$$"
    rm -rf "$tmpTree"; mkdir -p "$tmpTree"
    tar -xf "$tarball" -C "$tmpTree"
    top="$(ls -d "$tmpTree"/*/ | head -1)"
    [ -f "$top/etc/bashrc" ] || { echo "unexpected source layout in $tarball" >&2; exit 1; }
    rm -rf "$ofTree"
    mv "$top" "$ofTree"
    rm -rf "$tmpTree"
fi

#-- 4/5. wmake tools, lnInclude, build (in a bash script so etc/bashrc works) --
mkdir -p "$buildRoot/bin" "$buildRoot/lib"
exec bash "$here/build.sh" "$ofTree" "$buildRoot"
