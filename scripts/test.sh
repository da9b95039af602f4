#!/usr/bin/env bash
# Set up .venv if needed, lint, then run the whole test suite (unit, graph, contract).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash scripts/setup.sh
.venv/bin/ruff check .
exec .venv/bin/python -m pytest "$@"
