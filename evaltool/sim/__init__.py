"""Closed-loop simulator: ray-cast rendering (open3d), navigable map, geodesic distances, SimEnv.

Importing the package registers the ``geodesic`` distance provider; open3d, scipy and OpenCV are
imported only by the functions that need them.
"""

from evaltool.sim import distance_provider as _distance_provider  # noqa: F401  (registers "geodesic")
