"""The robot-model protocol every part of the core is written against.

Units: SI throughout — joint angles [rad], velocities [rad/s], torques [N·m], lengths [m].
Names follow Pinocchio: ``M`` (crba), ``C`` (Coriolis matrix), ``g`` (generalized gravity).
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@runtime_checkable
class RobotModel(Protocol):
    """Rigid serial manipulator ``M(q) q̈ + C(q, q̇) q̇ + g(q) = τ + τ_c`` (eq. 1)."""

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    def M(self, q: FloatArray) -> FloatArray:
        """Joint-space inertia matrix, ``(n, n)`` [kg·m²], symmetric positive definite."""
        ...

    def C(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Coriolis/centrifugal matrix ``(n, n)`` [kg·m²/s] (Christoffel form, Ṁ − 2C skew)."""
        ...

    def g(self, q: FloatArray) -> FloatArray:
        """Generalized gravity ``(n,)`` [N·m]."""
        ...

    def momentum(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Generalized momentum ``p = M(q) q̇`` ``(n,)`` [N·m·s]."""
        ...

    def nle(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Nonlinear effects ``C(q, q̇) q̇ + g(q)`` ``(n,)`` [N·m] (Pinocchio's name)."""
        ...

    def alpha(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``α = g − Cᵀ q̇`` ``(n,)`` [N·m], eq. (4): ``ṗ = τ + τ_c − α``."""
        ...


def _float_array(name: str, value: object, n: int, what: str = "numbers") -> FloatArray:
    """``value`` as a float array, or ``ValueError`` naming ``name`` if it is not numbers."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} {what}, got {value!r}") from None


def check_vector(name: str, value: object, n: int) -> FloatArray:
    """Return ``value`` as a finite float array of shape ``(n,)`` or raise ``ValueError``.

    The message names the argument, the expected shape and what was received.
    """
    arr = as_shaped(name, value, n)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def as_vector(name: str, value: object, n: int) -> FloatArray:
    """``value`` itself if it already is a finite contiguous float64 array of shape ``(n,)``
    (one cheap test, for per-sample hot paths), otherwise :func:`check_vector` (converts, or
    names what is wrong)."""
    if (
        type(value) is np.ndarray
        and value.shape == (n,)
        and value.dtype == np.float64
        and value.flags.c_contiguous
        and np.isfinite(value).all()
    ):
        return value
    return check_vector(name, value, n)


def as_shaped(name: str, value: object, n: int) -> FloatArray:
    """``value`` as a contiguous float64 array of shape ``(n,)`` (what the native core takes
    as it is) — non-finite entries allowed (the caller treats them as a sensor fault) —, else
    ``ValueError`` naming the argument and the shape."""
    if (
        type(value) is np.ndarray
        and value.shape == (n,)
        and value.dtype == np.float64
        and value.flags.c_contiguous
    ):
        return value
    arr = _float_array(name, value, n)
    if arr.shape != (n,):
        got = f"{value!r}" if arr.ndim == 0 else f"{arr.shape}"
        raise ValueError(f"{name} must have shape ({n},), got {got}")
    return np.ascontiguousarray(arr)


def check_time(t: object, name: str = "t") -> float:
    """``t`` as a float if it is a finite number [s], else ``ValueError`` naming it."""
    number = isinstance(t, int | float | np.integer | np.floating) and not isinstance(t, bool)
    if number and math.isfinite(t):  # type: ignore[arg-type]
        return float(t)  # type: ignore[arg-type]
    raise ValueError(f"{name} must be a finite number [s], got {t!r}")


def check_scalar(name: str, value: object, unit: str = "", allow_zero: bool = False) -> float:
    """Return ``value`` as a float if it is a finite number ``> 0`` (``>= 0`` with
    ``allow_zero``), numpy scalars included, else raise ``ValueError`` naming ``name``, the
    bound and ``unit``."""
    if isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    ):
        v = float(value)
        if math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0):
            return v
    bound = ">= 0" if allow_zero else "> 0"
    raise ValueError(f"{name} must be {bound}{' ' + unit if unit else ''}, got {value!r}")


def check_positive_vector(name: str, value: object, n: int) -> FloatArray:
    """Like :func:`check_vector`, additionally requiring every entry to be ``> 0`` (a scalar
    stands for all ``n``)."""
    arr = _float_array(name, value, n, "numbers > 0")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = check_vector(name, arr, n)
    if np.any(arr <= 0.0):
        raise ValueError(f"{name} must be > 0 in every entry, got {arr.tolist()}")
    return arr
