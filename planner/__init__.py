"""Vantage: integrated exploration and observation planning for indoor 3D mapping.

The package is split by role:

- ``planner.core``: the paper's algorithms (Sections II-III) as pure functions over the robot's own map.
- ``planner.sim``: the simulated world (mesh, ground truth, LIDAR, RGB-D camera, robot motion, clock).
  The planner never reads it; it only sees what the sensors return.
- ``planner.mapping``: what the robot builds from its sensors (log-odds grid, voxel cloud).
- ``planner.mission``: the Session that alone changes a mission's state, the two strategies, snapshots.
- ``planner.io``: exporters (ROS maps, PLY, meshes) and the world loaders' file formats.
"""

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params

__all__ = ["Cell", "GridSpec", "OccupancyGrid", "Params"]
