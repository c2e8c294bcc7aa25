#!/usr/bin/env bash
# Main job: solve the bundled default scene (the IAS domain) end to end and write its outputs
# (result.json, plan.png, overlaps.png, plan.html) to out/ias. Creates .venv on first use.
set -euo pipefail
cd "$(dirname "$0")"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import mdmp_drake, pydrake, daqp" >/dev/null 2>&1; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e .
fi
exec .venv/bin/mdmp solve "${@:-ias}" --out "${MDMP_OUT:-out/ias}"
