#!/usr/bin/env bash
# Set up (if needed) and run the test suite.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup-venv
set +e
# the test files spread over the machine's cores (pytest-xdist; at most 4 workers, each
# file on one worker so its module fixtures are built once); `-n 0` runs in this process
.venv/bin/python -m pytest -q -n auto --maxprocesses 4 --dist loadfile "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "pytest collected no tests" >&2
  exit 1
fi
exit "$rc"
