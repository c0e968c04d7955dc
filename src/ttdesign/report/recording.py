"""Which design values a computation reads: a recording view of the Design dataclass tree.

:func:`recording` returns a design that behaves as the given one (same class tree, ``==``,
hash, pickle, :func:`dataclasses.replace`) and notes each value read, as its dotted
design-file key (``pointing.wobble_arcsec``). A section of the report runs on such a view, and
its cache entry is keyed by the values of exactly the keys it read: a section that starts
reading another key is keyed by it too, without a list to keep by hand.

Whatever reads a whole section at once (``==``, ``hash``, ``repr``, pickling, ``__dict__``)
records every key below it: a result computed from the whole is keyed by the whole.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ttdesign.design.schema import Variants, leaf_specs

__all__ = ["Reads", "leaf_keys", "recording", "unwrap"]

_CLASSES: dict[type, type] = {}
_BASE: dict[type, type] = {}
_FIELDS: dict[type, dict[str, dataclasses.Field]] = {}  # the fields (not ClassVars) of each view class
_STATE = "_ttdesign_recording"  # (reads, prefix, wrapped children) on a recording instance


class Reads(set):
    """The dotted design-file keys read so far."""


def _key(field: dataclasses.Field) -> str:
    spec = field.metadata.get("spec")
    return spec.key if spec is not None else field.name


def leaf_keys(obj: Any, prefix: str = "") -> list[str]:
    """Every dotted design-file key below dataclass ``obj`` (its leaves; ``obj`` may be a
    recording view, read without recording)."""
    return list(leaf_specs(unwrap(obj), prefix))


def unwrap(obj: Any) -> Any:
    """The plain dataclass behind a recording view (``obj`` itself if it is not one)."""
    if isinstance(obj, _RecordingVariants):
        return Variants((name, unwrap(section)) for name, section in obj.plain_items())
    base = _BASE.get(type(obj))
    if base is None:
        return obj
    values = {f.name: unwrap(object.__getattribute__(obj, f.name)) for f in dataclasses.fields(base) if f.init}
    return base(**values)


def _record_all(obj: Any) -> None:
    """Note every key below a view (or below the views inside a copy made from one)."""
    state = object.__getattribute__(obj, "__dict__").get(_STATE)
    if state is not None:
        reads, prefix, _ = state
        reads.update(leaf_keys(obj, prefix))
        return
    for name in _FIELDS[type(obj)]:
        value = object.__getattribute__(obj, name)
        if type(value) in _BASE:
            _record_all(value)
        elif isinstance(value, _RecordingVariants):
            value.record_all()


def _getattribute(self: Any, name: str) -> Any:
    get = object.__getattribute__
    if name == "__dict__":
        _record_all(self)
        return get(self, name)
    fields = _FIELDS[type(self)]
    if name not in fields:
        return get(self, name)
    value = get(self, name)
    state = get(self, "__dict__").get(_STATE)
    if state is None:  # made by dataclasses.replace from a view: its parts record on their own
        return value
    reads, prefix, children = state
    field = fields[name]
    if isinstance(value, Variants):
        child = children.get(name)
        if child is None:
            table = field.metadata.get("key")
            child = children[name] = _RecordingVariants(value, reads, f"{prefix}{table}." if table else prefix)
        return child
    dotted = prefix + _key(field)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        child = children.get(name)
        if child is None:
            child = children[name] = recording(value, reads, dotted + ".")
        return child
    reads.add(dotted)
    return value


class _RecordingVariants(Variants):
    """A recording view of a slot's kinds: each kind's section read through it is a recording
    view under ``prefix + kind``; comparing or hashing the whole records every key below."""

    __slots__ = ("_children", "_prefix", "_reads")

    def __init__(self, plain: Variants, reads: Reads, prefix: str) -> None:
        super().__init__(plain.items())
        self._reads, self._prefix = reads, prefix
        self._children: dict[str, Any] = {}

    def plain_items(self) -> tuple[tuple[str, Any], ...]:
        return self._items

    def __getitem__(self, name: str) -> Any:
        child = self._children.get(name)
        if child is None:
            child = self._children[name] = recording(super().__getitem__(name), self._reads, f"{self._prefix}{name}.")
        return child

    def record_all(self) -> None:
        for name, section in self._items:
            self._reads.update(leaf_keys(section, f"{self._prefix}{name}."))

    def __eq__(self, other: object) -> bool:
        self.record_all()
        return unwrap(self) == unwrap(other)

    def __hash__(self) -> int:
        self.record_all()
        return hash(unwrap(self))

    def __reduce__(self) -> tuple:
        self.record_all()
        return unwrap(self).__reduce__()


def _eq(self: Any, other: Any) -> bool:
    _record_all(self)
    if type(other) in _BASE:
        _record_all(other)
    return unwrap(self) == unwrap(other)


def _hash(self: Any) -> int:
    _record_all(self)
    return hash(unwrap(self))


def _repr(self: Any) -> str:
    _record_all(self)
    return repr(unwrap(self))


def _reduce(self: Any) -> tuple:
    _record_all(self)
    plain = unwrap(self)
    return (type(plain), tuple(getattr(plain, f.name) for f in dataclasses.fields(plain) if f.init))


def _recording_class(cls: type) -> type:
    sub = _CLASSES.get(cls)
    if sub is None:
        namespace = {
            "__getattribute__": _getattribute,
            "__eq__": _eq,
            "__hash__": _hash,
            "__repr__": _repr,
            "__reduce__": _reduce,
            "__module__": cls.__module__,
            "__qualname__": f"Recording{cls.__qualname__}",
        }
        sub = _CLASSES[cls] = type(f"Recording{cls.__name__}", (cls,), namespace)
        _BASE[sub] = cls
        _FIELDS[sub] = {f.name: f for f in dataclasses.fields(cls)}
    return sub


def recording(obj: Any, reads: Reads, prefix: str = "") -> Any:
    """A view of dataclass ``obj`` that adds to ``reads`` the dotted key (after ``prefix``) of
    each value read through it."""
    obj = unwrap(obj)
    view: Any = object.__new__(_recording_class(type(obj)))
    for f in dataclasses.fields(obj):
        object.__setattr__(view, f.name, object.__getattribute__(obj, f.name))
    object.__getattribute__(view, "__dict__")[_STATE] = (reads, prefix, {})
    return view
