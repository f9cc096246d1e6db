#!/usr/bin/env bash
# make setup: create .venv (CPython 3.11), install the pinned dependencies from
# requirements.lock, repair the ROS wheels' CMake exports, build the workspace with
# colcon. Every step is skipped when its inputs did not change, so a second run is fast.
set -uo pipefail
RSC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$RSC_ROOT" || exit 1
VENV="$RSC_ROOT/.venv"
LOCK="$RSC_ROOT/requirements.lock"

say()  { printf '\033[1m[setup]\033[0m %s\n' "$*"; }
fail() { printf '\033[1;31m[setup] error:\033[0m %s\n' "$1" >&2; shift; for l in "$@"; do printf '        %s\n' "$l" >&2; done; exit 1; }

# One setup at a time (helpers, tests and users may call it concurrently).
exec 9>"$RSC_ROOT/.setup.lock"
flock 9

# --- 1. toolchain -----------------------------------------------------------------
PY="${RSC_PYTHON:-}"
if [ -n "$PY" ] && ! "$PY" -c 'import sys; assert sys.version_info[:2] == (3, 11)' >/dev/null 2>&1; then
  fail "RSC_PYTHON=$PY is not a working CPython 3.11 interpreter." \
    "Point RSC_PYTHON at a python3.11 executable, or unset it to search PATH and pyenv."
fi
if [ -z "$PY" ]; then
  for cand in python3.11 "$HOME/.pyenv/versions/3.11"*/bin/python3.11 /usr/bin/python3.11 /usr/local/bin/python3.11; do
    if command -v "$cand" >/dev/null 2>&1 && "$cand" -c 'import sys; assert sys.version_info[:2] == (3, 11)' 2>/dev/null; then PY="$(command -v "$cand")"; break; fi
  done
fi
[ -n "$PY" ] || fail "CPython 3.11 was not found." \
  "The ROS 2 Jazzy wheels are built for CPython 3.11 only." \
  "Install it (Debian/Ubuntu: apt-get install python3.11 python3.11-venv; or pyenv install 3.11)," \
  "or point RSC_PYTHON at a python3.11 executable, then run 'make setup' again."
"$PY" -c 'import venv, ensurepip' 2>/dev/null || fail "$PY has no venv/ensurepip module." \
  "Debian/Ubuntu: apt-get install python3.11-venv; then run 'make setup' again."
for tool in cc c++ cmake make; do
  command -v "$tool" >/dev/null 2>&1 || fail "'$tool' is not installed; rsc_msgs is generated and compiled with CMake and a C/C++ compiler." \
    "Debian/Ubuntu: apt-get install build-essential cmake; then run 'make setup' again."
done

# --- 2. virtual environment ---------------------------------------------------------
if [ -d "$VENV" ]; then
  if ! "$VENV/bin/python" -c 'import sys; assert sys.version_info[:2] == (3, 11)' >/dev/null 2>&1; then
    fail "The virtual environment $VENV is broken (its python does not start or is not 3.11)." \
      "Remove it and set up again:  rm -rf .venv && make setup"
  fi
else
  say "creating $VENV with $PY"
  "$PY" -m venv "$VENV" || fail "could not create the virtual environment with $PY -m venv." \
    "Check free disk space and that python3.11-venv is installed."
  touch "$VENV/COLCON_IGNORE"
fi
touch "$VENV/COLCON_IGNORE"

lock_hash="$(sha256sum "$LOCK" | cut -d' ' -f1)"
if [ "$(cat "$VENV/.rsc-lock-hash" 2>/dev/null)" != "$lock_hash" ]; then
  say "installing pinned dependencies from requirements.lock (first time: a few GB, torch pulls CUDA libraries)"
  pip_log="$RSC_ROOT/build/pip-install.log"; mkdir -p "$RSC_ROOT/build"
  "$VENV/bin/python" -m pip install --disable-pip-version-check -r "$LOCK" 2>&1 | tee "$pip_log" \
    | grep -E --line-buffered '^(Collecting|Successfully installed|ERROR)' | cut -c1-160
  pip_rc=${PIPESTATUS[0]}
  if [ "$pip_rc" != 0 ]; then
    if grep -qiE 'NewConnectionError|Temporary failure in name resolution|Max retries exceeded|No matching distribution|Could not find a version' "$pip_log"; then
      fail "pip could not download the pinned packages (see $pip_log)." \
        "This machine must reach the Python package index (PyPI) for the first setup." \
        "Check the network or the pip index configuration (pip config list), then run 'make setup' again."
    fi
    fail "pip install -r requirements.lock failed; the last lines of $pip_log say why:" "$(tail -5 "$pip_log")"
  fi
  echo "$lock_hash" > "$VENV/.rsc-lock-hash"
fi

# --- 3. repair the wheels' CMake exports (ENVIRONMENT.md, quirk 2) ---------------------
"$VENV/bin/python" "$RSC_ROOT/tools/fix_wheel_cmake.py" "$VENV" || fail "could not repair the CMake exports of the ROS wheels."

# --- 4. colcon build ----------------------------------------------------------------
export RSC_ROOT
# shellcheck source=tools/env.sh
. "$RSC_ROOT/tools/env.sh"
build_inputs() {
  # Python sources are symlinked into install/ (--symlink-install): editing them needs
  # no rebuild. Everything else (manifests, setup.py/cfg, messages, data) does.
  find rsc_* -type f ! -name '*.pyc' ! -path '*/__pycache__/*' \( ! -name '*.py' -o -name setup.py \) -print0 \
    | sort -z | xargs -0 sha256sum
  find rsc_* -type f -name '*.py' ! -path '*/__pycache__/*' | sort
}
build_hash="$( { build_inputs; sha256sum "$LOCK"; } | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$RSC_ROOT/install/.rsc-build-hash" 2>/dev/null)" != "$build_hash" ]; then
  say "building the workspace with colcon"
  mapfile -t pkgs < <(ls -d rsc_*/ | tr -d /)
  if ! colcon --log-base build/log build --merge-install --symlink-install \
        --base-paths "${pkgs[@]}" --build-base build --install-base install \
        --event-handlers console_cohesion- summary+ status- \
        --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF -Wno-dev > build/colcon.log 2>&1; then
    tail -40 build/colcon.log >&2
    fail "colcon build failed (full log: build/colcon.log, per package: build/log/latest_build/)."
  fi
  grep -E 'Summary|Finished|Failed' build/colcon.log | tail -3
  echo "$build_hash" > "$RSC_ROOT/install/.rsc-build-hash"
fi
say "ready: ./rsc --help lists the commands"
