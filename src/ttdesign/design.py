"""The design file: every number the models use, read once, validated, in SI.

The built-in default (``ttdesign/data/default_design.toml``) is the paper's recommended table
(Table 9 configuration, Table 10 budgets). A user's design file is a TOML file holding any part
of that structure; it is laid over the default. ``--set KEY=VALUE`` overrides come last. Keys
carry their unit (``wobble_arcsec``); a value may also be a string with its own unit of the same
dimension (``"0.1 urad"``). Anything unknown, out of range, NaN or of the wrong dimension raises
:class:`~ttdesign.schema.DesignError` naming the dotted key and the allowed range.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ttdesign.schema import (
    DesignError,
    axes,
    choice,
    quantity,
    section_from_dict,
    section_to_dict,
    text,
    values,
)

__all__ = [
    "Design",
    "DesignError",
    "Material",
    "Materials",
    "PointingSection",
    "StructureSection",
    "default_design_text",
    "design_from_dict",
    "design_to_dict",
    "load_design",
    "parse_override",
    "to_toml",
]


@dataclasses.dataclass(frozen=True)
class PointingSection:
    """Static pointing errors (Eq. 1-4), peak values per axis (outer, middle, inner), rad.

    ``orthogonality[1]`` is K1 (middle axis against the outer axis), ``orthogonality[2]`` is K2
    (inner against middle) and ``orthogonality[0]`` is K3 (the third pair: the inner axis against
    the outer axis in the ``table3`` convention, the outer axis against the base in
    ``k3_base``). ``wobble[i]`` tilts rotating member i about one body axis perpendicular to its
    own rotation axis (``wobble_convention``).
    """

    encoder: tuple[float, float, float] = axes("encoder_arcsec", "arcsec", 0.0, 3600.0)
    orthogonality: tuple[float, float, float] = axes("orthogonality_arcsec", "arcsec", 0.0, 3600.0)
    wobble: tuple[float, float, float] = axes("wobble_arcsec", "arcsec", 0.0, 3600.0)
    orthogonality_convention: str = choice("orthogonality_convention", ("table3", "k2_fixed", "k3_base"))
    wobble_convention: str = choice("wobble_convention", ("table3", "alternate"))
    goal: float = quantity("goal_arcsec", "arcsec", 0.0, 3600.0)
    certificate_gap: float = quantity("certificate_gap_arcsec", "arcsec", 1e-9, 1.0)


@dataclasses.dataclass(frozen=True)
class StructureSection:
    """Gimbal shells, base and test package (paper: Mechanical Structure; Table 9), SI.

    Shells are modelled as thin CFRP (or aluminum) skins: the outer and middle gimbals as two
    concentric spherical skins (o.d. and i.d.), the inner gimbal as one spherical skin with a
    square tube through it. ``skin_thickness`` is not in the paper; it is chosen so the inner
    axis carries about the 200 lb the magnetic-bearing text quotes.
    """

    gimbal_material: str = choice("gimbal_material", ("cfrp", "aluminum"))
    skin_thickness: float = quantity("skin_thickness_in", "in", 0.01, 6.0)
    outer_od: float = quantity("outer_od_in", "in", 1.0, 400.0)
    outer_id: float = quantity("outer_id_in", "in", 1.0, 400.0)
    middle_od: float = quantity("middle_od_in", "in", 1.0, 400.0)
    middle_id: float = quantity("middle_id_in", "in", 1.0, 400.0)
    inner_od: float = quantity("inner_od_in", "in", 1.0, 400.0)
    inner_hole: float = quantity("inner_square_hole_in", "in", 1.0, 400.0)
    center_height: float = quantity("center_height_in", "in", 1.0, 1000.0)
    base_block: tuple[float, ...] = values("base_block_in", "in", 3, 1.0, 1000.0)
    base_density: float = quantity("base_density_kg_per_m3", "kg/m^3", 100.0, 30000.0)
    test_package_mass: float = quantity("test_package_mass_lb", "lb", 0.0, 10000.0)
    test_package_cube: float = quantity("test_package_cube_in", "in", 0.1, 100.0)
    test_package_unbalance: float = quantity("test_package_unbalance_inlb", "in-lb", 0.0, 1000.0)


@dataclasses.dataclass(frozen=True)
class Material:
    """A gimbal material: density and the FEM test-package rotations of Table 5 (rad).

    The Table 5 rotations came from the paper's finite-element model; ttdesign carries them as
    budget inputs, it does not compute them.
    """

    density: float = quantity("density_kg_per_m3", "kg/m^3", 100.0, 30000.0)
    gravity_unbalance_rotation: float = quantity("gravity_1inlb_unbalance_arcsec", "arcsec", 0.0, 100.0)
    gravity_counterweighted_rotation: float = quantity(
        "gravity_100inlb_counterweighted_arcsec", "arcsec", 0.0, 100.0
    )
    thermal_offaxis_rotation: float = quantity("thermal_offaxis_1W_arcsec", "arcsec", 0.0, 100.0)


@dataclasses.dataclass(frozen=True)
class Materials:
    """The gimbal materials the structure trade (Table 5) compares."""

    cfrp: Material
    aluminum: Material


@dataclasses.dataclass(frozen=True)
class Design:
    """A whole test-table design; each field is one top-level table of the design file."""

    name: str = text("name")
    pointing: PointingSection = dataclasses.field(metadata={})
    structure: StructureSection = dataclasses.field(metadata={})
    materials: Materials = dataclasses.field(metadata={})

    @property
    def material(self) -> Material:
        """The material the structure section selects."""
        return getattr(self.materials, self.structure.gimbal_material)


def default_design_text() -> str:
    """The built-in default design file (the paper's recommended table), as TOML text."""
    return (importlib.resources.files("ttdesign") / "data" / "default_design.toml").read_text()


def _merge(base: dict[str, Any], over: Mapping[str, Any], where: str = "") -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        dotted = f"{where}.{key}" if where else key
        if key not in out:
            allowed = ", ".join(sorted(out))
            raise DesignError(f"unknown key {dotted}; allowed keys here: {allowed}")
        if isinstance(out[key], dict):
            if not isinstance(value, Mapping):
                raise DesignError(
                    f"{dotted}: expected a table of keys ({', '.join(sorted(out[key]))}), got {value!r}"
                )
            out[key] = _merge(out[key], value, dotted)
        else:
            out[key] = value
    return out


def parse_override(item: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` (dotted key) and read VALUE as TOML, a comma list, or a string."""
    if "=" not in item:
        raise DesignError(
            f"--set {item!r}: expected KEY=VALUE with a dotted KEY, e.g. pointing.wobble_arcsec=0.02"
        )
    key, raw = item.split("=", 1)
    key = key.strip()
    raw = raw.strip()
    if not key or any(not part for part in key.split(".")):
        raise DesignError(f"--set {item!r}: empty key")
    return key.split("."), _read_value(raw)


def _read_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    if raw.lower() in ("nan", "+nan", "-nan"):
        return math.nan
    if "," in raw:
        return [_read_value(part.strip()) for part in raw.split(",")]
    return raw


def _nest(path: list[str], value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {path[-1]: value}
    for part in reversed(path[:-1]):
        out = {part: out}
    return out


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
            user = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise DesignError(f"design file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise DesignError(f"design file {path} is not valid TOML: {exc}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise DesignError(f"design file {path} cannot be read: {exc}") from None
        data = _merge(data, user)
    for item in overrides:
        keys, value = parse_override(item)
        data = _merge(data, _nest(keys, value))
    return design_from_dict(data)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(value)


def to_toml(data: Mapping[str, Any], prefix: str = "") -> str:
    """Write a nested table as TOML (the subset design files use)."""
    lines: list[str] = []
    tables = []
    for key, value in data.items():
        if isinstance(value, Mapping):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    out = "\n".join(lines)
    for key, value in tables:
        name = f"{prefix}.{key}" if prefix else key
        body = to_toml(value, name)
        has_scalars = any(not isinstance(v, Mapping) for v in value.values())
        header = f"[{name}]\n" if has_scalars else ""
        out += ("\n\n" if out else "") + header + body
    return out.strip() + "\n"
