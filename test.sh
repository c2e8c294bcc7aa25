#!/usr/bin/env bash
# The whole test suite (lint, unit tests, notebooks). Creates .venv on first use.
set -euo pipefail
cd "$(dirname "$0")"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import mdmp_drake, pydrake, pytest, hypothesis, nbclient, ruff, distributed, optuna, msgpack, shapely, svgelements, pyarrow, daqp" \
    >/dev/null 2>&1; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e ".[test]"
fi
.venv/bin/python -m ruff check .
exec .venv/bin/python -m pytest "$@"
