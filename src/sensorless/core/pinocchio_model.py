"""Any serial arm from a URDF, through Pinocchio (implements ``RobotModel``).

What the observer needs, without numerical differentiation:

* ``M(q)`` — ``pin.crba`` (composite rigid body; includes ``model.armature`` on the
  diagonal, i.e. reflected rotor inertia), symmetrized from its upper triangle;
* ``α(q, q̇) = g(q) − C(q, q̇)ᵀ q̇`` (eq. 4, since ``Ṁ = C + Cᵀ``) from
  ``pin.computeCoriolisMatrix`` and ``pin.computeGeneralizedGravity``, plus the joint
  friction torque when a friction model is given (it enters ``ṗ`` like ``α``).

Joints can be locked at a reference value (e.g. gripper fingers): the reduced model is
``pin.buildReducedModel`` and every array here is in the reduced (unlocked) joint space.
Units: SI (rad, m, kg, N·m).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from sensorless.core.model import FloatArray, check_scalar


@dataclass(frozen=True)
class JointFriction:
    """Per-joint friction ``τ_f = F_v q̇ + F_c tanh(q̇ / v_s) + τ_0`` [N·m] (opposes motion).

    Attributes
    ----------
    viscous : (n,) — ``F_v`` [N·m·s/rad], >= 0
    coulomb : (n,) — ``F_c`` [N·m], >= 0
    offset : (n,) — ``τ_0`` [N·m]
    smooth_velocity : float — ``v_s`` [rad/s], width of the smooth sign, > 0
    """

    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]
    offset: tuple[float, ...]
    smooth_velocity: float = 0.01

    def __post_init__(self) -> None:
        n = len(self.viscous)
        for name in ("coulomb", "offset"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"JointFriction.{name} must have {n} entries like viscous")
        if any(not (v >= 0) for v in self.viscous + self.coulomb):
            raise ValueError("JointFriction.viscous and .coulomb must be >= 0")
        check_scalar("JointFriction.smooth_velocity", self.smooth_velocity, "rad/s")

    def torque(self, qd: FloatArray) -> FloatArray:
        """Friction torque ``(n,)`` [N·m] at joint velocity ``qd`` ``(n,)`` [rad/s]."""
        return (
            np.asarray(self.viscous) * qd
            + np.asarray(self.coulomb) * np.tanh(qd / self.smooth_velocity)
            + np.asarray(self.offset)
        )


class PinocchioModel:
    """Rigid-body dynamics of a URDF arm.

    Parameters
    ----------
    urdf : path to the URDF file
    locked_joints : mapping joint name → locked value [rad or m]; those joints are removed
    armature : (n,) rotor inertia reflected to each unlocked joint [kg·m²], or None
    friction : JointFriction or None — folded into :meth:`alpha`
    gravity : (3,) gravity in the base frame [m/s²]
    """

    def __init__(
        self,
        urdf: str | Path,
        locked_joints: Mapping[str, float] | None = None,
        armature: Sequence[float] | None = None,
        friction: JointFriction | None = None,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
    ) -> None:
        path = Path(urdf)
        if not path.is_file():
            raise FileNotFoundError(f"URDF not found: {path}")
        full = pin.buildModelFromUrdf(str(path))
        locked = dict(locked_joints or {})
        if locked:
            ids = []
            q_ref = pin.neutral(full)
            for name, value in locked.items():
                if not full.existJointName(name):
                    raise ValueError(f"locked joint {name!r} is not in {path.name}")
                jid = full.getJointId(name)
                ids.append(jid)
                q_ref[full.joints[jid].idx_q] = value
            full = pin.buildReducedModel(full, ids, q_ref)
        self.model = full
        if self.model.nq != self.model.nv:
            raise ValueError(
                "only revolute/prismatic chains are supported:"
                f" nq={self.model.nq} != nv={self.model.nv}"
            )
        n = self.model.nv
        if armature is not None:
            arm = np.asarray(armature, dtype=float)
            if arm.shape != (n,) or np.any(~(arm >= 0)):
                raise ValueError(f"armature must be {n} values >= 0 kg·m², got {arm.tolist()}")
            self.model.armature = arm
        if friction is not None and len(friction.viscous) != n:
            raise ValueError(
                f"friction must have {n} entries (unlocked joints), got {len(friction.viscous)}"
            )
        self.friction = friction
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity must be 3 finite numbers [m/s²], got {gravity!r}")
        self.model.gravity.linear = g
        self.data = self.model.createData()
        self.joint_names = tuple(self.model.names[1:])
        # Some Pinocchio versions fill only the upper triangle in crba: detect it once.
        probe = pin.crba(self.model, self.data, 0.1 * np.arange(1.0, n + 1.0)).copy()
        self._crba_full = bool(np.array_equal(probe, probe.T))
        self._lower = np.tril_indices(n, -1)

    @property
    def n(self) -> int:
        """Number of (unlocked) joints."""
        return int(self.model.nv)

    def M(self, q: FloatArray) -> FloatArray:
        """Inertia matrix ``(n, n)`` [kg·m²] (crba, armature included)."""
        M = pin.crba(self.model, self.data, q).copy()
        if not self._crba_full:
            M[self._lower] = M.T[self._lower]
        return M

    def C(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Coriolis matrix ``(n, n)`` [kg·m²/s] with ``Ṁ − 2C`` skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def g(self, q: FloatArray) -> FloatArray:
        """Generalized gravity ``(n,)`` [N·m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def alpha(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``α = g − Cᵀ q̇ (+ τ_friction(q̇))`` ``(n,)`` [N·m], eq. (4)."""
        C = pin.computeCoriolisMatrix(self.model, self.data, q, qd)
        a = pin.computeGeneralizedGravity(self.model, self.data, q) - C.T @ qd
        if self.friction is not None:
            a = a + self.friction.torque(qd)
        return a

    def frame_id(self, frame: str) -> int:
        """Index of a URDF link/frame name; ``ValueError`` naming it if absent."""
        if not self.model.existFrame(frame):
            raise ValueError(f"frame {frame!r} is not in the model")
        return int(self.model.getFrameId(frame))

    def point_jacobian(self, q: FloatArray, frame: str, point: FloatArray) -> FloatArray:
        """Linear Jacobian ``(3, n)`` [m/rad] of a point fixed to ``frame``.

        ``point`` ``(3,)`` [m] is expressed in ``frame``; the velocity is in the base frame.
        """
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        J = pin.computeFrameJacobian(
            self.model, self.data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        R = self.data.oMf[fid].rotation
        r = R @ np.asarray(point, dtype=float)
        # v_p = v_o + ω × r  →  J_p = J_v − [r]_× J_ω
        return J[:3] - np.cross(r, J[3:].T).T

    def point_position(self, q: FloatArray, frame: str, point: FloatArray) -> FloatArray:
        """Base-frame position ``(3,)`` [m] of ``point`` ``(3,)`` [m] given in ``frame``."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].act(np.asarray(point, dtype=float))
