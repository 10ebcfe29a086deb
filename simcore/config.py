"""Typed, frozen dataclass configs and the one override mechanism every package uses.

A config is a frozen dataclass whose fields carry their own validation in ``metadata``
(built with :func:`bounded` and :func:`choice`). :func:`from_dict` deep-merges a plain
mapping (from TOML, the command line or keyword arguments) into a config class: nested
dataclass fields merge recursively instead of being replaced (the cautionary tale is
highway-env issue #723, where nested defaults were silently dropped), unknown keys are an
error that lists the allowed keys, and every value is type- and range-checked with a
message that names the field and its allowed range.

It also holds the two helpers every package's config files share: :data:`tomllib` (the
standard library's TOML reader, or ``tomli`` before Python 3.11) and :func:`deep_merge`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "ConfigError", "bounded", "check_field", "choice", "deep_merge", "describe_range", "from_dict", "nested",
    "to_dict", "tomllib", "validate",
]

T = TypeVar("T")


class ConfigError(ValueError):
    """A config value or key is invalid; the message names the field and what is allowed."""


def bounded(
    default: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    allow_inf: bool = False,
    doc: str = "",
) -> Any:
    """A numeric dataclass field whose value must lie in ``[lo, hi]`` (ends optionally open)
    and be finite (``allow_inf=True`` admits an infinite value inside the range)."""
    return dataclasses.field(
        default=default,
        metadata={"range": (lo, hi, lo_open, hi_open), "doc": doc, "allow_inf": allow_inf},
    )


def choice(default: str, options: Sequence[str], *, doc: str = "") -> Any:
    """A string dataclass field restricted to ``options``."""
    return dataclasses.field(default=default, metadata={"choices": tuple(options), "doc": doc})


def nested(factory: type, *, doc: str = "") -> Any:
    """A nested config dataclass field (merged key by key by :func:`from_dict`)."""
    return dataclasses.field(default_factory=factory, metadata={"doc": doc})


def describe_range(meta: Mapping[str, Any]) -> str:
    """Human-readable allowed range of a field, e.g. ``(0, 1]``."""
    lo, hi, lo_open, hi_open = meta["range"]
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def check_field(owner: str, field: dataclasses.Field[Any], value: Any) -> None:
    """Raise :class:`ConfigError` if ``value`` violates ``field``'s metadata."""
    name = f"{owner}.{field.name}"
    meta = field.metadata
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(f"config field '{name}' = {value!r} is not allowed; choose one of {list(meta['choices'])}")
    if "range" in meta:
        values = value if isinstance(value, tuple) else (value,)
        for item in values:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise ConfigError(f"config field '{name}' = {value!r} must be a number")
            lo, hi, lo_open, hi_open = meta["range"]
            if math.isnan(item) or (math.isinf(item) and not meta.get("allow_inf", False)):
                raise ConfigError(
                    f"config field '{name}' = {value!r} must be a finite number; allowed: finite values in "
                    f"{describe_range(meta)}"
                )
            bad = (
                math.isnan(item)
                or (lo is not None and (item < lo or (lo_open and item == lo)))
                or (hi is not None and (item > hi or (hi_open and item == hi)))
            )
            if bad:
                raise ConfigError(
                    f"config field '{name}' = {value!r} is out of range; allowed {describe_range(meta)}"
                )


def validate(config: Any) -> None:
    """Check every field of a config dataclass instance (recursing into nested configs)."""
    owner = type(config).__name__
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        if dataclasses.is_dataclass(value):
            validate(value)
        else:
            check_field(owner, field, value)


def _coerce(owner: str, name: str, annotation: Any, value: Any) -> Any:
    """Convert a TOML/CLI value to the field's declared type, or raise a clear error."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    full = f"{owner}.{name}"
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        return _coerce(owner, name, non_none[0], value)
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"config field '{full}' = {value!r} must be true or false")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config field '{full}' = {value!r} must be an integer")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config field '{full}' = {value!r} must be a number")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"config field '{full}' = {value!r} must be a string")
        return value
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"config field '{full}' = {value!r} must be a table of keys")
        return from_dict(annotation, value)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config field '{full}' = {value!r} must be a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(owner, name, args[0], v) for v in value)
        if len(args) != len(value):
            raise ConfigError(f"config field '{full}' = {value!r} must have {len(args)} entries")
        return tuple(_coerce(owner, name, a, v) for a, v in zip(args, value, strict=True))
    return value


def from_dict(cls: type[T], overrides: Mapping[str, Any] | None = None, base: T | None = None) -> T:
    """Build ``cls`` from ``base`` (or its defaults) with ``overrides`` deep-merged in.

    Raises :class:`ConfigError` naming the offending key for an unknown key, a value of
    the wrong type, or a value out of its declared range.
    """
    overrides = dict(overrides or {})
    instance = base if base is not None else cls()
    owner = cls.__name__
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ConfigError(f"unknown config key(s) {unknown} for {owner}; allowed keys: {sorted(fields)}")
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        current = getattr(instance, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, Mapping):
                raise ConfigError(f"config field '{owner}.{key}' must be a table of keys, got {value!r}")
            changes[key] = from_dict(type(current), value, current)
        else:
            changes[key] = _coerce(owner, key, hints[key], value)
            # range-check before the class's own cross-field checks (__post_init__) run
            check_field(owner, fields[key], changes[key])
    result = dataclasses.replace(instance, **changes)  # type: ignore[type-var]
    validate(result)
    return result


def to_dict(config: Any) -> dict[str, Any]:
    """A plain nested dict of a config (tuples become lists), suitable for TOML."""
    out: dict[str, Any] = {}
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        if dataclasses.is_dataclass(value):
            out[field.name] = to_dict(value)
        elif isinstance(value, tuple):
            out[field.name] = [to_dict(item) if dataclasses.is_dataclass(item) else item for item in value]
        elif value is None:
            continue
        else:
            out[field.name] = value
    return out


def deep_merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """A new dict: ``base`` with ``extra`` merged in, recursing where both hold a table
    (``extra`` wins). Nested tables are copied, never shared with the inputs, so the result
    may be changed freely."""
    out = {key: deep_merge(value, {}) if isinstance(value, Mapping) else value for key, value in base.items()}
    for key, value in extra.items():
        if isinstance(value, Mapping):
            out[key] = deep_merge(out[key] if isinstance(out.get(key), Mapping) else {}, value)
        else:
            out[key] = value
    return out
