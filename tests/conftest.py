"""Shared test fixtures: free UDP ports, and offscreen MuJoCo rendering."""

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
