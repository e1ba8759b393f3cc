"""A runnable collision scenario for any serial arm from its URDF (``sensorless scenario new``).

1. The robot: the URDF's unlocked joints; prismatic joints (grippers) are locked at 0 (or at
   the nearest end of their range).
2. The motion: a quintic joint move from a configuration drawn from ``seed`` inside the middle
   60 % of each joint's range (continuous joints: ±0.6π) by at most 1 rad per joint (a reach,
   not a full turn), at rest at both ends.
3. The free motion is simulated in MuJoCo with the obstacle out of reach: its residual sets
   the thresholds (3 × its largest value per joint, at least 0.1 % of the joint's effort
   limit and 0.01 N·m: model-exact sensing leaves only the integrator's error).
4. The hit: at half the move (peak speed; else 35, 65, 20, 80 %), the point of the chosen
   link's collision surface that moves fastest along its outward normal; the move is rescaled
   in time so that this point meets the obstacle at ``speed`` [m/s]; a compliant sphere is put
   1 mm ahead of it, where no other link passes in the 80 ms that follow, and the hit is
   checked in MuJoCo (the chosen link must be the one that touches first).

Self-collision is not checked: the MuJoCo plant does not model it (robot geoms collide with
obstacles only).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from sensorless.config import ConfigError
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.surfaces import (
    SurfaceCandidates,
    candidate_jacobians,
    joint_placements,
    surface_candidates,
)
from sensorless.sim.obstacles import SphereObstacle
from sensorless.sim.runner import RunLog, run
from sensorless.sim.scenario import Scenario, scenario_from_dict

RADIUS, STIFFNESS, DAMPING, MASS = 0.05, 1000.0, 20.0, 0.5  # m, N/m, N·s/m, kg
MIN_NORMAL_SPEED = 0.1  # m/s: a collision, not a touch
ATTEMPTS = 6  # motions drawn from the seed before giving up
FRACTIONS = (0.5, 0.35, 0.65, 0.2, 0.8)  # of the move: when the hit is sought
GAP = 0.001  # m, the sphere sits this far ahead of the point
MAX_TRIALS = 4  # simulated checks per hit time before the next one is tried
OMEGA = 20.0  # rad/s, computed-torque bandwidth: Kp = ω², Kd = 2ω (critically damped)
K_OBSERVER = 500.0  # 1/s: eq. (7) bandwidth 80 Hz, fast enough for a 5 ms detection
FAR = (10.0, 10.0, 10.0)  # m, where the obstacle of the free motion sits
MAX_STEP = 1.0  # rad, largest joint displacement of the move (a reach, not a full turn)


@dataclass(frozen=True)
class Placement:
    """A sphere ``center`` (3,) [m] for a hit of ``link`` at normal speed ``speed`` [m/s],
    sought at ``t_hit`` [s] and found by MuJoCo at ``onset`` [s]."""

    link: int
    center: tuple[float, float, float]
    speed: float
    t_hit: float
    onset: float


def place_obstacle(
    free: Scenario,
    model: PinocchioModel,
    log: RunLog,
    link: int,
    fraction: float,
    surfaces: dict[int, SurfaceCandidates],
    spacing: float = 0.005,
) -> Placement | None:
    """A sphere that ``link`` (1-based joint) runs into at ``fraction`` of ``free``'s move
    (module docstring, step 4), or None."""
    motion = free.motion
    t_hit = motion.t_start + fraction * motion.move_time
    k = round(t_hit / free.simulation.control_period)
    q, qd = log.q[k], log.qd[k]
    samples = range(0, min(k + 80, len(log.t)), 5)  # the path up to 80 ms after t_hit, 5 ms
    others = [c for j, c in surfaces.items() if j != link]
    swept = _Sweep(model, log.q[samples], others, RADIUS + 0.005)
    cand = surface_candidates(model, free.urdf, link, spacing=spacing)
    P, N, J = candidate_jacobians(model, q, cand)
    v_out = -np.einsum("kij,j,ki->k", J, qd, N)  # speed along the outward normal
    trials = 0
    for idx in np.argsort(-v_out)[:400]:
        if v_out[idx] < MIN_NORMAL_SPEED or trials == MAX_TRIALS:
            return None
        center = P[idx] - N[idx] * (RADIUS + GAP)
        if swept.near(center):
            continue  # another link passes through the sphere
        sphere = SphereObstacle(tuple(center), RADIUS, STIFFNESS, DAMPING, MASS)
        trials += 1  # each check is a simulation up to just after the hit
        until = round(t_hit + 0.1, 3)
        short = dataclasses.replace(free.simulation, duration=until)
        L = run(dataclasses.replace(free, obstacles=(sphere,), simulation=short)).log
        hit = np.flatnonzero(L.contact_link)
        if hit.size and L.contact_link[hit[0]] == link:
            c = (float(center[0]), float(center[1]), float(center[2]))
            return Placement(link, c, float(v_out[idx]), t_hit, float(L.t[hit[0]]))
    return None


class _Sweep:
    """The surfaces ``others`` of other links along a path ``qs`` ``(k, n)`` [rad]:
    :meth:`near` asks whether one of their points comes within ``reach`` [m] of a world
    point at some configuration. Each surface is a KD-tree in its own link's frame, built
    once; the point is moved into that frame at every configuration instead (distances are
    rigid-invariant), so the swept cloud (points × configurations) is never formed."""

    def __init__(
        self, model: PinocchioModel, qs: np.ndarray, others: list[SurfaceCandidates], reach: float
    ) -> None:
        self.reach = reach
        self.links = [(cKDTree(c.points), *joint_placements(model, qs, c.joint)) for c in others]

    def near(self, x: np.ndarray) -> bool:
        """Whether some point lies within ``reach`` of ``x`` (3,) [m]."""
        for tree, R, t in self.links:
            local = np.einsum("kji,kj->ki", R, x - t)  # Rᵀ (x − t) at every configuration
            if np.any(tree.query_ball_point(local, self.reach, return_length=True) > 0):
                return True
        return False


def _vec(values: np.ndarray | tuple[float, ...] | list[float], digits: int = 6) -> str:
    return "[" + ", ".join(f"{float(v):.{digits}g}" for v in values) + "]"


def _locked(model: PinocchioModel) -> dict[str, float]:
    """Prismatic joints (grippers) locked at 0, or at the nearest end of their range."""
    out = {}
    for jid in range(1, model.model.njoints):
        shortname = model.model.joints[jid].shortname()
        if "P" in shortname.replace("Planar", ""):  # JointModelPX/PY/PZ/PrismaticUnaligned
            i = model.model.joints[jid].idx_q
            lo, hi = model.model.lowerPositionLimit[i], model.model.upperPositionLimit[i]
            out[model.model.names[jid]] = float(np.clip(0.0, lo, hi)) if hi > lo else 0.0
    return out


def free_motion_document(
    name: str,
    urdf_spec: str,
    locked: dict[str, float],
    q0: np.ndarray,
    q_goal: np.ndarray,
    move_time: float,
    duration: float,
    thresholds: np.ndarray,
) -> str:
    """The TOML text of a scenario (free motion, obstacle out of reach); every value with
    its reason."""
    n = len(q0)
    lock = ", ".join(f"{k} = {v:g}" for k, v in locked.items())
    return f"""# Generated by `sensorless scenario new` (sensorless.sim.generate): a quintic joint
# move under computed torque in MuJoCo; every value below says why it was chosen.
name = "{name}"

[robot]
urdf = "{urdf_spec}"
locked_joints = {{ {lock} }}   # prismatic joints (grippers) locked
gravity = [0.0, 0.0, -9.81]

[plant]
kind = "mujoco"
step = 0.0005      # s; MuJoCo Euler, 2 steps per control period (error first order in it)

[simulation]
duration = {duration:.3f}        # s; the hit, the stop and 1 s of quasi-static contact
control_period = 0.001   # s; 1 kHz, the usual joint-level rate
q0 = {_vec(q0)}   # rad; drawn inside the middle 60 % of each range

[motion]
q_goal = {_vec(q_goal)}   # rad; q0 + at most 1 rad per joint, inside the same range
t_start = 0.2
move_time = {move_time:.4f}   # s; scaled: the hit point meets the obstacle at the speed above

[sensors]
velocity = "exact"   # model-exact sensing: what remains is the observer, not the encoders

[observer]
K = {_vec([K_OBSERVER] * n)}   # 1/s; eq. (7) bandwidth 80 Hz

[detection]
# N·m; 3 × the free motion's largest |r| per joint, at least 0.1 % of effort and 0.01 N·m
thresholds = {_vec(thresholds, 4)}
arming_delay = 0.0

[free_motion]
Kp = {_vec([OMEGA**2] * n)}   # 1/s²; ω_n = {OMEGA:g} rad/s
Kd = {_vec([2 * OMEGA] * n)}   # 1/s; critically damped
on_collision = "stop2"   # brake along the path (a stop category 2 reaction)
stop_time = 0.1         # s

[[obstacles]]
type = "sphere"
center = {_vec(FAR)}   # m; out of reach
radius = {RADIUS}
stiffness = {STIFFNESS}   # N/m, spring mount of the sphere
damping = {DAMPING}       # N·s/m
mass = {MASS}             # kg
"""


def obstacle_text(p: Placement) -> str:
    """The ``[[obstacles]]`` table of a placement (replaces the far one)."""
    return (
        "[[obstacles]]\n"
        'type = "sphere"\n'
        f"center = [{p.center[0]:.6f}, {p.center[1]:.6f}, {p.center[2]:.6f}]   # m;"
        f" {GAP * 1000:g} mm ahead of the point of link {p.link} that moves fastest along its"
        f" outward normal at t = {p.t_hit:.3f} s ({p.speed:.3f} m/s); contact at {p.onset:.3f} s\n"
        f"radius = {RADIUS}\n"
        f"stiffness = {STIFFNESS}   # N/m, spring mount of the sphere\n"
        f"damping = {DAMPING}       # N·s/m\n"
        f"mass = {MASS}             # kg\n"
    )


def with_obstacle(text: str, p: Placement) -> str:
    """Scenario text with its (far) obstacle replaced by ``p``."""
    return text.split("[[obstacles]]")[0] + obstacle_text(p)


@dataclass(frozen=True)
class Generated:
    """A generated scenario: its TOML ``text``, the hit it was placed for, the joint names,
    and how many motions were drawn before one gave a clean hit."""

    text: str
    placement: Placement
    link_name: str
    attempts: int


def _joint_of_link(model: PinocchioModel, link: str) -> int:
    """1-based joint that moves URDF link ``link``."""
    if not model.model.existFrame(link):
        links = [f.name for f in model.model.frames if f.type.name == "BODY"]
        raise ConfigError(
            f"--link {link!r} is not a link of {model.urdf.name} ({', '.join(links)})"
        )
    joint = int(model.model.frames[model.model.getFrameId(link)].parentJoint)
    if joint == 0:
        raise ConfigError(f"--link {link!r} is fixed to the base: no joint moves it")
    return joint


def _moving_joints(model: PinocchioModel) -> list[int]:
    """Joints (1-based) that move some collision geometry."""
    geom = model.collision_geometry()
    return sorted({int(o.parentJoint) for o in geom.geometryObjects if o.parentJoint > 0})


def _link_of_joint(model: PinocchioModel, joint: int) -> str:
    """The URDF link that joint ``joint`` (1-based) moves."""
    return next(
        f.name for f in model.model.frames if f.parentJoint == joint and f.type.name == "BODY"
    )


def arm_model(urdf: Path) -> tuple[PinocchioModel, dict[str, float]]:
    """The arm as the generator sees it: the URDF with its prismatic joints locked, and
    those locked joints (name → value)."""
    locked = _locked(PinocchioModel(urdf))
    return PinocchioModel(urdf, locked), locked


def hittable_links(model: PinocchioModel) -> list[str]:
    """URDF links that a joint moves and that carry collision geometry, base to tip."""
    return [_link_of_joint(model, j) for j in _moving_joints(model)]


def _document(name: str, spec: str, locked, q0, q_goal, T: float, thresholds) -> str:
    duration = round(0.2 + max(T + 0.5, 0.5 * T + 1.3), 3)
    return free_motion_document(name, spec, locked, q0, q_goal, T, duration, thresholds)


SPEED_ITERATIONS = 3  # refinements of the move time towards the asked hit speed
SPEED_TOLERANCE = 0.1  # relative: a hit within 10 % of the asked speed is taken


def new_scenario(
    urdf_spec: str,
    base: Path,
    link: str | None = None,
    speed: float = 0.5,
    seed: int = 0,
    written_to: Path | None = None,
) -> Generated:
    """A collision scenario for the arm of ``urdf_spec`` (a path relative to ``base``, or
    ``example-robot-data:<path>``): module docstring. ``link``: URDF link to hit (default:
    the last one that carries collision geometry); ``speed`` [m/s]: the normal speed of the
    hit point; ``seed``: the motions drawn; ``written_to``: the folder the scenario file
    goes to (its URDF path is written relative to it, as scenario files resolve it)."""
    import tomllib

    from sensorless.sim.scenario import EXAMPLE_ROBOT_DATA, resolve_urdf

    if not (math.isfinite(speed) and speed > 0):
        raise ConfigError(f"--speed must be > 0 m/s, got {speed!r}")
    urdf = resolve_urdf(urdf_spec, base)
    if written_to is not None and not urdf_spec.startswith(EXAMPLE_ROBOT_DATA):
        # the document names the URDF as the file will, so it resolves against that folder
        base = written_to.resolve()
        urdf_spec = Path(os.path.relpath(urdf, base)).as_posix()
    try:
        model, locked = arm_model(urdf)
    except (ValueError, RuntimeError) as exc:  # not a URDF Pinocchio can read, unphysical
        raise ConfigError(f"--urdf {urdf}: {exc}") from exc
    moving = _moving_joints(model)
    if not moving:
        raise ConfigError(f"{urdf.name} has no collision geometry on a moving link")
    joint = _joint_of_link(model, link) if link else moving[-1]
    if joint not in moving:
        raise ConfigError(f"--link {link!r} carries no collision geometry in {urdf.name}")
    link_name = link or _link_of_joint(model, joint)
    title = f"{urdf.stem}_{link_name}"
    n = model.n
    lo, hi = model.position_limits
    lo = np.where(np.isfinite(lo), lo, -math.pi)
    hi = np.where(np.isfinite(hi), hi, math.pi)
    inner_lo, inner_hi = lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo)
    effort = np.where(np.isfinite(model.effort_limit), model.effort_limit, 0.0)
    # the other links' sweep is checked on a 2 cm grid of their surfaces (margin 5 mm)
    surfaces = {j: surface_candidates(model, None, j, spacing=0.02) for j in moving}
    rng = np.random.default_rng(seed)
    big = np.full(n, 1e6)  # no detection in the free runs: the stop would change the path
    for attempt in range(1, ATTEMPTS + 1):
        q0 = rng.uniform(inner_lo, inner_hi)
        q_goal = np.clip(q0 + rng.uniform(-MAX_STEP, MAX_STEP), inner_lo, inner_hi)

        def free_run(
            T: float, thresholds: np.ndarray, q0: np.ndarray = q0, q_goal: np.ndarray = q_goal
        ) -> tuple[Scenario, RunLog, str]:
            text = _document(title, urdf_spec, locked, q0, q_goal, T, thresholds)
            sc = scenario_from_dict(tomllib.loads(text), base)
            return sc, run(sc).log, text

        sc, log, _ = free_run(2.0, big)
        k = round((sc.motion.t_start + 0.5 * 2.0) / sc.simulation.control_period)
        _, N, J = candidate_jacobians(
            model, log.q[k], surface_candidates(model, None, joint, 0.005)
        )
        v_max = float(np.max(-np.einsum("kij,j,ki->k", J, log.qd[k], N)))
        if v_max < 1e-3:
            continue  # the link's surface does not move along its normal in this motion
        T = float(np.clip(2.0 * v_max / speed, 0.4, 8.0))  # speeds scale as 1 / move_time
        sc, log, _ = free_run(T, big)
        thresholds = np.maximum.reduce(
            [3.0 * np.abs(log.r).max(axis=0), 1e-3 * effort, np.full(n, 0.01)]
        )
        sc, log, text = free_run(T, thresholds)
        for fraction in FRACTIONS:
            placed = place_obstacle(sc, model, log, joint, fraction, surfaces)
            if placed is None:
                continue
            for _ in range(SPEED_ITERATIONS):  # the hit speed scales as 1 / move_time
                if abs(placed.speed - speed) <= SPEED_TOLERANCE * speed:
                    break
                T_next = float(np.clip(T * placed.speed / speed, 0.4, 8.0))
                if T_next == T:
                    break  # at a bound of the move time: as close as it gets
                sc2, log2, text2 = free_run(T_next, thresholds)
                again = place_obstacle(sc2, model, log2, joint, fraction, surfaces)
                if again is None or abs(again.speed - speed) >= abs(placed.speed - speed):
                    break
                T, sc, log, text, placed = T_next, sc2, log2, text2, again
            return Generated(with_obstacle(text, placed), placed, link_name, attempt)
    raise ConfigError(
        f"no clean hit of link {link_name!r} in {ATTEMPTS} motions drawn from seed {seed}: its"
        f" surface never ran at >= {MIN_NORMAL_SPEED} m/s along its normal into a place no"
        " other link sweeps (try another --seed or --link)"
    )
