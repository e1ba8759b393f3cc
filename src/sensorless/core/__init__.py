"""Pure core: robot models, momentum observer, detection, identification, control.

Nothing in this package imports :mod:`sensorless.sim`, :mod:`sensorless.report` or any
simulator; every object takes measured ``q`` [rad], ``qd`` [rad/s] and applied ``tau`` [N·m]
one sample at a time.
"""

from sensorless.core.control import (
    ComputedTorqueController,
    HybridForceMotionController,
    HybridGains,
    HybridTask,
)
from sensorless.core.detection import (
    CollisionBehavior,
    ConstantLevels,
    ThresholdLevels,
    isolate_link,
)
from sensorless.core.events import ContactEvent, EventTracker
from sensorless.core.identification import (
    ContactLocation,
    Link1Contact,
    Link2Contact,
    NotIdentifiable,
    PointForce,
    identify_link1,
    identify_link2_end_effector,
    identify_link2_tangential,
    identify_point_force,
    locate_contact,
)
from sensorless.core.model import RobotModel
from sensorless.core.monitor import (
    CollisionMonitor,
    CollisionRecord,
    ControlOutput,
    MonitorRecord,
    TaskController,
)
from sensorless.core.observer import MomentumObserver, ObserverState, observer_step, run_observer
from sensorless.core.planar2r import Planar2R, Planar2RParams
from sensorless.core.supervisor import Phase, Supervisor, SupervisorConfig
from sensorless.core.thresholds import StateLevels, StateThresholds
from sensorless.core.trajectory import ControlledStop, StraightPath

__all__ = [
    "CollisionBehavior",
    "CollisionMonitor",
    "CollisionRecord",
    "ComputedTorqueController",
    "ConstantLevels",
    "ContactEvent",
    "ContactLocation",
    "ControlOutput",
    "ControlledStop",
    "EventTracker",
    "HybridForceMotionController",
    "HybridGains",
    "HybridTask",
    "Link1Contact",
    "Link2Contact",
    "MomentumObserver",
    "MonitorRecord",
    "NotIdentifiable",
    "ObserverState",
    "Phase",
    "Planar2R",
    "Planar2RParams",
    "PointForce",
    "RobotModel",
    "StateLevels",
    "StateThresholds",
    "StraightPath",
    "Supervisor",
    "SupervisorConfig",
    "TaskController",
    "ThresholdLevels",
    "identify_link1",
    "identify_link2_end_effector",
    "identify_link2_tangential",
    "identify_point_force",
    "isolate_link",
    "locate_contact",
    "observer_step",
    "run_observer",
]
