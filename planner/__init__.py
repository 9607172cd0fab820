"""Vantage: integrated exploration and observation planning for indoor 3D mapping.

The package is split by role:

- ``planner.core``: the paper's algorithms (Sections II-III) as pure functions over the robot's own map.
- ``planner.sim``: the simulated world (mesh, ground truth, LIDAR, RGB-D camera, robot motion, clock).
  The planner never reads it; it only sees what the sensors return.
- ``planner.mapping``: what the robot builds from its sensors (log-odds grid, voxel cloud).
- ``planner.mission``: the Session that alone changes a mission's state, the two strategies, snapshots.
- ``planner.io``: exporters (ROS maps, PLY, meshes) and the world loaders' file formats.
"""

import os

# The planner's arrays are small and its hot loops are numpy element-wise work and Embree; OpenBLAS's
# worker threads only contend with them (measured: one thread doubled the camera's ray rate on this
# 2-core machine). A user who sets the variable keeps their value; it only applies if numpy is not yet
# imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from planner.grid import Cell, GridSpec, OccupancyGrid
from planner.params import Params

__all__ = ["Cell", "GridSpec", "OccupancyGrid", "Params"]
