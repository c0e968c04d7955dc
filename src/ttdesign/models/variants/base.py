"""What every layer asks of a kind of component, and the register of the kinds.

A slot of the design (the angle transducer, the bearing, the motor, the rings) takes one of
several kinds; the design file names it (``sensor.type = "inductosyn"``) and holds each kind's
own section (:class:`ttdesign.design.schema.Registry`). Each kind is one object here, an
instance of :class:`SensorKind`, :class:`BearingKind`, :class:`MotorKind` or
:class:`RingKind`, registered once with :func:`register`; everything that depends on the kind
(its parameters and systems, its lines of Table 10, its cost and the synthesis's options, its
words on the page) asks it, so no layer compares a kind's name. A kind from outside the package
registers its section with it (``section_class``); the built-in kinds' sections are the
design package's.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from ttdesign.design import BEARINGS, MOTORS, RINGS, SENSORS, Design, NoiseTightening
from ttdesign.design.schema import Registry

__all__ = [
    "BearingKind",
    "Kind",
    "KnobSpec",
    "MotorKind",
    "Option",
    "RingKind",
    "SensorKind",
    "TunableNoise",
    "bearing_kind",
    "kinds",
    "motor_kind",
    "register",
    "registered",
    "ring_kind",
    "sensor_kind",
    "unregister",
]


@dataclasses.dataclass(frozen=True)
class KnobSpec:
    """A continuous key of a kind's section a fix may move (relative to the section: the
    full key is ``<slot>.<kind>.<key>``), which way helps and the end of the search there."""

    key: str
    better: str  #: "lower" or "higher"
    limit: float  #: file units


@dataclasses.dataclass(frozen=True)
class Option:
    """One discrete choice of a kind the synthesis may make: the keys it sets (dotted below
    the kind's section, file units; the slot's ``type`` is set by the synthesis) and its cost."""

    settings: tuple[tuple[str, Any], ...]
    cost: float


@dataclasses.dataclass(frozen=True)
class TunableNoise:
    """A sensor noise the synthesis may buy down: the key (below the kind's section, arcsec
    rms), its value and the noise it adds to in quadrature (rad rms), and the cost of
    lowering it (``[cost]``: weight, the reference that costs nothing, the floor)."""

    key: str
    value: float
    other: float
    cost: NoiseTightening


class Kind(abc.ABC):
    """One kind of a slot: its ``name`` (the slot's ``type`` value), ``label`` (its short words,
    as the Diagram's system names and the trade tables use them), ``words`` (as the
    configuration table names it), and, for a kind registered from outside the design
    package, ``section_class`` (the dataclass of its design-file section)."""

    registry: ClassVar[Registry]
    name: str
    label: str
    words: str = ""
    section_class: ClassVar[type | None] = None
    #: Origin of the built-in default design's values of this kind's keys (prefixes below the
    #: section, longest match wins; "" for the whole section).
    provenance: ClassVar[Mapping[str, str]] = {}

    def describe(self, design: Design) -> str:
        """This kind as the configuration table names it (:attr:`words`, else the label)."""
        return self.words or self.label

    @property
    def prefix(self) -> str:
        """Dotted prefix of this kind's keys (``sensor.inductosyn.``)."""
        return f"{self.registry.slot}.{self.name}."

    def key(self, relative: str) -> str:
        """The full dotted key of ``relative`` below this kind's section."""
        return self.prefix + relative

    def section(self, design: Design) -> Any:
        """This kind's section of ``design``."""
        return self.variants(design)[self.name]

    @abc.abstractmethod
    def variants(self, design: Design) -> Mapping[str, Any]:
        """The slot's kinds' sections in ``design``."""

    @abc.abstractmethod
    def cost(self, design: Design) -> float:
        """The cost of this kind as ``design`` has it (``[cost]`` units, three axes)."""

    def options(self, design: Design) -> list[Option]:
        """The discrete choices of this kind the synthesis tries (one: as it is)."""
        return [Option((), self.cost(design))]

    def option_label(self, settings: Mapping[str, Any]) -> str:
        """Words for one :class:`Option` (its ``settings``, full keys)."""
        return self.label


class SensorKind(Kind):
    """An angle transducer: ``params`` for the systems, the Table 10 encoding lines, its cost."""

    registry = SENSORS
    #: Keys (below the section) each encoding line reads: the accuracy, the noise, the word.
    accuracy_keys: ClassVar[tuple[str, ...]] = ()
    noise_keys: ClassVar[tuple[str, ...]] = ()
    resolution_keys: ClassVar[tuple[str, ...]] = ()
    #: What a fix of the noise line may move.
    noise_knobs: ClassVar[tuple[KnobSpec, ...]] = ()
    #: Keys that change only what the disturbances are (the harmonics and noises), never the loop.
    source_keys: ClassVar[tuple[str, ...]] = ()

    def variants(self, design: Design) -> Mapping[str, Any]:
        return design.sensor.variants

    @abc.abstractmethod
    def params(self, design: Design, rng: np.random.Generator) -> Any:
        """The components view's parameters of the sensor system (random phases from ``rng``)."""

    @abc.abstractmethod
    def budget_params(self, design: Design, psi: tuple[float, float], rng: np.random.Generator) -> Any:
        """The budget view's (Table 4, Eq. 9 with phases ``psi`` = psi2, psi3, rad)."""

    @abc.abstractmethod
    def system(self, params: Any) -> Any:
        """The reference LeafSystem of ``params``."""

    @abc.abstractmethod
    def peak_error(self, design: Design) -> float:
        """Peak static error (rad) after what the sensor is calibrated by."""

    @abc.abstractmethod
    def accuracy_model(self, design: Design) -> str:
        """How :meth:`peak_error` is computed, in words."""

    @abc.abstractmethod
    def noise(self, design: Design) -> float:
        """Broadband noise of the reading (rad rms)."""

    noise_model: ClassVar[str] = "sensor noise"

    @abc.abstractmethod
    def resolution(self, design: Design) -> float:
        """One count of the output word (rad)."""

    def tunable_noise(self, design: Design) -> TunableNoise | None:
        """The noise the synthesis may buy down continuously, or None."""
        return None


class BearingKind(Kind):
    """A bearing: per-axis parameters and systems, its wobble and orthogonality, its cost."""

    registry = BEARINGS
    #: The fast form's input: "true_angle" or "true_rate".
    fast_input: ClassVar[str] = "true_angle"

    def variants(self, design: Design) -> Mapping[str, Any]:
        return design.bearing.variants

    @abc.abstractmethod
    def params(self, design: Design, axis: int, supported_mass: float, rng: np.random.Generator) -> Any:
        """Axis ``axis``'s parameters; ``supported_mass`` (kg): what the bearing carries."""

    @abc.abstractmethod
    def system(self, params: Any) -> Any:
        """The reference LeafSystem of ``params``."""

    @abc.abstractmethod
    def fast_system(self, params: Any) -> Any:
        """The fast form of ``params`` (its input: :attr:`fast_input`)."""

    def wobble(self, design: Design) -> tuple[float, float, float]:
        """Axis wobble per axis (rad, Table 6)."""
        return tuple(self.section(design).wobble)

    def orthogonality(self, design: Design) -> tuple[float, float, float]:
        """Axes orthogonality per axis (rad, Table 6)."""
        return tuple(self.section(design).orthogonality)

    @abc.abstractmethod
    def radial_stiffness(self, design: Design, supported_mass: float) -> float:
        """Radial stiffness (N/m) carrying ``supported_mass`` (kg), as Table 6 compares it."""

    @abc.abstractmethod
    def drag_words(self, design: Design) -> str:
        """The bearing's drag, in words with its size (in-lb), as Table 6 compares it."""

    @abc.abstractmethod
    def natural_frequency(self, design: Design, supported_mass: float) -> float:
        """The bearing's radial natural frequency (Hz) on ``supported_mass`` (kg): what the
        servo loop must stay below."""


class MotorKind(Kind):
    """A Table 8 motor and drive: its cogging and ripple (the section), its cost."""

    registry = MOTORS

    def variants(self, design: Design) -> Mapping[str, Any]:
        return design.motor.types


class RingKind(Kind):
    """A ring technology: its friction per 100 lines (the section), rated speed, cost."""

    registry = RINGS

    def variants(self, design: Design) -> Mapping[str, Any]:
        return design.signal_transmission.variants


K = TypeVar("K", bound=Kind)


class _Kinds(Generic[K]):
    def __init__(self, registry: Registry) -> None:
        self.registry = registry
        self.by_name: dict[str, K] = {}


_SLOTS: dict[type, _Kinds] = {
    SensorKind: _Kinds[SensorKind](SENSORS),
    BearingKind: _Kinds[BearingKind](BEARINGS),
    MotorKind: _Kinds[MotorKind](MOTORS),
    RingKind: _Kinds[RingKind](RINGS),
}


def _slot(kind: Kind) -> _Kinds:
    for base, slot in _SLOTS.items():
        if isinstance(kind, base):
            return slot
    raise TypeError(f"{type(kind).__name__} is none of SensorKind, BearingKind, MotorKind, RingKind")


def register(kind: K) -> K:
    """Register ``kind`` (and its ``section_class``, if it brings one, with the design's
    registry of the slot); returns it."""
    slot = _slot(kind)
    if kind.section_class is not None:
        slot.registry.add(kind.name, kind.section_class)
    elif kind.name not in slot.registry:
        raise ValueError(f"{slot.registry.slot} kind {kind.name!r} has no section: give section_class")
    known = slot.by_name.get(kind.name)
    if known is not None and known is not kind:
        raise ValueError(f"{slot.registry.slot} kind {kind.name!r} is registered already")
    slot.by_name[kind.name] = kind
    return kind


def unregister(kind: Kind) -> None:
    """Take ``kind`` out again (its section too, if it brought one)."""
    slot = _slot(kind)
    del slot.by_name[kind.name]
    if kind.section_class is not None:
        slot.registry.remove(kind.name)


class registered:
    """``with registered(kind):`` the kind is registered inside the block only."""

    def __init__(self, kind: Kind) -> None:
        self.kind = kind

    def __enter__(self) -> Kind:
        return register(self.kind)

    def __exit__(self, *exc: object) -> None:
        unregister(self.kind)


def _find(base: Any, name: str) -> Any:
    slot = _SLOTS[base]
    kind = slot.by_name.get(name)
    if kind is None:
        known = ", ".join(slot.by_name)
        raise KeyError(f"no {slot.registry.slot} kind {name!r} is registered (registered: {known})")
    return kind


def sensor_kind(design_or_name: Design | str) -> SensorKind:
    """The sensor kind ``design`` uses (or of that name)."""
    name = design_or_name if isinstance(design_or_name, str) else design_or_name.sensor.type
    return _find(SensorKind, name)


def bearing_kind(design_or_name: Design | str) -> BearingKind:
    """The bearing kind ``design`` uses (or of that name)."""
    name = design_or_name if isinstance(design_or_name, str) else design_or_name.bearing.type
    return _find(BearingKind, name)


def motor_kind(design_or_name: Design | str) -> MotorKind:
    """The Table 8 motor ``design`` uses (or of that name)."""
    name = design_or_name if isinstance(design_or_name, str) else design_or_name.motor.type
    return _find(MotorKind, name)


def ring_kind(design_or_name: Design | str) -> RingKind:
    """The ring technology ``design`` uses (or of that name)."""
    name = design_or_name if isinstance(design_or_name, str) else design_or_name.signal_transmission.type
    return _find(RingKind, name)


def kinds(base: Any) -> Sequence[Any]:
    """Every registered kind of the slot of ``base`` (e.g. ``kinds(SensorKind)``), in order."""
    return tuple(_SLOTS[base].by_name.values())
