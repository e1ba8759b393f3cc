"""MuJoCo as an independent plant for any URDF arm, with sphere and box obstacles.

Model matching (on by default, stated here because the observer's model must not silently
differ from the plant): URDF joint damping, armature and friction loss are set to zero and
joint limits are switched off, unless given explicitly; robot geoms collide only with
obstacles (no self-collision); every contact is frictionless (``condim = 1``).

Ground truth: the contact joint torque ``τ_c = Σ J_efcᵀ f_efc`` over the constraint rows of
type contact only (joint-limit and equality rows are not collisions). With the Euler
integrator, the constraint forces computed in ``mj_step`` act over ``[t_k, t_{k+1}]``; this
plant stores them after each step as :attr:`tau_c_last_step`, to be compared with the
residual at ``k+1``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sensorless.core.model import FloatArray, check_scalar, check_vector
from sensorless.sim.plant import SimulationDiverged


@dataclass(frozen=True)
class SphereObstacle:
    """Sphere fixed in the world: ``center`` (3,) [m], ``radius`` [m], contact ``stiffness``
    [N/m] and ``damping`` [N·s/m] (MuJoCo direct ``solref = (−stiffness, −damping)``)."""

    center: tuple[float, float, float]
    radius: float
    stiffness: float
    damping: float = 0.0

    def __post_init__(self) -> None:
        if len(self.center) != 3 or not all(math.isfinite(c) for c in self.center):
            raise ValueError(f"sphere center must be 3 finite numbers [m], got {self.center!r}")
        check_scalar("sphere radius", self.radius, "m")
        check_scalar("sphere stiffness", self.stiffness, "N/m")
        check_scalar("sphere damping", self.damping, "N·s/m", allow_zero=True)


@dataclass(frozen=True)
class BoxObstacle:
    """Box fixed in the world: ``center`` (3,) [m], ``half_size`` (3,) [m], axis-aligned,
    contact ``stiffness`` [N/m] and ``damping`` [N·s/m]."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    stiffness: float
    damping: float = 0.0

    def __post_init__(self) -> None:
        if len(self.center) != 3 or len(self.half_size) != 3:
            raise ValueError("box center and half_size must have 3 entries [m]")
        if any(not (h > 0) for h in self.half_size):
            raise ValueError(f"box half_size must be > 0 m, got {self.half_size!r}")
        check_scalar("box stiffness", self.stiffness, "N/m")
        check_scalar("box damping", self.damping, "N·s/m", allow_zero=True)


Obstacle = SphereObstacle | BoxObstacle

_CONTACT_TYPES = np.array(  # built once: the mask is taken every MuJoCo step
    [
        int(mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS),
        int(mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL),
        int(mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC),
    ]
)


class MujocoPlant:
    """A URDF arm simulated by MuJoCo, driven by joint torques (``qfrc_applied``).

    Parameters
    ----------
    urdf : path of a URDF whose collision shapes are primitives
    obstacles : spheres and boxes fixed in the world
    q0, qd0 : (n,) initial state [rad], [rad/s]
    timestep : MuJoCo step [s] (Euler integrator)
    gravity : (3,) [m/s²]
    joint_limits : keep the URDF joint limits (off by default: the observer model has none)
    """

    def __init__(
        self,
        urdf: str | Path,
        obstacles: Sequence[Obstacle],
        q0: FloatArray,
        qd0: FloatArray,
        timestep: float = 1e-4,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        joint_limits: bool = False,
    ) -> None:
        path = Path(urdf)
        if not path.is_file():
            raise FileNotFoundError(f"URDF not found: {path}")
        if not (math.isfinite(timestep) and timestep > 0):
            raise ValueError(f"timestep must be > 0 s, got {timestep!r}")
        spec = mujoco.MjSpec.from_file(str(path))
        for joint in spec.joints:  # model matching with the rigid-body observer model
            joint.damping = np.zeros_like(joint.damping)
            joint.armature = 0.0
            joint.frictionloss = 0.0
            if not joint_limits:
                joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        for geom in spec.geoms:  # robot geoms: collide with obstacles only, frictionless
            geom.contype, geom.conaffinity, geom.condim = 1, 0, 1
        for k, obs in enumerate(obstacles):
            g = spec.worldbody.add_geom()
            g.name = f"obstacle{k}"
            if isinstance(obs, SphereObstacle):
                g.type = mujoco.mjtGeom.mjGEOM_SPHERE
                g.size = [obs.radius, 0.0, 0.0]
            elif isinstance(obs, BoxObstacle):
                g.type = mujoco.mjtGeom.mjGEOM_BOX
                g.size = list(obs.half_size)
            else:
                raise TypeError(
                    f"obstacle {k} must be a SphereObstacle or BoxObstacle, got {obs!r}"
                )
            g.pos = list(obs.center)
            g.contype, g.conaffinity, g.condim = 0, 1, 1
            g.solref = [-obs.stiffness, -obs.damping]
            g.solimp = [0.99, 0.99, 0.001, 0.5, 2.0]
            g.margin = 0.0
        spec.option.timestep = timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        spec.option.gravity = list(gravity)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.n = int(self.model.nv)
        self.data.qpos[:] = check_vector("q0", q0, self.n)
        self.data.qvel[:] = check_vector("qd0", qd0, self.n)
        mujoco.mj_forward(self.model, self.data)
        self.tau_c_last_step = np.zeros(self.n)
        self._scratch = np.zeros(self.n)

    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    @property
    def q(self) -> FloatArray:
        """Joint positions ``(n,)`` [rad] (a copy)."""
        return self.data.qpos.copy()

    @property
    def qd(self) -> FloatArray:
        """Joint velocities ``(n,)`` [rad/s] (a copy)."""
        return self.data.qvel.copy()

    def inertia(self) -> FloatArray:
        """MuJoCo's joint-space inertia ``(n, n)`` [kg·m²] at the current state (``mj_fullM``)."""
        M = np.zeros((self.n, self.n))
        mujoco.mj_fullM(self.model, self.data, M)
        return M

    def bias(self) -> FloatArray:
        """MuJoCo's ``qfrc_bias`` ``(n,)`` [N·m] = ``C q̇ + g`` at the current state."""
        return self.data.qfrc_bias.copy()

    def contact_torque(self) -> FloatArray:
        """``Σ J_efcᵀ f_efc`` over contact rows ``(n,)`` [N·m] of the current ``data``."""
        d = self.data
        if d.nefc == 0:
            return np.zeros(self.n)
        mask = np.isin(d.efc_type[: d.nefc], _CONTACT_TYPES)
        force = np.where(mask, d.efc_force[: d.nefc], 0.0)
        out = np.zeros(self.n)
        mujoco.mj_mulJacTVec(self.model, d, out, force)
        return out

    def step(self, tau: FloatArray, period: float, substeps: int) -> None:
        """Advance ``period`` [s] under constant joint torque ``tau`` (n,) [N·m].

        ``period`` must equal ``substeps`` MuJoCo steps. After the call,
        :attr:`tau_c_last_step` is the mean contact torque over the period.
        """
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if abs(period - substeps * self.model.opt.timestep) > 1e-12:
            raise ValueError(
                f"period {period} s must be {substeps} MuJoCo steps of {self.model.opt.timestep} s"
            )
        self.data.qfrc_applied[:] = tau
        acc = np.zeros(self.n)
        for _ in range(substeps):
            mujoco.mj_step(self.model, self.data)
            acc += self.contact_torque()  # forces of this step's start state, acting over it
        self.tau_c_last_step = acc / substeps
        if not np.all(np.isfinite(self.data.qpos)):
            raise SimulationDiverged(f"MuJoCo state not finite at t={self.t:.6f} s")
