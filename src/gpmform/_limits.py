"""The bounds on options that size the work (animation, qgc export, turbulence), in one
import-free place: the modules that enforce them and the command line's --help both read
them here, so stating a limit loads no plotting or solver code."""

from __future__ import annotations

__all__ = [
    "DPI_RANGE",
    "FPS_RANGE",
    "MAX_FIELD_BYTES",
    "MAX_FIELD_POINTS",
    "MAX_FRAMES",
    "MAX_PIXELS",
    "MAX_TURBULENCE_W20_MPS",
    "MAX_WAYPOINTS",
    "SPACING_RANGE_M",
]

#: Accepted animation resolutions [dots per inch] of the 11 x 5.5 inch figure.
DPI_RANGE = (10, 300)
#: Accepted animation frame rates [1/s]: at 0.1 a GIF frame shows for 10 s (the format
#: stops at 655 s), and more than 60 frames per second is more than a screen shows.
FPS_RANGE = (0.1, 60.0)
#: Most frames of one animation (about a minute of rendering per 1000 at the default dpi).
MAX_FRAMES = 3000
#: Most pixels of all frames together (a GIF holds them in memory, 2 bytes each).
MAX_PIXELS = 1.2e9
#: Accepted qgc ``--spacing`` [m]: below 0.1 m the waypoints are the grid's own samples.
SPACING_RANGE_M = (0.1, 100_000.0)
#: Most waypoints per qgc mission, a bound on the work and on the mission's size.
MAX_WAYPOINTS = 100_000
#: Largest Dryden W20 [m/s] accepted, a physical bound: MIL-F-8785C's severe turbulence
#: is 23.1 m/s (45 kt).
MAX_TURBULENCE_W20_MPS = 30.0
#: Most grid points (nodes x times) of one gridded wind field (``[wind] field``): the
#: spline's coefficients are fitted axis by axis in memory, 24 bytes per point.
MAX_FIELD_POINTS = 4_000_000
#: Largest gridded wind file [bytes] read (refused unread above it).
MAX_FIELD_BYTES = 512 * 1024 * 1024
