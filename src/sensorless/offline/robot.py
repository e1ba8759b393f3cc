"""A robot file (TOML) for logs: the robot (:mod:`sensorless.core.robot`: ``[robot]``,
``[friction]``, ``[[links]]``, ``[[payloads]]``), and what reading its logs takes.

Tables (see ``examples/ur10e/robot.toml``)::

    name = "ur10e"
    [robot] [friction] [[links]] [[payloads]]   the robot, as in a scenario
                (:mod:`sensorless.core.robot`); the friction law is
                τ_f = s (F_v q̇ + (F_c + F_l |g(q)|) tanh(q̇ / v_s) + τ_0)
    [observer]  K (n,) [1/s]; optional: without it K_i = 1 / (10 T_s), T_s the median step of
                the log (the residual's time constant spans 10 samples: noise averaged over
                ten, a contact seen within ten — the UR10e's K = 10/s at 100 Hz)
    [log]       the CSV layout, see :mod:`sensorless.offline.logfile`

Every error is a :class:`~sensorless.config.ConfigError` naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.config import ConfigError, build_table, read_toml
from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.robot import TABLES, RobotSpec, robot_spec
from sensorless.offline.logfile import LogFormat


@dataclass(frozen=True)
class ObserverTable:
    """``[observer]``: diagonal gains ``K`` (n,) [1/s]; empty: by the rule of :func:`gain_rule`."""

    K: tuple[float, ...] = ()


SAMPLES_PER_TIME_CONSTANT = 10


def gain_rule(period: float, n: int) -> FloatArray:
    """Observer gains ``(n,)`` [1/s] for a sample period [s] when none are given: the residual's
    time constant ``1/K`` spans :data:`SAMPLES_PER_TIME_CONSTANT` samples."""
    return np.full(n, 1.0 / (SAMPLES_PER_TIME_CONSTANT * period))


@dataclass(frozen=True)
class RobotFile:
    """A validated robot file: the robot ``spec``, the observer gains and the log layout;
    :meth:`build_model` makes the dynamics model."""

    name: str
    path: Path
    spec: RobotSpec
    observer: ObserverTable
    log: LogFormat

    @property
    def urdf(self) -> Path:
        """The URDF, resolved against the robot file's folder."""
        assert self.spec.path is not None  # load_robot refuses an analytic model
        return self.spec.path

    def build_model(self, friction: bool = True, identified: bool = True) -> PinocchioModel:
        """The model (:meth:`RobotSpec.build_model`), checked against the observer gains and
        the log's columns."""
        model = self.spec.build_model(friction, identified)
        assert isinstance(model, PinocchioModel)  # load_robot refuses an analytic model
        n = model.n
        for key, values in (("observer.K", self.observer.K), ("log.q", self.log.q)):
            if values and len(values) != n:
                raise ConfigError(
                    f"{key} must have {n} entries (joints of the URDF), got {len(values)}"
                )
        return model

    def gains(self, t: FloatArray, n: int) -> FloatArray:
        """Observer gains ``(n,)`` [1/s]: ``observer.K`` if given, else :func:`gain_rule` of
        the median step of sample times ``t`` (N,) [s]."""
        if self.observer.K:
            return np.asarray(self.observer.K, dtype=float)
        return gain_rule(float(np.median(np.diff(t))), n)


def load_robot(path: str | Path) -> RobotFile:
    """Read and validate a robot TOML file."""
    try:
        path = Path(path).resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop
        raise ConfigError(f"{path}: cannot be resolved: {exc}") from None
    data: dict[str, Any] = read_toml(path)
    allowed = {"name", *TABLES, "observer", "log"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    for key in ("robot", "log"):
        if key not in data:
            raise ConfigError(f"missing table [{key}]")
    if isinstance(data["robot"], dict) and "urdf" not in data["robot"]:
        raise ConfigError("missing key robot.urdf: a robot file for logs names its arm's URDF")
    spec = robot_spec(data, path.parent)
    if spec.analytic:
        raise ConfigError("robot.model: a robot file for logs names its arm's robot.urdf")
    observer = build_table(ObserverTable, data.get("observer", {}), "observer")
    if any(not k > 0 for k in observer.K):
        raise ConfigError(f"observer.K must be > 0 in every entry, got {list(observer.K)}")
    return RobotFile(
        name=str(data.get("name", path.stem)),
        path=path,
        spec=spec,
        observer=observer,
        log=build_table(LogFormat, data["log"], "log"),
    )
