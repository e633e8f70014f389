"""Closed-loop simulator: ray-cast rendering (open3d), navigable map, geodesic distances, SimEnv.

Importing the package registers the ``geodesic`` distance provider; open3d, scipy and OpenCV are
imported only by the functions that need them.
"""

#: version of the simulator's motion and navigable-map semantics; datasets whose gt the simulator's
#: follower produced are rebuilt when it changes (2: one sampling of a forward step for motion and goto)
SIM_VERSION = 2

from evaltool.sim import distance_provider as _distance_provider  # noqa: F401, E402  (registers "geodesic")
