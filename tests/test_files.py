"""Atomic outputs: a real SIGKILL mid-write, a failing writer and a full disk leave the old file or the new one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from watchdemo.core.errors import UserError
from watchdemo.core.files import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_json,
    read_json,
    recover,
)

SIZE = 4_000_000


def test_sigkill_mid_write_leaves_a_whole_old_or_new_file(tmp_path):
    target = tmp_path / "out.bin"
    writer = (
        "import sys\nfrom watchdemo.core.files import atomic_write_bytes\n"
        f"for i in range(1, 10**6):\n    atomic_write_bytes(sys.argv[1], bytes([i % 256]) * {SIZE})\n"
        "    print(i, flush=True)\n"
    )
    seen = set()
    for delay in (0.05, 0.13, 0.21, 0.34):
        atomic_write_bytes(target, bytes([0]) * SIZE)
        process = subprocess.Popen([sys.executable, "-c", writer, str(target)], stdout=subprocess.PIPE, text=True)
        assert process.stdout.readline()  # it has written once: the next writes are under way
        time.sleep(delay)
        process.send_signal(signal.SIGKILL)
        process.wait()
        data = target.read_bytes()
        assert len(data) == SIZE and data == bytes([data[0]]) * SIZE  # one write, whole
        seen.add(data[0])
        assert [p.name for p in tmp_path.iterdir() if p.name != "out.bin"] in ([], [".out.partial.bin"])
    assert len(seen) > 1  # the kills landed at different writes


def test_a_failing_writer_leaves_the_old_file_and_no_partial(tmp_path):
    target = tmp_path / "run.json"
    atomic_write_json(target, {"steps": 1})
    with pytest.raises(RuntimeError):
        with atomic_path(target) as partial:
            partial.write_text('{"steps": ')
            raise RuntimeError("the writer crashed")
    assert read_json(target) == {"steps": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


def test_a_full_disk_is_one_user_error_and_the_old_file_stays(small_disk):
    target = small_disk / "model.pt"
    atomic_write_bytes(target, b"old model")
    with pytest.raises(UserError, match=r"cannot write .*model.pt: No space left on device"):
        atomic_write_bytes(target, os.urandom(400_000))
    assert target.read_bytes() == b"old model"
    assert sorted(p.name for p in small_disk.iterdir()) == ["model.pt"]
    with pytest.raises(UserError, match="cannot write .*No such file or directory"):
        atomic_write_bytes(small_disk / "missing" / "x.json", b"{}")


def make_folder(path, label: str) -> None:
    path.mkdir()
    for name in ("a.pt", "b.json"):
        (path / name).write_text(f"{label} {name}")


def folder_label(path) -> set[str]:
    return {(path / name).read_text().split()[0] for name in ("a.pt", "b.json")}


def test_a_folder_is_replaced_whole(tmp_path):
    folder = tmp_path / "checkpoint"
    make_folder(folder, "old")
    with atomic_path(folder) as partial:
        make_folder(partial, "new")
        assert folder_label(folder) == {"old"}
    assert folder_label(folder) == {"new"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]


@pytest.mark.parametrize("cut", ["between the renames", "after the renames"])
def test_recover_finishes_a_folder_swap_a_kill_cut_short(tmp_path, cut):
    # The two states a kill can leave inside the swap, made on the real file system as the swap makes them.
    folder, partial, old = tmp_path / "checkpoint", tmp_path / ".checkpoint.partial", tmp_path / ".checkpoint.old"
    make_folder(old, "old")
    make_folder(folder if cut == "after the renames" else partial, "new")
    recover(folder)
    assert folder_label(folder) == {"new"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]
    recover(folder)  # nothing left to do
    assert folder_label(folder) == {"new"}


def test_read_json_names_a_garbled_or_cut_file(tmp_path):
    path = tmp_path / "config.json"
    for text in ('{"config": {"algo": "ga', "\x89PNG\x00\xff", "[1, 2]"):
        path.write_bytes(text.encode("latin-1"))
        with pytest.raises(UserError, match="cannot read .*config.json"):
            read_json(path)
