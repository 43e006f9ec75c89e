#!/usr/bin/env bash
# The whole check, as CI runs it: lint, types, tests. Run tools/setup.sh first.
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/ruff check engine tests tools examples
.venv/bin/mypy
.venv/bin/pytest -q "$@"
