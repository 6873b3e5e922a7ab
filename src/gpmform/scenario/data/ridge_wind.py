"""Write ``ridge-wind.nc``: an analytic wind over a ridge, for the built-in ``ridge`` scenario.

Run from the repository root (it rewrites the shipped file)::

    python src/gpmform/scenario/data/ridge_wind.py [OUT.nc]

The field (x east, y north, h height above the ground [m]; the ridge of ``ridge.toml``'s
terrain, a Gaussian crest across the track):

    ridge        z_r(x)    = H exp(-((x - x_c) / s)^2)
    background   u_0(h)    = U_ref ln(h / z0) / ln(z_ref / z0)            (the log law)
    speed-up     S(x, h)   = (2 H / L_h) exp(-A h / L_h) exp(-((x - x_c) / s)^2)
    wind         u         = u_0(h) (1 + S(x, h))
                 v         = V_0 (1 - exp(-((y - y_0) / s_y)^2 / 2) / 2)    (a weak cross flow)
                 w         = u_0(h) dz_r/dx exp(-A h / L_h)                 (up the windward
                                                                             slope, down the lee)

with L_h = s sqrt(ln 2) the ridge's half-width at half height: the fractional speed-up
over a low two-dimensional ridge is about 2 H / L_h at the crest and decays with height
over a scale of L_h / A (the form of the Jackson-Hunt estimate as used in engineering
guidelines, with A = 3). The constants are below; the grid is 41 x 11 x 9 points in
float32 (about 60 kB).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

#: the ridge (matches ridge.toml's terrain peak)
H_M, X_C_M, S_M = 4.0, 300.0, 60.0
#: the background log law
U_REF_MPS, Z_REF_M, Z0_M = 3.0, 10.0, 0.05
#: height decay of the speed-up, and the cross flow
A_DECAY, V0_MPS, Y0_M, SY_M = 3.0, 0.6, 0.0, 60.0
#: the grid [m]
X_M = np.linspace(-100.0, 700.0, 41)
Y_M = np.linspace(-100.0, 100.0, 11)
H_GRID_M = np.array([0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0])


def wind(x: np.ndarray, y: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, ...]:
    """(u, v, w) [m/s] of the module docstring at (x, y, h) [m] (broadcast)."""
    l_h = S_M * math.sqrt(math.log(2.0))
    bump = np.exp(-(((x - X_C_M) / S_M) ** 2))
    decay = np.exp(-A_DECAY * h / l_h)
    u0 = U_REF_MPS * np.log(h / Z0_M) / math.log(Z_REF_M / Z0_M)
    u = u0 * (1.0 + 2.0 * H_M / l_h * decay * bump)
    v = V0_MPS * (1.0 - 0.5 * np.exp(-0.5 * ((y - Y0_M) / SY_M) ** 2)) + 0.0 * x * h
    slope = H_M * bump * (-2.0 * (x - X_C_M) / S_M**2)
    w = u0 * slope * decay + 0.0 * y
    return u, v, w


def dataset():
    """The field as an :class:`xarray.Dataset` (CF names and units)."""
    import xarray as xr

    x, y, h = np.meshgrid(X_M, Y_M, H_GRID_M, indexing="ij")
    u, v, w = (np.transpose(c, (2, 1, 0)).astype(np.float32) for c in wind(x, y, h))
    dims = ("height", "y", "x")
    attrs = {"units": "m s-1"}
    return xr.Dataset(
        {
            "u": (dims, u, {**attrs, "standard_name": "eastward_wind"}),
            "v": (dims, v, {**attrs, "standard_name": "northward_wind"}),
            "w": (dims, w, {**attrs, "standard_name": "upward_air_velocity"}),
        },
        coords={
            "x": ("x", X_M, {"units": "m", "standard_name": "projection_x_coordinate"}),
            "y": ("y", Y_M, {"units": "m", "standard_name": "projection_y_coordinate"}),
            "height": (
                "height",
                H_GRID_M,
                {"units": "m", "standard_name": "height", "positive": "up"},
            ),
        },  # fmt: skip
        attrs={
            "title": "Analytic wind over a ridge (gpmform built-in scenario 'ridge')",
            "source": "src/gpmform/scenario/data/ridge_wind.py (formula in its docstring)",
            "Conventions": "CF-1.8",
        },
    )


def main(out: str | Path) -> None:
    ds = dataset()
    enc = {k: {"zlib": True, "complevel": 4} for k in ds.data_vars}
    ds.to_netcdf(out, encoding=enc, format="NETCDF4")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("ridge-wind.nc"))
