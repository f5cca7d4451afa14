"""heli-mj: a MuJoCo model of the Quanser 3-DOF helicopter and the classical controllers taught on it.

Submodules are imported on demand (``from heli_mj.plant.trim import hover_trim``); importing
the package itself loads nothing heavy.
"""

__version__ = "0.1.0"
