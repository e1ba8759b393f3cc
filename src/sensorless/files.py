"""Run-log CSV, summary JSON and figures, written atomically (temporary name, then rename),
into output folders that are whole or untouched (:func:`staged_folder`).

Imports neither the simulator nor the offline analysis: both write through it."""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from sensorless.config import ConfigError

if TYPE_CHECKING:  # matplotlib is an extra: needed only by who writes figures
    from matplotlib.figure import Figure


class ColumnLog(Protocol):
    """A run log that flattens to named columns (``RunLog``)."""

    def columns(self) -> dict[str, np.ndarray]: ...


def write_file_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling: the old file, if any, stays
    whole until the new one is complete."""
    tmp = path.with_name(path.name + ".partial")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_log_csv(log: ColumnLog, path: Path) -> None:
    """All columns of ``log`` as CSV with a header row (see :meth:`RunLog.columns`)."""
    write_columns_csv(log.columns(), path)


def write_columns_csv(cols: dict[str, np.ndarray], path: Path) -> None:
    """Named columns of equal length as CSV with a header row."""
    data = np.column_stack([np.asarray(c, dtype=float) for c in cols.values()])
    tmp = path.with_name(path.name + ".partial")
    np.savetxt(tmp, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    os.replace(tmp, path)


def write_summary(summary: dict[str, Any], path: Path) -> None:
    """``summary`` as indented JSON."""
    write_file_atomic(path, json.dumps(summary, indent=2) + "\n")


def save_figures(figs: dict[str, Figure], out: Path) -> list[Path]:
    """Write each figure as ``out/name`` (atomically: temporary name, then rename)."""
    paths = []
    for name, f in figs.items():
        path = out / name
        tmp = path.with_suffix(".partial.png")
        f.savefig(tmp, dpi=110)  # a pyplot-free Figure: nothing to close
        tmp.replace(path)
        paths.append(path)
    return paths


def check_output_folder(
    path: str | Path, outputs: tuple[str, ...], inputs: tuple[str | Path, ...], flag: str = "--out"
) -> Path:
    """Refuse (:class:`ConfigError`) an output folder that is a file, holds an input, or holds
    anything but the ``outputs`` of this command; nothing is created."""
    if not str(path).strip():
        raise ConfigError(f"{flag}: empty path; name the folder to write")
    out = Path(path)
    if out.is_symlink():
        raise ConfigError(
            f"{flag} {out}: is a symbolic link; give the folder it points to (the folder is"
            " replaced as a whole, a link would be replaced instead)"
        )
    if out.name.startswith(STAGE_PREFIX):
        raise ConfigError(f"{flag} {out}: is a staging folder of another sensorless command")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{flag} {out}: is a file, expected a folder")
    resolved = out.resolve()
    for p in inputs:
        if Path(p).resolve().is_relative_to(resolved):
            raise ConfigError(
                f"{flag} {out}: holds the input {p}, which the new results would replace;"
                " write them to another folder"
            )
    if out.is_dir():
        foreign = sorted(
            c.name
            for c in out.iterdir()
            if c.name not in outputs or c.is_symlink() or not c.is_file()
        )
        if foreign:
            raise ConfigError(
                f"{flag} {out}: holds {foreign[0]!r}, which this command does not write;"
                " give a new or empty folder (the folder is replaced as a whole)"
            )
    return out


STAGE_PREFIX = ".sensorless-"  # staging and old folders beside --out (short: long names fit)
_STAGE = re.compile(rf"{re.escape(STAGE_PREFIX)}(\d+)-[^/]*\.(partial|old)")


def _stage_dir(parent: Path, suffix: str) -> Path:
    """A new staging (``.partial``) or old-results (``.old``) folder in ``parent``, named
    with this process's id, so that the next command can tell a killed one's leftovers."""
    return Path(tempfile.mkdtemp(prefix=f"{STAGE_PREFIX}{os.getpid()}-", suffix=suffix, dir=parent))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's: alive
        return True
    return True


def remove_stale_stages(parent: Path) -> list[Path]:
    """Remove the staging and old-results folders in ``parent`` that a killed command left
    (its process id is no longer running); a note on stderr for each. Their results were
    never complete: the folder beside them is as it was before that command."""
    removed: list[Path] = []
    try:
        entries = list(parent.iterdir()) if parent.is_dir() else []
    except OSError:
        return removed
    for entry in entries:
        m = _STAGE.fullmatch(entry.name)
        if m is None or not entry.is_dir() or entry.is_symlink() or _alive(int(m.group(1))):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        if not entry.exists():
            removed.append(entry)
            print(
                f"sensorless: note: removed {entry}, left by a command that was killed"
                f" (process {m.group(1)}): its results were never complete",
                file=sys.stderr,
            )
    return removed


@contextmanager
def staged_folder(
    path: str | Path,
    outputs: tuple[str, ...],
    inputs: tuple[str | Path, ...] = (),
    flag: str = "--out",
) -> Iterator[Path]:
    """An output folder that is whole or untouched.

    Yields a fresh staging folder beside ``path``; when the ``with`` block ends without an
    exception the staging folder replaces ``path`` as a whole (two renames, the old folder
    removed after), otherwise it is deleted and ``path`` stays as it was. Refused with a
    :class:`ConfigError` before anything is written: ``path`` is a file, an input lies inside
    it, or it holds anything but the ``outputs`` this command writes (it would be lost).
    """
    out = check_output_folder(path, outputs, inputs, flag)
    remove_stale_stages(out.parent)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = _stage_dir(out.parent, ".partial")
    except OSError as exc:
        raise ConfigError(f"{flag} {out}: cannot create the folder: {exc.strerror}") from exc
    try:
        umask = os.umask(0)
        os.umask(umask)
        stage.chmod(0o777 & ~umask)
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    try:  # what is in --out now (a file may have come during the run) must still be ours
        check_output_folder(path, outputs, inputs, flag)
    except ConfigError as exc:
        raise ConfigError(f"{exc}; the new results are kept in {stage}") from exc
    try:
        if out.is_dir():
            old = _stage_dir(out.parent, ".old")
            old.rmdir()
            os.rename(out, old)
            try:
                os.rename(stage, out)
            except OSError:
                try:
                    os.rename(old, out)  # put the previous results back
                except OSError as lost:
                    raise ConfigError(
                        f"{flag} {out}: could not swap in the new results ({lost.strerror}):"
                        f" they are in {stage}, the previous ones in {old}"
                    ) from lost
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(stage, out)
    except OSError as exc:
        shutil.rmtree(stage, ignore_errors=True)
        raise ConfigError(
            f"{flag} {out}: cannot replace it ({exc.strerror}; a mount point or the current"
            " folder cannot be swapped): write to a folder inside it"
        ) from exc
