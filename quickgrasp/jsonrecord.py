"""Frozen result records with a fixed JSON form, and typed reading of that form back.

A record is a frozen dataclass deriving from :class:`JsonRecord`: ``to_json()`` gives a dict with the
fields in declaration order (a field's JSON key may differ from its name, see :func:`renamed`), tuples as
lists and nested records as dicts; a field declared with :func:`optional` is left out while it is None,
so a record written without it reads back and writes out the same bytes. ``from_reader()`` reads that
form back, each field by its annotation (:func:`convert_for`); :class:`JsonReader` reads one JSON object
key by key with a type check, and every error names the path of the bad value.
"""

from __future__ import annotations

import types
from collections.abc import Callable, Mapping
from dataclasses import field, fields
from typing import Any, Self, TypeVar, Union, get_args, get_origin, get_type_hints

from quickgrasp.errors import InputError

__all__ = [
    "JsonRecord",
    "JsonReader",
    "optional",
    "renamed",
    "to_json_value",
    "convert_for",
    "number",
    "integer",
    "string",
    "boolean",
    "numbers",
    "matrix",
    "strings",
    "array_of",
    "mapping_of",
    "nullable",
    "record",
]

T = TypeVar("T")
#: Converts one JSON value (and the path naming it in errors) to a typed value.
Convert = Callable[[object, str], T]


def optional(*, key: str | None = None) -> Any:
    """A field that defaults to None and is left out of the JSON while None."""
    return field(default=None, metadata={"omit_none": True, "key": key})


def renamed(key: str) -> Any:
    """A field written under another JSON key (a key that is no Python name, or reads badly as one)."""
    return field(metadata={"key": key})


class JsonRecord:
    """Mixin of the frozen result records: ``to_json()`` in field order (see the module)."""

    __slots__ = ()

    def to_json(self) -> dict[str, Any]:
        """The record as JSON-ready builtins: fields in order, optional ones left out while None."""
        out: dict[str, Any] = {}
        for f in fields(self):  # type: ignore[arg-type]  # every subclass is a dataclass
            value = getattr(self, f.name)
            if value is None and f.metadata.get("omit_none"):
                continue
            out[f.metadata.get("key") or f.name] = to_json_value(value)
        return out

    @classmethod
    def from_reader(cls, r: JsonReader) -> Self:
        """The record ``to_json()`` wrote: every field read by its annotation from its key, which must be
        present (null only for ``X | None``), except for an :func:`optional` field, None while absent."""
        values = {name: r.get(key, convert) for name, key, omit, convert in _fields(cls) if not omit or key in r.data}
        return cls(**values)


_FIELDS: dict[type, tuple[tuple[str, str, bool, Convert[Any]], ...]] = {}


def _fields(cls: type) -> tuple[tuple[str, str, bool, Convert[Any]], ...]:
    """Per field of the record class ``cls``: its name, JSON key, whether it is optional, its converter."""
    if cls not in _FIELDS:
        hints = get_type_hints(cls)
        _FIELDS[cls] = tuple(
            (f.name, f.metadata.get("key") or f.name, bool(f.metadata.get("omit_none")), convert_for(hints[f.name]))
            for f in fields(cls)
        )
    return _FIELDS[cls]


def to_json_value(value: object) -> Any:
    """Records as dicts, mappings with their keys in order, tuples and lists as lists; other values as they are."""
    if isinstance(value, JsonRecord):
        return value.to_json()
    if isinstance(value, Mapping):
        return {k: to_json_value(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [to_json_value(v) for v in value]
    return value


def _kind(value: object) -> str:
    return "null" if value is None else type(value).__name__


def number(value: object, where: str) -> float:
    """A JSON number (int or float, as written: the value is not converted)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where} must be a number, got {_kind(value)}")
    return value


def integer(value: object, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{where} must be an integer, got {_kind(value)}")
    return value


def string(value: object, where: str) -> str:
    if not isinstance(value, str):
        raise InputError(f"{where} must be a string, got {_kind(value)}")
    return value


def boolean(value: object, where: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(f"{where} must be true or false, got {_kind(value)}")
    return value


def _array(value: object, where: str) -> list[object]:
    if not isinstance(value, list):
        raise InputError(f"{where} must be an array, got {_kind(value)}")
    return value


def array_of(convert: Convert[T]) -> Convert[tuple[T, ...]]:
    """An array whose every item ``convert`` reads."""
    return lambda value, where: tuple(convert(v, f"{where}[{i}]") for i, v in enumerate(_array(value, where)))


def mapping_of(convert: Convert[T]) -> Convert[dict[str, T]]:
    """An object whose every value ``convert`` reads, keys in the file's order."""
    return lambda value, where: {k: convert(v, f"{where}[{k!r}]") for k, v in JsonReader(value, where).data.items()}


def nullable(convert: Convert[T]) -> Convert[T | None]:
    """``convert``, or None for null."""
    return lambda value, where: None if value is None else convert(value, where)


def record(read: Callable[[JsonReader], T]) -> Convert[T]:
    """An object read by ``read`` (a record's ``from_reader``)."""
    return lambda value, where: read(JsonReader(value, where))


#: An array of numbers.
numbers: Convert[tuple[float, ...]] = array_of(number)
#: An array of arrays of numbers (rows may differ in length).
matrix: Convert[tuple[tuple[float, ...], ...]] = array_of(numbers)
#: An array of strings.
strings: Convert[tuple[str, ...]] = array_of(string)

_SCALARS: dict[object, Convert[Any]] = {float: number, int: integer, str: string, bool: boolean}


def convert_for(hint: Any) -> Convert[Any]:
    """The converter of a field annotation: ``float``, ``int``, ``str``, ``bool``, ``X | None``,
    ``tuple[X, ...]``, ``list[X]``, ``dict[str, X]`` and :class:`JsonRecord` subclasses, nested."""
    if hint in _SCALARS:
        return _SCALARS[hint]
    if isinstance(hint, type) and issubclass(hint, JsonRecord):
        return record(hint.from_reader)
    origin, args = get_origin(hint), get_args(hint)
    if origin in (Union, types.UnionType) and len(args) == 2 and type(None) in args:
        return nullable(convert_for(args[args[0] is type(None)]))
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return array_of(convert_for(args[0]))
    if origin is list:
        items = array_of(convert_for(args[0]))
        return lambda value, where: list(items(value, where))
    if origin is dict and args[0] is str:
        return mapping_of(convert_for(args[1]))
    raise TypeError(f"no JSON converter for {hint!r}")


class JsonReader:
    """One JSON object, read key by key; a missing key or a value of the wrong type is an InputError
    naming its path (``where``) and what was expected."""

    __slots__ = ("data", "where")

    def __init__(self, data: object, where: str) -> None:
        if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
            raise InputError(f"{where} must be a JSON object, got {_kind(data)}")
        self.data: dict[str, object] = data
        self.where = where

    def path(self, key: str) -> str:
        return f"{self.where}.{key}"

    def get(self, key: str, convert: Convert[T]) -> T:
        """The value of ``key``, which must be present and not null."""
        if key not in self.data:
            raise InputError(f"{self.where} lacks {key!r}")
        return convert(self.data[key], self.path(key))

    def maybe(self, key: str, convert: Convert[T], *, missing: bool = False) -> T | None:
        """The value of ``key``, or None for null (or, if ``missing``, for an absent key)."""
        if key not in self.data:
            if missing:
                return None
            raise InputError(f"{self.where} lacks {key!r}")
        value = self.data[key]
        return None if value is None else convert(value, self.path(key))
