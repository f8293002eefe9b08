"""Strict TOML-table -> frozen-dataclass conversion: unknown keys and mistyped values are errors naming the key."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

from sim.errors import ConfigError, ScenarioError, SimError

__all__ = ["ScenarioError", "build_dataclass", "allowed_keys"]


def allowed_keys(cls: type) -> tuple[str, ...]:
    """The field names of dataclass ``cls`` in declaration order."""
    return tuple(f.name for f in dataclasses.fields(cls))


def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # annotations naming types only imported for checking
        return {f.name: f.type for f in dataclasses.fields(cls)}


_SINGULAR = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
_PLURAL = {float: "numbers", int: "integers", bool: "booleans", str: "strings"}


def _type_name(tp: Any) -> str:
    """How a TOML author would call type ``tp``: "a number", "an array of 3 numbers", ..."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"an array of {_PLURAL.get(args[0], str(args[0]))}"
        return f"an array of {len(args)} {_PLURAL.get(args[0], str(args[0]))}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp) if a is not type(None))
    if dataclasses.is_dataclass(tp):
        return "a table"
    return _SINGULAR.get(tp, str(tp))


def _toml(value: Any) -> str:
    """``value`` written as in a TOML file (true, "text", [1, 2])."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _subtable(where: str, key: str) -> str:
    """Message prefix of table ``key`` nested in ``where``: "" + "camera" -> "[camera]."."""
    if not where:
        return f"[{key}]."
    return f"[{where.strip('[].')}.{key}]."


def _coerce(value: Any, tp: Any, key: str, where: str) -> Any:
    """``value`` (from TOML) converted to type ``tp``; raises ScenarioError naming ``where``.``key``."""
    origin = typing.get_origin(tp)
    bad = ScenarioError(f"{where}{key} = {_toml(value)} is not {_type_name(tp)}")
    if origin in (typing.Union, types.UnionType):
        for arg in [a for a in typing.get_args(tp) if a is not type(None)]:
            try:
                return _coerce(value, arg, key, where)
            except ScenarioError:
                continue
        raise bad
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise bad
        return build_dataclass(typing.cast(type, tp), value, _subtable(where, key))
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list):
            raise bad
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], key, where) for v in value)
        if len(value) != len(args):
            raise ScenarioError(f"{where}{key} = {_toml(value)} needs exactly {len(args)} values")
        return tuple(_coerce(v, a, key, where) for v, a in zip(value, args))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise bad
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    return value  # types we do not know: handed to the dataclass's own validation


def build_dataclass(cls: type, table: dict[str, Any], where: str = "") -> Any:
    """Instance of frozen dataclass ``cls`` from a TOML table; defaults fill missing optional keys.

    Args:
        cls: the dataclass.
        table: the parsed TOML table.
        where: key prefix for messages, e.g. "[object]." .

    Raises:
        ScenarioError: unknown key (the message lists the allowed ones), a value of the wrong type,
            a missing required key, or a value the dataclass's validation rejects.
    """
    names = allowed_keys(cls)
    hints = _hints(cls)
    for key, value in table.items():
        if key not in names:
            shown = f"[{key}]" if not where and isinstance(value, dict) else f"{where}{key}"
            raise ScenarioError(f"unknown key {shown}; allowed: {', '.join(names)}")
    kwargs = {key: _coerce(value, hints.get(key, Any), key, where) for key, value in table.items()}
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in kwargs and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        name = missing[0]
        shown = (
            f"table {_subtable(where, name)[:-1]}"
            if dataclasses.is_dataclass(hints.get(name))
            else f"key {where}{name}"
        )
        raise ScenarioError(f"missing {shown} (required)")
    try:
        return cls(**kwargs)
    except ConfigError as exc:  # the dataclass's own check: name the table
        raise ScenarioError(f"{where.rstrip('.') or cls.__name__}: {exc}") from exc
    except ScenarioError:
        raise
    except (SimError, ValueError, TypeError) as exc:
        raise ScenarioError(f"{where.rstrip('.') or cls.__name__}: {exc}") from exc
