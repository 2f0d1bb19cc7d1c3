"""Outputs written whole or not at all: a kill or a crash leaves the old file or the new one, never half.

Every command writes its outputs through here. The data goes to a hidden temporary name in the
same folder (``.NAME.partial.EXT``: the same file system, and the extension that writers such as
matplotlib, NumPy and Pillow go by), is flushed to disk, and is then renamed over the target with
``os.replace``, which POSIX makes atomic. Writers that need a path of their own (``torch.save``,
``savefig``, a folder of files) get one from :func:`atomic_path`.

Folders: a folder cannot be renamed over one that holds files, so replacing one takes two renames,
the old one aside (``.NAME.old``) and the new one in. A kill between them leaves both whole under
names :func:`recover` knows; it finishes the swap, and :func:`atomic_path` calls it first, as
should whoever reads such a folder.

A write that fails (no such folder, no permission, disk full) raises :class:`UserError` naming
the file, and leaves the old one in place. :func:`read_json` is the reading side of the JSON files.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from pathlib import Path
from typing import Any, Iterator

from watchdemo.core.errors import UserError, one_line


def read_json(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON object in ``path`` (every JSON file watchdemo writes holds one).

    Raises:
        UserError: the file is missing, unreadable, garbled or cut short, or not a JSON object.
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:  # ValueError: bad JSON, or bytes that are not text
        raise UserError(f"cannot read {path}: {one_line(error)}") from None
    if not isinstance(data, dict):
        raise UserError(f"cannot read {path}: it holds a JSON {type(data).__name__}, not an object")
    return data


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Replace ``path`` with ``data``, atomically."""
    with atomic_path(path) as partial:
        partial.write_bytes(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Replace ``path`` with ``text`` (UTF-8), atomically."""
    atomic_write_bytes(path, text.encode())


def atomic_write_json(path: str | os.PathLike, data: Any, indent: int | None = 2) -> None:
    """Replace ``path`` with ``data`` as JSON (and a final newline), atomically."""
    atomic_write_text(path, json.dumps(data, indent=indent) + "\n")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer to make a file or a folder at; when the block
    ends without an exception, what was made there replaces ``path``.

    Raises:
        UserError: the block or the replacement raised ``OSError`` (nothing at ``path`` changed).
    """
    path = Path(path)
    partial = _partial(path)
    try:
        recover(path)
        _remove(partial)
        yield partial
        if partial.is_file():
            _sync(partial)
        _put(partial, path)
    except OSError as error:
        raise UserError(f"cannot write {path}: {error.strerror or error}") from None
    finally:
        _remove(partial)


def recover(path: str | os.PathLike) -> None:
    """Finish a folder replacement that a kill interrupted (see the module docstring); else nothing."""
    path = Path(path)
    old = _old(path)
    if not old.exists():
        return
    if not path.exists():
        partial = _partial(path)
        os.replace(partial if partial.exists() else old, path)  # the new folder was whole before the old moved aside
    _remove(old)


def _partial(path: Path) -> Path:
    return path.with_name(f".{path.stem}.partial{path.suffix}")


def _old(path: Path) -> Path:
    return path.with_name(f".{path.name}.old")


def _sync(path: Path) -> None:
    """Push a file's data to the disk, so that the rename never lands before its contents."""
    handle = os.open(path, os.O_RDONLY)
    try:
        os.fsync(handle)
    finally:
        os.close(handle)


def _put(partial: Path, path: Path) -> None:
    if partial.is_dir() and path.is_dir():
        old = _old(path)
        os.replace(path, old)
        os.replace(partial, path)
        _remove(old)
    else:
        os.replace(partial, path)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
