"""Any serial arm from a URDF, through Pinocchio (implements ``RobotModel``).

What the observer needs, without numerical differentiation:

* ``M(q)`` — ``pin.crba`` (composite rigid body; includes ``model.armature`` on the
  diagonal, i.e. reflected rotor inertia), symmetrized from its upper triangle;
* ``α(q, q̇) = g(q) − C(q, q̇)ᵀ q̇`` (eq. 4, since ``Ṁ = C + Cᵀ``) from
  ``pin.computeCoriolisMatrix`` and ``pin.computeGeneralizedGravity``, plus the joint
  friction torque when a friction model is given (it enters ``ṗ`` like ``α``).

These Pinocchio calls are the reference. :meth:`PinocchioModel.native` gives the same terms
from the native core (one O(n) Newton–Euler pass, no n×n matrix; ``core.native``), which the
observer and the batch residual use when it is built.

Joints can be locked at a reference value (e.g. gripper fingers): the reduced model is
``pin.buildReducedModel`` and every array here is in the reduced (unlocked) joint space.
Units: SI (rad, m, kg, N·m).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from sensorless.core import native
from sensorless.core.model import FloatArray, as_shaped, check_scalar
from sensorless.core.urdf import MeshNotFound, package_dirs, urdf_xml


@dataclass(frozen=True)
class JointFriction:
    """Per-joint friction [N·m]::

        τ_f = s (F_v q̇ + (F_c + F_l |g(q)| + F_s exp(−(q̇/v_st)²)) tanh(q̇ / v_s) + τ_0)

    Gear friction grows with the transmitted torque; the gravity load ``|g_i(q)|`` is the
    part of it known without acceleration, so the Coulomb level rises by ``F_l`` per N·m of
    it (a joint reversing under 143 N·m of load holds more than one reversing unloaded).
    The Stribeck term ``F_s`` raises the level near zero speed (static friction above
    Coulomb), over a velocity width ``v_st``; ``τ_0`` makes the two directions' levels differ
    (an asymmetric Coulomb friction, or a torque-sensing offset).

    Attributes
    ----------
    viscous : (n,) — ``F_v`` [N·m·s/rad], >= 0
    coulomb : (n,) — ``F_c`` [N·m], >= 0
    offset : (n,), optional — ``τ_0`` [N·m] (default 0)
    smooth_velocity : float — ``v_s`` [rad/s], width of the smooth sign, > 0
    load : (n,), optional — ``F_l`` [-], >= 0 (default 0: no load dependence)
    scale : (n,), optional — ``s`` [-], > 0 (default 1)
    stribeck : (n,), optional — ``F_s`` [N·m], >= 0 (default 0: no Stribeck term)
    stribeck_velocity : (n,), optional — ``v_st`` [rad/s], > 0 (needed with ``stribeck``)
    """

    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]
    offset: tuple[float, ...] = ()
    smooth_velocity: float = 0.01
    load: tuple[float, ...] = ()
    scale: tuple[float, ...] = ()
    stribeck: tuple[float, ...] = ()
    stribeck_velocity: tuple[float, ...] = ()
    _fv: FloatArray = field(init=False, repr=False, compare=False)
    _fc: FloatArray = field(init=False, repr=False, compare=False)
    _off: FloatArray = field(init=False, repr=False, compare=False)
    _fl: FloatArray | None = field(init=False, repr=False, compare=False)
    _fs: FloatArray | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.viscous)
        for name in ("coulomb", "offset", "load", "scale", "stribeck", "stribeck_velocity"):
            values = getattr(self, name)
            if (values or name == "coulomb") and len(values) != n:
                raise ValueError(
                    f"JointFriction.{name} has {len(values)} entries and JointFriction.viscous"
                    f" {n}: one per joint in each"
                )
        if any(not (v >= 0) for v in self.viscous + self.coulomb + self.load):
            raise ValueError("JointFriction.viscous, .coulomb and .load must be >= 0")
        if any(not (v > 0 and math.isfinite(v)) for v in self.scale):
            raise ValueError(f"JointFriction.scale must be > 0, got {list(self.scale)}")
        if any(not (v >= 0 and math.isfinite(v)) for v in self.stribeck):
            raise ValueError(f"JointFriction.stribeck must be >= 0, got {list(self.stribeck)}")
        if bool(self.stribeck) != bool(self.stribeck_velocity):
            raise ValueError(
                "JointFriction.stribeck and .stribeck_velocity go together: give both or neither"
            )
        if any(not (v > 0 and math.isfinite(v)) for v in self.stribeck_velocity):
            raise ValueError(
                f"JointFriction.stribeck_velocity must be > 0 rad/s, got"
                f" {list(self.stribeck_velocity)}"
            )
        check_scalar("JointFriction.smooth_velocity", self.smooth_velocity, "rad/s")
        # the coefficient arrays, built once (the torque is evaluated every sample)
        s = np.asarray(self.scale, dtype=float) if self.scale else np.ones(n)
        object.__setattr__(self, "_fv", s * np.asarray(self.viscous, dtype=float))
        object.__setattr__(self, "_fc", s * np.asarray(self.coulomb, dtype=float))
        object.__setattr__(self, "_off", s * np.asarray(self.offset or np.zeros(n), dtype=float))
        fl = s * np.asarray(self.load, dtype=float) if any(self.load) else None
        object.__setattr__(self, "_fl", fl)
        fs = s * np.asarray(self.stribeck, dtype=float) if any(self.stribeck) else None
        object.__setattr__(self, "_fs", fs)

    @property
    def load_dependent(self) -> bool:
        """Whether the torque depends on the gravity load (then :meth:`torque` needs it)."""
        return self._fl is not None

    def torque(self, qd: FloatArray, gravity: FloatArray | None = None) -> FloatArray:
        """Friction torque ``(n,)`` or ``(N, n)`` [N·m] at joint velocity ``qd`` [rad/s] of the
        same shape, with the gravity torque ``gravity`` = ``g(q)`` [N·m] (same shape; needed
        only if :attr:`load_dependent`)."""
        level = self._fc
        if self._fl is not None:
            if gravity is None:
                raise ValueError("a load-dependent friction needs g(q)")
            level = level + self._fl * np.abs(gravity)
        if self._fs is not None:
            vst = np.asarray(self.stribeck_velocity, dtype=float)
            level = level + self._fs * np.exp(-((qd / vst) ** 2))
        return self._fv * qd + level * np.tanh(qd / self.smooth_velocity) + self._off

    def scaled(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``s F_v``, ``s F_c``, ``s F_l``, ``s τ_0`` and ``s F_s``, each (n,): the law's
        coefficients as it applies them (a plant that realizes the law term by term needs
        them); zeros for a term the law lacks."""
        zero = np.zeros_like(self._fv)
        fl = self._fl if self._fl is not None else zero
        fs = self._fs if self._fs is not None else zero
        return self._fv.copy(), self._fc.copy(), fl.copy(), self._off.copy(), fs.copy()

    @property
    def coulomb_level(self) -> FloatArray:
        """``s F_c`` (n,) [N·m]: the scaled Coulomb level without load, the stiction band's
        scale in the thresholds (their load term carries the rest; the Stribeck term, which
        the model itself holds near zero speed, is not in it)."""
        return self._fc


def inertia_problem(inertia: pin.Inertia, tol: float = 1e-4) -> str | None:
    """What makes a body inertia unphysical, or None: mass < 0 or not finite, a rotational
    inertia about the centre of mass that is not symmetric positive semi-definite or breaks
    the triangle inequality of its principal moments (``I1 + I2 >= I3``: no mass
    distribution has less); ``tol`` relative to the largest moment: identified parameters
    sit on that boundary to their precision (the UR10e's by 2e-6), a wrong sign is far off."""
    m = float(inertia.mass)
    I_c = np.asarray(inertia.inertia, dtype=float)
    if not (math.isfinite(m) and m >= 0.0) or not np.all(np.isfinite(I_c)):
        return f"mass {m!r} kg must be finite and >= 0"
    if np.max(np.abs(I_c - I_c.T)) > tol * max(1.0, np.max(np.abs(I_c))):
        return f"rotational inertia is not symmetric: {I_c.tolist()}"
    eig = np.linalg.eigvalsh(I_c)
    scale = max(float(np.max(np.abs(eig))), 1e-300)
    floor = 1e-12  # kg·m²: rounding of a point mass moved to its centre of mass
    if eig[0] < -(tol * scale + floor):
        return (
            f"rotational inertia about the centre of mass has a negative principal moment"
            f" ({eig[0]:.6g} kg·m²; moments {np.round(eig, 9).tolist()}): not positive"
            " semi-definite"
        )
    if eig[0] + eig[1] < eig[2] - (tol * scale + floor):
        return (
            f"principal moments {np.round(eig, 9).tolist()} kg·m² about the centre of mass"
            " break the triangle inequality I1 + I2 >= I3: no mass distribution has them"
        )
    if m == 0.0 and eig[2] > floor:
        return "a massless body cannot have rotational inertia"
    return None


def inertia_from_standard(standard: Sequence[float]) -> pin.Inertia:
    """Pinocchio inertia from ``[I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, m c_x, m c_y, m c_z, m]``
    (joint frame, inertia about the frame origin). Pinocchio's dynamic-parameter vector is
    ``[m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` about the same origin: only the order
    differs, and Pinocchio moves the inertia to the centre of mass itself."""
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz, mx, my, mz, m = (float(v) for v in standard)
    if not m > 0:
        raise ValueError(f"link mass must be > 0 kg, got {m!r}")
    inertia = pin.Inertia.FromDynamicParameters(
        np.array([m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz])
    )
    problem = inertia_problem(inertia)
    if problem:
        raise ValueError(problem)
    return inertia


class PinocchioModel(native.NativeTwin):
    """Rigid-body dynamics of a URDF arm.

    Parameters
    ----------
    urdf : path to the URDF file
    locked_joints : mapping joint name → locked value [rad or m]; those joints are removed
    armature : (n,) rotor inertia reflected to each unlocked joint [kg·m²], or None
    friction : JointFriction or None — folded into :meth:`alpha`
    gravity : (3,) gravity in the base frame [m/s²]

    A model does not change after construction: :meth:`with_friction`,
    :meth:`with_link_inertias` and :meth:`with_payload` return new ones. So the native
    dynamics it hands out (:meth:`native`) stay its own, and an observer or levels built on
    it never has to follow it.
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
        self._xml = urdf_xml(path)  # continuous joints as revolute (one q per joint)
        full = pin.buildModelFromXML(self._xml)
        locked = dict(locked_joints or {})
        if locked:
            ids = []
            q_ref = pin.neutral(full)
            for name, value in locked.items():
                if not full.existJointName(name):
                    raise ValueError(f"locked joint {name!r} is not in {path.name}")
                jid = full.getJointId(name)
                ids.append(jid)
                iq = full.joints[jid].idx_q
                lo, hi = float(full.lowerPositionLimit[iq]), float(full.upperPositionLimit[iq])
                bounded = hi > lo and max(abs(lo), abs(hi)) < 1e8  # continuous: ±1e9
                if not math.isfinite(value) or (bounded and not lo <= value <= hi):
                    raise ValueError(
                        f"locked joint {name!r} = {value!r} is outside its URDF limits"
                        f" [{lo:g}, {hi:g}]"
                    )
                q_ref[iq] = value
            full = pin.buildReducedModel(full, ids, q_ref)
        self.model = full
        self.urdf = path
        self.package_dirs = package_dirs(path)
        self._geometry: Any = None
        if self.model.nq != self.model.nv:
            raise ValueError(
                "only revolute/prismatic chains are supported:"
                f" nq={self.model.nq} != nv={self.model.nv}"
            )
        n = self.model.nv
        if n == 0:
            raise ValueError(
                f"{path.name}: has no joint left to move"
                + (f" (locked: {', '.join(locked)})" if locked else "")
                + ": the observer needs at least one revolute or prismatic joint"
            )
        if armature is not None:
            arm = np.asarray(armature, dtype=float)
            if arm.shape != (n,) or np.any(~(arm >= 0)):
                raise ValueError(f"armature must be {n} values >= 0 kg·m², got {arm.tolist()}")
            self.model.armature = arm
        self._friction = self._checked_friction(friction)
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity must be 3 finite numbers [m/s²], got {gravity!r}")
        self.model.gravity.linear = g
        self.data = self.model.createData()
        self.joint_names = tuple(self.model.names[1:])
        for jid, name in enumerate(self.joint_names, start=1):
            problem = inertia_problem(self.model.inertias[jid])
            if problem:
                raise ValueError(f"{path.name}: the body moved by joint {name!r}: {problem}")
        # Some Pinocchio versions fill only the upper triangle in crba: detect it once.
        probe = pin.crba(self.model, self.data, 0.1 * np.arange(1.0, n + 1.0)).copy()
        self._crba_full = bool(np.array_equal(probe, probe.T))
        self._lower = np.tril_indices(n, -1)
        self._m0: tuple[pin.Model, pin.Data] | None = None
        self._zero_v = np.zeros(n)
        problem = self._mass_matrix_problem()
        if problem:
            raise ValueError(f"{path.name}: {problem}")
        self._choose_engine()

    @property
    def n(self) -> int:
        """Number of (unlocked) joints."""
        return int(self.model.nv)

    @property
    def friction(self) -> JointFriction | None:
        """The joint friction folded into :meth:`alpha` (``None``: none)."""
        return self._friction

    def _checked_friction(self, friction: JointFriction | None) -> JointFriction | None:
        n = self.model.nv
        if friction is not None and len(friction.viscous) != n:
            raise ValueError(
                f"friction must have {n} entries (unlocked joints), got {len(friction.viscous)}"
            )
        return friction

    # ------------------------------------------- new models (a model never changes)
    def _copy(self) -> PinocchioModel:
        """A model with its own Pinocchio model and data, to be finished by a ``with_*``
        method (which then chooses its engine)."""
        new = object.__new__(PinocchioModel)  # not copy.copy: it would choose an engine
        new.__dict__.update(self.__dict__)
        new.model = pin.Model(self.model)
        new.data = new.model.createData()
        new._m0 = None
        new._geometry = None
        return new

    def with_friction(self, friction: JointFriction | None) -> PinocchioModel:
        """This model with another joint friction (``None``: none)."""
        new = self._copy()
        new._friction = new._checked_friction(friction)
        new._choose_engine()
        return new

    def with_link_inertias(self, inertias: Mapping[str, pin.Inertia]) -> PinocchioModel:
        """This model with the inertia of the bodies moved by the named joints replaced (e.g.
        identified parameters instead of the URDF's); ``ValueError`` naming an unknown joint
        or an unphysical inertia."""
        new = self._copy()
        new._set_link_inertias(inertias)
        new._choose_engine()
        return new

    def with_payload(
        self,
        link: str,
        mass: float,
        com: Sequence[float],
        inertia: Sequence[float] | None = None,
    ) -> PinocchioModel:
        """This model with a rigid payload (a tool, a gripped part) on URDF ``link``: ``mass``
        [kg] > 0, centre of mass ``com`` (3,) [m] in the link's frame, rotational inertia about
        it ``inertia`` = ``[I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]`` [kg·m²] in the link's axes
        (default: a point mass). It adds to the body of the joint that moves the link, moved
        there through the link's placement; ``ValueError`` naming what is wrong."""
        new = self._copy()
        new._add_payload(link, mass, com, inertia)
        new._choose_engine()
        return new

    def M(self, q: FloatArray) -> FloatArray:
        """Inertia matrix ``(n, n)`` [kg·m²] (crba, armature included)."""
        q = as_shaped("q", q, self.n)
        M = np.asarray(pin.crba(self.model, self.data, q).copy(), dtype=float)
        if not self._crba_full:
            M[self._lower] = M.T[self._lower]
        return M

    def momentum(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``p = M(q) q̇`` ``(n,)`` [N·m·s]: one RNEA pass on the gravity-free copy (with
        ``q̇ = 0`` and ``q̈ = v`` RNEA returns ``M v``), no matrix formed."""
        q = as_shaped("q", q, self.n)
        qd = as_shaped("qd", qd, self.n)
        m0, d0 = self.without_gravity()
        return np.asarray(pin.rnea(m0, d0, q, self._zero_v, qd).copy(), dtype=float)

    def C(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Coriolis matrix ``(n, n)`` [kg·m²/s] with ``Ṁ − 2C`` skew-symmetric."""
        q = as_shaped("q", q, self.n)
        qd = as_shaped("qd", qd, self.n)
        return np.asarray(
            pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy(), dtype=float
        )

    def g(self, q: FloatArray) -> FloatArray:
        """Generalized gravity ``(n,)`` [N·m]."""
        q = as_shaped("q", q, self.n)
        return np.asarray(
            pin.computeGeneralizedGravity(self.model, self.data, q).copy(), dtype=float
        )

    def nle(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``C(q, q̇) q̇ + g(q)`` ``(n,)`` [N·m] (``pin.nonLinearEffects``, one RNEA pass;
        rigid body only: the friction model is not in it)."""
        q = as_shaped("q", q, self.n)
        qd = as_shaped("qd", qd, self.n)
        return np.asarray(pin.nonLinearEffects(self.model, self.data, q, qd).copy(), dtype=float)

    def alpha(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``α = g − Cᵀ q̇ (+ τ_friction(q̇))`` ``(n,)`` [N·m], eq. (4)."""
        q = as_shaped("q", q, self.n)
        qd = as_shaped("qd", qd, self.n)
        C = np.asarray(pin.computeCoriolisMatrix(self.model, self.data, q, qd), dtype=float)
        g = np.asarray(pin.computeGeneralizedGravity(self.model, self.data, q), dtype=float)
        a = g - C.T @ qd
        if self.friction is not None:
            a = a + self.friction.torque(qd, g)
        return a

    def _set_link_inertias(self, inertias: Mapping[str, pin.Inertia]) -> None:
        """:meth:`with_link_inertias` on this (new) model."""
        for name, inertia in inertias.items():
            if name not in self.joint_names:
                raise ValueError(f"joint {name!r} is not an unlocked joint of the model")
            problem = inertia_problem(inertia)
            if problem:
                raise ValueError(f"the inertia given for joint {name!r}: {problem}")
        self._set_body_inertias(
            {self.model.getJointId(name): inertia for name, inertia in inertias.items()}
        )

    def _set_body_inertias(self, inertias: Mapping[int, pin.Inertia]) -> None:
        """Set the inertias of the bodies of joints (by id); if ``M(q)`` is then not positive
        definite, put the old ones back and raise ``ValueError`` saying so."""
        old = {jid: self.model.inertias[jid] for jid in inertias}
        for jid, inertia in inertias.items():
            self.model.inertias[jid] = inertia
        self.data = self.model.createData()
        self._m0 = None
        problem = self._mass_matrix_problem()
        if problem:
            for jid, inertia in old.items():  # leave the model as it was
                self.model.inertias[jid] = inertia
            self.data = self.model.createData()
            raise ValueError(problem)

    def _add_payload(
        self,
        link: str,
        mass: float,
        com: Sequence[float],
        inertia: Sequence[float] | None = None,
    ) -> None:
        """:meth:`with_payload` on this (new) model."""
        fid = self.frame_id(link)
        frame = self.model.frames[fid]
        jid = int(frame.parentJoint)
        if jid == 0:
            raise ValueError(f"payload link {link!r} is fixed to the base: no joint carries it")
        c = np.asarray(com, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"payload com must be 3 finite numbers [m], got {list(com)!r}")
        if not (math.isfinite(mass) and mass > 0):
            raise ValueError(f"payload mass must be > 0 kg, got {mass!r}")
        I6 = np.zeros(6) if inertia is None else np.asarray(inertia, dtype=float)
        if I6.shape != (6,) or not np.all(np.isfinite(I6)):
            raise ValueError(f"payload inertia must be 6 finite numbers [kg·m²], got {inertia!r}")
        Ixx, Ixy, Ixz, Iyy, Iyz, Izz = I6
        I_c = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
        body = pin.Inertia(float(mass), c, I_c)
        problem = inertia_problem(body)
        if problem:
            raise ValueError(f"payload on {link!r}: {problem}")
        self._set_body_inertias({jid: self.model.inertias[jid] + frame.placement.act(body)})

    def _mass_matrix_problem(self) -> str | None:
        """Whether ``M(q)`` is positive definite at a few configurations (zero, and two
        fixed pseudo-random ones inside the limits), else what is wrong."""
        lo, hi = self.position_limits
        lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
        rng = np.random.default_rng(0)
        for q in (np.clip(np.zeros(self.n), lo, hi), *(rng.uniform(lo, hi) for _ in range(2))):
            M = pin.crba(self.model, self.data, q)
            M = np.triu(M) + np.triu(M, 1).T
            eig = np.linalg.eigvalsh(M)
            if not eig[0] > 1e-12 * max(1.0, abs(eig[-1])):
                return (
                    f"M(q) is not positive definite at q = {np.round(q, 3).tolist()} rad"
                    f" (smallest eigenvalue {eig[0]:.3g} kg·m²): the inertias are not physical"
                )
        return None

    def without_gravity(self) -> tuple[pin.Model, pin.Data]:
        """A copy of the Pinocchio model and data without gravity, made once: one RNEA pass
        with ``q̇ = 0, q̈ = v`` on it is ``M(q) v``."""
        if self._m0 is None:
            m0 = pin.Model(self.model)
            m0.gravity.linear = np.zeros(3)
            self._m0 = (m0, m0.createData())
        return self._m0

    def _choose_engine(self) -> None:
        """The one place the engine is chosen, once per model (a model never changes: a
        payload is a new model): the native core's dynamics (``sensorless._native.
        ArmDynamics``: ``terms(q, qd) -> (p, α, g)`` with friction, and the batch calls)
        when it is available (:func:`sensorless.core.native.unavailable_reason`), built
        against the Pinocchio loaded, and covers every joint (revolute and prismatic);
        else the Pinocchio calls, with :attr:`native_problem` saying why."""
        self._native: Any = None
        self.native_problem = ""
        ext = native.module()
        if ext is None:
            self.native_problem = native.unavailable_reason()
            return
        if ext.pinocchio_version != pin.__version__:
            self.native_problem = (
                f"the native core was built against Pinocchio {ext.pinocchio_version}, this"
                f" process runs {pin.__version__}: reinstall sensorless"
            )
            return
        try:
            dyn = ext.ArmDynamics.from_serialized(self.model.saveToString())
        except ValueError as exc:  # a joint the native pass does not cover: Python path
            self.native_problem = str(exc)
            return
        f = self.friction
        if f is not None:
            dyn.set_friction(
                list(f.viscous), list(f.coulomb), list(f.offset) or [0.0] * self.n,
                f.smooth_velocity, list(f.load), list(f.scale), list(f.stribeck),
                list(f.stribeck_velocity),
            )  # fmt: skip
        self._native = dyn

    def momentum_and_alpha_batch(
        self, q: FloatArray, qd: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """``p = M q̇`` and ``α``, each ``(N, n)`` (see :meth:`batch_terms`)."""
        p, a, _ = self.batch_terms(q, qd)
        return p, a

    def batch_terms(
        self, q: FloatArray, qd: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``p = M q̇`` [N·m·s] and ``α`` [N·m], each ``(N, n)``, for ``q``, ``qd`` ``(N, n)``:
        the Pinocchio calls of :meth:`M` and :meth:`alpha` in one tight loop, friction
        added for all samples at once; and the gravity torque ``g(q)`` ``(N, n)`` [N·m] the
        loop computes on the way. The native core's pass when it is built."""
        dyn = self.native()
        if dyn is not None:
            q = np.ascontiguousarray(q, dtype=float)
            qd = np.ascontiguousarray(qd, dtype=float)
            return tuple(dyn.terms_batch(q, qd))
        m, d = self.model, self.data
        m0, d0 = self.without_gravity()
        rnea, coriolis = pin.rnea, pin.computeCoriolisMatrix
        gravity = pin.computeGeneralizedGravity
        N = len(q)
        p, a = np.empty((N, self.n)), np.empty((N, self.n))
        g = np.empty((N, self.n))
        zero = np.zeros(self.n)
        for k in range(N):
            qk, vk = q[k], qd[k]
            p[k] = rnea(m0, d0, qk, zero, vk)  # zero gravity, q̇ = 0, q̈ = v: exactly M(q) v
            g[k] = gravity(m, d, qk)
            a[k] = g[k] - vk @ coriolis(m, d, qk, vk)  # vᵀC = (Cᵀ v)ᵀ
        if self.friction is not None:
            a += self.friction.torque(qd, g)
        return p, a, g

    def frame_id(self, frame: str) -> int:
        """Index of a URDF link/frame name; ``ValueError`` naming it if absent."""
        if not self.model.existFrame(frame):
            raise ValueError(f"frame {frame!r} is not in the model")
        return int(self.model.getFrameId(frame))

    @property
    def effort_limit(self) -> FloatArray:
        """URDF effort limits ``(n,)`` [N·m or N]; ``inf`` where the URDF gives none (0)."""
        lim = np.asarray(self.model.effortLimit, dtype=float).copy()
        lim[~(lim > 0)] = np.inf
        return lim

    @property
    def velocity_limit(self) -> FloatArray:
        """URDF velocity limits ``(n,)`` [rad/s or m/s]; ``inf`` where none (0)."""
        lim = np.asarray(self.model.velocityLimit, dtype=float).copy()
        lim[~(lim > 0)] = np.inf
        return lim

    @property
    def position_limits(self) -> tuple[FloatArray, FloatArray]:
        """URDF position limits ``(lower, upper)``, each ``(n,)`` [rad or m]; ``∓inf`` for
        continuous joints (and where the URDF gives none)."""
        lo = np.asarray(self.model.lowerPositionLimit, dtype=float).copy()
        hi = np.asarray(self.model.upperPositionLimit, dtype=float).copy()
        none = ~(hi > lo) | (np.abs(lo) >= 1e8) | (np.abs(hi) >= 1e8)
        lo[none], hi[none] = -np.inf, np.inf
        return lo, hi

    def collision_geometry(self) -> Any:
        """The URDF's collision shapes as a ``pin.GeometryModel`` (meshes loaded from the
        package folders of :mod:`sensorless.core.urdf`), read once."""
        if self._geometry is None:
            try:
                self._geometry = pin.buildGeomFromUrdfString(
                    self.model,
                    self._xml,
                    pin.GeometryType.COLLISION,
                    package_dirs=[str(d) for d in self.package_dirs],
                )
            except ValueError as exc:  # Pinocchio names the mesh it could not find
                raise MeshNotFound(f"{self.urdf.name}: {exc}") from exc
        return self._geometry

    def joint_placement(self, q: FloatArray, joint: str) -> pin.SE3:
        """World placement ``oMi`` of joint ``joint`` at ``q`` (n,) [rad] (a copy)."""
        if joint not in self.joint_names:
            raise ValueError(f"unknown joint {joint!r}; joints: {', '.join(self.joint_names)}")
        pin.forwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMi[self.model.getJointId(joint)])

    def point_jacobian(self, q: FloatArray, frame: str, point: FloatArray) -> FloatArray:
        """Linear Jacobian ``(3, n)`` [m/rad] of a point fixed to ``frame``.

        ``point`` ``(3,)`` [m] is expressed in ``frame``; the velocity is in the base frame.
        """
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        J = np.asarray(
            pin.computeFrameJacobian(
                self.model, self.data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ),
            dtype=float,
        )
        R = self.data.oMf[fid].rotation
        r = R @ np.asarray(point, dtype=float)
        # v_p = v_o + ω × r  →  J_p = J_v − [r]_× J_ω
        return J[:3] - np.cross(r, J[3:].T).T

    def point_position(self, q: FloatArray, frame: str, point: FloatArray) -> FloatArray:
        """Base-frame position ``(3,)`` [m] of ``point`` ``(3,)`` [m] given in ``frame``."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.asarray(self.data.oMf[fid].act(np.asarray(point, dtype=float)), dtype=float)
