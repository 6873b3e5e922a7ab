"""report.html and the animation, from the session's tiny plan (tests/conftest.py).

The plan folder is written as ``gpmform plan tests/data/tiny.toml --out DIR --no-figures``
writes it (the plan's files, then report.html; tests/cli/test_cli.py checks that the command
does so by default). A headless Chromium opens the report (skipped, with the reason, where
Chromium is not installed).
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from gpmform.cli import main

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


@pytest.fixture(scope="session")
def plan_dir(tmp_path_factory, tiny_plan) -> Path:
    from gpmform.report import plan_outputs

    out = tmp_path_factory.mktemp("tiny_plan") / "plan"
    tiny_plan.write(out, outputs=plan_outputs(figures=False))
    return out


def _copy(plan_dir: Path, tmp_path: Path, *names: str) -> Path:
    d = tmp_path / "plan"
    d.mkdir(parents=True)
    for n in names:
        shutil.copy(plan_dir / n, d / n)
    return d


def test_plan_writes_scenario_and_report(plan_dir):
    for name in ("summary.json", "trajectory.csv", "scenario.toml", "report.html"):
        assert (plan_dir / name).is_file(), name
    assert (plan_dir / "scenario.toml").read_text() == TINY.read_text()


_PACKED = re.compile(r'(<script type="text/plain" id="gpmform-plotlyjs"[^>]*>)([^<]*)(</script>)')
_FIGURES = re.compile(r'<script type="application/json" id="gpmform-figures">(.*?)</script>', re.S)


def _unpacked_plotlyjs(text: str) -> str:
    (m,) = _PACKED.finditer(text)  # embedded exactly once
    return zlib.decompress(base64.b64decode(m.group(2))).decode("utf-8")


def _figures(text: str) -> dict[str, dict]:
    (m,) = _FIGURES.finditer(text)
    return {f["id"]: f for f in json.loads(m.group(1))["figures"]}


def _typed(spec) -> np.ndarray:
    """A Plotly typed array (as report.html writes them) or a list, as float64."""
    if isinstance(spec, dict):
        assert spec["dtype"] == "f4"
        return np.frombuffer(base64.b64decode(spec["bdata"]), "<f4").astype(float)
    return np.asarray(spec, float)


def test_report_is_self_contained_with_3d_slider_and_checks(plan_dir):
    from plotly.offline import get_plotlyjs

    text = (plan_dir / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=", text), "no external scripts: it must open offline"
    assert _unpacked_plotlyjs(text) == get_plotlyjs(), "plotly.js must be embedded"
    # plotly.js itself names a CDN for geo maps (unused); nothing else may reach out
    assert "http" not in _PACKED.sub("", text)
    assert '"type":"scatter3d"' in text and '"type":"surface"' in text
    assert '"sliders"' in text and '"method":"animate"' in text
    assert 'id="view3d"' in text
    for div in ("ts-wind", "ts-controls", "ts-attitude", "ts-formation", "ts-positions", "ts-hag"):
        assert f'id="{div}"' in text, div
    summary = json.loads((plan_dir / "summary.json").read_text())
    n_checks = len(summary["verification"]["checks"])
    assert text.count("✔ pass") == n_checks
    assert "Monte Carlo" not in text  # no montecarlo.json yet


def test_report_is_small_same_bytes_and_decimated(plan_dir, tmp_path):
    """The page is plotly.js (packed, 2 MB) plus at most 500 kB; writing it again gives the
    same bytes; every time series keeps its plan's first, last, smallest and largest sample."""
    from gpmform import read_plan as load_plan_dir
    from gpmform.report.html import write_report
    from gpmform.report.prep import MAX_POINTS

    report = plan_dir / "report.html"
    text = report.read_text(encoding="utf-8")
    assert report.stat().st_size < 3_000_000
    assert len(_PACKED.sub("", text).encode()) < 500_000, "the plan's data takes too much"
    again = write_report(plan_dir, tmp_path / "again.html")
    assert again.read_bytes() == report.read_bytes()

    pd = load_plan_dir(plan_dir)
    figs = _figures(text)
    lead = pd.vehicle_names.index("leader")
    series = [(tr, pd.states[i, :, j]) for j in range(3) for i in range(len(pd.vehicle_names))
              for tr in [figs["ts-positions"]["data"][j * len(pd.vehicle_names) + i]]]  # fmt: skip
    controls = [tr for tr in figs["ts-controls"]["data"] if tr.get("name") != "bound"]
    series += [(tr, pd.controls[lead, :, j]) for j, tr in enumerate(controls)]
    assert len(series) == 3 * len(pd.vehicle_names) + 4
    for tr, y in series:
        x_drawn, y_drawn = _typed(tr["x"]), _typed(tr["y"])
        assert x_drawn.size == y_drawn.size <= MAX_POINTS
        f32 = y.astype(np.float32).astype(float)
        assert y_drawn.min() == f32.min() and y_drawn.max() == f32.max(), tr["name"]
        assert y_drawn[0] == f32[0] and y_drawn[-1] == f32[-1]
        assert x_drawn[0] == np.float32(pd.t[0]) and x_drawn[-1] == np.float32(pd.t[-1])


def test_failed_check_is_marked(plan_dir, tmp_path):
    from gpmform.report.html import write_report

    d = _copy(plan_dir, tmp_path, "summary.json", "plan.npz", "scenario.toml")
    s = json.loads((d / "summary.json").read_text())
    s["status"] = "unverified"
    s["verification"]["checks"][0]["passed"] = False
    (d / "summary.json").write_text(json.dumps(s))
    text = write_report(d).read_text(encoding="utf-8")
    assert text.count("✘ FAIL") == 1
    assert 'class="badge warn">unverified' in text


def test_montecarlo_envelopes_and_tolerant_reader(plan_dir, tmp_path):
    from gpmform.report.html import read_montecarlo, write_report

    d = _copy(plan_dir, tmp_path, "summary.json", "plan.npz", "scenario.toml")
    t = [0.0, 20.0, 40.0, 60.0]
    mc = {
        "t": t,
        "runs": 8,
        "share_within_tolerance": 0.75,
        "formation_error_envelope": {"mean": [0, 0.02, 0.03, 0.01], "p95": [0, 0.05, 0.08, 0.02],
                                     "max": [[0, 0.1, 0.1, 0.03], [0, 0.2, 0.1, 0.01]]},
        "tracking_error_envelope": {"mean": "not a list"},
        "share_keeping": {"ceiling": 1.0},
        "distribution": {"max_formation_error_m": {"mean": 0.05, "p95": 0.2}},
        "per_run": [{"run": 0}],
    }  # fmt: skip
    (d / "montecarlo.json").write_text(json.dumps(mc))
    got, notes = read_montecarlo(d / "montecarlo.json")
    assert got is not None
    assert got["envelopes"]["formation_error"]["max"].tolist() == [0, 0.2, 0.1, 0.03]
    assert "tracking_error" not in got["envelopes"]
    assert got["scalars"] == {
        "runs": 8.0,
        "share_within_tolerance": 0.75,
        "share_keeping.ceiling": 1.0,
    }
    assert got["distribution"] == {"max_formation_error_m": {"mean": 0.05, "p95": 0.2}}
    assert any("tracking_error_envelope.mean" in n for n in notes)
    text = write_report(d).read_text(encoding="utf-8")
    assert 'id="ts-mc"' in text and "Monte Carlo envelopes" in text
    assert "share_within_tolerance" in text and "over 8 runs" in text

    (d / "montecarlo.json").write_text("{not json")
    got, notes = read_montecarlo(d / "montecarlo.json")
    assert got is None and "could not be read" in notes[0]
    text = write_report(d).read_text(encoding="utf-8")
    assert "montecarlo.json could not be read" in text and 'id="ts-mc"' not in text


def test_an_incomplete_folder_is_refused_naming_the_file(plan_dir, tmp_path, capsys):
    d = _copy(plan_dir, tmp_path, "summary.json", "plan.npz")  # no scenario.toml
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scenario.toml not found" in err
    d2 = _copy(plan_dir, tmp_path / "b", "summary.json", "scenario.toml")  # no plan.npz
    assert main(["report", str(d2)]) == 2
    assert "plan.npz not found" in capsys.readouterr().err


def test_cli_report_errors_are_one_line_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gpmform: error: ") and err.count("\n") == 1
    assert "is not a folder" in err
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "summary.json not found" in err and "gpmform plan" in err


def test_animate_gif_and_clear_errors(plan_dir, tmp_path, capsys, monkeypatch):
    from PIL import Image

    gif = tmp_path / "flight.gif"
    code = main(["animate", str(plan_dir), "--out", str(gif), "--fps", "5", "--duration", "2",
                 "--quiet"])  # fmt: skip
    assert code == 0
    with Image.open(gif) as im:
        assert im.n_frames == 10
    assert main(["animate", str(plan_dir), "--out", str(tmp_path / "f.avi")]) == 2
    assert "must end in .gif or .mp4" in capsys.readouterr().err
    assert main(["animate", str(plan_dir), "--out", str(gif), "--fps", "0"]) == 2
    assert "--fps must be > 0" in capsys.readouterr().err
    monkeypatch.setattr("shutil.which", lambda name: None)
    assert main(["animate", str(plan_dir), "--out", str(tmp_path / "f.mp4")]) == 2
    err = capsys.readouterr().err
    assert "needs the ffmpeg program" in err and err.count("\n") == 1
    assert not (tmp_path / "f.mp4").exists()


# ---------------------------------------------------------------------- in a browser
def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # software WebGL for the 3D view
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1400,1000",
    "--virtual-time-budget=10000",
    "--enable-logging=stderr",
    "--v=0",
)


def _run_chromium(exe: str, tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    return subprocess.run(
        [exe, *_FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=180,
    )


def test_report_renders_in_headless_chromium(plan_dir, tmp_path):
    exe = _chromium()
    if exe is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium; .ci/run does)")
    url = (plan_dir / "report.html").resolve().as_uri()
    shot = tmp_path / "report.png"
    r = _run_chromium(exe, tmp_path, f"--screenshot={shot}", url)
    assert shot.is_file() and shot.stat().st_size > 20_000, r.stderr[-2000:]
    print(f"screenshot: {shot}")
    r = _run_chromium(exe, tmp_path, "--dump-dom", url)
    console = r.stderr
    errors = [ln for ln in console.splitlines() if "Uncaught" in ln or "TypeError" in ln]
    assert not errors, "JavaScript errors:\n" + "\n".join(errors)
    dom = re.sub(r"<script.*?</script>", "", r.stdout, flags=re.DOTALL)  # the page, not its JS
    assert 'data-gpmform-ready="7"' in dom, "the linking script did not finish"
    assert "gl-container" in dom, "the 3D scene was not rendered"
    assert "WebGL is not supported" not in dom
    assert "slider-container" in dom and "updatemenu-button" in dom, "no slider / play button"
    assert dom.count('class="main-svg"') >= 6


def test_report_of_a_plan_in_memory_decodes_to_the_prepared_data():
    """report_html takes a plan object too (no folder): the figures' arrays decode to what
    prep decimated, the 3D view has one frame per slider step, and no NaN reaches JSON."""
    from test_report_figures import NAMES, make_plan

    from gpmform.report.html import report_html
    from gpmform.report.prep import N_FRAMES, prepare

    plan = make_plan()
    text = report_html(plan)
    assert text == report_html(plan), "same plan, same page"
    figs = _figures(text)
    d = prepare(plan)
    view = figs["view3d"]
    steps = view["layout"]["sliders"][0]["steps"]
    assert len(view["frames"]) == len(steps) == N_FRAMES
    assert [f["name"] for f in view["frames"]] == [s["args"][0][0] for s in steps]
    paths = {tr["name"]: tr for tr in view["data"] if tr["name"] in NAMES}
    assert list(paths) == NAMES
    for i, name in enumerate(NAMES):
        np.testing.assert_allclose(_typed(paths[name]["x"]), d.paths[i].p[:, 0], rtol=1e-6)
    last = view["frames"][-1]["data"][0]  # the formation at the end of the flight
    np.testing.assert_allclose(last["x"], plan.states[:, -1, 0], atol=0.005)
    wind = [tr for tr in figs["ts-wind"]["data"] if tr["name"] == "|V_w|"]
    np.testing.assert_allclose(_typed(wind[0]["y"]), d.wind[3].y, rtol=1e-6)
    # bounds of ±inf are left out rather than written as non-JSON numbers
    (spec,) = _FIGURES.findall(text)
    spec = re.sub(r'"bdata":"[^"]*"', "", spec)  # base64 may spell "NaN" by chance
    assert "Infinity" not in spec and "NaN" not in spec


def test_the_report_has_the_energy_table_of_the_summary(plan_dir):
    s = json.loads((plan_dir / "summary.json").read_text())
    text = (plan_dir / "report.html").read_text(encoding="utf-8")
    assert "<h2>Energy</h2>" in text
    for name, v in s["energy"]["vehicles"].items():
        assert (
            f"<td>{name}</td><td>{v['shaft_Wh']:.2f}</td><td>{v['electrical_Wh']:.2f}</td>" in text
        )
    # one shaft energy (the power model's); k_d sum(w^3) only as the seed's labelled figure
    assert f"{s['energy']['shaft_Wh']:.4g} Wh" in text
    kd_wh = s["rotor_coefficient_energy_J"] / 3600.0
    kd_label = "rotor-coefficient figure k<sub>d</sub> &Sigma; &omega;&sup3; integrates to"
    assert f"{kd_label} {kd_wh:.2f} Wh" in text


def test_the_figures_output_draws_power_per_vehicle(tiny_plan, tmp_path):
    from PIL import Image

    from gpmform.report.energy import write_power_figure

    (path,) = write_power_figure(tiny_plan, tmp_path)
    with Image.open(path) as im:
        assert im.size[1] > im.size[0] / 2  # one panel per vehicle
        assert len(set(im.convert("RGB").getdata())) > 50  # drawn, not blank


def test_a_robust_plan_is_shown_beside_its_nominal_one(plan_dir, tmp_path):
    """summary.robust (gpmform.robust) gives a table: nominal and robust energy and J,
    the share kept in the first and the last round with their intervals, the back-offs."""
    from gpmform.report.html import write_report

    d = _copy(plan_dir, tmp_path, "summary.json", "plan.npz", "scenario.toml")
    s = json.loads((d / "summary.json").read_text())
    s["robust"] = {
        "status": "target reached", "iterations": 1, "target": 0.95, "runs": 100,
        "backoff": {"state.phi_dot": 0.0663}, "nominal_electrical_Wh": 69.094,
        "electrical_Wh": 69.099, "energy_cost_Wh": 0.0047, "nominal_objective": 51339.3,
        "rounds": [{"share_kept": 0.0, "share_interval_95": [0.0, 0.037]},
                   {"share_kept": 1.0, "share_interval_95": [0.963, 1.0]}],
    }  # fmt: skip
    (d / "summary.json").write_text(json.dumps(s))
    text = write_report(d).read_text(encoding="utf-8")
    sec = text[text.index("<h2>Robust plan</h2>") :]
    sec = sec[: sec.index("</section>")]
    for want in ("target reached", "state.phi_dot 0.0663", "69.09", "69.1", "0.963", "5.134e+04"):
        assert want in sec, want
    nominal = _copy(plan_dir, tmp_path / "n", "summary.json", "plan.npz", "scenario.toml")
    assert "Robust plan" not in write_report(nominal).read_text(encoding="utf-8")
