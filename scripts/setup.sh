#!/usr/bin/env bash
# Set up watchdemo on a fresh Debian or Ubuntu machine: the system libraries that offscreen MuJoCo
# rendering needs (MUJOCO_GL=egl) and espeak-ng and flite (the virtual person's voices), then a virtual environment
# .venv with the package (editable) and its test tools. Safe to run again, and quick then: it reinstalls only when pyproject.toml changed.
set -euo pipefail
cd "$(dirname "$0")/.."

# EGL for offscreen MuJoCo rendering; espeak-ng and flite for the virtual person's voices (watchdemo watch --say).
packages=(libegl1 libgl1 libegl-mesa0 espeak-ng flite)
if ! dpkg -s "${packages[@]}" >/dev/null 2>&1; then
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
    $sudo apt-get update -q
    $sudo apt-get install -y -q "${packages[@]}"
fi

stamp=.venv/.installed-from
wanted=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$wanted" ]; then
    python3 -m venv .venv
    .venv/bin/pip install -q -e '.[test]'
    echo "$wanted" > "$stamp"
fi
