"""Every code block of README.md and docs/*.md works.

- ```python blocks run, in order, one namespace per file, in a scratch folder where
  ``tests/`` points at the repository's (so ``tests/data/tiny.toml`` resolves). A block
  right after a ``<!-- no-test ... -->`` comment is skipped (only for what truly cannot run
  in CI, e.g. the full seed plan).
- ```bash blocks parse (``bash -n``), and every ``gpmform ...`` command in them names real
  sub-commands and options: ``gpmform SUB... --help`` exits 0 and lists each ``--option``.
- ```toml blocks parse, and those of docs/scenario.md are valid scenarios.
- docs/scenario.md names every key of every scenario section.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_FENCE = re.compile(r"(<!--\s*no-test[^>]*-->\s*\n)?```(\w+)\n(.*?)```", re.DOTALL)


def _blocks(path: Path, lang: str) -> list[tuple[int, str, bool]]:
    """(line, code, skipped) of every ```lang block."""
    text = path.read_text(encoding="utf-8")
    out = []
    for m in _FENCE.finditer(text):
        if m.group(2) == lang:
            line = text.count("\n", 0, m.start(2)) + 1
            out.append((line, m.group(3), m.group(1) is not None))
    return out


def _ids(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


@pytest.mark.parametrize("doc", [p for p in DOCS if _blocks(p, "python")], ids=_ids)
def test_python_blocks_run(doc, tmp_path, monkeypatch):
    (tmp_path / "tests").symlink_to(ROOT / "tests")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__doc_example__"}
    ran = 0
    for line, code, skipped in _blocks(doc, "python"):
        if skipped:
            continue
        try:
            exec(compile(code, f"{doc.name}:{line}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"{doc.name} line {line}: the example fails: {exc!r}") from exc
        ran += 1
    assert ran, f"{doc.name}: every python block is marked no-test"


_SUBCOMMANDS = {
    "plan",
    "report",
    "animate",
    "scenario",
    "show",
    "check",
    "simulate",
    "sweep",
    "export",
}


def _gpmform_commands(code: str) -> list[list[str]]:
    cmds = []
    for raw in code.replace("\\\n", " ").splitlines():
        for part in re.split(r"&&|\|\||;|\|", raw.split(" #")[0]):
            words = shlex.split(part.strip(), comments=True) if part.strip() else []
            words = [w for w in words if not w.startswith(">")]
            if words and Path(words[0]).name == "gpmform":
                cmds.append(words[1:])
    return cmds


@pytest.mark.parametrize("doc", [p for p in DOCS if _blocks(p, "bash")], ids=_ids)
def test_bash_blocks_parse_and_name_real_commands(doc):
    for line, code, _ in _blocks(doc, "bash"):
        r = subprocess.run(["bash", "-n"], input=code, capture_output=True, text=True)
        assert r.returncode == 0, f"{doc.name} line {line}: bash cannot parse: {r.stderr}"
        for args in _gpmform_commands(code):
            sub = []
            for w in args:
                if w in _SUBCOMMANDS:
                    sub.append(w)
                elif not w.startswith("-"):
                    break
            r = subprocess.run(
                [sys.executable, "-m", "gpmform.cli", *sub, "--help"],
                capture_output=True,
                text=True,
                env={**os.environ, "COLUMNS": "200"},
            )
            where = f"{doc.name} line {line}: gpmform {' '.join(args)}"
            assert r.returncode == 0, f"{where}: --help fails: {r.stderr}"
            for opt in (w.split("=")[0] for w in args if w.startswith("--")):
                assert opt in r.stdout, f"{where}: no option {opt} in `gpmform {' '.join(sub)}`"


@pytest.mark.parametrize("doc", [p for p in DOCS if _blocks(p, "toml")], ids=_ids)
def test_toml_blocks_parse(doc):
    from gpmform.scenario import scenario_from_dict

    for line, code, _ in _blocks(doc, "toml"):
        if doc.name == "model.md":  # a commented schema excerpt there
            continue
        data = tomllib.loads(code)
        if doc.name == "scenario.md":  # files named as the built-in scenarios name theirs
            scenario_from_dict(data, ROOT / "src" / "gpmform" / "scenario")  # raises if wrong
        assert data, f"{doc.name} line {line}: empty TOML block"


def test_scenario_doc_names_every_key():
    from gpmform.scenario import Formation, Limits, Mission, SolverSettings, Verification
    from gpmform.vehicle import VehicleParams
    from gpmform.world.terrain import BaseTerrain, Peak

    text = (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8")
    missing = []
    for cls in (Mission, Formation, Limits, SolverSettings, Verification, VehicleParams,
                BaseTerrain, Peak):  # fmt: skip
        for f in dataclasses.fields(cls):
            if f.init and f"`{f.name}`" not in text and f.name not in "abcdefg":
                missing.append(f"{cls.__name__}.{f.name}")
    assert not missing, f"docs/scenario.md does not document: {', '.join(missing)}"


def test_seed_scenario_keys_are_documented():
    from gpmform.scenario import seed_toml_text

    text = (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8")
    seed = tomllib.loads(seed_toml_text())
    missing = []
    for section, table in seed.items():
        keys = table.keys() if isinstance(table, dict) else [section]
        for k in keys:
            if f"`{k}`" not in text:
                missing.append(f"{section}.{k}")
    assert not missing, f"docs/scenario.md does not document: {', '.join(missing)}"


def test_scenario_doc_names_every_wind_key():
    from gpmform.wind import LogProfile, LogWind, PowerProfile, ShearWind
    from gpmform.wind.gridded import FIELD_KEYS

    text = (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8")
    names = [
        f"{cls.__name__}.{f.name}"
        for cls in (ShearWind, LogWind, LogProfile, PowerProfile)
        for f in dataclasses.fields(cls)
        if f.init and f.name != "ground" and f"`{f.name}`" not in text
    ]
    names += [f"wind.field.{k}" for k in FIELD_KEYS if f"`{k}`" not in text]
    names += [k for k in ("profile", "apply_to", "law") if f"`{k}" not in text]
    assert not names, f"docs/scenario.md does not document: {', '.join(names)}"
