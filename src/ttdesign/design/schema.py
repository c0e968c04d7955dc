"""Typed design-file sections: fields that know their file key, unit and allowed range.

A section of the design file is a frozen dataclass whose fields are declared with
:func:`quantity`, :func:`axes`, :func:`choice`, :func:`integer` or :func:`flag`. The field
name is the SI quantity used by the models (``wobble``, rad); the metadata carries the key the
file uses (``wobble_arcsec``), the unit of that key and the allowed range in that unit. Reading
and writing a section (:func:`section_from_dict`, :func:`section_to_dict`) convert at this edge
only, and every rejected value raises :class:`DesignError` naming the dotted key and the range.

A slot that takes one of several kinds of component (the sensor, the bearing, the motor, the
rings) is a tagged union: a :class:`Registry` of the kinds, each with the section class of its
own keys; a :func:`choice` over the registry names the kind used, and a :func:`variants`
field holds the sections of the kinds the file describes (:class:`Variants`), each under its
kind's name. Registering a kind is all the schema needs to read, write, check and document it.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import re
import reprlib
import typing
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any

from ttdesign.design import units

__all__ = [
    "AXES",
    "DesignError",
    "ReferenceRow",
    "Registry",
    "Rule",
    "Variants",
    "axes",
    "check_rules",
    "file_value",
    "choice",
    "field_for",
    "file_key",
    "flag",
    "integer",
    "leaf_specs",
    "quantity",
    "read_value",
    "reference_rows",
    "rule",
    "section_from_dict",
    "section_to_dict",
    "spec",
    "spec_of",
    "subsection",
    "text",
    "variant_tables",
    "variants",
]


class DesignError(ValueError):
    """A design file or ``--set`` value is invalid; the message names the key and the range."""


#: The three axes, outer to inner: the order of every per-axis value (``axes`` fields, and the
#: models' ``AXIS_NAMES``).
AXES = ("outer", "middle", "inner")


@dataclasses.dataclass(frozen=True)
class _Spec:
    key: str
    kind: str  # "quantity" | "axes" | "choice" | "integer" | "flag" | "text" | "list"
    unit: str | None = None
    lo: float | None = None
    hi: float | None = None
    choices: Sequence[str] = ()  #: a tuple, or a :class:`Registry` (its names when read)
    length: int | None = None
    doc: str = ""
    note: str = ""  #: where a range comes from, appended to the allowed range
    exact: bool = False  #: written with every digit (computed values a rounding would move)

    def range_text(self) -> str:
        text = self._range_text()
        return f"{text} ({self.note})" if self.note else text

    def _number(self, x: float) -> str:
        return str(int(x)) if self.kind == "integer" else f"{x:g}"

    def _range_text(self) -> str:
        unit = f" {self.unit}" if self.unit and self.unit not in ("1", "count") else ""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "flag":
            return "true or false"
        if self.kind == "text":
            return "a string"
        parts = []
        if self.lo is not None:
            parts.append(f">= {self._number(self.lo)}{unit}")
        if self.hi is not None:
            parts.append(f"<= {self._number(self.hi)}{unit}")
        what = "an integer" if self.kind == "integer" else "a finite number"
        if self.kind == "axes":
            what = "one number or three (outer, middle, inner), each a finite number"
        if self.kind == "list":
            what = f"a list of {self.length} finite numbers" if self.length else "a list of finite numbers"
        return what + (" " + " and ".join(parts) if parts else "")


def _field(spec: _Spec) -> Any:
    return dataclasses.field(metadata={"spec": spec})


def quantity(key: str, unit: str, lo: float | None = 0.0, hi: float | None = None, doc: str = "") -> Any:
    """A scalar physical quantity, stored in SI; the file gives it in ``unit``.

    Parameters
    ----------
    key : str
        The design-file key (carries its unit).
    unit : str
        The key's file unit.
    lo, hi : float or None, optional
        Allowed range in ``unit`` (default at least 0, no upper end); None for no bound.
    doc : str, optional
        One line for the design-file reference.

    Returns
    -------
    dataclasses.Field
        The field, its spec in the metadata.
    """
    return _field(_Spec(key, "quantity", unit, lo, hi, doc=doc))


def axes(key: str, unit: str, lo: float | None = 0.0, hi: float | None = None, doc: str = "") -> Any:
    """One value per axis (outer, middle, inner), stored in SI as a 3-tuple.

    Parameters
    ----------
    key : str
        The design-file key (carries its unit: ``wobble_arcsec``).
    unit : str
        The key's file unit (``"arcsec"``).
    lo, hi : float or None, optional
        Allowed range of each value in ``unit`` (default at least 0, no upper end); None for no bound.
    doc : str, optional
        One line for the design-file reference.

    Returns
    -------
    dataclasses.Field
        The field, its spec in the metadata.
    """
    return _field(_Spec(key, "axes", unit, lo, hi, doc=doc))


def values(
    key: str,
    unit: str,
    length: int | None = None,
    lo: float | None = 0.0,
    hi: float | None = None,
    doc: str = "",
    exact: bool = False,
) -> Any:
    """A list of quantities in ``unit``, stored in SI as a tuple; ``exact``: written with
    every digit (a filter's coefficients, which 15 digits would move)."""
    return _field(_Spec(key, "list", unit, lo, hi, length=length, doc=doc, exact=exact))


def subsection() -> Any:
    """A nested section: a table of its own, with its own keys.

    Returns
    -------
    dataclasses.Field
        The field (no spec: its type, a section class, says what it holds).
    """
    return dataclasses.field(metadata={})


def choice(key: str, choices: Sequence[str], doc: str = "") -> Any:
    """One of a set of strings: a fixed tuple, or a :class:`Registry` (the kinds registered
    when the value is read).

    Parameters
    ----------
    key : str
        The design-file key.
    choices : Sequence of str or Registry
        The allowed strings.
    doc : str, optional
        One line for the design-file reference.

    Returns
    -------
    dataclasses.Field
        The field, its spec in the metadata.
    """
    return _field(_Spec(key, "choice", choices=choices, doc=doc))


class Registry(Sequence[str]):
    """The kinds one slot of the design may take (a tagged union): each kind's name, the value
    of the slot's :func:`choice`, with the section class of its own keys. A sequence of the
    names, in the order registered (the order the design file and the reference list them)."""

    def __init__(self, slot: str) -> None:
        self.slot = slot  #: dotted key of the slot's table, e.g. ``"sensor"``
        self._sections: dict[str, type] = {}

    def add(self, name: str, section: type) -> None:
        """Register kind ``name`` with the section class of its keys (again with the same class:
        nothing changes).

        Parameters
        ----------
        name : str
            The kind's name, a design-file key (an identifier).
        section : type
            The section dataclass of its keys.
        """
        known = self._sections.get(name)
        if known is not None and known is not section:
            raise ValueError(f"{self.slot} kind {name!r} is registered already, with {known.__name__}")
        if not name.isidentifier():
            raise ValueError(f"{self.slot} kind {name!r}: a kind's name is a design-file key (an identifier)")
        self._sections[name] = section

    def remove(self, name: str) -> None:
        """Unregister kind ``name`` (a kind a test registered for itself).

        Parameters
        ----------
        name : str
            A registered kind.
        """
        del self._sections[name]

    def section(self, name: str) -> type:
        """The section class of kind ``name``.

        Parameters
        ----------
        name : str
            A registered kind.

        Returns
        -------
        type
            Its section dataclass.
        """
        return self._sections[name]

    def __getitem__(self, index: Any) -> Any:
        return tuple(self._sections)[index]

    def __len__(self) -> int:
        return len(self._sections)

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._sections))

    def __contains__(self, name: object) -> bool:
        return name in self._sections

    def __repr__(self) -> str:
        return f"Registry({self.slot!r}, {list(self._sections)!r})"


class Variants(Mapping[str, Any]):
    """The sections of a slot's kinds that a design describes: kind name -> section, in the
    registry's order; immutable and hashable, like the dataclass sections around it."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, Any] | Iterable[tuple[str, Any]] = ()) -> None:
        self._items: tuple[tuple[str, Any], ...] = tuple(dict(items).items())

    def __getitem__(self, name: str) -> Any:
        for key, value in self._items:
            if key == name:
                return value
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return iter([key for key, _ in self._items])

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(self._items)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Variants) and self._items == other._items

    def __repr__(self) -> str:
        return f"Variants({dict(self._items)!r})"

    def __reduce__(self) -> tuple:
        return (Variants, (self._items,))

    def replace(self, name: str, section: Any) -> Variants:
        """A copy with kind ``name``'s section ``section`` (added if it was not there).

        Parameters
        ----------
        name : str
            The kind.
        section : Any
            Its section (a section dataclass instance).

        Returns
        -------
        Variants
            The new variants.
        """
        return Variants({**dict(self._items), name: section})


def variants(registry: Registry, key: str | None = None, selector: str = "type") -> Any:
    """The sections of ``registry``'s kinds: each under its kind's name, in the section's own
    table (``key=None``: ``[sensor.inductosyn]``) or in a table of its own (``key="types"``:
    ``[motor.types.induction_laminated_copper]``). A kind's section may be absent unless the
    field ``selector`` (the slot's :func:`choice`) names it.

    Parameters
    ----------
    registry : Registry
        The slot's kinds.
    key : str or None, optional
        The table of the kinds' sections below the section (default None: the section's own table).
    selector : str, optional
        The name of the section's field that chooses the kind (default ``"type"``).

    Returns
    -------
    dataclasses.Field
        The field, holding a ``Variants`` mapping of kind name to section.
    """
    return dataclasses.field(metadata={"variants": registry, "key": key, "selector": selector})


def _variants_of(f: dataclasses.Field) -> Registry | None:
    return f.metadata.get("variants")


def _variant_prefix(f: dataclasses.Field) -> str:
    """Dotted prefix of the kinds' tables below their section ("" or "types.")."""
    key = f.metadata.get("key")
    return f"{key}." if key else ""


def integer(key: str, lo: int | None = None, hi: int | None = None, doc: str = "") -> Any:
    """An integer count.

    Parameters
    ----------
    key : str
        The design-file key.
    lo, hi : int or None, optional
        Allowed range (default none).
    doc : str, optional
        One line for the design-file reference.

    Returns
    -------
    dataclasses.Field
        The field, its spec in the metadata (unit ``"count"``).
    """
    return _field(_Spec(key, "integer", "count", lo, hi, doc=doc))


def flag(key: str, doc: str = "") -> Any:
    """A boolean switch.

    Parameters
    ----------
    key : str
        The design-file key.
    doc : str, optional
        One line for the design-file reference.

    Returns
    -------
    dataclasses.Field
        The field, its spec in the metadata.
    """
    return _field(_Spec(key, "flag", doc=doc))


def text(key: str, doc: str = "") -> Any:
    """A free string (names, descriptions).

    Parameters
    ----------
    key : str
        The design-file key.
    doc : str, optional
        One line for the design-file reference.

    Returns
    -------
    dataclasses.Field
        The field, its spec in the metadata.
    """
    return _field(_Spec(key, "text", doc=doc))


def file_key(cls: type, name: str) -> str:
    """The design-file key of field ``name`` of section class ``cls``.

    Parameters
    ----------
    cls : type
        A section class.
    name : str
        The field's (SI) name, e.g. ``"wobble"``.

    Returns
    -------
    str
        Its file key, e.g. ``"wobble_arcsec"`` (the field name where the field has no spec).

    Raises
    ------
    KeyError
        If ``cls`` has no field ``name``.
    """
    for f in dataclasses.fields(cls):
        if f.name == name:
            spec = f.metadata.get("spec")
            return spec.key if spec else f.name
    raise KeyError(name)


def leaf_specs(obj: Any, prefix: str = "") -> dict[str, _Spec | None]:
    """Every dotted design-file key below the dataclass ``obj`` (a design or a section) with
    its field spec (None for a field that has none).

    Parameters
    ----------
    obj : object
        A section dataclass instance.
    prefix : str, optional
        Prepended to every key (``"sensor."``); default none.

    Returns
    -------
    dict of str to _Spec or None
        Each dotted file key, in field order, with its spec.
    """
    out: dict[str, _Spec | None] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        spec = f.metadata.get("spec")
        key = f"{prefix}{spec.key if spec else f.name}"
        if _variants_of(f) is not None:
            for name, section in value.items():
                out.update(leaf_specs(section, f"{prefix}{_variant_prefix(f)}{name}."))
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            out.update(leaf_specs(value, key + "."))
        else:
            out[key] = spec
    return out


def spec_of(cls: type, key: str) -> _Spec:
    """The field spec of design-file key ``key`` of section class ``cls`` (for checking a
    command-line value against the same range, with the same message).

    Parameters
    ----------
    cls : type
        A section class.
    key : str
        One of its file keys.

    Returns
    -------
    _Spec
        The key's spec.

    Raises
    ------
    KeyError
        If ``cls`` has no such key.
    """
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        if spec is not None and spec.key == key:
            return spec
    raise KeyError(key)


def spec(
    kind: str,
    key: str,
    unit: str | None = None,
    lo: float | None = None,
    hi: float | None = None,
    note: str = "",
) -> _Spec:
    """A spec for a value that is not a design key (a command-line option): ``kind`` is
    ``"quantity"`` or ``"integer"``; ``note`` says where the range comes from.

    Parameters
    ----------
    kind : str
        ``"quantity"`` or ``"integer"``.
    key : str
        The name the messages use (an option, ``--rate``).
    unit : str or None, optional
        The unit of a quantity (ignored for an integer, whose unit is ``"count"``).
    lo, hi : float or None, optional
        Allowed range in ``unit`` (default none).
    note : str, optional
        Where the range comes from, appended to the range text.

    Returns
    -------
    _Spec
        The spec, for :func:`read_value`.

    Raises
    ------
    ValueError
        If ``kind`` is neither.
    """
    if kind not in ("quantity", "integer"):
        raise ValueError(f"kind must be 'quantity' or 'integer', got {kind!r}")
    return _Spec(key, kind, unit if kind == "quantity" else "count", lo, hi, note=note)


#: How an echoed value is shown in an error line: as ``repr`` up to these sizes, then cut with
#: ``...`` (a 2 MB string or a list nested 3000 deep is not echoed whole, nor recursed into).
_ECHO = reprlib.Repr()  # Python 3.11's takes no keyword arguments
_ECHO.maxlevel, _ECHO.maxlist, _ECHO.maxtuple, _ECHO.maxdict = 4, 12, 12, 12
_ECHO.maxstring, _ECHO.maxother, _ECHO.maxlong = 120, 120, 60


def shown(value: object) -> str:
    """``repr(value)`` for an error line, cut where it would be long or deep."""
    return _ECHO.repr(value)


def read_value(raw: object, where: str, field_spec: _Spec) -> Any:
    """Check ``raw`` (file units, or a string with its own unit) against ``field_spec``; the
    value in SI, or :class:`DesignError` naming ``where`` and the allowed range.

    Parameters
    ----------
    raw : object
        The value as the file or the command line gives it.
    where : str
        The dotted key, for the message.
    field_spec : _Spec
        The key's spec (kind, unit, range).

    Returns
    -------
    object
        The value in SI (a float, a tuple for axes and list keys, an int, a str or a bool).

    Raises
    ------
    ~ttdesign.design.schema.DesignError
        If ``raw`` is of the wrong kind, not finite or out of range.
    """
    return _read(raw, where, field_spec)


def _finite(value: float, where: str, spec: _Spec) -> float:
    if not math.isfinite(value):
        raise DesignError(f"{where}: got {shown(value)}; allowed: {spec.range_text()}")
    return value


def _check_range(value_in_unit: float, where: str, spec: _Spec, given: object) -> None:
    if (spec.lo is not None and value_in_unit < spec.lo) or (spec.hi is not None and value_in_unit > spec.hi):
        raise DesignError(f"{where}: got {shown(given)}; allowed: {spec.range_text()}")


def _read_quantity(raw: object, where: str, spec: _Spec) -> float:
    assert spec.unit is not None
    try:
        si = units.parse_quantity(raw, spec.unit)
    except units.UnitError as exc:
        raise DesignError(f"{where}: {exc}; allowed: {spec.range_text()}") from None
    _finite(si, where, spec)
    # A plain number is in the key's unit: check it as given (the round trip through SI may
    # move a range's end by an ulp); a value with its own unit, converted to the key's unit.
    if isinstance(raw, (int, float)) and not isinstance(raw, bool):
        given = float(raw)
    else:
        given = units.from_si(si, spec.unit)
    _check_range(given, where, spec, raw)
    return si


def _read(raw: object, where: str, spec: _Spec) -> Any:
    if spec.kind == "quantity":
        return _read_quantity(raw, where, spec)
    if spec.kind == "axes":
        if not isinstance(raw, list):
            return (_read_quantity(raw, where, spec),) * 3
        if len(raw) != 3:
            raise DesignError(f"{where}: got {len(raw)} values; allowed: {spec.range_text()}")
        return tuple(_read_quantity(v, f"{where}[{AXES[i]}]", spec) for i, v in enumerate(raw))
    if spec.kind == "list":
        if not isinstance(raw, list):
            raise DesignError(f"{where}: got {shown(raw)}; allowed: {spec.range_text()}")
        if spec.length is not None and len(raw) != spec.length:
            raise DesignError(f"{where}: got {len(raw)} values; allowed: {spec.range_text()}")
        return tuple(_read_quantity(v, f"{where}[{i}]", spec) for i, v in enumerate(raw))
    if spec.kind == "integer":
        if isinstance(raw, bool) or not isinstance(raw, int):
            if isinstance(raw, float) and raw.is_integer():
                raw = int(raw)
            else:
                raise DesignError(f"{where}: got {shown(raw)}; allowed: {spec.range_text()}")
        _check_range(raw, where, spec, raw)
        return int(raw)
    if spec.kind == "choice":
        if raw not in spec.choices:
            raise DesignError(f"{where}: got {shown(raw)}; allowed: {spec.range_text()}")
        return raw
    if spec.kind == "flag":
        if not isinstance(raw, bool):
            raise DesignError(f"{where}: got {shown(raw)}; allowed: {spec.range_text()}")
        return raw
    if spec.kind == "text":
        if not isinstance(raw, str):
            raise DesignError(f"{where}: got {shown(raw)}; allowed: {spec.range_text()}")
        return raw
    raise AssertionError(spec.kind)


@dataclasses.dataclass(frozen=True)
class Rule:
    """A check between keys of one section: ``test`` takes the values of ``keys`` (file keys,
    dotted below the section, in file units) and is true when they fit together; ``text``
    states the rule in those keys. A key may name the chosen kind of a slot by its selector in
    braces (``signal_transmission.{signal_transmission.type}.max_rpm``)."""

    keys: tuple[str, ...]
    test: Callable[..., bool]
    text: str

    def keys_of(self, obj: Any) -> list[str]:
        """The keys with each ``{selector}`` replaced by its value in section ``obj``.

        Parameters
        ----------
        obj : Any
            The section the selectors are read from.

        Returns
        -------
        list[str]
            The dotted keys.
        """
        return [_TEMPLATE.sub(lambda m: str(file_value(obj, m.group(1))), k) for k in self.keys]


_TEMPLATE = re.compile(r"\{([A-Za-z0-9_.]+)\}")


def rule(keys: str, test: Callable[..., bool], text: str) -> Rule:
    """A :class:`Rule` on the space-separated ``keys``.

    Parameters
    ----------
    keys : str
        The file keys the rule reads, separated by spaces (dotted below the section; a
        ``{selector}`` is replaced by its value).
    test : callable
        Takes their values (file units) in that order; true when they fit together.
    text : str
        The rule in those keys, for the message.

    Returns
    -------
    Rule
        The rule.
    """
    return Rule(tuple(keys.split()), test, text)


def file_value(obj: Any, dotted: str) -> Any:
    """The value of the dotted design-file key ``dotted`` of section ``obj``, in file units
    (reads that one value, and the sections along its path).

    Parameters
    ----------
    obj : object
        A section dataclass (a design or one of its sections).
    dotted : str
        A design-file key below it (``"sensor.inductosyn.cycle_error_arcsec"``).

    Returns
    -------
    object
        The value in the key's file unit (a list for an axes or list key); a section dataclass if
        ``dotted`` names a table.

    Raises
    ------
    KeyError
        If no field holds the key.
    """
    value = obj
    parts = dotted.split(".")
    while parts:
        part = parts.pop(0)
        field = field_for(value, part)
        if field is None:
            raise KeyError(dotted)
        if _variants_of(field) is not None:
            if field.metadata.get("key"):  # the kinds' own table: the next part names the kind
                part = parts.pop(0) if parts else ""
            value = getattr(value, field.name)[part]
            continue
        value = getattr(value, field.name)
        spec = field.metadata.get("spec")
        if spec is not None:
            return _write(value, spec)
    return value


def field_for(section: Any, key: str) -> dataclasses.Field | None:
    """The field of dataclass ``section`` that holds file key ``key`` (a kind's name: the
    variants field whose kinds sit in the section's own table).

    Parameters
    ----------
    section : object
        A section dataclass or its class.
    key : str
        One file key of that section (no dots).

    Returns
    -------
    dataclasses.Field or None
        The field, or None if the section has no such key.
    """
    for f in dataclasses.fields(section):
        registry = _variants_of(f)
        if registry is not None:
            if f.metadata.get("key") == key or (not f.metadata.get("key") and key in registry):
                return f
        elif (f.metadata.get("spec") or _NoSpec(f.name)).key == key:
            return f
    return None


@dataclasses.dataclass(frozen=True)
class _NoSpec:
    key: str


def check_rules(cls: type, obj: Any, where: str) -> None:
    """Raise :class:`DesignError` naming the keys if section ``obj`` breaks a rule of ``cls``.

    Parameters
    ----------
    cls : type
        The section class, with its ``__rules__`` and its variants fields.
    obj : object
        The section, an instance of ``cls`` (SI values).
    where : str
        The section's dotted table in the file (``""`` for the top level), for the message.

    Raises
    ------
    ~ttdesign.design.schema.DesignError
        If a selector names a kind the section does not describe, or a rule does not hold: the
        rule's keys, their values in file units and the rule's text.
    """
    for f in dataclasses.fields(cls):
        if _variants_of(f) is not None:
            _check_selected(obj, f, where)
    for r in getattr(cls, "__rules__", ()):
        own = r.keys_of(obj)
        values = [file_value(obj, k) for k in own]
        if not r.test(*values):
            keys = [f"{where}.{k}" if where else k for k in own]
            others = zip(keys[1:], values[1:], strict=True)
            got = f"got {shown(values[0])} with " + ", ".join(f"{k} = {shown(v)}" for k, v in others)
            raise DesignError(f"{keys[0]}: {got}; allowed: {r.text}")


def _check_selected(obj: Any, f: dataclasses.Field, where: str) -> None:
    """The kind the selector names must be described: its section among the variants."""
    selector = f.metadata["selector"]
    name = getattr(obj, selector)
    if name not in getattr(obj, f.name):
        prefix = f"{where}." if where else ""
        raise DesignError(
            f"{prefix}{selector}: got {shown(name)}, whose table [{prefix}{_variant_prefix(f)}{name}] the design"
            " does not have; allowed: a kind the design describes"
        )


def _is_section(tp: object) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """A section class's type hints (a class's never change; ``typing.get_type_hints`` took
    most of the time of building a design, which the synthesis does thousands of times).
    Read-only: the dict is shared."""
    return typing.get_type_hints(cls)


def section_from_dict(cls: type, data: Mapping[str, Any], where: str) -> Any:
    """Build section ``cls`` from its design-file table ``data`` (file units) at ``where``.

    Parameters
    ----------
    cls : type
        The section class.
    data : Mapping
        Its design-file table (file units).
    where : str
        The table's dotted name (``""`` for the top level), for the messages.

    Returns
    -------
    object
        The section, an instance of ``cls`` (SI values).

    Raises
    ------
    ~ttdesign.design.schema.DesignError
        On a missing or unknown key, a value of the wrong kind or out of range, or a broken rule.
    """
    if not isinstance(data, Mapping):
        raise DesignError(f"{where}: expected a table, got {shown(data)}")
    hints = _hints(cls)
    by_key: dict[str, dataclasses.Field] = {}
    inline: list[dataclasses.Field] = []  # variants whose kinds sit in this table
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        registry = _variants_of(f)
        if registry is not None and not f.metadata.get("key"):
            inline.append(f)
            by_key.update((name, f) for name in registry)
        else:
            by_key[spec.key if spec else (f.metadata.get("key") or f.name)] = f
    _refuse_unknown(data, by_key, where)
    kwargs: dict[str, Any] = {f.name: {} for f in inline}
    for key, f in by_key.items():
        dotted = f"{where}.{key}" if where else key
        registry = _variants_of(f)
        if registry is not None and f in inline:
            if key in data:
                kwargs[f.name][key] = section_from_dict(registry.section(key), data[key], dotted)
            continue
        if key not in data:
            raise DesignError(f"missing key {dotted}")
        if registry is not None:
            kwargs[f.name] = _variants_from_dict(registry, data[key], dotted)
            continue
        tp = hints[f.name]
        if _is_section(tp):
            kwargs[f.name] = section_from_dict(tp, data[key], dotted)
        else:
            kwargs[f.name] = _read(data[key], dotted, f.metadata["spec"])
    for f in inline:  # in the file's order (a table written back keeps it)
        kwargs[f.name] = Variants((name, kwargs[f.name][name]) for name in data if name in kwargs[f.name])
    obj = cls(**kwargs)
    check_rules(cls, obj, where)
    return obj


def _refuse_unknown(data: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
    known = set(allowed)
    unknown = sorted(set(data) - known)
    if unknown:
        prefix = f"{where}." if where else ""
        raise DesignError(f"unknown key {prefix}{unknown[0]}; allowed keys here: {', '.join(sorted(known))}")


def _variants_from_dict(registry: Registry, data: Any, where: str) -> Variants:
    """The kinds' table ``data`` at ``where``: each registered kind it describes, by its section."""
    if not isinstance(data, Mapping):
        raise DesignError(f"{where}: expected a table, got {shown(data)}")
    _refuse_unknown(data, registry, where)
    return Variants((name, section_from_dict(registry.section(name), data[name], f"{where}.{name}")) for name in data)


def _write(value: Any, spec: _Spec) -> Any:
    unit = typing.cast(str, spec.unit)  # numbers (quantity, axes, list) always have one
    if spec.kind == "quantity":
        return _tidy(units.from_si(value, unit))
    if spec.kind in ("axes", "list"):
        if spec.exact:
            return [units.from_si(v, unit) for v in value]
        return [_tidy(units.from_si(v, unit)) for v in value]
    return value


def _tidy(x: float) -> float:
    # Conversions through SI leave 1e-16 residue (0.019999999999999997); print 15 digits.
    return float(f"{x:.15g}")


def section_to_dict(obj: Any) -> dict[str, Any]:
    """The design-file table (file units) of section ``obj``; inverse of section_from_dict.

    Parameters
    ----------
    obj : object
        A section dataclass instance (SI values).

    Returns
    -------
    dict
        Its table, values in file units (nested tables for subsections and kinds).
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        spec = f.metadata.get("spec")
        if _variants_of(f) is not None:
            kinds = {name: section_to_dict(section) for name, section in value.items()}
            if f.metadata.get("key"):
                out[f.metadata["key"]] = kinds
            else:
                out.update(kinds)
        elif dataclasses.is_dataclass(value):
            out[f.name if spec is None else spec.key] = section_to_dict(value)
        else:
            assert spec is not None, f"{f.name}: a value field carries its spec"
            out[spec.key] = _write(value, spec)
    return out


@dataclasses.dataclass(frozen=True)
class ReferenceRow:
    """One key of the design file as the reference documentation lists it (file units, not SI).

    ``section`` is the dotted table holding the key (``""`` at the top level) and
    ``section_doc`` the first paragraph of that table's class docstring; ``key`` is the full
    dotted key (as ``--set`` takes it); ``unit``, ``allowed`` and ``doc`` come from the field's
    spec (``allowed`` is the text a rejected value's error message shows); ``default`` is the
    value in the defaults given to :func:`reference_rows` (``None`` where they have none).
    """

    section: str
    section_doc: str
    key: str
    kind: str
    unit: str | None
    allowed: str
    default: Any
    doc: str


def _first_paragraph(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    if doc.startswith(f"{cls.__name__}("):  # the signature dataclasses write when there is no docstring
        return ""
    return " ".join(doc.split("\n\n")[0].split())


def reference_rows(cls: type, defaults: Mapping[str, Any] | None = None, where: str = "") -> list[ReferenceRow]:
    """Every key of section ``cls`` and of its subsections, one row each, in file order.

    A section's own keys come first (declaration order), then its subsections, depth first, as
    in a TOML file. ``defaults`` is the matching design table in file units, e.g.
    ``design_to_dict(load_design())`` for :class:`~ttdesign.design.config.Design`.

    Parameters
    ----------
    cls : type
        A section class (``Design`` for the whole file).
    defaults : Mapping or None, optional
        Its design table in file units, for the default column (default none).
    where : str, optional
        The section's dotted table (default the top level).

    Returns
    -------
    list of ReferenceRow
        One row per key, in file order.
    """
    defaults = {} if defaults is None else defaults
    hints = _hints(cls)
    rows: list[ReferenceRow] = []
    subsections: list[tuple[str, type]] = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        key = spec.key if spec else f.name
        registry = _variants_of(f)
        if registry is not None:
            given = value_in(defaults, f.metadata["key"]) if f.metadata.get("key") else defaults
            names = [n for n in given or {} if n in registry] + [n for n in registry if n not in (given or {})]
            subsections += [(f"{_variant_prefix(f)}{name}", registry.section(name)) for name in names]
            continue
        if _is_section(hints[f.name]):
            subsections.append((key, hints[f.name]))
            continue
        assert spec is not None, f"{f.name}: a value field carries its spec"
        rows.append(
            ReferenceRow(
                section=where,
                section_doc=_first_paragraph(cls),
                key=f"{where}.{key}" if where else key,
                kind=spec.kind,
                unit=spec.unit,
                allowed=spec.range_text(),
                default=defaults.get(key),
                doc=spec.doc,
            )
        )
    for key, sub in subsections:
        sub_defaults = value_in(defaults, key)
        rows += reference_rows(
            sub, sub_defaults if isinstance(sub_defaults, Mapping) else None, f"{where}.{key}" if where else key
        )
    return rows


def value_in(table: Mapping[str, Any], dotted: str) -> Any:
    """The value at dotted key ``dotted`` of the nested ``table``, or None."""
    value: Any = table
    for part in dotted.split("."):
        if not isinstance(value, Mapping):
            return None
        value = value.get(part)
    return value


def variant_tables(cls: type, where: str = "") -> dict[str, Registry]:
    """The dotted tables below section class ``cls`` that hold a slot's kinds, with the slot's
    registry (``{"sensor": SENSORS, "motor.types": MOTORS, ...}`` for the design).

    Parameters
    ----------
    cls : type
        A section class (``Design`` for the whole file).
    where : str, optional
        The section's dotted table (default the top level).

    Returns
    -------
    dict of str to Registry
        Each dotted table that holds a slot's kinds, with the slot's registry.
    """
    out: dict[str, Registry] = {}
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        key = spec.key if spec else f.name
        dotted = f"{where}.{key}" if where else key
        registry = _variants_of(f)
        if registry is not None:
            table = f"{where}.{f.metadata['key']}" if f.metadata.get("key") else where
            out[table.strip(".")] = registry
            for name in registry:
                out.update(variant_tables(registry.section(name), f"{table}.{name}".strip(".")))
        elif _is_section(hints[f.name]):
            out.update(variant_tables(hints[f.name], dotted))
    return out
