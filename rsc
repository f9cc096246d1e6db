#!/usr/bin/env bash
# The RSC command line. Sets the workspace environment up itself: no sourcing needed.
RSC_ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
export RSC_ROOT
if [ ! -x "$RSC_ROOT/.venv/bin/python" ] || [ ! -f "$RSC_ROOT/install/.rsc-build-hash" ]; then
  echo "rsc: the workspace is not set up yet; run 'make setup' in $RSC_ROOT first." >&2
  exit 1
fi
# shellcheck source=tools/env.sh
. "$RSC_ROOT/tools/env.sh"
exec "$RSC_VENV/bin/python" -m rsc_bringup.cli "$@"
