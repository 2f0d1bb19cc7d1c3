"""Shared test fixtures: free UDP ports, a small disk, the shipped pose model, and offscreen MuJoCo rendering."""

from __future__ import annotations

import os
import socket

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def free_udp_port() -> int:
    """A UDP port on the loopback interface that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="session")
def predictor():
    """The shipped pose model (loaded once: several test modules use it)."""
    from watchdemo.pose.inference import PosePredictor

    return PosePredictor.load()


@pytest.fixture
def small_disk(tmp_path):
    """A real 200 KB file system (tmpfs) mounted for the test, to fill up; skips where mounting is not allowed."""
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {mounted.stderr.decode().strip()}")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)
