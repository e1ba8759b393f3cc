"""The plant protocol every simulator implements, and the planar 2R plant (fixed-step RK4).

A plant holds the true state, advances under a joint torque held constant over a control
period (zero-order hold), and reports ground truth the observer never sees
(:class:`PlantTruth`): the *mean* contact joint torque over the last step — the quantity
whose eq. (7) response the residual must equal —, and the contacted link, point and force at
the current state. World frame: the robot's URDF frame (see :mod:`sensorless.sim.obstacles`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sensorless.core.model import FloatArray, check_scalar, check_vector
from sensorless.core.planar2r import Planar2R
from sensorless.sim.contact import ContactState, contact_state, contact_torque
from sensorless.sim.obstacles import CircleObstacle


class SimulationDiverged(RuntimeError):
    """The plant state became non-finite (or the engine flagged it)."""


@dataclass(frozen=True)
class PlantTruth:
    """Ground truth after a step.

    Attributes
    ----------
    tau_c : (n,) — mean contact joint torque over the last step [N·m] (0 before any step)
    link : int — highest robot link in contact at the current state (1-based, 0 none)
    point : (3,) — contact point, force-weighted over contacts, world [m] (nan if none)
    force : (3,) — total contact force on the robot, world [N]
    n_contacts : int — number of contacts
    """

    tau_c: FloatArray
    link: int
    point: FloatArray
    force: FloatArray
    n_contacts: int


class Plant(Protocol):
    """A simulated robot: true state, a zero-order-hold step, ground truth."""

    @property
    def n(self) -> int: ...

    @property
    def t(self) -> float: ...

    @property
    def q(self) -> FloatArray:
        """True joint positions (n,) [rad] (a copy)."""
        ...

    @property
    def qd(self) -> FloatArray:
        """True joint velocities (n,) [rad/s] (a copy)."""
        ...

    def step(self, tau: FloatArray, duration: float) -> None:
        """Advance ``duration`` [s] (a whole number of internal steps) under ``tau`` (n,)."""
        ...

    def truth(self) -> PlantTruth: ...


def closed_loop(
    plant: Plant,
    control: Callable[[int, float], FloatArray],
    samples: int,
    period: float,
    disturbance: Callable[[float], FloatArray] | None = None,
) -> None:
    """The one closed loop of every simulation: at sample ``k`` (``t_k = k`` ``period`` [s])
    ``control(k, t_k)`` reads the plant (and records what it wants) and returns ``τ_k`` (n,)
    [N·m], which the plant holds over ``[t_k, t_{k+1}]`` (zero-order hold), plus an external
    joint torque ``disturbance(t_k)`` (n,) [N·m] the control never sees (a push)."""
    for k in range(samples):
        t = k * period
        tau = control(k, t)
        if k < samples - 1:
            plant.step(tau if disturbance is None else tau + disturbance(t), period)


def check_duration(duration: float, h: float) -> int:
    """Number of internal steps of ``h`` [s] in ``duration`` [s]; ``ValueError`` unless it is
    a whole number >= 1."""
    check_scalar("duration", duration, "s")
    steps = round(duration / h)
    if steps < 1 or abs(duration - steps * h) > 1e-9 * duration:
        raise ValueError(f"duration {duration} s must be a whole number of plant steps of {h} s")
    return steps


_NO_POINT = np.full(3, math.nan)


class Planar2RPlant:
    """Ground-truth 2R arm in contact with compliant circles, fixed-step RK4.

    Parameters
    ----------
    model : Planar2R — the true robot (may differ from the controller's model)
    obstacles : tuple of CircleObstacle
    q0, qd0 : (2,) array_like — initial state [rad], [rad/s]
    h : float — RK4 step [s]
    """

    n = 2

    def __init__(
        self,
        model: Planar2R,
        obstacles: tuple[CircleObstacle, ...],
        q0: FloatArray,
        qd0: FloatArray,
        h: float = 5e-4,
    ) -> None:
        self.model = model
        self.obstacles = tuple(obstacles)
        for k, o in enumerate(self.obstacles):
            if not isinstance(o, CircleObstacle):
                raise TypeError(f"obstacle {k}: the 2R plant takes circles, got {o!r}")
        self._q = check_vector("q0", q0, 2).copy()
        self._qd = check_vector("qd0", qd0, 2).copy()
        self.h = check_scalar("h", h, "s")
        self._t = 0.0
        self._tau_c_mean = np.zeros(2)
        self._checked: tuple[float, int] | None = None

    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return self._t

    @property
    def q(self) -> FloatArray:
        """Joint positions (2,) [rad] (a copy)."""
        return self._q.copy()

    @property
    def qd(self) -> FloatArray:
        """Joint velocities (2,) [rad/s] (a copy)."""
        return self._qd.copy()

    def _rhs(
        self, q1: float, q2: float, v1: float, v2: float, tau1: float, tau2: float
    ) -> tuple[float, float, float, float]:
        """Accelerations (2 floats) [rad/s²] and contact torque (2 floats) [N·m] at one
        state: scalars, as the RK4 stages below call it eight times per control period."""
        t1, t2 = contact_torque(self.model, self.obstacles, (q1, q2), (v1, v2))
        a1, a2 = self.model.forward_dynamics_scalar(q1, q2, v1, v2, tau1 + t1, tau2 + t2)
        return a1, a2, t1, t2

    def step(self, tau: FloatArray, duration: float) -> None:
        """Advance ``duration`` [s] under constant torque ``tau`` (2,) [N·m] with RK4 steps
        of ``h``; the mean contact torque over the interval is the RK4 quadrature of the
        stage torques (weights 1, 2, 2, 1 over 6)."""
        if self._checked is None or self._checked[0] != duration:
            self._checked = (duration, check_duration(duration, self.h))
        substeps = self._checked[1]
        h = duration / substeps
        q, qd = self._q, self._qd
        # a diverging state overflows on the way: the check below says so, as an error
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                q, qd, c1, c2 = self._rk4(q, qd, tau, h, substeps)
        except (ValueError, OverflowError):  # math.sqrt/exp of a state already diverged
            q = np.full(2, math.nan)
        if not (math.isfinite(q[0] + q[1] + qd[0] + qd[1])):
            raise SimulationDiverged(f"plant state not finite by t = {self._t + duration:.6f} s")
        self._q, self._qd = q, qd
        self._tau_c_mean = np.array([c1, c2]) / substeps
        self._t += duration

    def _rk4(
        self, q: FloatArray, qd: FloatArray, tau: FloatArray, h: float, substeps: int
    ) -> tuple[FloatArray, FloatArray, float, float]:
        # per joint in scalars: the arithmetic of the (2,) vector form, without its arrays
        x1, x2, v1, v2 = float(q[0]), float(q[1]), float(qd[0]), float(qd[1])
        f1, f2 = float(tau[0]), float(tau[1])
        c1 = c2 = 0.0
        hh, h6 = 0.5 * h, h / 6.0
        for _ in range(substeps):
            a1, b1, u1, w1 = self._rhs(x1, x2, v1, v2, f1, f2)
            y1, y2, s1, s2 = x1 + hh * v1, x2 + hh * v2, v1 + hh * a1, v2 + hh * b1
            a2, b2, u2, w2 = self._rhs(y1, y2, s1, s2, f1, f2)
            z1, z2, r1, r2 = x1 + hh * s1, x2 + hh * s2, v1 + hh * a2, v2 + hh * b2
            a3, b3, u3, w3 = self._rhs(z1, z2, r1, r2, f1, f2)
            e1, e2, p1, p2 = x1 + h * r1, x2 + h * r2, v1 + h * a3, v2 + h * b3
            a4, b4, u4, w4 = self._rhs(e1, e2, p1, p2, f1, f2)
            x1 = x1 + h6 * (v1 + 2.0 * s1 + 2.0 * r1 + p1)
            x2 = x2 + h6 * (v2 + 2.0 * s2 + 2.0 * r2 + p2)
            v1 = v1 + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            v2 = v2 + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            c1 += (u1 + 2.0 * u2 + 2.0 * u3 + u4) / 6.0
            c2 += (w1 + 2.0 * w2 + 2.0 * w3 + w4) / 6.0
        return np.array([x1, x2]), np.array([v1, v2]), c1, c2

    def contact(self) -> ContactState:
        """Contact state at the current plant state (planar terms)."""
        return contact_state(self.model, self.obstacles, self._q, self._qd)

    def truth(self) -> PlantTruth:
        """Mean contact torque of the last step; the strongest contact now, in the world."""
        c = self.contact()
        if not c.link:
            return PlantTruth(self._tau_c_mean.copy(), 0, _NO_POINT.copy(), np.zeros(3), 0)
        px, py = c.point
        nx, ny = math.cos(c.angle), math.sin(c.angle)  # outward obstacle normal
        return PlantTruth(
            self._tau_c_mean.copy(),
            c.link,
            np.array([px, 0.0, py]),  # the paper's plane is the world x–z plane
            np.array([c.normal_force * nx, 0.0, c.normal_force * ny]),
            c.n_contacts,
        )

    def energy(self) -> float:
        """Kinetic + gravity + contact-spring energy [J] (conserved for τ = 0, D_c = 0)."""
        m = self.model
        spring = contact_state(m, self.obstacles, self._q, self._qd).spring_energy
        return m.kinetic_energy(self._q, self._qd) + m.potential_energy(self._q) + spring
