#!/usr/bin/env bash
# Main job: solve the bundled default scene (the IAS domain) end to end and write its outputs
# (result.json, plan.png, overlaps.png, plan.html) to out/ias. Creates .venv on first use.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/ensure-venv.sh
exec .venv/bin/mdmp solve "${@:-ias}" --out "${MDMP_OUT:-out/ias}"
