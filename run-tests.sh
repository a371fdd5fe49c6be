#!/usr/bin/env bash
# Runs the whole test suite on the real components; sets up first (quick
# when nothing changed). Extra arguments go to pytest, e.g. -k decay.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
"$root/setup.sh" --no-case
cd "$root"
exec "$root/.venv/bin/python" -m pytest "$@"
