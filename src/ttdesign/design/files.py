"""The design file: read once, laid over the built-in default, overridden, validated, written.

The built-in default (``ttdesign/data/default_design.toml``) is the paper's recommended table
(Table 9 configuration, Table 10 budgets). A user's design file is a TOML file holding any part
of that structure; it is laid over the default. ``--set KEY=VALUE`` overrides come last. Keys
carry their unit (``wobble_arcsec``); a value may also be a string with its own unit of the same
dimension (``"0.1 urad"``). Anything unknown, out of range, NaN or of the wrong dimension raises
:class:`~ttdesign.design.schema.DesignError` naming the dotted key and the allowed range.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources
import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import tomli_w

from ttdesign.design.config import Design
from ttdesign.design.schema import (
    DesignError,
    Variants,
    check_rules,
    field_for,
    read_value,
    section_from_dict,
    section_to_dict,
    shown,
    variant_tables,
)

__all__ = [
    "MAX_NESTING",
    "MAX_TEXT",
    "builtin_design_path",
    "default_design_text",
    "design_from_dict",
    "design_to_dict",
    "load_design",
    "parse_override",
    "to_toml",
    "value_at",
    "with_overrides",
]


def builtin_design_path(name: str) -> Path:
    """Path of the built-in design file ``name`` (``"air_bearing_table"``, ...) shipped in the
    package (``ttdesign/data/designs/<name>.toml``)."""
    path = Path(str(importlib.resources.files("ttdesign") / "data" / "designs" / f"{name}.toml"))
    if not path.is_file():
        raise DesignError(f"no built-in design {shown(name)}")
    return path


def default_design_text() -> str:
    """The built-in default design file (the paper's recommended table), as TOML text."""
    return (importlib.resources.files("ttdesign") / "data" / "default_design.toml").read_text()


def _merge(
    base: dict[str, Any], over: Mapping[str, Any], where: str = "", tables: Mapping[str, Sequence[str]] | None = None
) -> dict[str, Any]:
    out = copy.deepcopy(base)
    tables = variant_tables(Design) if tables is None else tables
    kinds = tables.get(where, ())  # a registered kind's table the base lacks may be added
    for key, value in over.items():
        dotted = f"{where}.{key}" if where else key
        if key not in out and key in kinds:
            out[key] = value
            continue
        if key not in out:
            allowed = ", ".join(sorted({*out, *kinds}))
            raise DesignError(f"unknown key {dotted}; allowed keys here: {allowed}")
        if isinstance(out[key], dict):
            if not isinstance(value, Mapping):
                raise DesignError(
                    f"{dotted}: expected a table of keys ({', '.join(sorted(out[key]))}), got {shown(value)}"
                )
            out[key] = _merge(out[key], value, dotted, tables)
        else:
            out[key] = value
    return out


#: Deepest nesting of lists and tables a design value may have (a per-axis list is 1 deep).
MAX_NESTING = 8
#: Longest text a design value (or a ``--set`` item) may be, in characters.
MAX_TEXT = 10_000


def _check_shape(value: Any, where: str) -> None:
    """Refuse a value nested deeper than :data:`MAX_NESTING` or holding a text longer than
    :data:`MAX_TEXT` (walked without recursion, so any depth is safe to check)."""
    stack = [(value, where, 0)]
    while stack:
        item, at, depth = stack.pop()
        if isinstance(item, str) and len(item) > MAX_TEXT:
            raise DesignError(f"{at}: got a text of {len(item)} characters; allowed: at most {MAX_TEXT}")
        if isinstance(item, Mapping):
            children = [(f"{at}.{k}" if at else str(k), v) for k, v in item.items()]
        elif isinstance(item, list):
            children = [(f"{at}[{i}]", v) for i, v in enumerate(item)]
        else:
            continue
        if depth >= MAX_NESTING and any(isinstance(v, (Mapping, list)) for _, v in children):
            raise DesignError(
                f"{at}: got lists or tables nested deeper than {MAX_NESTING}; allowed: at most {MAX_NESTING}"
            )
        stack += [(v, name, depth + 1) for name, v in children]


def _toml(text: str, what: str) -> dict[str, Any]:
    """``text`` parsed as TOML (``what`` names it in errors); a nesting too deep for the
    parser is refused like one too deep for a design."""
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise DesignError(
            f"{what}: lists or tables nested deeper than the TOML reader goes; allowed: at most {MAX_NESTING}"
        ) from None


def parse_override(item: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` (dotted key) and read VALUE as TOML, a comma list, or a string."""
    key, _, value_text = item.partition("=")
    if len(key) > MAX_TEXT:  # no key to name (a whole item without "=" is a key)
        raise DesignError(f"--set: got an item of {len(item)} characters; allowed: at most {MAX_TEXT}")
    if len(value_text) > MAX_TEXT:  # the key is known: the error names it
        raise DesignError(f"{key.strip()}: got a text of {len(value_text)} characters; allowed: at most {MAX_TEXT}")
    if "=" not in item:
        raise DesignError(
            f"--set {shown(item)}: expected KEY=VALUE with a dotted KEY, e.g. pointing.wobble_arcsec=0.02"
        )
    key, raw = item.split("=", 1)
    key = key.strip()
    raw = raw.strip()
    if not key or any(not part for part in key.split(".")):
        raise DesignError(f"--set {shown(item)}: empty key")
    value = _read_value(raw, key)
    _check_shape(value, key)
    return key.split("."), value


def _read_value(raw: str, key: str) -> Any:
    try:
        return _toml(f"v = {raw}", key)["v"]
    except tomllib.TOMLDecodeError:
        pass
    if raw.lower() in ("nan", "+nan", "-nan"):
        return math.nan
    if "," in raw:
        return [_read_value(part.strip(), key) for part in raw.split(",")]
    return raw


def _nest(path: list[str], value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {path[-1]: value}
    for part in reversed(path[:-1]):
        out = {part: out}
    return out


_MISSING = "<no such key>"


def value_at(data: Mapping[str, Any], dotted: str, missing: Any = _MISSING) -> Any:
    """The value of dotted key ``dotted`` in the design table ``data`` (file units), or
    ``missing`` when there is no such key."""
    value: Any = data
    for part in dotted.split("."):
        if not isinstance(value, Mapping) or part not in value:
            return missing
        value = value[part]
    return value


def design_from_dict(data: Mapping[str, Any]) -> Design:
    """Build and validate a :class:`Design` from a complete design table (file units)."""
    return section_from_dict(Design, data, "")


def design_to_dict(design: Design) -> dict[str, Any]:
    """The design table (file units) of ``design``; ``design_from_dict`` inverts it."""
    return section_to_dict(design)


def load_design(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Design:
    """Load the default design, lay ``path`` over it, then the ``--set`` ``overrides``.

    Raises :class:`DesignError` (one message naming the key and the allowed range) for any
    unreadable file, unknown key or invalid value.
    """
    data = tomllib.loads(default_design_text())
    if path is not None:
        path = Path(path)
        try:
            user = _toml(path.read_text(), f"design file {path}")
        except FileNotFoundError:
            raise DesignError(f"design file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise DesignError(f"design file {path} is not valid TOML: {exc}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise DesignError(f"design file {path} cannot be read: {exc}") from None
        _check_shape(user, "")
        data = _merge(data, user)
    for item in overrides:
        keys, value = parse_override(item)
        data = _merge(data, _nest(keys, value))
    return design_from_dict(data)


def with_overrides(design: Design, overrides: Iterable[str]) -> Design:
    """``design`` with the ``KEY=VALUE`` overrides laid over it (the trade studies' variants).

    Each value is checked as in a design file (same ranges, same messages, the rules of its
    section) and put in place by :func:`dataclasses.replace` along its key, so the variant
    shares every untouched part with ``design`` (and reads nothing else of it)."""
    for item in overrides:
        keys, value = parse_override(item)
        design = _replace_key(design, keys, value, "")
    return design


def _replace_key(obj: Any, keys: list[str], raw: Any, where: str) -> Any:
    """``obj`` (a section) with the value at dotted ``keys`` read from ``raw`` (file units)."""
    dotted = f"{where}.{keys[0]}" if where else keys[0]
    field = field_for(obj, keys[0])
    if field is None:
        raise DesignError(f"unknown key {dotted}; allowed keys here: {', '.join(sorted(section_to_dict(obj)))}")
    current = getattr(obj, field.name)
    if isinstance(current, Variants):
        value = _replace_kind(current, field, keys, raw, dotted)
    elif dataclasses.is_dataclass(current):
        value = _replace_section(current, keys[1:], raw, dotted)
    else:
        if len(keys) > 1:
            raise DesignError(f"{dotted}: a value, not a table; got keys below it ({'.'.join(keys[1:])})")
        value = read_value(raw, dotted, field.metadata["spec"])
    new = dataclasses.replace(obj, **{field.name: value})
    check_rules(type(new), new, where)
    return new


def _replace_section(current: Any, keys: list[str], raw: Any, dotted: str) -> Any:
    """Section ``current`` at ``dotted`` with ``keys`` below it set (all of it: ``keys`` empty)."""
    if keys:
        return _replace_key(current, keys, raw, dotted)
    if not isinstance(raw, Mapping):  # a whole table: laid over the section's, then read as a file's
        table = section_to_dict(current)
        raise DesignError(f"{dotted}: expected a table of keys ({', '.join(sorted(table))}), got {shown(raw)}")
    return section_from_dict(type(current), _merge(section_to_dict(current), raw, dotted), dotted)


def _replace_kind(current: Variants, field: dataclasses.Field, keys: list[str], raw: Any, dotted: str) -> Variants:
    """The kinds' sections ``current`` with the key ``keys`` (``[kind, ...]`` or, below a kinds'
    table of its own, ``["types", kind, ...]``) set."""
    registry = field.metadata["variants"]
    if field.metadata.get("key"):
        if len(keys) < 2:
            raise DesignError(f"{dotted}: a table of kinds; give a kind's key ({', '.join(current)})")
        keys = keys[1:]
        dotted = f"{dotted}.{keys[0]}"
    name = keys[0]
    if name not in current:
        if name not in registry or len(keys) > 1 or not isinstance(raw, Mapping):
            known = ", ".join(registry)
            raise DesignError(f"{dotted}: no such table in the design; allowed: a whole table of a kind ({known})")
        return current.replace(name, section_from_dict(registry.section(name), raw, dotted))
    return current.replace(name, _replace_section(current[name], keys[1:], raw, dotted))


def to_toml(data: Mapping[str, Any]) -> str:
    """Write a nested table (a design table in file units) as TOML, by tomli-w: every string
    (newlines, quotes, any Unicode) and every float reads back as the same value."""
    return tomli_w.dumps(_plain_table(data))


def _plain_table(value: Any) -> Any:
    """``value`` with tuples as lists and numpy scalars as Python numbers (what tomli-w takes)."""
    if isinstance(value, Mapping):
        return {str(k): _plain_table(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_table(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int) or (hasattr(value, "dtype") and value.dtype.kind in "iu"):
        return int(value)
    if isinstance(value, float) or hasattr(value, "dtype"):
        return float(value)
    return value
