"""A handful of the corpus's random valid missions planned as a user would (the CLI, one
process each): every one must verify and pass the independent CSV check. The full corpus
(200 missions) is ``benchmarks/corpus.py``; these cases span both frames, reconfiguration,
the SQP and a free flight time (corpus seed 1)."""

from __future__ import annotations

import importlib.util
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: (index, what it covers) in corpus seed 1
CASES = {
    141: "world frame",
    104: "world frame, free flight time",
    69: "heading frame, diamond",
    125: "heading frame, SQP",
    31: "heading frame, reconfiguring",
}


def _runner():
    spec = importlib.util.spec_from_file_location("corpus_bench", ROOT / "benchmarks" / "corpus.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    run = _runner().run_case
    out = tmp_path_factory.mktemp("corpus")
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = pool.map(lambda i: run(1, i, out, 300.0), CASES)
        return {r["index"]: r for r in done}


@pytest.mark.parametrize("index", list(CASES))
def test_the_mission_verifies_and_its_csv_passes_the_independent_check(rows, index):
    r = rows[index]
    assert r["outcome"] == "verified", f"{CASES[index]}: {r['outcome']}: {r.get('message')}"
    assert r["csv_check"] == "passed", f"{CASES[index]}: {r['csv_check']}"
