# Source from bash:  source openfoam-solver/env.sh
# OpenFOAM v1912 runtime from Debian's package plus this project's solver
# and library (built by install.sh into ~/.cache/bgk-cfdem/openfoam-build).
# Debian's bashrc prints harmless foamEtcFile warnings; they are silenced.
# Works from scripts running with set -euo pipefail: OpenFOAM's bashrc
# uses unset variables and non-zero statuses, so the options are relaxed
# while it runs and restored afterwards.
_bgk_opts="$(set +o)"
set +eu +o pipefail
_bgk_cache="${BGK_CFDEM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/bgk-cfdem}"
if [ -f /usr/share/openfoam/etc/bashrc ]; then
    # shellcheck disable=SC1091
    source /usr/share/openfoam/etc/bashrc > /dev/null 2>&1 || true
else
    echo "env.sh: /usr/share/openfoam/etc/bashrc missing; run openfoam-solver/install.sh" >&2
fi
export FOAM_USER_APPBIN="$_bgk_cache/openfoam-build/bin"
export FOAM_USER_LIBBIN="$_bgk_cache/openfoam-build/lib"
case ":$PATH:" in *":$FOAM_USER_APPBIN:"*) ;; *) export PATH="$FOAM_USER_APPBIN:$PATH" ;; esac
case ":${LD_LIBRARY_PATH:-}:" in
    *":$FOAM_USER_LIBBIN:"*) ;;
    *) export LD_LIBRARY_PATH="$FOAM_USER_LIBBIN${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;;
esac
unset _bgk_cache
eval "$_bgk_opts"
unset _bgk_opts
