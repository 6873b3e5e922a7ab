"""A real site's costs, in one run: reading and fitting an elevation model, and the
built-in ``front-range`` plan against the seed's.

    python benchmarks/site.py [--size 1000] [--plans] [--json FILE]

1. **DEM load and surface fit.** Writes a GeoTIFF of ``--size`` x ``--size`` cells (10 m,
   UTM 13N, a smooth random surface with 300 m of relief; seeded) and times
   :func:`gpmform.world.dem.read_dem` over a box covering all of it: the read, the
   carrying into the local frame, the spline's fit and the measuring of its deviation.
   Prints the time, the spline's grid and the measured deviation.
2. **Plans** (``--plans``): ``gpmform.plan("seed")`` and ``gpmform.plan("front-range")`` in
   this process, one after the other, each once warmed (its compiled node functions
   cached); prints the IPOPT solve time of each, their ratio and the iterations.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def dem_case(size: int) -> dict:
    import rasterio
    from affine import Affine
    from pyproj import Transformer

    from gpmform.world.dem import read_dem
    from gpmform.world.site import Site

    site = Site(40.15, -105.45, 2400.0)
    e0, n0 = Transformer.from_crs("EPSG:4326", "EPSG:32613", always_xy=True).transform(
        site.lon_deg, site.lat_deg
    )
    cell = 10.0
    half = size * cell / 2
    rng = np.random.default_rng(1)
    k = rng.normal(size=(6, 4))
    cols, rows = np.meshgrid(np.arange(size), np.arange(size))
    e = (cols + 0.5) * cell - half
    n = half - (rows + 0.5) * cell
    z = 2400.0 + sum(
        50.0 * a * np.sin(e / (300.0 + 200 * i) + b) * np.cos(n / (400.0 + 150 * i) + c)
        for i, (a, b, c, _) in enumerate(k)
    )
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "big.tif"
        profile = {"driver": "GTiff", "width": size, "height": size, "count": 1,
                   "dtype": "float64", "crs": "EPSG:32613",
                   "transform": Affine(cell, 0, e0 - half, 0, -cell, n0 + half)}  # fmt: skip
        with rasterio.open(f, "w", **profile) as dst:
            dst.write(z, 1)
        r = 0.97 * half  # the local frame turns against UTM: its box stays inside
        box = (-r, r, -r, r)
        t0 = time.perf_counter()
        dem = read_dem(f, site=site, box=box)
        dt = time.perf_counter() - t0
    return {"raster": f"{size} x {size}", "load_and_fit_s": dt,
            "spline_grid": f"{dem.xs.size} x {dem.ys.size}",
            "spline_cell_m": float(dem.xs[1] - dem.xs[0]),
            "above_m": dem.above_m, "below_m": dem.below_m}  # fmt: skip


def plan_case(name: str) -> dict:
    import gpmform

    gpmform.plan(name)  # warm: compiled node functions cached
    p = gpmform.plan(name)
    return {"scenario": name, "status": p.status,
            "solve_s": float(p.summary["solve_time_s"]),
            "iterations": p.summary.get("iterations")}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1000)
    ap.add_argument("--plans", action="store_true")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    load = os.getloadavg()[0]
    print(
        f"{platform.node()} {os.cpu_count()} cores, load {load:.2f}, "
        f"python {sys.version.split()[0]}"
    )
    out: dict = {"load": load, "dem": dem_case(a.size)}
    d = out["dem"]
    print(f"DEM {d['raster']}: load and fit {d['load_and_fit_s']:.2f} s; spline {d['spline_grid']} "
          f"at {d['spline_cell_m']:.1f} m; deviation {d['above_m']:.3f} m above, "
          f"{d['below_m']:.3f} m below")  # fmt: skip
    if a.plans:
        rows = [plan_case("seed"), plan_case("front-range")]
        for r in rows:
            print(f"{r['scenario']:12s} {r['status']:10s} solve {r['solve_s']:7.2f} s, "
                  f"{r['iterations']} iterations")  # fmt: skip
        out["plans"] = rows
        out["ratio"] = rows[1]["solve_s"] / rows[0]["solve_s"]
        print(f"front-range / seed solve: {out['ratio']:.2f}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
