"""The type check: mypy over ``src/gpmform`` with the ``[tool.mypy]`` table of pyproject.toml
(strict for ``gpmform.ocp``), run as a test so that CI's one command (``.ci/run``) runs it.

mypy keeps its incremental cache in ``.mypy_cache`` at the repository root: a clean clone
checks everything once (17 s on 2 cores), later runs only what changed.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import tomli_w

ROOT = Path(__file__).parents[1]


def _mypy(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(cwd / "pyproject.toml"), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_mypy_passes_over_the_package():
    proc = _mypy(ROOT)
    assert proc.returncode == 0, f"mypy found type errors:\n{proc.stdout}{proc.stderr}"


def test_the_engine_alone_is_checked_strictly(tmp_path):
    """The same untyped function fails in ``gpmform.ocp`` and passes elsewhere: the strict
    flags reach the engine and only it (a ``strict = true`` in an override would reach
    every module)."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    table = config["tool"]["mypy"]
    (tmp_path / "pyproject.toml").write_text(
        tomli_w.dumps({"tool": {"mypy": {**table, "files": ["gpmform"]}}}), encoding="utf-8"
    )
    untyped = "def twice(x):\n    return 2 * x\n"
    (tmp_path / "gpmform" / "ocp").mkdir(parents=True)
    (tmp_path / "gpmform" / "__init__.py").write_text(untyped, encoding="utf-8")
    (tmp_path / "gpmform" / "ocp" / "__init__.py").write_text(untyped, encoding="utf-8")
    proc = _mypy(tmp_path, "--cache-dir", str(tmp_path / "cache"))
    found = [line for line in proc.stdout.splitlines() if "[no-untyped-def]" in line]
    assert len(found) == 1 and found[0].startswith(str(Path("gpmform/ocp/__init__.py"))), (
        proc.stdout + proc.stderr
    )
