"""MuJoCo as an independent plant for any URDF arm, with compliant sphere and box obstacles.

Model matching (on by default, stated here because the observer's model must not silently
differ from the plant): the URDF's joint damping, armature and friction loss are replaced by
the robot's (:mod:`sensorless.core.robot`: its armature, its
:class:`~sensorless.core.pinocchio_model.JointFriction`, none if it has none) and joint
limits are switched off, unless asked for; locked joints (e.g. gripper fingers) are
removed and their bodies welded at the locked value, as ``pin.buildReducedModel`` does;
mimic equalities of removed joints go with them. Robot geoms collide only with obstacles (no
self-collision) and every contact is frictionless (``condim = 1``).

Compliant obstacles
-------------------
MuJoCo's contact is a soft *constraint*, not a spring: its force cancels the unconstrained
acceleration plus a reference-acceleration term, so no contact parameter is a stiffness in
N/m. A compliant obstacle of stiffness ``K_c`` [N/m] is therefore built as what it
physically is: a rigid sphere or box on three orthogonal slide joints, each a spring
``K_c`` with damping ``b`` [N·s/m], of mass ``m`` [kg], gravity-compensated. In a
quasi-static contact the force is ``K_c δ`` with ``δ`` the obstacle's displacement along the
contact normal (the paper's ``K_c`` × penetration); the robot–obstacle contact itself is
near-rigid (``solref`` time constant ``contact_timeconst``, default ``max(2 ms, 2 h)``).
``stiffness = inf`` gives an obstacle fixed in the world.

Ground truth
------------
The contact joint torque ``τ_c = Σ J_efcᵀ f_efc`` over constraint rows of type *contact*
only, restricted to the robot's joints (joint-limit and equality rows are not collisions).
With the Euler integrator the constraint forces computed in ``mj_step`` act over
``[t_k, t_{k+1}]``; :attr:`tau_c_last_step` is their mean over a :meth:`step` call, to be
compared with the residual at its end. :meth:`contacts` gives each contact's robot link,
world point and world force on the robot.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sensorless.core.model import FloatArray, check_scalar, check_vector
from sensorless.core.pinocchio_model import JointFriction
from sensorless.core.robot import Payload
from sensorless.sim.mujoco_urdf import spec_from_urdf
from sensorless.sim.obstacles import BoxObstacle, MountedObstacle, SphereObstacle
from sensorless.sim.plant import PlantTruth, SimulationDiverged, check_duration

# MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working folder unless a handler is
# installed. The plant installs one (once, unless the user has their own) that keeps the last
# messages here; divergence itself is read from ``data.warning`` and raised as an error.
MUJOCO_WARNINGS: deque[str] = deque(maxlen=20)


def _keep_warning(message: str) -> None:
    MUJOCO_WARNINGS.append(str(message))


def _install_warning_handler() -> None:
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_keep_warning)


# efc_type → is a contact row; a lookup table, built once (np.isin costs ~40 µs a step)
_IS_CONTACT = np.zeros(max(int(c) for c in mujoco.mjtConstraint.__members__.values()) + 1, bool)
for _c in (
    mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS,
    mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL,
    mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC,
):
    _IS_CONTACT[int(_c)] = True


_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


@dataclass(frozen=True)
class Contact:
    """One robot–obstacle contact: robot ``link`` (1-based, joint ``link`` moves it),
    ``obstacle`` index, world ``point`` (3,) [m], world ``force`` (3,) [N] on the robot,
    ``body`` name of the MuJoCo body touched."""

    link: int
    obstacle: int
    point: FloatArray
    force: FloatArray
    body: str


def _axis_angle_quat(axis: FloatArray, angle: float) -> FloatArray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * a)])


def _lock_joint(spec: mujoco.MjSpec, joint: mujoco.MjsJoint, value: float) -> None:
    """Remove ``joint`` and weld its body at ``value`` [rad or m] (joint at the body origin)."""
    body = joint.parent
    axis = np.asarray(joint.axis, float)
    if np.linalg.norm(np.asarray(joint.pos, float)) > 1e-12:
        raise ValueError(f"cannot lock joint {joint.name!r}: its axis is off the body origin")
    quat = np.asarray(body.quat, float)
    if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        body.pos = np.asarray(body.pos, float) + R.reshape(3, 3) @ (axis * value)
    elif joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, quat, _axis_angle_quat(axis, value))
        body.quat = out
    else:
        raise ValueError(f"cannot lock joint {joint.name!r}: only hinge and slide joints")
    spec.delete(joint)


class MujocoPlant:
    """A URDF arm simulated by MuJoCo, driven by joint torques (``qfrc_applied``).

    Parameters
    ----------
    urdf : path of a URDF whose collision shapes are primitives
    obstacles : compliant spheres and boxes (see module docstring)
    q0, qd0 : (n,) initial state of the robot's (unlocked) joints [rad], [rad/s]
    timestep : MuJoCo step h [s] (Euler integrator)
    gravity : (3,) [m/s²]
    joint_limits : keep the URDF joint limits (off by default: the observer model has none)
    locked_joints : joint name → locked value [rad or m], removed from the model
    contact_timeconst : robot–obstacle contact ``solref`` time constant [s]
    armature : (n,) rotor inertia reflected to each joint [kg·m²] (empty: none)
    friction : joint frictions, summed (the robot's and what its model does not know), each
        the law of :class:`JointFriction` itself: ``s F_v`` as joint damping (integrated
        implicitly), the smooth Coulomb term ``s (F_c + F_l |g(q)|) tanh(q̇ / v_s)`` linearized
        at every MuJoCo step, its slope added to that damping and the rest applied (an
        explicit ``tanh`` would be unstable at the plant step: its slope is ``F_c / v_s``),
        the load from MuJoCo's own ``g(q)``; ``s τ_0`` as a constant applied torque
    payloads : rigid payloads (:class:`~sensorless.core.robot.Payload`), each a welded body
        on its URDF link (a point mass: a 1 cm sphere's inertia)
    """

    def __init__(
        self,
        urdf: str | Path,
        obstacles: Sequence[MountedObstacle],
        q0: FloatArray,
        qd0: FloatArray,
        timestep: float = 1e-4,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        joint_limits: bool = False,
        locked_joints: Mapping[str, float] | None = None,
        contact_timeconst: float | None = None,
        armature: Sequence[float] = (),
        friction: Sequence[JointFriction] = (),
        payloads: Sequence[Payload] = (),
    ) -> None:
        _install_warning_handler()
        path = Path(urdf)
        if not path.is_file():
            raise FileNotFoundError(f"URDF not found: {path}")
        check_scalar("timestep", timestep, "s")
        tc = max(2e-3, 2.0 * timestep) if contact_timeconst is None else contact_timeconst
        check_scalar("contact_timeconst", tc, "s")
        spec = spec_from_urdf(path)
        locked = dict(locked_joints or {})
        by_name = {j.name: j for j in spec.joints}
        for name in locked:
            if name not in by_name:
                raise ValueError(f"locked joint {name!r} is not in {path.name}")
        for eq in list(spec.equalities):  # mimic constraints of locked joints go with them
            if eq.name1 in locked or eq.name2 in locked:
                spec.delete(eq)
        for name, value in locked.items():
            _lock_joint(spec, by_name[name], float(value))
        n = len(spec.joints)
        arm = check_vector("armature", armature, n) if len(armature) else np.zeros(n)
        self._viscous, self._offset = np.zeros(n), np.zeros(n)
        # (s F_c, s F_l, v_s, s F_s, v_st) of each friction law
        self._smooth: list[tuple[FloatArray, FloatArray, float, FloatArray, FloatArray]] = []
        for k, f in enumerate(friction):
            if len(f.viscous) != n:
                raise ValueError(f"friction[{k}] must have {n} entries, got {len(f.viscous)}")
            fv, fc, fl, off, fs = f.scaled()
            self._viscous += fv
            self._offset += off
            vst = np.asarray(f.stribeck_velocity or (1.0,) * n, dtype=float)
            if np.any(fc) or np.any(fl) or np.any(fs):
                self._smooth.append((fc, fl, f.smooth_velocity, fs, vst))
        for joint, b_i, a_i in zip(spec.joints, self._viscous, arm, strict=True):
            # linear damping only: MuJoCo 4's further entries are higher powers of q̇
            joint.damping = np.r_[b_i, np.zeros(len(joint.damping) - 1)]
            joint.armature = float(a_i)
            joint.frictionloss = 0.0
            if not joint_limits:
                joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        self.joint_names = tuple(j.name for j in spec.joints)
        for k, pl in enumerate(p for p in payloads if p.mass > 0):
            self._add_payload(spec, k, pl)
        for geom in spec.geoms:  # robot geoms: collide with obstacles only, frictionless
            fixed_to_world = geom.parent.name == "world"
            geom.contype, geom.conaffinity, geom.condim = (0 if fixed_to_world else 1), 0, 1
        self._obstacle_bodies: list[str] = []
        for k, obs in enumerate(obstacles):
            self._add_obstacle(spec, k, obs, tc)
        if any(not math.isfinite(o.stiffness) for o in obstacles):
            spec.compiler.fusestatic = False  # a fixed obstacle's body must keep its name
        spec.option.timestep = timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        spec.option.gravity = list(gravity)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.n = len(self.joint_names)
        robot_dofs = [int(m.jnt_dofadr[m.joint(nm).id]) for nm in self.joint_names]
        if robot_dofs != list(range(self.n)):  # robot first: its dofs are 0..n−1
            raise RuntimeError(f"unexpected MuJoCo dof layout {robot_dofs}")
        self._link_of_body = self._body_links()
        self._obstacle_of_body = {m.body(nm).id: k for k, nm in enumerate(self._obstacle_bodies)}
        self.data.qpos[: self.n] = check_vector("q0", q0, self.n)
        self.data.qvel[: self.n] = check_vector("qd0", qd0, self.n)
        mujoco.mj_forward(m, self.data)
        self.tau_c_last_step = np.zeros(self.n)
        self._jac_out = np.zeros(m.nv)
        self._acc = np.zeros(self.n)
        self._checked_timing: tuple[float, int] | None = None
        loaded = any(np.any(s[1]) for s in self._smooth)
        self._gdata = mujoco.MjData(m) if loaded else None  # g(q) at rest
        self._bias = np.zeros(m.nv)

    def _add_payload(self, spec: mujoco.MjSpec, k: int, pl: Payload) -> None:
        names = [b.name for b in spec.bodies]
        if pl.link not in names:
            raise ValueError(f"payload link {pl.link!r} is not a link of the URDF ({names[1:]})")
        body = spec.body(pl.link).add_body()
        body.name = f"payload{k}"
        body.ipos = list(pl.com)
        body.mass = pl.mass
        if pl.inertia is None:
            body.inertia = [0.4 * pl.mass * 0.01**2] * 3  # a 1 cm sphere: nearly a point
        else:
            Ixx, Ixy, Ixz, Iyy, Iyz, Izz = pl.inertia
            body.fullinertia = [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]  # MuJoCo's order
        body.explicitinertial = True

    def _linearize_coulomb(self, tau: FloatArray) -> None:
        """The smooth Coulomb term ``c(q̇) = (F_c + F_l |g(q)| + F_s e^{−(q̇/v_st)²})
        tanh(q̇ / v_s)`` over the next MuJoCo step, linearized at the step's ``q̇₀``: its slope
        ``∂c/∂q̇`` joins the joint damping, which the Euler integrator takes implicitly (stable
        however steep the smooth sign is at the step), and ``c(q̇₀) − ∂c/∂q̇ q̇₀`` is applied as
        a torque. Where the Stribeck decay makes the slope negative, only its positive part
        is damping (a negative damping is no damping), the rest applied with the torque."""
        n, m, d = self.n, self.model, self.data
        qd0 = d.qvel[:n]
        load = np.abs(self._gravity_torque()) if self._gdata is not None else 0.0
        slope = self._viscous.copy()
        bias = np.zeros(n)
        for fc, fl, v_s, fs, vst in self._smooth:
            bump = fs * np.exp(-((qd0 / vst) ** 2))
            level = fc + fl * load + bump
            th = np.tanh(qd0 / v_s)
            ds = np.maximum(level * (1.0 - th * th) / v_s - 2.0 * bump * qd0 / vst**2 * th, 0.0)
            slope += ds
            bias += level * th - ds * qd0
        m.dof_damping[:n] = slope
        d.qfrc_applied[:n] = tau - self._offset - bias

    def _gravity_torque(self) -> FloatArray:
        """``g(q)`` (n,) [N·m] of the plant as it is (payloads included), from MuJoCo's RNE at
        rest on a scratch ``MjData``."""
        m, g = self.model, self._gdata
        assert g is not None
        g.qpos[:] = self.data.qpos
        mujoco.mj_kinematics(m, g)
        mujoco.mj_comPos(m, g)
        mujoco.mj_rne(m, g, 0, self._bias)
        return self._bias[: self.n]

    def _add_obstacle(self, spec: mujoco.MjSpec, k: int, obs: MountedObstacle, tc: float) -> None:
        body = spec.worldbody.add_body()
        body.name = f"obstacle{k}"
        body.pos = list(obs.center)
        self._obstacle_bodies.append(body.name)
        if math.isfinite(obs.stiffness):
            body.mass = obs.mass
            body.inertia = [1e-6, 1e-6, 1e-6]  # slide joints only: rotation never moves
            body.explicitinertial = True
            body.gravcomp = 1.0
            for i, axis in enumerate(np.eye(3)):
                j = body.add_joint()
                j.name = f"obstacle{k}_slide{i}"
                j.type = mujoco.mjtJoint.mjJNT_SLIDE
                j.axis = axis
                j.stiffness = np.array([obs.stiffness, 0.0, 0.0])
                j.damping = np.array([obs.damping, 0.0, 0.0])
                j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        g = body.add_geom()
        g.name = f"obstacle{k}_geom"
        if isinstance(obs, SphereObstacle):
            g.type = mujoco.mjtGeom.mjGEOM_SPHERE
            g.size = [obs.radius, 0.0, 0.0]
        elif isinstance(obs, BoxObstacle):
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = list(obs.half_size)
        else:
            raise TypeError(f"obstacle {k} must be a SphereObstacle or BoxObstacle, got {obs!r}")
        g.contype, g.conaffinity, g.condim = 0, 1, 1
        g.solref = [tc, 1.0]
        g.margin = 0.0
        if math.isfinite(obs.stiffness):
            g.mass = 0.0  # the body's explicit mass is the mount's

    def _body_links(self) -> dict[int, int]:
        """MuJoCo body id → robot link (1-based index of the joint that moves it; 0 base)."""
        m = self.model
        out: dict[int, int] = {}
        for b in range(m.nbody):
            a = b
            while a != 0 and not (m.body_dofnum[a] and m.body_dofadr[a] < self.n):
                a = int(m.body_parentid[a])  # fixed (welded) bodies move with their parent
            out[b] = 0 if a == 0 else int(m.body_dofadr[a] + m.body_dofnum[a])
        return out

    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    @property
    def q(self) -> FloatArray:
        """Robot joint positions ``(n,)`` [rad] (a copy)."""
        return self.data.qpos[: self.n].copy()

    @property
    def qd(self) -> FloatArray:
        """Robot joint velocities ``(n,)`` [rad/s] (a copy)."""
        return self.data.qvel[: self.n].copy()

    def inertia(self) -> FloatArray:
        """MuJoCo's robot joint-space inertia ``(n, n)`` [kg·m²] (``mj_fullM``)."""
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M[: self.n, : self.n]

    def bias(self) -> FloatArray:
        """MuJoCo's ``qfrc_bias`` on the robot joints ``(n,)`` [N·m] = ``C q̇ + g``."""
        return self.data.qfrc_bias[: self.n].copy()

    def contact_torque(self) -> FloatArray:
        """``Σ J_efcᵀ f_efc`` over contact rows, robot joints ``(n,)`` [N·m], current ``data``."""
        d = self.data
        if d.nefc == 0:
            return np.zeros(self.n)
        mask = _IS_CONTACT[d.efc_type[: d.nefc]]
        force = np.where(mask, d.efc_force[: d.nefc], 0.0)
        mujoco.mj_mulJacTVec(self.model, d, self._jac_out, force)
        return self._jac_out[: self.n].copy()

    def contacts(self) -> list[Contact]:
        """Robot–obstacle contacts of the current ``data`` (the last step's start state)."""
        m, d = self.model, self.data
        out = []
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if b2 in self._obstacle_of_body:  # normal points from geom1 to geom2
                robot_body, obstacle, sign = b1, self._obstacle_of_body[b2], -1.0
            elif b1 in self._obstacle_of_body:
                robot_body, obstacle, sign = b2, self._obstacle_of_body[b1], 1.0
            else:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            force = sign * (c.frame.reshape(3, 3).T @ f6[:3])
            out.append(
                Contact(
                    link=self._link_of_body[robot_body],
                    obstacle=obstacle,
                    point=c.pos.copy(),
                    force=force,
                    body=m.body(robot_body).name,
                )
            )
        return out

    def step(self, tau: FloatArray, duration: float) -> None:
        """Advance ``duration`` [s] (a whole number of MuJoCo steps) under constant robot
        joint torque ``tau`` (n,) [N·m]. After the call, :attr:`tau_c_last_step` is the mean
        contact torque over the interval."""
        if self._checked_timing is None or self._checked_timing[0] != duration:
            self._checked_timing = (duration, check_duration(duration, self.model.opt.timestep))
        substeps = self._checked_timing[1]
        m, d = self.model, self.data
        t_end = float(d.time) + duration  # MuJoCo resets the state (and time) on divergence
        n = self.n
        d.qfrc_applied[:n] = tau - self._offset
        acc = self._acc
        acc[:] = 0.0
        for _ in range(substeps):
            if self._smooth:
                self._linearize_coulomb(tau)
            mujoco.mj_step(m, d)
            if d.nefc:  # forces of this step's start state, acting over it
                acc += self.contact_torque()
        self.tau_c_last_step = acc / substeps
        # MuJoCo flags a non-finite or huge acceleration and resets the state: never continue
        if d.warning[_BADQACC].number or not math.isfinite(d.qpos.sum()):
            last = MUJOCO_WARNINGS[-1] if MUJOCO_WARNINGS else "state not finite"
            raise SimulationDiverged(f"MuJoCo diverged by t = {t_end:.6f} s: {last}")

    def truth(self) -> PlantTruth:
        """Mean contact torque of the last step; contacts of the current ``data``."""
        contacts = self.contacts()
        if not contacts:
            return PlantTruth(self.tau_c_last_step.copy(), 0, np.full(3, math.nan), np.zeros(3), 0)
        forces = np.array([c.force for c in contacts])
        weights = np.linalg.norm(forces, axis=1)
        points = np.array([c.point for c in contacts])
        point = weights @ points / weights.sum() if weights.sum() > 0 else np.full(3, math.nan)
        return PlantTruth(
            self.tau_c_last_step.copy(),
            max(c.link for c in contacts),
            point,
            forces.sum(axis=0),
            len(contacts),
        )
