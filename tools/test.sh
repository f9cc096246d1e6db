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
mapfile -t dirs < <(ls -d rsc_*/test test 2>/dev/null)
pytest -p no:cacheprovider "${dirs[@]}" "$@"
