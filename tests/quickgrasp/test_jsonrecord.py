"""JsonRecord reads itself back from its field annotations: no hand-written reader needed."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest

from quickgrasp.errors import InputError
from quickgrasp.jsonrecord import JsonReader, JsonRecord, optional, renamed


@dataclass(frozen=True, slots=True, kw_only=True)
class _Inner(JsonRecord):
    count: int
    label: str | None


@dataclass(frozen=True, slots=True, kw_only=True)
class _Outer(JsonRecord):
    object_id: str = renamed("object")
    values: tuple[float, ...]
    inner: _Inner
    by_name: dict[str, _Inner]
    flags: list[bool]
    note: str | None = optional()


def _read(data: object) -> _Outer:
    return _Outer.from_reader(JsonReader(data, "f.json"))


def test_a_record_without_a_reader_round_trips() -> None:
    full = _Outer(
        object_id="a",
        values=(1.5, 2),
        inner=_Inner(count=3, label=None),
        by_name={"b": _Inner(count=0, label="x")},
        flags=[True, False],
        note="n",
    )
    for record in (full, _Outer(object_id="a", values=(), inner=full.inner, by_name={}, flags=[])):
        text = json.dumps(record.to_json())
        back = _read(json.loads(text))
        assert back == record and json.dumps(back.to_json()) == text
    data = json.loads(json.dumps(full.to_json()))
    assert list(data) == ["object", "values", "inner", "by_name", "flags", "note"]
    assert isinstance(_read(data).values[1], int)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("object"), "f.json lacks 'object'"),
        (lambda d: d["inner"].pop("label"), "f.json.inner lacks 'label'"),  # null allowed, absent not
        (lambda d: d.update(values=[1, "2"]), "f.json.values[1] must be a number, got str"),
        (lambda d: d["by_name"]["b"].update(count=1.0), "f.json.by_name['b'].count must be an integer, got float"),
        (lambda d: d.update(flags=[None]), "f.json.flags[0] must be true or false, got null"),
        (lambda d: d.update(note=3), "f.json.note must be a string, got int"),
    ],
)
def test_a_bad_value_is_named_by_its_path(edit, message) -> None:
    data = _Outer(
        object_id="a",
        values=(1.0,),
        inner=_Inner(count=1, label=None),
        by_name={"b": _Inner(count=2, label="y")},
        flags=[],
    ).to_json()
    edit(data)
    with pytest.raises(InputError) as err:
        _read(data)
    assert str(err.value) == message
