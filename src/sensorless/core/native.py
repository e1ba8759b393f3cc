"""The native core (C++, ``sensorless._native``), used by the Python API when it is built.

``pip install`` compiles it (scikit-build-core, nanobind) against the Pinocchio C++ library
of the ``pin`` wheel: an O(n) pass for ``p = M q̇``, ``Cᵀq̇`` and ``g`` (see
``native/src/arm_dynamics.cpp``), the observer step and the batch residual, with the Python
arithmetic. The Python code stays the readable reference and the test oracle; it is used
when the extension is missing, when ``SENSORLESS_NATIVE=0`` (or ``false``, ``off``, ``no``)
is set, or for a model the
native core does not cover (:func:`unavailable_reason` says why).
"""

from __future__ import annotations

import os
from typing import Any

try:  # the compiled extension; absent in a source tree that was never built
    import sensorless._native as _ext

    _IMPORT_ERROR = ""
except ImportError as exc:  # pragma: no cover - depends on the build
    _ext = None
    _IMPORT_ERROR = f"the extension sensorless._native did not load: {exc}"


OFF = ("0", "false", "off", "no")  # values of SENSORLESS_NATIVE that select the Python path


def unavailable_reason() -> str:
    """Why the native core is not used ("" when it is)."""
    value = os.environ.get("SENSORLESS_NATIVE", "")
    if value.strip().lower() in OFF:
        return f"SENSORLESS_NATIVE={value} is set"
    return _IMPORT_ERROR


def module() -> Any | None:
    """The extension module, or None when :func:`unavailable_reason` is not empty."""
    return None if unavailable_reason() else _ext


def cmake_dir() -> str:
    """The folder of ``sensorlessConfig.cmake``, for a C++ build's ``-Dsensorless_DIR=``
    (``find_package(sensorless)``); ``RuntimeError`` if the native core is not built."""
    if _ext is None or _ext.__file__ is None:
        raise RuntimeError(_IMPORT_ERROR or "the native core is not built")
    return os.path.join(os.path.dirname(_ext.__file__), "lib", "cmake", "sensorless")


class NativeTwin:
    """What a model with a native engine shares: the engine object (``_native``, set by the
    model's ``_choose_engine()`` at construction) handed out by :meth:`native`, left out of a
    pickle or copy and chosen again on unpickling (a native object does not pickle)."""

    _native: Any

    def _choose_engine(self) -> None:  # pragma: no cover - every model defines it
        raise NotImplementedError

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_native"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._choose_engine()

    def native(self) -> Any | None:
        """The native engine of this model, or ``None``: the Python one (chosen at
        construction; ``SENSORLESS_NATIVE=0`` still switches the native core off for the
        process, the Python reference's switch)."""
        return self._native if module() is not None else None
