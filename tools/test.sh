#!/usr/bin/env bash
# make test: ruff on the whole tree, then every package's tests and the whole-graph tests.
set -uo pipefail
RSC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export RSC_ROOT
cd "$RSC_ROOT" || exit 1
# shellcheck source=tools/env.sh
. tools/env.sh
echo "[test] ruff check"
ruff check . || { echo "[test] ruff found problems (fix them, or 'ruff check --fix .')" >&2; exit 1; }
echo "[test] pytest"
# With path arguments, test only those; otherwise every package's test/ and test/.
if [ $# -gt 0 ] && [ -e "$1" ]; then
  pytest -p no:cacheprovider "$@"
else
  mapfile -t dirs < <(ls -d rsc_*/test test 2>/dev/null)
  pytest -p no:cacheprovider "${dirs[@]}" "$@"
fi
