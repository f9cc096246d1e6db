#!/usr/bin/env bash
# make setup: create .venv with a CPython that has a lock file (3.11: requirements.lock,
# 3.12: requirements-py312.lock; tools/locks.sh), install its pinned dependencies, the
# simulator extra where asked (RSC_WITH_SIM=1), repair the ROS wheels' CMake exports,
# build the workspace with colcon. Every step is skipped when its inputs did not change,
# so a second run is fast.
#   RSC_PYTHON=python3.12   the interpreter of a new .venv (default: the first of
#                           python3.11, python3.12 ... that works, oldest lock first)
#   RSC_WITH_SIM=1          also install the simulator (pybullet) where the lock has no
#                           wheel of it (3.12: built from source, needs a C++ compiler)
set -uo pipefail
RSC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$RSC_ROOT" || exit 1
VENV="$RSC_ROOT/.venv"
# shellcheck source=tools/locks.sh
. "$RSC_ROOT/tools/locks.sh"

say()  { printf '\033[1m[setup]\033[0m %s\n' "$*"; }
fail() { printf '\033[1;31m[setup] error:\033[0m %s\n' "$1" >&2; shift; for l in "$@"; do printf '        %s\n' "$l" >&2; done; exit 1; }

# One setup at a time (helpers, tests and users may call it concurrently).
exec 9>"$RSC_ROOT/.setup.lock"
flock 9

# --- 1. toolchain -----------------------------------------------------------------
mapfile -t SUPPORTED < <(rsc_supported_versions "$RSC_ROOT")
supported_list() { local v out=""; for v in "${SUPPORTED[@]}"; do out+="${out:+, }$v ($(rsc_lock_name "$v"))"; done; echo "${out:-none}"; }
[ "${#SUPPORTED[@]}" -gt 0 ] || fail "no lock file (requirements.lock, requirements-pyXY.lock) in $RSC_ROOT."
has_lock() { local v; for v in "${SUPPORTED[@]}"; do [ "$v" = "$1" ] && return 0; done; return 1; }
PY="${RSC_PYTHON:-}"
PY_VER=""
if [ -n "$PY" ]; then
  PY_VER="$(rsc_python_version "$PY")" || fail "RSC_PYTHON=$PY is not a working CPython interpreter." \
    "Supported versions (one lock file each): $(supported_list)." \
    "Point RSC_PYTHON at one of them (e.g. RSC_PYTHON=python${SUPPORTED[0]}), or unset it to search PATH and pyenv."
  has_lock "$PY_VER" || fail "RSC_PYTHON=$PY is CPython $PY_VER, which has no lock file here." \
    "Supported versions (one lock file each): $(supported_list)." \
    "Point RSC_PYTHON at one of them, or make a lock for $PY_VER first: make lock PYTHON=$PY"
  PY="$(command -v "$PY")"
fi
VENV_VER=""
if [ -d "$VENV" ]; then
  VENV_VER="$(rsc_python_version "$VENV/bin/python")" || fail "The virtual environment $VENV is broken (its python does not start)." \
    "Remove it and set up again:  rm -rf .venv && make setup"
  has_lock "$VENV_VER" || fail "The virtual environment $VENV has CPython $VENV_VER, which has no lock file here." \
    "Supported versions (one lock file each): $(supported_list)." \
    "Remove it and set up again:  rm -rf .venv && make setup"
  if [ -n "$PY_VER" ] && [ "$PY_VER" != "$VENV_VER" ]; then
    fail "The virtual environment $VENV has CPython $VENV_VER, not $PY_VER (RSC_PYTHON=$RSC_PYTHON)." \
      "To switch: rm -rf .venv && RSC_PYTHON=$RSC_PYTHON make setup   (or unset RSC_PYTHON to keep $VENV_VER)"
  fi
  PY_VER="$VENV_VER"
elif [ -z "$PY" ]; then
  for v in "${SUPPORTED[@]}"; do
    for cand in "python$v" "$HOME/.pyenv/versions/$v"*/bin/"python$v" "/usr/bin/python$v" "/usr/local/bin/python$v"; do
      if command -v "$cand" >/dev/null 2>&1 && [ "$(rsc_python_version "$cand")" = "$v" ]; then
        PY="$(command -v "$cand")"; PY_VER="$v"; break 2
      fi
    done
  done
  [ -n "$PY" ] || fail "No supported CPython was found: $(supported_list | sed 's/ (requirements[^)]*)//g')." \
    "The ROS 2 Jazzy wheels are built for these versions (one lock file each: $(supported_list))." \
    "Install one (Debian/Ubuntu 24.04: apt-get install python3.12 python3.12-venv; Debian 12:" \
    "python3.11 python3.11-venv; or pyenv install 3.11), or point RSC_PYTHON at it, then run 'make setup' again."
fi
if [ -z "$VENV_VER" ]; then
  "$PY" -c 'import venv, ensurepip' 2>/dev/null || fail "$PY has no venv/ensurepip module." \
    "Debian/Ubuntu: apt-get install python$PY_VER-venv; then run 'make setup' again."
fi
for tool in cc c++ cmake make; do
  command -v "$tool" >/dev/null 2>&1 || fail "'$tool' is not installed; rsc_msgs is generated and compiled with CMake and a C/C++ compiler." \
    "Debian/Ubuntu: apt-get install build-essential cmake; then run 'make setup' again."
done
LOCK_NAME="$(rsc_lock_name "$PY_VER")"
LOCK="$RSC_ROOT/$LOCK_NAME"
SIM_IN="$RSC_ROOT/requirements-sim.in"

# --- 2. virtual environment ---------------------------------------------------------
if [ -z "$VENV_VER" ]; then
  say "creating $VENV with $PY (CPython $PY_VER, pins: $LOCK_NAME)"
  "$PY" -m venv "$VENV" || fail "could not create the virtual environment with $PY -m venv." \
    "Check free disk space and that python$PY_VER-venv is installed."
  [ "$(rsc_python_version "$VENV/bin/python")" = "$PY_VER" ] || fail "the new virtual environment $VENV does not run CPython $PY_VER." \
    "Remove it and set up again:  rm -rf .venv && make setup"
fi
touch "$VENV/COLCON_IGNORE"

lock_hash="$(sha256sum "$LOCK" | cut -d' ' -f1)"
if [ "$(cat "$VENV/.rsc-lock-hash" 2>/dev/null)" != "$lock_hash" ]; then
  say "installing pinned dependencies from $LOCK_NAME (first time: a few GB, torch pulls CUDA libraries)"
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
    fail "pip install -r $LOCK_NAME failed; the last lines of $pip_log say why:" "$(tail -5 "$pip_log")"
  fi
  echo "$lock_hash" > "$VENV/.rsc-lock-hash"
fi

# --- 2b. the simulator extra (requirements-sim.in) -------------------------------------
# Pinned in the lock where pybullet has a wheel (3.11); elsewhere installed only when asked.
sim_installed() { "$VENV/bin/python" -c 'import importlib.util as u, sys; sys.exit(u.find_spec("pybullet") is None)' 2>/dev/null; }
if [ "${RSC_WITH_SIM:-0}" = 1 ] && [ -f "$SIM_IN" ] && ! sim_installed; then
  say "installing the simulator extra (requirements-sim.in): no wheel for CPython $PY_VER, pip builds pybullet from source (C++, many minutes)"
  sim_log="$RSC_ROOT/build/pip-install-sim.log"; mkdir -p "$RSC_ROOT/build"
  if ! "$VENV/bin/python" -m pip install --disable-pip-version-check -r "$SIM_IN" > "$sim_log" 2>&1; then
    fail "pip install -r requirements-sim.in failed; the last lines of $sim_log say why:" "$(tail -5 "$sim_log")" \
      "Without it the product packages still run: unset RSC_WITH_SIM and run 'make setup' again."
  fi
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
  mkdir -p build  # a checkout whose venv was installed elsewhere has none yet
  # --symlink-install leaves a link in build/ and install/ to every data file it installed;
  # once the source file is renamed or removed the link dangles and setup.py's glob
  # (run in build/<package>) would list it: colcon then fails with "can't copy". Drop them.
  find build/rsc_* install/share/rsc_* -xtype l -delete 2>/dev/null || true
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
if ! sim_installed; then
  say "without the simulator: pybullet is not installed (no wheel of it for CPython $PY_VER in $LOCK_NAME)."
  say "  The product packages (rsc_sensing, rsc_slip_detector, rsc_grasp_model, rsc_controller, rsc_msgs) run;"
  say "  rsc_sim_bridge, ./rsc sim, the experiments and 'make demo' need it: RSC_WITH_SIM=1 make setup builds it from source."
fi
say "ready (CPython $PY_VER): ./rsc --help lists the commands"
