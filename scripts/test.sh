#!/usr/bin/env bash
# One command on a fresh machine: set up (scripts/setup.sh), then run the tests. Arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec .venv/bin/pytest -q "$@"
