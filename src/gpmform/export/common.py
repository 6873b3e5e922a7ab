"""What every exporter shares: its result record, its error and output paths."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ExportError", "ExportResult", "fresh_folder", "needs"]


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


def fresh_folder(path: Path, marker: str) -> Path:
    """``path`` as an empty folder: created, or emptied if it holds only an earlier export
    (recognised by the file pattern ``marker``); any other content is refused."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ExportError(f"--out {str(path)!r} exists and is not a folder; choose another")
    if path.is_dir() and any(path.iterdir()):
        others = [p for p in path.iterdir() if not p.match(marker)]
        if others:
            raise ExportError(
                f"--out {str(path)!r} holds other files than an earlier export "
                f"({others[0].name}); choose an empty or new folder"
            )
        shutil.rmtree(path)
    path.mkdir(parents=True, exist_ok=True)
    return path
