"""sensorless: collision detection and hybrid force/motion control from proprioception only.

Reference: A. De Luca and R. Mattone, "Sensorless Robot Collision Detection and Hybrid
Force/Motion Control", ICRA 2005.

Layers (imports point one way only): ``sensorless.core`` (pure: numpy and Pinocchio only, runs on
a real robot) <- ``sensorless.sim`` (plants, sensors, scenarios) <- ``sensorless.report`` and
``sensorless.cli``.
"""

from importlib.metadata import version as _version

__version__ = _version("sensorless")  # written once, in pyproject.toml
