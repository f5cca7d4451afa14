"""heli-mj's version, in one place: the package, the build (``[tool.hatch.version]``) and every module read it here.

A leaf module (it imports nothing), so any module of heli-mj can import it without importing the package's
public face (:mod:`heli_mj`), and nothing imports upward.
"""

__version__ = "0.1.0"
