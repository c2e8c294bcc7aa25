#!/usr/bin/env bash
# Creates .venv on first use and (re)installs the package into it whenever pyproject.toml has
# changed since the last install (a stamp holds its hash), so a checkout that gained a
# dependency never runs against a stale environment. Usage: scripts/ensure-venv.sh [EXTRAS]
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"
extras="${1:-}"
spec="."
[ -n "$extras" ] && spec=".[$extras]"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
want="$(sha256sum pyproject.toml | cut -d' ' -f1) $extras"
stamp=".venv/.mdmp-installed${extras:+-$extras}"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ] \
    || ! .venv/bin/python -c "import mdmp_drake, pydrake" >/dev/null 2>&1; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e "$spec"
  echo "$want" > "$stamp"
fi
