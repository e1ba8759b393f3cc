"""The paper's 2R experiment with MuJoCo as the plant (``simulation.plant = "mujoco"``).

The arm is ``robots/planar_2r.urdf`` (x–z plane; the analytic frame's ``(x, y)`` is MuJoCo's
``(x, z)``). Each circular obstacle of stiffness ``K_c`` becomes a sphere on a spring mount
of the same stiffness (see :mod:`sensorless.sim.mujoco_plant`) with radius reduced by the
links' 5 mm collision radius, so that contact starts where the paper's circle touches the
link's centre line. Differences from the own plant, which the comparison test states:

* MuJoCo's obstacle has a mass (``simulation.obstacle_mass``): the paper's massless spring
  becomes a mass–spring, so an impact transfers momentum and the contact force is
  ``K_c`` × the mount's displacement rather than × the penetration;
* the logged contact torque is MuJoCo's mean over the control period ending at ``t_k``
  (the own plant logs the instantaneous value at ``t_k``).
"""

from __future__ import annotations

import math

import numpy as np

from sensorless.core.model import FloatArray
from sensorless.robots import PLANAR_2R_URDF
from sensorless.sim.contact import NO_CONTACT_POINT, CircleObstacle, ContactState
from sensorless.sim.mujoco_plant import MujocoPlant, SphereObstacle

LINK_RADIUS = 0.005  # m, collision cylinders of planar_2r.urdf


class Mujoco2RPlant:
    """Adapter with the own plant's interface (``q``, ``qd``, ``step``, ``contact``)."""

    def __init__(
        self,
        obstacles: tuple[CircleObstacle, ...],
        q0: FloatArray,
        qd0: FloatArray,
        timestep: float,
        g0: float,
        obstacle_mass: float,
    ) -> None:
        self.obstacles = obstacles
        spheres = [
            SphereObstacle(
                (o.center[0], 0.0, o.center[1]),
                o.radius - LINK_RADIUS,
                o.stiffness,
                o.damping,
                obstacle_mass,
            )
            for o in obstacles
        ]
        self.mj = MujocoPlant(PLANAR_2R_URDF, spheres, q0, qd0, timestep, gravity=(0, 0, -g0))

    @property
    def q(self) -> FloatArray:
        """Joint positions (2,) [rad]."""
        return self.mj.q

    @property
    def qd(self) -> FloatArray:
        """Joint velocities (2,) [rad/s]."""
        return self.mj.qd

    def step(self, tau: FloatArray, period: float, substeps: int) -> None:
        """Advance ``period`` [s] under constant ``tau`` (2,) [N·m]."""
        self.mj.step(tau, period, substeps)

    def contact(self) -> ContactState:
        """MuJoCo's contact in the own plant's terms (dominant contact by force)."""
        contacts = self.mj.contacts()
        tau_c = self.mj.tau_c_last_step.copy()
        if not contacts:
            return ContactState(tau_c, 0, 0, math.nan, NO_CONTACT_POINT, 0.0, 0.0, math.nan, 0.0)
        c = max(contacts, key=lambda c: float(np.linalg.norm(c.force)))
        obs = self.obstacles[c.obstacle]
        px, pz = float(c.point[0]), float(c.point[2])
        joint = self.mj.data.xanchor[c.link - 1]  # world position of the link's joint
        d = math.hypot(px - joint[0], pz - joint[2])
        fn = float(np.linalg.norm(c.force))
        shifts = [self.mj.obstacle_displacement(k) for k in range(len(self.obstacles))]
        shift = shifts[c.obstacle]
        energy = sum(
            0.5 * o.stiffness * float(u @ u) for o, u in zip(self.obstacles, shifts, strict=True)
        )
        return ContactState(
            tau_c=tau_c,
            n_contacts=len(contacts),
            link=c.link,
            d=d,
            point=np.array([px, pz]),
            normal_force=fn,
            penetration=float(np.linalg.norm(shift)),  # mount displacement: F = K_c δ
            angle=math.atan2(pz - obs.center[1], px - obs.center[0]),
            spring_energy=energy,
        )
