"""Generic loader from nested dicts into frozen config dataclasses.

The schema is the dataclasses themselves: field types give the expected
types, ``spec(...)`` metadata gives ranges. Anything unexpected (an unknown
key, a wrong type, a value out of range) raises :class:`ConfigError` naming
the file and the dotted key.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

from robot.core.errors import ConfigError

T = TypeVar("T")


def spec(
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
) -> Any:
    """A required dataclass field with an allowed numeric range.

    Config fields carry no defaults: config.yaml is the one place that holds
    every tunable number, and a missing key is an error.
    """
    return dataclasses.field(metadata={"ge": ge, "gt": gt, "le": le, "lt": lt})


def build(cls: type[T], data: Any, source: str, prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data`` (a mapping), checking everything."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(
            source, prefix or "<top>", f"expected a mapping, got {describe_value(data)}"
        )
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for key in data:
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(source, _join(prefix, str(key)), f"unknown key (known: {known})")
    values: dict[str, Any] = {}
    for name, f in fields.items():
        key = _join(prefix, name)
        if name in data:
            values[name] = _convert(hints[name], data[name], source, key)
            _check_range(f, values[name], source, key)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(source, key, "missing required key")
    try:
        return cls(**values)
    except (ValueError, TypeError) as exc:
        raise ConfigError(source, prefix or "<top>", str(exc)) from None


def to_dict(obj: Any) -> Any:
    """Plain-data (YAML/JSON-ready) view of a config dataclass tree."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    return obj


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data['a']['b'] = value`` for ``dotted == 'a.b'``, creating levels."""
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = {}
            node[part] = child
        if not isinstance(child, dict):
            raise ConfigError("command line", dotted, f"'{part}' is not a section")
        node = child
    node[parts[-1]] = value


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def describe_value(value: Any) -> str:
    """What a parsed YAML value is, for error messages ("a string ('x')")."""
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"a number ({value})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if value is None:
        return "nothing (null)"
    return type(value).__name__


def _convert(tp: Any, value: Any, source: str, key: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, source, key)
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        others = [a for a in args if a is not type(None)]
        errors = []
        for a in others:
            try:
                return _convert(a, value, source, key)
            except ConfigError as exc:
                errors.append(exc.problem)
        raise ConfigError(source, key, " or ".join(errors))
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            allowed = ", ".join(repr(c) for c in choices)
            raise ConfigError(source, key, f"must be one of {allowed}, got {value!r}")
        return value
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, key, f"expected a list, got {describe_value(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, source, f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(source, key, f"expected a list of {len(args)}, got {len(value)}")
        return tuple(
            _convert(a, v, source, f"{key}[{i}]")
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"expected true or false, got {describe_value(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, key, f"expected an integer, got {describe_value(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, f"expected a number, got {describe_value(value)}")
        if not math.isfinite(value):
            raise ConfigError(source, key, f"expected a finite number, got {value}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, got {describe_value(value)}")
        return value
    raise ConfigError(source, key, f"unsupported config type {tp!r}")  # pragma: no cover


def _check_range(f: dataclasses.Field[Any], value: Any, source: str, key: str) -> None:
    md = f.metadata
    if not md or isinstance(value, bool):
        return
    items = value if isinstance(value, tuple) else (value,)
    for v in items:
        if not isinstance(v, (int, float)):
            continue
        if md.get("ge") is not None and not v >= md["ge"]:
            raise ConfigError(source, key, f"must be >= {md['ge']}, got {v}")
        if md.get("gt") is not None and not v > md["gt"]:
            raise ConfigError(source, key, f"must be > {md['gt']}, got {v}")
        if md.get("le") is not None and not v <= md["le"]:
            raise ConfigError(source, key, f"must be <= {md['le']}, got {v}")
        if md.get("lt") is not None and not v < md["lt"]:
            raise ConfigError(source, key, f"must be < {md['lt']}, got {v}")
