"""Writing output files whole or not at all."""

from __future__ import annotations

import contextlib
import glob
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "current_umask", "leftovers", "put_back", "swap_in", "write_text"]


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path`` to write; it becomes ``path`` when the block ends.

    On success the file gets the permissions ``open()`` would have given it (0666 less
    the umask; ``mkstemp`` makes 0600) and replaces ``path`` in one step, so a reader sees
    the old file or the new one. On any error it is removed and ``path`` is untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` whole or not at all."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8", newline="")
    return Path(path)


def current_umask() -> int:
    """The process's umask (read without changing it for longer than the call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def swap_in(stage: Path, path: Path) -> None:
    """Move the complete folder ``stage`` to ``path``; a folder already there goes last.

    The earlier folder is first renamed aside (``.NAME.old-*`` beside it, which the next
    writer puts back if a killed one leaves it), so ``path`` never holds half of either.
    """
    if not path.exists():
        os.rename(stage, path)
        return
    old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.old-"))
    os.rmdir(old)
    os.rename(path, old)
    try:
        os.rename(stage, path)
    except BaseException:
        os.rename(old, path)
        raise
    if old.is_symlink():  # a path that linked to the earlier folder: drop the link only
        old.unlink()
    else:
        shutil.rmtree(old, ignore_errors=True)


def leftovers(path: Path, kind: str) -> list[Path]:
    """The ``.NAME.KIND-*`` folders beside ``path`` (``staging``, ``old``), oldest first."""
    return sorted(path.parent.glob(f".{glob.escape(path.name)}.{kind}-*"))


def put_back(path: Path) -> list[Path]:
    """Put back the folder a killed :func:`swap_in` had moved aside (the newest), if
    ``path`` is missing; return the others still aside."""
    olds = leftovers(path, "old")
    if olds and not path.exists():
        os.rename(olds.pop(), path)
    return olds
