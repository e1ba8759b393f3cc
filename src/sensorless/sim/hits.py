"""Where a hit happens, placed on the planned path (a scenario's ``[hit]`` table).

A study varies the hit — link, surface point, time, speed — as scenario keys; this module
turns them into an obstacle position, a move time and a duration, by kinematics alone (no
simulation: :mod:`sensorless.sim.generate` checks its hits in MuJoCo, at some hundred times
the cost). On the straight joint path ``q(s) = q0 + s (q_goal − q0)`` of
:class:`~sensorless.core.trajectory.StraightPath`, the configuration at a fraction ``u`` of
the move does not depend on the move time ``T``, and every point's velocity scales as
``1 / T``; so:

1. at ``u = hit.time``: ``q = q0 + s(u) Δq`` and, for the scenario's ``T``,
   ``q̇ = ṡ(u) Δq``;
2. the link's collision surface (:func:`~sensorless.core.surfaces.surface_candidates`,
   every 5 mm) gives each point's outward-normal speed ``v = −n · J q̇``; the points whose
   velocity is within 60° of the outward normal (``v >= ‖J q̇‖ / 2``: a hit, not a graze) are
   ranked by ``v``, fastest first; ``hit.point`` picks one
   (``floor(point × count)``), or, if it is not admissible, the next in that order (wrapping
   round to the fastest) whose sphere stays 5 mm clear
   (coal distances to the URDF's collision shapes) of the other links before the hit and
   over the next 5 % of the move, and which the point reaches first: before the hit, its
   own link stays at least half as far from the sphere as the point (32 configurations, 16
   of them over the last 10 % before the hit);
3. ``hit.speed > 0``: ``T ← T v / speed`` (then the point meets the sphere at ``speed``);
4. the sphere's centre goes ``radius + gap`` behind the point along its inward normal;
   ``hit.after > 0``: the duration becomes ``t_start + u T + after`` (whole control periods).

The resolved scenario's ``hit.point`` is the rank fraction of the point settled on (the
summary's ``hit_point_resolved``). The plant then decides what really touches: tracking
error, the sphere's size and other links make MuJoCo's contact (the summary's
``true_link``) the truth a study is scored on.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from sensorless.config import ConfigError
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.surfaces import SurfaceCandidates, candidate_jacobians, surface_candidates
from sensorless.core.trajectory import StraightPath
from sensorless.sim.obstacles import SphereObstacle

if TYPE_CHECKING:  # scenario imports this module to place its hit
    from sensorless.sim.scenario import Scenario

HEAD_ON = 0.5  # cos 60°: a point's velocity within 60° of its outward normal (a hit, not a graze)
MOVES_ALONG_NORMAL = 1e-3  # m/s at the scenario's move time: the point moves at all (the
# requested hit speed is reached by rescaling the move time; the generator asks at least
# min(--speed, generate.MIN_HIT_SPEED) within the move times it keeps to, generate.MOVE_TIME)
SPACING = 0.005  # m, candidate points on the hit link
SWEEP_MARGIN = 0.005  # m
SWEEP_FRACTION = 0.05  # of the move after the hit, checked for the other links
SWEEP_SAMPLES = 6
APPROACH_SAMPLES = 16  # configurations from the start of the move to the hit
MOVE_TIME_RANGE = (0.5, 20.0)  # s: a move time outside is refused


_Key = tuple[Path, tuple[tuple[str, float], ...], tuple[float, ...]]  # urdf, locked, gravity


@functools.lru_cache(maxsize=8)
def _model(key: _Key) -> PinocchioModel:
    """One model per process and robot: the hits of a study share it."""
    urdf, locked, gravity = key
    return PinocchioModel(urdf, dict(locked), gravity=gravity)


@functools.lru_cache(maxsize=64)
def _surface(key: _Key, joint: int, spacing: float) -> SurfaceCandidates | None:
    try:
        return surface_candidates(_model(key), None, joint, spacing)
    except ValueError:  # the joint moves no collision geometry
        return None


@dataclass(frozen=True)
class HitPlan:
    """Where ``[hit]`` puts its obstacle (module docstring): the sphere's ``center`` (3,) [m],
    the point settled on as a rank fraction ``point`` in [0, 1), its outward-normal speed
    ``speed`` [m/s] at the scenario's move time, and the move time ``move_time`` [s] that
    gives ``hit.speed`` (the scenario's own if ``hit.speed = 0``; not bounded here)."""

    center: tuple[float, float, float]
    point: float
    speed: float
    move_time: float


def plan_hit(scenario: Scenario) -> HitPlan:
    """The one hit placer: the obstacle of ``scenario``'s ``[hit]`` (module docstring, steps
    1–4); ``ConfigError`` naming ``hit.*`` if no point of the link can make that hit."""
    hit = scenario.hit
    assert hit is not None and scenario.urdf is not None  # checked by Scenario
    rob, motion, sim = scenario.robot, scenario.motion, scenario.simulation
    key: _Key = (scenario.urdf, tuple(sorted(rob.locked_joints.items())), tuple(rob.gravity))
    model = _model(key)
    cand = _surface(key, hit.link, SPACING)
    if cand is None:
        raise ConfigError(f"hit.link: joint {hit.link} moves no collision geometry")
    T = motion.move_time
    path = StraightPath(np.array(sim.q0), np.array(motion.q_goal), 0.0, T)

    def state(u: float) -> tuple[np.ndarray, np.ndarray]:
        """``q`` [rad] and ``q̇`` [rad/s] at fraction ``u`` of the move."""
        q, qd, _ = path.sample(u * T)
        return q, qd

    q, qd = state(hit.time)
    P, N, J = candidate_jacobians(model, q, cand)
    v = np.einsum("kij,j->ki", J, qd)  # point velocities [m/s]
    v_out = -np.einsum("ki,ki->k", v, N)  # along the outward normal [m/s]
    head_on = (v_out >= HEAD_ON * np.linalg.norm(v, axis=1)) & (v_out > MOVES_ALONG_NORMAL)
    order = [int(i) for i in np.argsort(-v_out, kind="stable") if head_on[i]]
    if not order:
        raise ConfigError(
            f"hit: no point of link {hit.link} moves into its outward normal within"
            f" {math.degrees(math.acos(HEAD_ON)):.0f}° at hit.time = {hit.time} of this move"
        )
    sphere = scenario.obstacles[hit.obstacle]
    assert isinstance(sphere, SphereObstacle)  # checked by Scenario
    radius = sphere.radius
    others, own = _swept(model, hit.link, state, hit.time)
    first = min(int(hit.point * len(order)), len(order) - 1)
    for rank in [*range(first, len(order)), *range(first)]:  # from the picked point on
        idx = order[rank]
        center = P[idx] - N[idx] * (radius + hit.gap)
        if not others.within(center, radius, SWEEP_MARGIN) and _first_to_arrive(
            cand.points[idx], own, center, radius
        ):
            break
    else:
        raise ConfigError(
            f"hit: every point of link {hit.link} that moves into an obstacle at hit.time ="
            f" {hit.time} has a link passing through the obstacle's place"
        )
    speed = float(v_out[idx])
    c = (float(center[0]), float(center[1]), float(center[2]))
    return HitPlan(c, rank / len(order), speed, T * speed / hit.speed if hit.speed > 0 else T)


def apply_hit(scenario: Scenario, plan: HitPlan) -> Scenario:
    """``scenario`` with ``plan``'s obstacle, move time and (``hit.after > 0``) duration."""
    hit, motion, sim = scenario.hit, scenario.motion, scenario.simulation
    assert hit is not None
    obstacles = list(scenario.obstacles)
    sphere = obstacles[hit.obstacle]
    assert isinstance(sphere, SphereObstacle)  # checked by Scenario
    obstacles[hit.obstacle] = dataclasses.replace(sphere, center=plan.center)
    if hit.after > 0:
        Ts = sim.control_period
        duration = math.ceil((motion.t_start + hit.time * plan.move_time + hit.after) / Ts) * Ts
        sim = dataclasses.replace(sim, duration=round(duration, 9))
    return dataclasses.replace(
        scenario,
        hit=dataclasses.replace(hit, point=plan.point),  # the point settled on
        obstacles=tuple(obstacles),
        motion=dataclasses.replace(motion, move_time=plan.move_time),
        simulation=sim,
    )


def resolve_hit(scenario: Scenario) -> Scenario:
    """``scenario`` with its ``[hit]`` obstacle placed, move time and duration set (module
    docstring); ``ConfigError`` naming ``hit.*`` if no point of the link can make that hit,
    or if the move time it needs is outside :data:`MOVE_TIME_RANGE`."""
    hit = scenario.hit
    if hit is None:
        return scenario
    plan = plan_hit(scenario)
    if not MOVE_TIME_RANGE[0] <= plan.move_time <= MOVE_TIME_RANGE[1]:
        raise ConfigError(
            f"hit.speed = {hit.speed} m/s needs a move time of {plan.move_time:.3g} s for this"
            f" point ({plan.speed:.3g} m/s at {scenario.motion.move_time} s), outside"
            f" {MOVE_TIME_RANGE} s"
        )
    return apply_hit(scenario, plan)


class Shapes:
    """Collision shapes placed in the world (coal), with their bounding spheres: a distance
    query calls coal only for the shapes whose bounding sphere is near."""

    def __init__(self) -> None:
        self.items: list[tuple[Any, Any]] = []
        self._spheres: list[tuple[float, float, float, float]] = []  # centre (3,), radius [m]

    def add(self, geometry: Any, M: Any) -> None:
        """``geometry`` (a coal shape) at placement ``M`` (a ``pin.SE3``)."""
        geometry.computeLocalAABB()
        self.items.append((geometry, coal.Transform3s(M.rotation, M.translation)))
        x, y, z = (float(v) for v in M.rotation @ np.asarray(geometry.aabb_center) + M.translation)
        self._spheres.append((x, y, z, float(geometry.aabb_radius)))
        self.__dict__.pop("_bounds", None)  # the arrays below are of the shapes added so far

    @functools.cached_property
    def _bounds(self) -> np.ndarray:
        """Bounding spheres ``(k, 4)``: centre [m], radius [m]."""
        return np.asarray(self._spheres, dtype=float).reshape(-1, 4)

    def within(self, center: np.ndarray, radius: float, limit: float) -> bool:
        """Whether a sphere of ``radius`` [m] at ``center`` (3,) comes closer than ``limit``
        [m] to some shape."""
        if not self.items:
            return False
        c, r = self._bounds[:, :3], self._bounds[:, 3]
        bound = np.linalg.norm(c - center, axis=1) - r
        near = np.flatnonzero(bound - radius < limit)
        ball, at = coal.Sphere(radius), coal.Transform3s(np.eye(3), center)
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        for i in near.tolist():
            g, T = self.items[i]
            if coal.distance(ball, at, g, T, req, res) < limit:
                return True
        return False


def _swept(
    model: PinocchioModel,
    link: int,
    state: Callable[[float], tuple[np.ndarray, np.ndarray]],
    u: float,
) -> tuple[Shapes, list[tuple[pin.SE3, Shapes]]]:
    """What the obstacle must stay clear of: the other links' collision shapes from the
    start of the move to ``u`` and over the 5 % of the move after it; and, per
    configuration before ``u``, the hit link's joint placement ``oMi`` and its own shapes
    (:func:`_first_to_arrive`)."""
    geom = model.collision_geometry()
    gdata = pin.GeometryData(geom)
    before = np.r_[np.linspace(0.0, u, APPROACH_SAMPLES, endpoint=False),
                   np.linspace(0.9 * u, u, APPROACH_SAMPLES, endpoint=False)]  # fmt: skip
    after = np.linspace(u, min(u + SWEEP_FRACTION, 1.0), SWEEP_SAMPLES)
    others = Shapes()
    own: list[tuple[pin.SE3, Shapes]] = []
    for v in [*before, *after]:
        q = state(float(v))[0]
        pin.updateGeometryPlacements(model.model, model.data, geom, gdata, q)
        mine = Shapes()
        for i, o in enumerate(geom.geometryObjects):
            if o.parentJoint == link:
                mine.add(o.geometry, gdata.oMg[i])
            elif o.parentJoint != 0:
                others.add(o.geometry, gdata.oMg[i])
        if v < u:  # the link's joint placement, computed with the shapes' placements
            own.append((pin.SE3(model.data.oMi[link]), mine))
    return others, own


def _first_to_arrive(
    point: np.ndarray,
    own: list[tuple[pin.SE3, Shapes]],
    center: np.ndarray,
    radius: float,
) -> bool:
    """Whether, at every configuration before the hit, the hit link's shapes stay at least
    half as far from the sphere as the chosen ``point`` (3,) [m, in the link's joint frame]
    is: the point, not another part of its link, arrives first."""
    for oMi, shapes in own:
        ahead = float(np.linalg.norm(oMi.act(point) - center)) - radius
        if shapes.within(center, radius, 0.5 * ahead):
            return False
    return True
