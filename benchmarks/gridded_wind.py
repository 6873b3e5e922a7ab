"""The seed with a gridded wind field equal to its own steady wind, against the seed.

    python benchmarks/gridded_wind.py [--scenario seed|seed-world] [--out DIR]

The seed's steady component (3.3 m/s toward 45 degrees, weight 0.3) is written as a
uniform NetCDF field on an x/y/height grid over the mission's area (``wind.field``, the
same weight; gust, ramp and random as they are), and both scenarios are planned in one
process, the plain one first. The field is the same wind, so the optimum is the same
(J to 1e-6); the difference is the cost of evaluating the field's B-spline at every
vehicle (the followers then meet the field at their own positions, not the leader's wind).
Prints one Markdown table: status, J, iterations, solve and build seconds, and the field
plan's solve over the plain one's.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def write_field(path: Path, speed: float, azimuth_deg: float) -> Path:
    """A uniform field of ``speed`` toward ``azimuth_deg`` (from +x, counter-clockwise)."""
    import xarray as xr

    x = np.linspace(-200.0, 1400.0, 17)
    y = np.linspace(-200.0, 1400.0, 17)
    h = np.array([0.0, 5.0, 10.0, 20.0])
    az = np.radians(azimuth_deg)
    shape = (h.size, y.size, x.size)
    dims = ("height", "y", "x")
    ds = xr.Dataset(
        {
            "u": (dims, np.full(shape, speed * np.cos(az)), {"units": "m s-1"}),
            "v": (dims, np.full(shape, speed * np.sin(az)), {"units": "m s-1"}),
        },
        coords={"x": x, "y": y, "height": ("height", h, {"units": "m"})},
    )
    ds.to_netcdf(path)
    return path


def main(argv: list[str] | None = None) -> int:
    import gpmform
    from gpmform.scenario import scenario_from_dict
    from gpmform.scenario.schema import seed_toml_text

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", choices=("seed", "seed-world"), default="seed")
    ap.add_argument("--out", help="folder for the field file (default: a temporary one)")
    args = ap.parse_args(argv)
    folder = Path(args.out or tempfile.mkdtemp(prefix="gpmform-field-"))
    folder.mkdir(parents=True, exist_ok=True)
    d = tomllib.loads(seed_toml_text(args.scenario))
    steady = d["wind"]["steady"]
    write_field(folder / "steady.nc", steady["speed_mps"], steady["azimuth_deg"])
    field = {**d, "wind": {k: v for k, v in d["wind"].items() if k != "steady"}}
    field["wind"]["field"] = "steady.nc"
    field["wind"]["weights"] = {
        ("field" if k == "steady" else k): w for k, w in d["wind"]["weights"].items()
    }
    print(
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f} at the start; scenario {args.scenario}\n"
    )
    print("| wind | status | J | iterations | solve s | build s | solve / plain |")
    print("|---|---|---|---|---|---|---|")
    first = None
    for label, scn in (
        ("analytic steady", scenario_from_dict(d)),
        ("gridded field (NetCDF)", scenario_from_dict(field, folder)),
    ):
        t0 = time.perf_counter()
        p = gpmform.plan(scn)
        s = p.summary
        first = first or s["solve_time_s"]
        print(
            f"| {label} | {s['status']} | {s['objective']:.4f} | {s['iterations']} | "
            f"{s['solve_time_s']:.2f} | {s['build_time_s']:.2f} | "
            f"{s['solve_time_s'] / first:.2f} |",
            flush=True,
        )
        print(f"<!-- plan() {time.perf_counter() - t0:.1f} s -->")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
