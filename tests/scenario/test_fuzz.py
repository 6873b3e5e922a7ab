"""Fuzz suite: hostile scenarios are refused with one line naming a key, or accepted.

Property-based (hypothesis, derandomized): mutations of the seed scenario's keys (wrong
types, NaN/inf, extremes, huge counts, deleted and unknown keys, semantic nonsense) and
hostile text (deep nesting, long dotted headers, huge files, many peaks, a 1000-vehicle
formation), each through ``gpmform scenario check`` in-process. A larger run:
``PYTHONPATH=src python tests/scenario/run_fuzz.py --cases 3000``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

sys.path.insert(0, str(Path(__file__).parent))

from hostile import CASES, Case, hostile_texts, problems, run_check  # noqa: E402


def _settings(n: int) -> settings:
    return settings(
        max_examples=n,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )


def _run(case: Case, directory: Path) -> list[str]:
    f = directory / "case.toml"
    f.write_text(case.text, encoding="utf-8", errors="surrogateescape")
    outcome = run_check(f)
    return problems(outcome, case, max_seconds=10.0)


@pytest.fixture(scope="module")
def case_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@_settings(480)
@given(case=CASES)
def test_hostile_scenarios_are_refused_in_one_line_or_accepted(case, case_dir):
    assert _run(case, case_dir) == [], case.keys


@_settings(60)  # the text attacks are a finite set: hypothesis runs each of its 36 once
@given(case=hostile_texts())
def test_hostile_text_is_refused_in_one_line(case, case_dir):
    assert _run(case, case_dir) == [], case.keys
