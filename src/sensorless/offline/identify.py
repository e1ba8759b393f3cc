"""``sensorless identify``: a robot's dynamics identified from its own free-motion logs.

Each log is read as ``analyze`` reads it (the robot file's ``[log]`` layout, currents times
its drive gains), its faulty samples left out. ``q``, ``q̇`` and ``τ`` go through the same
zero-phase low-pass (a 4th-order Butterworth run forwards and backwards: no lag between the
torque and the motion it explains), ``q̈`` is the time derivative of the filtered ``q̇``, and
the filter's first and last :data:`EDGE` seconds are dropped. The samples of every
``LOGS`` file are fit together (:func:`sensorless.core.model_id.identify`); each
``--holdout`` log is then predicted by the identified model and by the robot file's own.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import butter, filtfilt

from sensorless.config import ConfigError
from sensorless.core.model import FloatArray
from sensorless.core.model_id import (
    DriveGains,
    FrictionLaw,
    FrictionSignals,
    Identified,
    drive_gains,
    friction_columns,
    friction_torque,
    gravity,
    identify,
    regressor,
)
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.offline.jointlog import LogError
from sensorless.offline.logfile import LogFormat
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import check_log
from sensorless.offline.validation import group

CUTOFF_HZ = 4.0  # Hz, the low-pass of q, q̇, τ: above the trajectories' harmonics, below noise
EDGE = 0.5  # s dropped at both ends of a filtered log
MAX_SAMPLES = 20_000  # samples fit at most (every k-th of each log beyond): 0.3 s per 10 k


@dataclass(frozen=True)
class Samples:
    """One log's filtered samples: ``t`` (N,) [s], ``q``, ``qd``, ``qdd``, ``tau`` (N, n)
    [rad, rad/s, rad/s², N·m], and the file."""

    path: Path
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    tau: FloatArray
    signals: FrictionSignals


def samples(
    cfg: RobotFile,
    model: PinocchioModel,
    path: str | Path,
    cutoff: float,
    velocities: Sequence[float] = (),
) -> Samples:
    """A log's samples for identification (module docstring), with the friction's signals
    from the raw ``q̇`` filtered the same way (the Stribeck ones for ``velocities`` [rad/s]
    and those of :data:`STRIBECK_VELOCITIES`)."""
    checked = check_log(cfg, model, path)
    log, ok = checked.log, checked.ok
    step = float(np.median(np.diff(log.t)))
    nyquist = 0.5 / step
    if not 0 < cutoff < nyquist:
        raise ConfigError(
            f"--cutoff must be in (0, {nyquist:g}) Hz for {log.path.name}, got {cutoff}"
        )
    pad = round(EDGE / step)
    if len(log.t) <= 2 * pad + 20:
        raise LogError(f"{log.path.name}: {len(log.t)} samples; identification needs more than"
                       f" {2 * pad + 20} ({EDGE} s of filter edge at each end)")  # fmt: skip
    b, a = butter(4, cutoff / nyquist)
    q, qd, tau = (filtfilt(b, a, x, axis=0) for x in (log.q, log.qd, checked.tau))
    qdd = np.gradient(qd, log.t, axis=0)
    keep = np.zeros(len(log.t), dtype=bool)
    keep[pad : len(log.t) - pad] = True
    keep &= ok
    v_s = cfg.spec.friction.smooth_velocity if cfg.spec.friction else 0.01
    sign = np.tanh(log.qd / v_s)
    bumps = {v: filtfilt(b, a, np.exp(-((log.qd / v) ** 2)) * sign, axis=0)[keep]
             for v in {*STRIBECK_VELOCITIES, *velocities}}  # fmt: skip
    signals = FrictionSignals(filtfilt(b, a, sign, axis=0)[keep], bumps)
    return Samples(log.path, log.t[keep], q[keep], qd[keep], qdd[keep], tau[keep], signals)


def input_torque(model: PinocchioModel, s: Samples) -> FloatArray:
    """What the robot file's own model predicts for ``s`` (N, n) [N·m]: ``M q̈ + C q̇ + g``
    and its friction."""
    tau = np.array([model.M(q) @ a + model.nle(q, v) for q, v, a in zip(s.q, s.qd, s.qdd,
                                                                       strict=True)])  # fmt: skip
    if model.friction is not None:
        g = np.array([model.g(q) for q in s.q]) if model.friction.load_dependent else None
        tau += friction_torque(model.friction, s.qd, g, s.signals)
    return tau


def rms(err: FloatArray) -> list[float]:
    """Per-joint RMS of ``err`` (N, n) [N·m], to 1e-4."""
    return [round(float(v), 4) for v in np.sqrt(np.mean(err**2, axis=0))]


@dataclass(frozen=True)
class Prediction:
    """A held-out log's measured torque and what each model predicts, ``(N, n)`` [N·m]."""

    samples: Samples
    identified: FloatArray
    input_model: FloatArray


@dataclass(frozen=True)
class Piece:
    """Samples fit together: a log, or a block of time of the only one. ``Y`` (N, n, 10 n)
    the rigid-body regressor, ``load`` (N, n) ``|g(q)|`` of the starting model [N·m],
    ``payload`` the log's payload mass [kg] and centre of mass (3,) [m] in the last link's
    frame (``None``: not known), or ``None`` for a log without one."""

    label: str
    file: str
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    tau: FloatArray
    Y: FloatArray
    load: FloatArray
    signals: FrictionSignals
    payload: tuple[float, FloatArray | None] | None = None

    def scaled(self, gain: FloatArray) -> Piece:
        """The piece with its torque in other drive gains (``gain`` (n,) times these)."""
        return dataclasses.replace(self, tau=self.tau * gain)


STRIBECK_VELOCITIES = (0.02, 0.05, 0.1, 0.2)  # rad/s: the Stribeck widths tried
GAIN_SPREAD = 0.05  # the drive gains are taken from a payload log if its blocks agree within 5 %
MIN_GAIN_NM = 1e-3  # … and by 1 mN·m (below a drive's torque resolution: no evidence)
SIMPLER_WITHIN = 0.01  # a richer friction law must lower the held-out RMS by 1 % to be kept
BLOCKS = 4  # folds of a single log: blocks of time


def candidate_laws() -> list[FrictionLaw]:
    """Every friction candidate tried, simplest first."""
    out = [FrictionLaw("coulomb"), FrictionLaw("asymmetric"), FrictionLaw("load")]
    for kind in ("stribeck", "load_stribeck"):
        out += [FrictionLaw(kind, v) for v in STRIBECK_VELOCITIES]
    return out


def _usable(law: FrictionLaw, loaded: bool) -> FrictionLaw:
    """A law a joint can be fit with: without load (a vertical axis) no load term."""
    if loaded or "load" not in law.kind:
        return law
    return FrictionLaw("asymmetric" if law.kind == "load" else "stribeck", law.stribeck_velocity)


def _gram(
    pieces: list[Piece], v_s: float
) -> tuple[FloatArray, FloatArray, FloatArray, dict[tuple[int, str, float], int], int]:
    """Per piece and joint, the normal equations of every candidate column at once:
    ``G`` (pieces, n, P, P), ``h`` (pieces, n, P), ``yy`` (pieces, n); where each friction
    column is, ``(joint, term, Stribeck width) → index`` (width 0 for the other terms); and
    the number of rigid-body and rotor columns before them. The friction columns are
    :func:`friction_columns`' own, of the richest law at each Stribeck width."""
    n = pieces[0].q.shape[1]
    G, h, yy = [], [], []
    where: dict[tuple[int, str, float], int] = {}
    for p in pieces:
        cols = [p.Y, p.qdd[:, :, None] * np.eye(n)]
        rigid = p.Y.shape[2] + n
        picked: dict[tuple[int, str, float], FloatArray] = {}
        for v in STRIBECK_VELOCITIES:
            laws = [FrictionLaw("load_stribeck", v)] * n
            fcols, labels = friction_columns(p.qd, p.load, laws, v_s, p.signals)
            for k, (j, term) in enumerate(labels):
                picked.setdefault((j, term, v if term == "stribeck" else 0.0), fcols[:, :, k])
        keys = sorted(picked)
        where = {key: rigid + k for k, key in enumerate(keys)}
        A = np.concatenate([*cols, np.stack([picked[key] for key in keys], axis=2)], axis=2)
        G.append(np.einsum("kip,kiq->ipq", A, A))
        h.append(np.einsum("kip,ki->ip", A, p.tau))
        yy.append(np.sum(p.tau**2, axis=0))
    return np.array(G), np.array(h), np.array(yy), where, rigid


def _columns_of(
    laws: list[FrictionLaw], where: dict[tuple[int, str, float], int], rigid: int
) -> np.ndarray:
    """The indices, in :func:`_gram`'s layout ``where``, of the columns of per-joint
    ``laws`` (the rigid-body and rotor columns first)."""
    idx = list(range(rigid))
    for j, law in enumerate(laws):
        for t in law.terms:
            idx.append(where[(j, t, law.stribeck_velocity if t == "stribeck" else 0.0)])
    return np.array(sorted(idx))


def select_friction(
    pieces: list[Piece], groups: dict[str, list[int]], v_s: float
) -> tuple[list[FrictionLaw], dict[str, list[float]]]:
    """Per joint, the friction law of least held-out RMS torque error over the folds
    ``groups``: ordinary least squares on the other folds, the joint's law varied while the
    others keep theirs (richest first, then the choice; twice over), a richer law kept only
    where it gains :data:`SIMPLER_WITHIN` and :data:`MIN_GAIN_NM`. Returns the laws and every
    candidate's held-out RMS per joint [N·m] (with the others at their chosen laws)."""
    n = pieces[0].q.shape[1]
    loaded = np.max([np.abs(p.load).max(axis=0) for p in pieces], axis=0) > 1e-3
    G, h, yy, where, rigid = _gram(pieces, v_s)
    count = sum(len(p.q) for p in pieces)
    folds = []  # per fold, what every candidate shares: the train and held-out sums
    for held in groups.values():
        train = [k for k in range(len(pieces)) if k not in held]
        folds.append((G[train].sum(axis=(0, 1)), h[train].sum(axis=(0, 1)),
                      G[held].sum(axis=0), h[held].sum(axis=0), yy[held].sum(axis=0)))  # fmt: skip

    def held_out(laws: list[FrictionLaw]) -> FloatArray:
        idx = _columns_of(laws, where, rigid)
        sse = np.zeros(n)
        for Gt, ht, Gh, hh, yh in folds:
            Gt, ht = Gt[np.ix_(idx, idx)], ht[idx]
            scale = np.sqrt(np.maximum(np.diag(Gt), 1e-300))
            x = np.linalg.lstsq(Gt / np.outer(scale, scale), ht / scale, rcond=1e-12)[0] / scale
            Gi, hi = Gh[:, idx][:, :, idx], hh[:, idx]
            sse += yh - 2 * hi @ x + np.einsum("p,ipq,q->i", x, Gi, x)
        return np.sqrt(np.maximum(sse, 0.0) / count)

    candidates = candidate_laws()
    laws = [_usable(FrictionLaw("load_stribeck", 0.05), bool(loaded[j])) for j in range(n)]
    table: dict[str, list[float]] = {}
    for _ in range(2):
        table = {c.name: [0.0] * n for c in candidates}
        for j in range(n):
            best: tuple[FrictionLaw, float] | None = None
            for c in candidates:
                trial = [*laws[:j], _usable(c, bool(loaded[j])), *laws[j + 1 :]]
                err = float(held_out(trial)[j])
                table[c.name][j] = round(err, 4)
                gain = max(SIMPLER_WITHIN * best[1], MIN_GAIN_NM) if best else 0.0
                if best is None or err < best[1] - gain:
                    best = (trial[j], err)
            assert best is not None
            laws[j] = best[0]
    return laws, table


def _pieces(
    cfg: RobotFile,
    model: PinocchioModel,
    logs: list[str],
    cutoff: float,
    meta: dict[str, dict[str, Any]] | None,
) -> list[Piece]:
    """The logs' samples, every ``stride``-th (at most :data:`MAX_SAMPLES` in all), with
    their regressors; a single log is cut into :data:`BLOCKS` blocks of time."""
    widths = _widths(cfg.build_model())  # the input model's, for its own predictions
    read = [samples(cfg, model, p, cutoff, widths) for p in logs]
    total = sum(len(s.q) for s in read)
    stride = max(1, -(-total // MAX_SAMPLES))
    out = []
    for s in read:
        q, qd, qdd, tau = (getattr(s, k)[::stride] for k in ("q", "qd", "qdd", "tau"))
        sig = s.signals.take(slice(None, None, stride))
        Y = regressor(model, q, qd, qdd)
        load = np.abs(gravity(model.model, q))
        row = (meta or {}).get(s.path.name)
        payload = None
        if row is not None and row.get("payload_kg"):
            com = row["payload_com"]
            payload = (row["payload_kg"], None if com is None else np.asarray(com, dtype=float))
        parts = [(s.path.name, slice(None))]
        if len(read) == 1:
            edges = np.linspace(0, len(q), BLOCKS + 1).round().astype(int)
            parts = [(f"{s.path.name} [block {k + 1}]", slice(edges[k], edges[k + 1]))
                     for k in range(BLOCKS)]  # fmt: skip
        for label, cut in parts:
            out.append(Piece(label, s.path.name, q[cut], qd[cut], qdd[cut], tau[cut], Y[cut],
                             load[cut], sig.take(cut), payload))  # fmt: skip
    return out


def _fit_pieces(
    model: PinocchioModel, pieces: list[Piece], laws: list[FrictionLaw], v_s: float
) -> Identified:
    """The physically consistent fit over payload-free ``pieces``."""
    stack = {k: np.vstack([getattr(p, k) for p in pieces]) for k in ("q", "qd", "qdd", "tau")}
    signals = FrictionSignals.stack([p.signals for p in pieces])
    try:
        return identify(model, stack["q"], stack["qd"], stack["qdd"], stack["tau"], v_s,
                        laws=laws, signals=signals)  # fmt: skip
    except ValueError as exc:
        raise LogError(f"identify: {exc}") from None


def _gains(model: PinocchioModel, est: Identified, loaded: list[Piece]) -> DriveGains:
    """The drive gains of the payload logs ``loaded`` (one payload; :func:`drive_gains`)."""
    masses = {(p.payload[0], None if p.payload[1] is None else tuple(p.payload[1]))
              for p in loaded if p.payload is not None}  # fmt: skip
    if len(masses) != 1:
        raise ConfigError(
            f"the payload logs declare {len(masses)} different payloads in --meta: identify"
            " the drive gains from one payload at a time"
        )
    mass, com = next(iter(masses))
    n = model.n
    pred = np.vstack([est.predict(model, p.q, p.qd, p.qdd, p.signals) for p in loaded])
    tau = np.vstack([p.tau for p in loaded])
    last = np.vstack([p.Y[:, :, 10 * (n - 1) :] for p in loaded])  # the payload's link
    try:
        return drive_gains(pred, tau, last, mass, None if com is None else np.asarray(com))
    except ValueError as exc:
        raise LogError(f"identify: {exc}") from None


def identify_logs(
    cfg: RobotFile,
    logs: list[str],
    holdout: list[str],
    cutoff: float = CUTOFF_HZ,
    folds_by: str = "file",
    meta: dict[str, dict[str, Any]] | None = None,
) -> tuple[Identified, dict[str, Any], list[Prediction]]:
    """Identify from ``logs``, score on ``holdout``: the estimate, the summary and the
    held-out predictions. Each joint's friction law is chosen on folds of ``logs`` (by
    ``folds_by``, with ``meta``'s days and motions; one log: blocks of time), and the chosen
    model is scored on those folds too; logs with a payload of known mass (``meta``'s
    ``payload_kg``) fix the drive gains."""
    if cfg.spec.payloads:
        raise ConfigError(
            "payloads: identify the arm from logs without a payload (its [[payloads]] would be"
            " counted twice: in the logs' torques and in the file written); declare a payload"
            " log's payload in --meta (payload_kg) instead"
        )
    model = cfg.build_model(identified=False)  # the URDF's bodies: the start of the fit
    v_s = cfg.spec.friction.smooth_velocity if cfg.spec.friction else 0.01
    pieces = _pieces(cfg, model, logs, cutoff, meta)
    free = [p for p in pieces if p.payload is None]
    if not free:
        raise ConfigError("identify needs at least one log without a payload")
    groups = group([(p.label, p.file) for p in free], folds_by, meta, "the payload-free logs")
    laws, table = select_friction(free, groups, v_s)
    est = _fit_pieces(model, free, laws, v_s)
    loaded = [p for p in pieces if p.payload is not None]
    gain = np.ones(model.n)
    payload_summary = None
    if loaded:  # the known mass fixes the gains; then the arm again, in the true gains
        if not cfg.spec.drive_gains:
            raise ConfigError(
                "a payload log fixes the drive gains, and the robot file has none"
                " ([robot] drive_gains): its torques are not from currents"
            )
        found = _gains(model, est, loaded)
        fixed = found.spread <= GAIN_SPREAD
        # all or none: one joint's gain changed alone misfits the bodies every joint shares
        gain = found.scale if fixed.all() else np.ones(model.n)
        free = [p.scaled(gain) for p in free]
        est = dataclasses.replace(_fit_pieces(model, free, laws, v_s), gain_scale=gain)
        payload_summary = {
            "logs": sorted({p.file for p in loaded}),
            "mass_kg": loaded[0].payload[0] if loaded[0].payload else None,
            "com_m": [round(float(v), 4) for v in found.com],
            "rms_nm": [round(float(v), 4) for v in found.rms_nm],
            "gain_scale_fitted": [round(float(v), 4) for v in found.scale],
            "gain_spread": [round(float(v), 4) for v in found.spread],
            "gains_kept_from_input": [j + 1 for j in np.flatnonzero(~fixed).tolist()],
        }
    reference = cfg.build_model()
    summary: dict[str, Any] = {
        "logs": [Path(p).name for p in logs],
        "samples": sum(len(p.q) for p in pieces),
        "cutoff_hz": cutoff,
        "condition": round(est.condition, 1),
        "prior": est.prior,
        "unexcited": list(est.unexcited),
        "rms_nm_fit": [round(float(v), 4) for v in est.rms_nm],
        "friction": {
            "laws": [law.name for law in laws],
            "folds_by": folds_by,
            "held_out_rms_nm": table,
        },
        "drive_gain_scale": [round(float(v), 4) for v in est.gain_scale],
        "payload": payload_summary,
        "folds": [],
        "holdout": [],
    }
    for name, held in groups.items():
        train = [p for k, p in enumerate(free) if k not in held]
        test = [free[k] for k in held]
        try:
            part = _fit_pieces(model, train, laws, v_s)
        except LogError as exc:  # the other folds alone say too little: the fold is named
            summary["folds"].append({"fold": name, "held_out": [p.label for p in test],
                                     "not_scored": str(exc)})  # fmt: skip
            continue
        tau = np.vstack([p.tau for p in test])  # in the gains found
        q, qd, qdd = (np.vstack([getattr(p, k) for p in test]) for k in ("q", "qd", "qdd"))
        sig = FrictionSignals.stack([p.signals for p in test])
        mine = part.predict(model, q, qd, qdd, sig)
        theirs = input_torque(
            reference, Samples(Path(name), np.zeros(len(q)), q, qd, qdd, tau, sig)
        )
        theirs = theirs * gain  # against its own gains' torque, as the fit against the found
        summary["folds"].append({"fold": name, "held_out": [p.label for p in test],
                                 **scores(mine - tau, theirs - tau)})  # fmt: skip
    predictions = []
    for p in holdout:
        s = samples(cfg, model, p, cutoff, _widths(reference))
        s = dataclasses.replace(s, tau=s.tau * gain)  # the torque in the gains found
        theirs = input_torque(reference, s) * gain
        pred = Prediction(s, est.predict(model, s.q, s.qd, s.qdd, s.signals), theirs)
        predictions.append(pred)
        summary["holdout"].append(
            {"file": s.path.name, **scores(pred.identified - s.tau, pred.input_model - s.tau)}
        )
    return est, summary, predictions


def _widths(model: PinocchioModel) -> tuple[float, ...]:
    """The Stribeck widths of a model's friction [rad/s]."""
    return model.friction.stribeck_velocity if model.friction is not None else ()


def scores(mine: FloatArray, theirs: FloatArray) -> dict[str, list[float]]:
    """RMS and max ``|error|`` per joint [N·m] of the identified model's prediction error
    ``mine`` and the input model's ``theirs`` (each (N, n))."""
    return {"rms_nm": rms(mine), "rms_nm_input_model": rms(theirs),
            "max_nm": peak(mine), "max_nm_input_model": peak(theirs)}  # fmt: skip


def peak(err: FloatArray) -> list[float]:
    """Per-joint max ``|err|`` of (N, n) [N·m], to 1e-4."""
    return [round(float(v), 4) for v in np.max(np.abs(err), axis=0)]


def _toml(value: Any) -> str:
    return json.dumps(value)  # numbers, strings, booleans and their arrays read as TOML


def _vec(values: FloatArray | Sequence[float]) -> str:
    return "[" + ", ".join(f"{float(v):.10g}" for v in values) + "]"


def robot_text(
    cfg: RobotFile, model: PinocchioModel, est: Identified, out_dir: Path, note: str
) -> str:
    """The robot file of the identified model, its URDF path relative to ``out_dir``."""
    spec = cfg.spec
    urdf = Path(os.path.relpath(cfg.urdf, out_dir.resolve())).as_posix()
    lines = [f"# sensorless identify: {note}", f"name = {_toml(cfg.name + '_identified')}", "",
             "[robot]", f"urdf = {_toml(urdf)}", f"gravity = {_vec(spec.gravity)}"]  # fmt: skip
    if spec.locked_joints:
        lines.append("locked_joints = { " + ", ".join(
            f"{k} = {float(v)!r}" for k, v in spec.locked_joints.items()) + " }")  # fmt: skip
    if spec.drive_gains:
        if np.allclose(est.gain_scale, 1.0):
            lines.append(f"drive_gains = {_vec(spec.drive_gains)}   # N·m/A, the input file's")
        else:
            gains = np.asarray(spec.drive_gains, dtype=float) * est.gain_scale
            lines.append(f"drive_gains = {_vec(gains)}   # N·m/A, identified (a known payload)")
    fr = est.friction
    lines += [f"armature = {_vec(est.armature)}   # kg·m², identified", "",
              "[friction]   # identified; laws by held-out error: "
              + ", ".join(law.name for law in est.laws),
              f"viscous = {_vec(fr.viscous)}   # N·m·s/rad",
              f"coulomb = {_vec(fr.coulomb)}   # N·m", f"offset = {_vec(fr.offset)}   # N·m",
              f"smooth_velocity = {fr.smooth_velocity}   # rad/s"]  # fmt: skip
    if fr.load:
        lines.append(f"load = {_vec(fr.load)}   # per N·m of |g(q)|")
    if fr.stribeck:
        lines += [f"stribeck = {_vec(fr.stribeck)}   # N·m",
                  f"stribeck_velocity = {_vec(fr.stribeck_velocity)}   # rad/s"]  # fmt: skip
    lines.append("")
    if cfg.observer.K:
        lines += ["[observer]", f"K = {_vec(cfg.observer.K)}", ""]
    log = {f.name: getattr(cfg.log, f.name) for f in dataclasses.fields(LogFormat)
           if getattr(cfg.log, f.name) != f.default}  # fmt: skip
    lines += ["[log]", *(f"{k} = {_toml(list(v) if isinstance(v, tuple) else v)}"
                         for k, v in log.items()), ""]  # fmt: skip
    for name, pi in zip(model.joint_names, est.standard, strict=True):
        m, mx, my, mz, ixx, ixy, iyy, ixz, iyz, izz = pi  # Pinocchio's order → the file's
        standard = _vec([ixx, ixy, ixz, iyy, iyz, izz, mx, my, mz, m])
        lines += ["[[links]]   # [I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, m c_x, m c_y, m c_z, m]",
                  f"joint = {_toml(name)}", f"standard = {standard}", ""]  # fmt: skip
    return "\n".join(lines)
