"""Frames: ENU (the plan's), NED (PX4 and compass headings) and WGS-84 geodetic.

The plan's world frame is East-North-Up with yaw psi measured from East towards North
(body x forward, y left, z up: ROS REP 103). NED: x North, y East, z Down; its yaw (a
compass heading for a forward-right-down body) is pi/2 - psi. Geodetic coordinates come
from a local tangent plane at a given origin (latitude, longitude [deg], altitude [m] of
the plan's z = 0 above the ellipsoid or mean sea level, as the user gives it): ENU ->
ECEF -> latitude, longitude, height on the WGS-84 ellipsoid (the latitude by fixed-point
iteration, to 1e-14 rad).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "body_rates",
    "quaternions",
    "WGS84_A",
    "WGS84_F",
    "ecef_to_geodetic",
    "enu_to_geodetic",
    "enu_to_ned",
    "geodetic_to_ecef",
    "yaw_enu_to_ned",
]

WGS84_A = 6378137.0  #: semi-major axis [m]
WGS84_F = 1.0 / 298.257223563  #: flattening
_E2 = WGS84_F * (2.0 - WGS84_F)


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """A vector (..., 3) from ENU to NED axes: (n, e, d) = (y, x, -z)."""
    v = np.asarray(v, dtype=float)
    return np.stack((v[..., 1], v[..., 0], -v[..., 2]), axis=-1)


def yaw_enu_to_ned(psi: np.ndarray) -> np.ndarray:
    """ENU yaw (from East, counter-clockwise) to NED yaw (from North, clockwise), wrapped
    to (-pi, pi]."""
    y = np.pi / 2.0 - np.asarray(psi, dtype=float)
    return np.pi - np.mod(np.pi - y, 2.0 * np.pi)


def geodetic_to_ecef(lat_deg, lon_deg, h_m) -> np.ndarray:
    """WGS-84 geodetic to ECEF [m], shape (..., 3)."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    return np.stack(
        (
            (n + h_m) * np.cos(lat) * np.cos(lon),
            (n + h_m) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - _E2) + h_m) * np.sin(lat),
        ),
        axis=-1,
    )


def ecef_to_geodetic(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF (..., 3) to WGS-84 latitude, longitude [deg] and height [m]."""
    xyz = np.asarray(xyz, dtype=float)
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - _E2))
    for _ in range(10):  # converges to 1e-12 rad in 2-3 steps near the surface
        n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat_new = np.arctan2(z, p * (1.0 - _E2 * n / (n + h)))
        if np.all(np.abs(lat_new - lat) < 1e-14):
            lat = lat_new
            break
        lat = lat_new
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    h = p / np.cos(lat) - n
    return np.degrees(lat), np.degrees(lon), h


def _enu_basis(lat_deg: float, lon_deg: float) -> np.ndarray:
    """Rows: the East, North, Up unit vectors at (lat, lon) in ECEF."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def enu_to_geodetic(
    enu: np.ndarray, origin: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local ENU (..., 3) [m] about ``origin = (lat [deg], lon [deg], alt [m])`` to
    latitude, longitude [deg] and altitude [m] (the origin's altitude datum)."""
    lat0, lon0, h0 = (float(v) for v in origin)
    ecef = geodetic_to_ecef(lat0, lon0, h0) + np.asarray(enu, dtype=float) @ _enu_basis(lat0, lon0)
    return ecef_to_geodetic(ecef)


def quaternions(attitude: np.ndarray) -> np.ndarray:
    """(x, y, z, w) quaternions of Z-Y-X Euler angles ``attitude[..., (phi, theta, psi)]``."""
    a = np.asarray(attitude, dtype=float).reshape(-1, 3)
    q = Rotation.from_euler("ZYX", a[:, ::-1]).as_quat()
    return q.reshape(*np.shape(attitude)[:-1], 4)


def body_rates(attitude: np.ndarray, euler_rates: np.ndarray) -> np.ndarray:
    """Body angular velocity (p, q, r) of Z-Y-X Euler angles and their rates, (..., 3)."""
    phi, theta = attitude[..., 0], attitude[..., 1]
    dphi, dtheta, dpsi = euler_rates[..., 0], euler_rates[..., 1], euler_rates[..., 2]
    return np.stack(
        (
            dphi - dpsi * np.sin(theta),
            dtheta * np.cos(phi) + dpsi * np.cos(theta) * np.sin(phi),
            -dtheta * np.sin(phi) + dpsi * np.cos(theta) * np.cos(phi),
        ),
        axis=-1,
    )
