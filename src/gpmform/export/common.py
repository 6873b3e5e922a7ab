"""What every exporter shares: its result record, its error and output paths."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gpmform._files import current_umask, put_back, swap_in

__all__ = [
    "ExportError",
    "ExportResult",
    "check_finite",
    "check_folder_out",
    "needs",
    "staged_folder",
]


class ExportError(ValueError):
    """An export that cannot be made; the message names the option or package and the fix."""


@dataclass
class ExportResult:
    """What an export wrote and what a reader should know about it.

    Attributes
    ----------
    format : str
    files : list of Path
    notes : list of str
        Frame, reference and what the format loses.
    metrics : dict
        Format-specific numbers (e.g. the fit's maximum position deviation per vehicle).
    """

    format: str
    files: list[Path]
    notes: list[str] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)


def needs(module: str, extra: str, what: str):
    """Import ``module`` or raise an :class:`ExportError` naming the extra to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ExportError(
            f"{what} needs the {module.split('.')[0]!r} package; install it with "
            f"pip install 'gpmform[{extra}]'"
        ) from None


def check_folder_out(path: Path, marker: str | tuple[str, ...]) -> Path:
    """``path`` if it may take a folder export: absent, or a folder that holds nothing or
    only an earlier export (entries matching ``marker``, a pattern or a tuple of them);
    anything else is refused."""
    markers = (marker,) if isinstance(marker, str) else tuple(marker)
    path = Path(path)
    put_back(path)  # an earlier export a killed writer had moved aside
    if path.exists() and not path.is_dir():
        raise ExportError(f"--out {str(path)!r} exists and is not a folder; choose another")
    if path.is_dir():
        others = [p for p in path.iterdir() if not any(p.match(m) for m in markers)]
        if others:
            raise ExportError(
                f"--out {str(path)!r} holds other files than an earlier export "
                f"({others[0].name}); choose an empty or new folder"
            )
    return path


@contextlib.contextmanager
def staged_folder(path: Path, *, create: bool = True) -> Iterator[Path]:
    """A folder beside ``path`` to write the export into; it replaces ``path`` when the
    block ends.

    An export replaces the earlier one whole or not at all: on any error the staged folder
    is removed and ``path`` is left as it was. With ``create=False`` the staged path, named
    like ``path``, does not exist yet (for writers that make their folder themselves).
    """
    path = Path(path)
    put_back(path)  # an earlier export a killed writer had moved aside
    stage = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.staging-"))
    try:
        os.chmod(stage, 0o777 & ~current_umask())  # mkdtemp makes 0700
        target = stage if create else stage / path.name
        yield target
        swap_in(target, path)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def check_finite(plan, what: str, *arrays: np.ndarray) -> None:
    """Refuse to write an export whose numbers are not all finite (a damaged plan)."""
    if all(np.all(np.isfinite(a)) for a in arrays):
        return
    where = Path(plan.path) / "plan.npz" if getattr(plan, "path", None) else "the plan"
    raise ExportError(
        f"{where}: the {what} to export are not finite; re-run `gpmform plan` and export again"
    )
