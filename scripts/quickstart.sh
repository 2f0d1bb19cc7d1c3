#!/usr/bin/env bash
# One command on a fresh machine: set up (scripts/setup.sh), then run the whole pipeline on the
# virtual watch (watchdemo quickstart). Arguments go to quickstart, e.g. --out DIR or --json.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec .venv/bin/watchdemo quickstart "$@"
