#!/usr/bin/env bash
# One command on a fresh machine: set up (scripts/setup.sh), then run the tests, one pytest-xdist worker per
# core (the tests bind only free ports and write only under their own tmp_path). Arguments go to pytest
# (`-n 0` runs them in this one process).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec .venv/bin/pytest -q -n auto "$@"
