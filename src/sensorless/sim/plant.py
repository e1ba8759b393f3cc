"""Planar 2R plant: rigid-body dynamics (eq. 1) plus compliant contact, fixed-step RK4.

The control torque is held constant over each control period (zero-order hold) and the
plant takes ``substeps`` RK4 steps of ``h = T_s / substeps`` inside it; the control period
is an integer multiple of the integration step by construction.
"""

from __future__ import annotations

import math

from sensorless.core.model import FloatArray, check_vector
from sensorless.core.planar2r import Planar2R
from sensorless.sim.contact import CircleObstacle, ContactState, contact_state, contact_torque


class SimulationDiverged(RuntimeError):
    """The plant state became non-finite."""


class Planar2RPlant:
    """Ground-truth 2R arm in contact with circular obstacles.

    Parameters
    ----------
    model : Planar2R — the true robot (may differ from the controller's model)
    obstacles : tuple of CircleObstacle
    q0, qd0 : (2,) array_like — initial state [rad], [rad/s]
    """

    def __init__(
        self,
        model: Planar2R,
        obstacles: tuple[CircleObstacle, ...],
        q0: FloatArray,
        qd0: FloatArray,
    ) -> None:
        self.model = model
        self.obstacles = tuple(obstacles)
        self.q = check_vector("q0", q0, 2).copy()
        self.qd = check_vector("qd0", qd0, 2).copy()
        self.t = 0.0

    def _rhs(self, q: FloatArray, qd: FloatArray, tau: FloatArray) -> FloatArray:
        t1, t2 = contact_torque(self.model, self.obstacles, q, qd)
        return self.model.forward_dynamics(q, qd, (tau[0] + t1, tau[1] + t2))

    def step(self, tau: FloatArray, period: float, substeps: int) -> None:
        """Advance by ``period`` [s] under constant torque ``tau`` (2,) [N·m] with RK4.

        ``substeps`` (int >= 1) RK4 steps of ``period / substeps`` each.
        """
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        h = period / substeps
        q, qd = self.q, self.qd
        for _ in range(substeps):
            a1 = self._rhs(q, qd, tau)
            q2, v2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
            a2 = self._rhs(q2, v2, tau)
            q3, v3 = q + 0.5 * h * v2, qd + 0.5 * h * a2
            a3 = self._rhs(q3, v3, tau)
            q4, v4 = q + h * v3, qd + h * a3
            a4 = self._rhs(q4, v4, tau)
            q = q + (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4)
            qd = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if not (math.isfinite(q[0] + q[1] + qd[0] + qd[1])):
            raise SimulationDiverged(f"plant state not finite at t={self.t + period:.6f} s")
        self.q, self.qd = q, qd
        self.t += period

    def contact(self) -> ContactState:
        """Contact state at the current plant state."""
        return contact_state(self.model, self.obstacles, self.q, self.qd)

    def energy(self) -> float:
        """Kinetic + gravity + contact-spring energy [J] (conserved for τ = 0, D_c = 0)."""
        m = self.model
        spring = contact_state(m, self.obstacles, self.q, self.qd).spring_energy
        return m.kinetic_energy(self.q, self.qd) + m.potential_energy(self.q) + spring
