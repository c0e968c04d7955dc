"""Typed design-file sections: fields that know their file key, unit and allowed range.

A section of the design file is a frozen dataclass whose fields are declared with
:func:`quantity`, :func:`axes`, :func:`choice`, :func:`integer` or :func:`flag`. The field
name is the SI quantity used by the models (``wobble``, rad); the metadata carries the key the
file uses (``wobble_arcsec``), the unit of that key and the allowed range in that unit. Reading
and writing a section (:func:`section_from_dict`, :func:`section_to_dict`) convert at this edge
only, and every rejected value raises :class:`DesignError` naming the dotted key and the range.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import typing
from collections.abc import Callable, Mapping
from typing import Any

from ttdesign.design import units

__all__ = [
    "DesignError",
    "ReferenceRow",
    "Rule",
    "axes",
    "check_rules",
    "choice",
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
    "text",
]


class DesignError(ValueError):
    """A design file or ``--set`` value is invalid; the message names the key and the range."""


AXES = ("outer", "middle", "inner")


@dataclasses.dataclass(frozen=True)
class _Spec:
    key: str
    kind: str  # "quantity" | "axes" | "choice" | "integer" | "flag" | "text" | "list"
    unit: str | None = None
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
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
    """A scalar physical quantity, stored in SI; the file gives it in ``unit``."""
    return _field(_Spec(key, "quantity", unit, lo, hi, doc=doc))


def axes(key: str, unit: str, lo: float | None = 0.0, hi: float | None = None, doc: str = "") -> Any:
    """One value per axis (outer, middle, inner), stored in SI as a 3-tuple."""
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


def choice(key: str, choices: tuple[str, ...], doc: str = "") -> Any:
    """One of a fixed set of strings."""
    return _field(_Spec(key, "choice", choices=choices, doc=doc))


def integer(key: str, lo: int | None = None, hi: int | None = None, doc: str = "") -> Any:
    """An integer count."""
    return _field(_Spec(key, "integer", "count", lo, hi, doc=doc))


def flag(key: str, doc: str = "") -> Any:
    """A boolean switch."""
    return _field(_Spec(key, "flag", doc=doc))


def text(key: str, doc: str = "") -> Any:
    """A free string (names, descriptions)."""
    return _field(_Spec(key, "text", doc=doc))


def file_key(cls: type, name: str) -> str:
    """The design-file key of field ``name`` of section class ``cls``."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            spec = f.metadata.get("spec")
            return spec.key if spec else f.name
    raise KeyError(name)


def leaf_specs(obj: Any, prefix: str = "") -> dict[str, _Spec | None]:
    """Every dotted design-file key below the dataclass ``obj`` (a design or a section) with
    its field spec (None for a field that has none)."""
    out: dict[str, _Spec | None] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        spec = f.metadata.get("spec")
        key = f"{prefix}{spec.key if spec else f.name}"
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out.update(leaf_specs(value, key + "."))
        else:
            out[key] = spec
    return out


def spec_of(cls: type, key: str) -> _Spec:
    """The field spec of design-file key ``key`` of section class ``cls`` (for checking a
    command-line value against the same range, with the same message)."""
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
    ``"quantity"`` or ``"integer"``; ``note`` says where the range comes from."""
    if kind not in ("quantity", "integer"):
        raise ValueError(f"kind must be 'quantity' or 'integer', got {kind!r}")
    return _Spec(key, kind, unit if kind == "quantity" else "count", lo, hi, note=note)


def read_value(raw: object, where: str, field_spec: _Spec) -> Any:
    """Check ``raw`` (file units, or a string with its own unit) against ``field_spec``; the
    value in SI, or :class:`DesignError` naming ``where`` and the allowed range."""
    return _read(raw, where, field_spec)


def _finite(value: float, where: str, spec: _Spec) -> float:
    if not math.isfinite(value):
        raise DesignError(f"{where}: got {value!r}; allowed: {spec.range_text()}")
    return value


def _check_range(value_in_unit: float, where: str, spec: _Spec, shown: object) -> None:
    if (spec.lo is not None and value_in_unit < spec.lo) or (spec.hi is not None and value_in_unit > spec.hi):
        raise DesignError(f"{where}: got {shown!r}; allowed: {spec.range_text()}")


def _read_quantity(raw: object, where: str, spec: _Spec) -> float:
    assert spec.unit is not None
    try:
        si = units.parse_quantity(raw, spec.unit)
    except units.UnitError as exc:
        raise DesignError(f"{where}: {exc}; allowed: {spec.range_text()}") from None
    _finite(si, where, spec)
    # A plain number is in the key's unit: check it as given (the round trip through SI may
    # move a range's end by an ulp); a value with its own unit, converted to the key's unit.
    plain = isinstance(raw, (int, float)) and not isinstance(raw, bool)
    _check_range(float(raw) if plain else units.from_si(si, spec.unit), where, spec, raw)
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
            raise DesignError(f"{where}: got {raw!r}; allowed: {spec.range_text()}")
        if spec.length is not None and len(raw) != spec.length:
            raise DesignError(f"{where}: got {len(raw)} values; allowed: {spec.range_text()}")
        return tuple(_read_quantity(v, f"{where}[{i}]", spec) for i, v in enumerate(raw))
    if spec.kind == "integer":
        if isinstance(raw, bool) or not isinstance(raw, int):
            if isinstance(raw, float) and raw.is_integer():
                raw = int(raw)
            else:
                raise DesignError(f"{where}: got {raw!r}; allowed: {spec.range_text()}")
        _check_range(raw, where, spec, raw)
        return int(raw)
    if spec.kind == "choice":
        if raw not in spec.choices:
            raise DesignError(f"{where}: got {raw!r}; allowed: {spec.range_text()}")
        return raw
    if spec.kind == "flag":
        if not isinstance(raw, bool):
            raise DesignError(f"{where}: got {raw!r}; allowed: {spec.range_text()}")
        return raw
    if spec.kind == "text":
        if not isinstance(raw, str):
            raise DesignError(f"{where}: got {raw!r}; allowed: {spec.range_text()}")
        return raw
    raise AssertionError(spec.kind)


@dataclasses.dataclass(frozen=True)
class Rule:
    """A check between keys of one section: ``test`` takes the values of ``keys`` (file keys,
    dotted below the section, in file units) and is true when they fit together; ``text``
    states the rule in those keys."""

    keys: tuple[str, ...]
    test: Callable[..., bool]
    text: str


def rule(keys: str, test: Callable[..., bool], text: str) -> Rule:
    """A :class:`Rule` on the space-separated ``keys``."""
    return Rule(tuple(keys.split()), test, text)


def _file_value(obj: Any, dotted: str) -> Any:
    value = obj
    for part in dotted.split("."):
        field = next(f for f in dataclasses.fields(value) if (f.metadata.get("spec") or _NoSpec(f.name)).key == part)
        value = getattr(value, field.name)
        spec = field.metadata.get("spec")
        if spec is not None:
            return _write(value, spec)
    return value


@dataclasses.dataclass(frozen=True)
class _NoSpec:
    key: str


def check_rules(cls: type, obj: Any, where: str) -> None:
    """Raise :class:`DesignError` naming the keys if section ``obj`` breaks a rule of ``cls``."""
    for r in getattr(cls, "__rules__", ()):
        values = [_file_value(obj, k) for k in r.keys]
        if not r.test(*values):
            keys = [f"{where}.{k}" if where else k for k in r.keys]
            others = zip(keys[1:], values[1:], strict=True)
            shown = f"got {values[0]!r} with " + ", ".join(f"{k} = {v!r}" for k, v in others)
            raise DesignError(f"{keys[0]}: {shown}; allowed: {r.text}")


def _is_section(tp: object) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def section_from_dict(cls: type, data: Mapping[str, Any], where: str) -> Any:
    """Build section ``cls`` from its design-file table ``data`` (file units) at ``where``."""
    if not isinstance(data, Mapping):
        raise DesignError(f"{where}: expected a table, got {data!r}")
    hints = typing.get_type_hints(cls)
    by_key: dict[str, dataclasses.Field] = {}
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        by_key[spec.key if spec else f.name] = f
    unknown = sorted(set(data) - set(by_key))
    if unknown:
        prefix = f"{where}." if where else ""
        raise DesignError(f"unknown key {prefix}{unknown[0]}; allowed keys here: {', '.join(sorted(by_key))}")
    kwargs = {}
    for key, f in by_key.items():
        dotted = f"{where}.{key}" if where else key
        if key not in data:
            raise DesignError(f"missing key {dotted}")
        tp = hints[f.name]
        if _is_section(tp):
            kwargs[f.name] = section_from_dict(tp, data[key], dotted)
        else:
            kwargs[f.name] = _read(data[key], dotted, f.metadata["spec"])
    obj = cls(**kwargs)
    check_rules(cls, obj, where)
    return obj


def _write(value: Any, spec: _Spec) -> Any:
    if spec.kind == "quantity":
        return _tidy(units.from_si(value, spec.unit))
    if spec.kind in ("axes", "list"):
        if spec.exact:
            return [units.from_si(v, spec.unit) for v in value]
        return [_tidy(units.from_si(v, spec.unit)) for v in value]
    return value


def _tidy(x: float) -> float:
    # Conversions through SI leave 1e-16 residue (0.019999999999999997); print 15 digits.
    return float(f"{x:.15g}")


def section_to_dict(obj: Any) -> dict[str, Any]:
    """The design-file table (file units) of section ``obj``; inverse of section_from_dict."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        spec = f.metadata.get("spec")
        if dataclasses.is_dataclass(value):
            out[f.name if spec is None else spec.key] = section_to_dict(value)
        else:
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
    """
    defaults = {} if defaults is None else defaults
    hints = typing.get_type_hints(cls)
    rows: list[ReferenceRow] = []
    subsections: list[tuple[str, type]] = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        key = spec.key if spec else f.name
        if _is_section(hints[f.name]):
            subsections.append((key, hints[f.name]))
            continue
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
        sub_defaults = defaults.get(key)
        rows += reference_rows(
            sub, sub_defaults if isinstance(sub_defaults, Mapping) else None, f"{where}.{key}" if where else key
        )
    return rows
