"""A plan folder whose files parse but whose contents are damaged is refused with one
PlanFolderError naming the file, never a crash in a reader further on."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gpmform.planfolder import Plan, PlanFolderError, read_plan
from gpmform.scenario import load_scenario

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _hover_plan() -> Plan:
    """A hand-made plan (no solve): the tiny formation hovering at 5 m for 4 s."""
    scn = load_scenario(TINY)
    t = np.linspace(0.0, 4.0, 41)
    states = np.zeros((3, t.size, 12))
    states[:, :, 2] = 5.0
    p = Plan.from_trajectory(scn, t, states, np.full((3, t.size, 4), 0.1))
    p.summary.update(status="unverified", objective=1.0, solver="ipopt")
    return p


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("damaged") / "plan"
    _hover_plan().write(out)
    assert read_plan(out).t.size == 41  # the undamaged folder reads
    return out


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


def _summary(change):
    def apply(d: Path) -> None:
        s = json.loads((d / "summary.json").read_text())
        change(s)
        (d / "summary.json").write_text(json.dumps(s))

    return apply


def _npz(change):
    def apply(d: Path) -> None:
        with np.load(d / "plan.npz") as z:
            data = {k: z[k] for k in z.files}
        change(data)
        np.savez(d / "plan.npz", **data)

    return apply


def _cut_time(n: int):
    def change(z):
        for k in ("t", "states", "controls", "rotor_speeds", "formation_error"):
            z[k] = z[k][..., :n] if k == "t" else z[k][:, :n]

    return change


DAMAGE = {
    "verification a string": (_summary(lambda s: s.update(verification="x")), "summary.json"),
    "checks a string": (
        _summary(lambda s: s.update(verification={"checks": "abc"})),
        "verification checks are damaged",
    ),
    "check without value": (
        _summary(lambda s: s.update(verification={"checks": [{"name": "a"}]})),
        "verification checks are damaged",
    ),
    "check value a word": (
        _summary(
            lambda s: s.update(
                verification={
                    "checks": [{"name": "a", "value": "x", "limit": 1, "sense": "<=", "unit": "m"}]
                }
            )
        ),
        "verification checks are damaged",
    ),
    "energy a string": (_summary(lambda s: s.update(energy="x")), "'energy' is a str"),
    "nested too deeply": (
        lambda d: (d / "summary.json").write_text("[" * 100000 + "]" * 100000),
        "nested too deeply",
    ),
    "states a scalar": (_npz(lambda z: z.update(states=np.array(1.0))), "wrong shape"),
    "states strings": (
        _npz(lambda z: z.update(states=z["states"].astype(str))),
        "not real numbers",
    ),
    "states complex": (
        _npz(lambda z: z.update(states=z["states"].astype(complex))),
        "not real numbers",
    ),
    "states NaN": (
        _npz(lambda z: z.update(states=np.full_like(z["states"], np.nan))),
        "not finite",
    ),
    "controls inf": (
        _npz(lambda z: z.update(controls=np.full_like(z["controls"], np.inf))),
        "not finite",
    ),
    "no vehicles": (
        _npz(lambda z: z.update(states=z["states"][:0], controls=z["controls"][:0])),
        "wrong shape",
    ),
    "one sample": (_npz(_cut_time(1)), "strictly increasing grid"),
    "time reversed": (_npz(lambda z: z.update(t=z["t"][::-1].copy())), "strictly increasing"),
    "time NaN": (_npz(lambda z: z.update(t=np.full_like(z["t"], np.nan))), "finite times"),
    "time 2-D": (_npz(lambda z: z.update(t=z["t"][:, None])), "strictly increasing"),
    "formation error shape": (
        _npz(lambda z: z.update(formation_error=np.zeros((2, 2)))),
        "formation_error of shape",
    ),
    "rotor speeds shape": (
        _npz(lambda z: z.update(rotor_speeds=np.zeros((2, 2)))),
        "rotor_speeds of shape",
    ),
    "formation error strings": (
        _npz(lambda z: z.update(formation_error=z["formation_error"].astype(str))),
        "formation_error holds",
    ),
    "collocation mesh": (
        _npz(lambda z: z.update(mesh_fractions=np.array([0.5, 0.2]), mesh_orders=np.array([0]))),
        "collocation solution is damaged",
    ),
    "collocation arrays missing": (
        _npz(lambda z: z.update(mesh_fractions=np.array([0.0, 1.0]), mesh_orders=np.array([4]))),
        "collocation solution is damaged",
    ),
}


@pytest.mark.parametrize("name", list(DAMAGE))
def test_damaged_contents_are_refused_with_one_error(folder, tmp_path, name):
    damage, message = DAMAGE[name]
    d = _copy(folder, tmp_path / "copy")
    damage(d)
    with pytest.raises(PlanFolderError, match=message):
        read_plan(d)


def test_a_failed_plan_with_nan_states_still_reads(folder, tmp_path):
    """A failed solve's folder keeps what it has (NaN where the iterate had none): it is
    readable, for its report, and only a solved plan's arrays must be finite."""
    d = _copy(folder, tmp_path / "failed")
    _summary(lambda s: s.update(status="failed"))(d)
    _npz(lambda z: z.update(states=np.full_like(z["states"], np.nan)))(d)
    assert read_plan(d).status == "failed"


def test_a_one_vehicle_plan_reads(folder, tmp_path):
    d = _copy(folder, tmp_path / "one")

    def one(z):
        for k in (
            "states",
            "controls",
            "offsets",
            "vehicle_names",
            "rotor_speeds",
            "formation_error",
        ):
            z[k] = z[k][:1]

    _npz(one)(d)
    assert read_plan(d).states.shape[0] == 1
