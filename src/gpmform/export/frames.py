"""Frames: ENU (the plan's), NED (PX4 and compass headings) and WGS-84 geodetic.

The plan's world frame is East-North-Up with yaw psi measured from East towards North
(body x forward, y left, z up: ROS REP 103). NED: x North, y East, z Down; its yaw (a
compass heading for a forward-right-down body) is pi/2 - psi. Geodetic coordinates come
from :class:`gpmform.world.site.Site` (pyproj: the ENU frame at a site's origin).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "body_rates",
    "quaternions",
    "enu_to_ned",
    "yaw_enu_to_ned",
]


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """A vector (..., 3) from ENU to NED axes: (n, e, d) = (y, x, -z)."""
    v = np.asarray(v, dtype=float)
    return np.stack((v[..., 1], v[..., 0], -v[..., 2]), axis=-1)


def yaw_enu_to_ned(psi: np.ndarray) -> np.ndarray:
    """ENU yaw (from East, counter-clockwise) to NED yaw (from North, clockwise), wrapped
    to (-pi, pi]."""
    y = np.pi / 2.0 - np.asarray(psi, dtype=float)
    return np.pi - np.mod(np.pi - y, 2.0 * np.pi)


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
