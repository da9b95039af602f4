#!/usr/bin/env bash
# Set up .venv if needed, then run the default scenario (writes bags/<name>.mcap, prints its summary).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash scripts/setup.sh
exec .venv/bin/ckdrive run "$@"
