"""TOML configuration validated into frozen dataclasses, shared by every layer.

An unknown key, a missing key, a wrong type or a bad value raises :class:`ConfigError` naming
the key as ``table.key``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any


class InputError(ValueError):
    """Something a user gave — a file, a key, a value, a column — is wrong. The message names
    it, the rule it breaks and what to do; the command line prints it as one line and exits
    with code 2."""


class ConfigError(InputError):
    """A configuration file (scenario, robot, thresholds) or an argument is malformed; the
    message names the offending key."""


ALLOW_INF = {"allow_inf": True}  # dataclass field metadata: ``inf`` is a valid value


def _convert(path: str, value: Any, hint: Any, allow_inf: bool = False) -> Any:
    """Check/convert a TOML value against a type hint (float, int, str, bool, tuple[float...])."""
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):  # ``X | None``: a given value is an X
        (inner,) = (a for a in typing.get_args(hint) if a is not type(None))
        return _convert(path, value, inner, allow_inf)
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return build_table(hint, value, path)
    if origin is tuple:
        if not isinstance(value, list):
            raise ConfigError(f"{path} must be an array, got {value!r}")
        args = typing.get_args(hint)
        n = len(args) if args[-1] is not Ellipsis else len(value)
        if len(value) != n:
            raise ConfigError(f"{path} must have {n} entries, got {len(value)}")
        return tuple(_convert(f"{path}[{i}]", v, args[0]) for i, v in enumerate(value))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{path} must be a number, got {value!r}")
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise ConfigError(f"{path} must be finite, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path} must be an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} must be true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} must be a string, got {value!r}")
        return value
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{path} must be a table, got {value!r}")
        _, value_hint = typing.get_args(hint)
        return {str(k): _convert(f"{path}.{k}", v, value_hint) for k, v in value.items()}
    raise TypeError(f"unsupported field type {hint!r} for {path}")  # programming error


FLAT = {"flat": True}  # dataclass field metadata: a nested dataclass whose keys are the table's


def _keys(cls: type) -> dict[str, dataclasses.Field[Any]]:
    """The keys a table of ``cls`` holds: its fields, a :data:`FLAT` one's keys in its place."""
    out: dict[str, dataclasses.Field[Any]] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init or f.metadata.get("not_a_key"):
            continue
        out.update(_keys(hints[f.name]) if f.metadata.get("flat") else {f.name: f})
    return out


def build_table(cls: type, table: Any, path: str) -> Any:
    """Validate one TOML table into dataclass ``cls``; errors name ``path.key``. A field with
    :data:`FLAT` metadata is a dataclass built from keys of the same table (one schema, kept
    where its law is)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{path} must be a table, got {table!r}")
    unknown = sorted(set(table) - set(_keys(cls)))
    if unknown:
        raise ConfigError(f"unknown key {path}.{unknown[0]} (allowed: {', '.join(_keys(cls))})")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        name = f.name
        if not f.init or f.metadata.get("not_a_key"):
            continue
        if f.metadata.get("flat"):
            own = _keys(hints[name])
            kwargs[name] = build_table(hints[name], {k: table[k] for k in own if k in table}, path)
        elif name in table:
            kwargs[name] = _convert(
                f"{path}.{name}", table[name], hints[name], bool(f.metadata.get("allow_inf"))
            )
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"missing key {path}.{name}")
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:  # a rule of the dataclass: name the key as the file has it
        message = str(exc).replace(f"{cls.__name__}.", f"{path}.")
        raise ConfigError(message if path in message else f"[{path}] {message}") from exc


COMPRESSED = {b"\x1f\x8b": "gzip", b"\xfd7zXZ\x00": "xz", b"BZh": "bzip2"}  # magic → format


def read_text(path: Path, error: type[InputError] = InputError, compressed_ok: bool = False) -> str:
    """The text of ``path`` (UTF-8, a byte-order mark skipped; gzip-, xz- or
    bzip2-compressed when ``compressed_ok``, recognised by content). Errors name the file:
    unreadable, compressed where text is expected, or not UTF-8 (with the byte offset)."""
    try:
        if path.exists() and not path.is_file() and not path.is_dir():
            raise error(f"{path}: is not a regular file (a device or a pipe); expected a file")
        raw = path.read_bytes()
    except IsADirectoryError:
        raise error(f"{path}: is a folder, expected a file") from None
    except OSError as exc:
        raise error(f"cannot read {path}: {exc.strerror}") from exc
    kind = next((k for magic, k in COMPRESSED.items() if raw.startswith(magic)), None)
    if kind is not None:
        if not compressed_ok:
            raise error(f"{path}: is {kind}-compressed; expected plain text (decompress it)")
        import bz2
        import gzip
        import lzma

        decompress = {"gzip": gzip.decompress, "xz": lzma.decompress, "bzip2": bz2.decompress}
        try:
            raw = decompress[kind](raw)
        except (OSError, EOFError, lzma.LZMAError, ValueError) as exc:
            raise error(f"{path}: is a damaged {kind} file ({exc})") from exc
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start});"
            " save it as UTF-8"
        ) from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; :class:`ConfigError` naming the file if unreadable or invalid."""
    path = Path(path)
    text = read_text(path, ConfigError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML: {exc}") from exc
    return data
