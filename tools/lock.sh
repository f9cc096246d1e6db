#!/usr/bin/env bash
# make lock [PYTHON=python3.X]: re-pin the lock of that Python's minor version
# (tools/locks.sh names it) from requirements.in, in a throw-away venv. The simulator
# part (requirements-sim.in) joins the lock only where it installs from a wheel: on a
# Python without a pybullet wheel it is the opt-in extra of `RSC_WITH_SIM=1 make setup`.
set -euo pipefail
RSC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$RSC_ROOT"
# shellcheck source=tools/locks.sh
. tools/locks.sh
PY="${1:-python3.11}"
ver="$(rsc_python_version "$PY")" || { echo "make lock: PYTHON=$PY is not a working CPython interpreter" >&2; exit 1; }
lock="$(rsc_lock_name "$ver")"
cmd="make lock"; [ "$ver" = 3.11 ] || cmd="make lock PYTHON=python$ver"
venv="build/lockvenv-$ver"
rm -rf "$venv"
"$PY" -m venv "$venv"
# The lock of another Python follows the 3.11 one (requirements.lock as constraints): both
# Pythons then run the same versions, and a difference between them is the Python's. So
# after re-pinning requirements.lock, re-pin the others too.
constraints=()
if [ "$lock" != requirements.lock ] && [ -f requirements.lock ]; then constraints=(-c requirements.lock); fi
"$venv/bin/pip" install -r requirements.in "${constraints[@]}"
if "$venv/bin/pip" install --only-binary=:all: -r requirements-sim.in "${constraints[@]}"; then
  echo "make lock: the simulator (requirements-sim.in) installs from wheels on Python $ver: pinned in $lock"
else
  echo "make lock: no wheel of the simulator (requirements-sim.in) for Python $ver: left out of $lock" \
       "(RSC_WITH_SIM=1 make setup builds it from source)"
fi
"$venv/bin/python" tools/freeze_lock.py "$cmd" > "$lock.tmp"
mv "$lock.tmp" "$lock"
rm -rf "$venv"
echo "make lock: wrote $lock"
