# Which lock file belongs to which Python (sourced by tools/setup.sh and tools/lock.sh).
# One lock per CPython minor version: requirements.lock for 3.11 (the first one, its name
# kept), requirements-pyXY.lock for every other X.Y. A version is supported when its lock
# file exists.

# rsc_lock_name X.Y -> the lock file's name for that version
rsc_lock_name() {
  if [ "$1" = 3.11 ]; then echo requirements.lock; else echo "requirements-py${1/./}.lock"; fi
}

# rsc_supported_versions ROOT -> the versions that have a lock in ROOT, oldest first
rsc_supported_versions() {
  local f v
  { [ -f "$1/requirements.lock" ] && echo 3.11
    for f in "$1"/requirements-py3*.lock; do
      [ -f "$f" ] || continue
      v="${f##*/requirements-py}"; v="${v%.lock}"
      case "$v" in 3[0-9]*) echo "3.${v#3}" ;; esac
    done; } | sort -t. -k1,1n -k2,2n -u
}

# rsc_python_version PY -> "X.Y" of a CPython interpreter, nothing (status 1) otherwise
rsc_python_version() {
  "$1" -c 'import sys; assert sys.implementation.name == "cpython"; print("%d.%d" % sys.version_info[:2])' 2>/dev/null
}
