#!/usr/bin/env bash
# The whole test suite (lint, unit tests, notebooks). Creates .venv on first use.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/ensure-venv.sh test
.venv/bin/python -m ruff check .
exec .venv/bin/python -m pytest "$@"
