#!/usr/bin/env bash
# Runs the whole test suite on the real components; sets up first (quick
# when nothing changed). Extra arguments go to pytest, e.g. -k decay.
# Test files run on BGK_TEST_WORKERS pytest-xdist workers (default 2, one
# per core of the reference machine; 0 runs them in this process); the
# tests of one file stay on one worker, so a file's shared runs happen once.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
"$root/setup.sh" --no-case
cd "$root"
workers=${BGK_TEST_WORKERS:-2}
case "$workers" in
  ''|*[!0-9]*) echo "run-tests.sh: BGK_TEST_WORKERS = '$workers': expected a whole number >= 0" >&2; exit 2 ;;
esac
if [ "$workers" -eq 0 ]; then
  exec "$root/.venv/bin/python" -m pytest "$@"
fi
exec "$root/.venv/bin/python" -m pytest -n "$workers" --dist loadfile "$@"
