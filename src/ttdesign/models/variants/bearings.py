"""The bearings of Table 6 as kinds: the active magnetic bearing of ``[bearing.magnetic]``
(Fig. 12-14) and the air bearing of ``[bearing.air]``; each axis's parameters, the reference
system and its fast form, the natural frequency the loop must stay below, the cost."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ttdesign.design import Design, units
from ttdesign.models.systems.bearing import (
    AirBearing,
    AirBearingParams,
    MagneticBearing,
    MagneticBearingParams,
    dynamic_stiffness,
)
from ttdesign.models.systems.fast import FastAirBearing, FastMagneticBearing
from ttdesign.models.variants.base import BearingKind, register

__all__ = ["AIR", "MAGNETIC", "AirBearingKind", "MagneticBearingKind", "air_bearing_params", "magnetic_bearing_params"]


#: Frequency (Hz) at which Table 6's comparison takes the magnetic bearing's dynamic stiffness.
STIFFNESS_AT_HZ = 10.0


def _check_axis(axis: int) -> None:
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0 (outer), 1 (middle) or 2 (inner), got {axis!r}")


def magnetic_bearing_params(
    design: Design, axis: int, rotor_mass: float, rng: np.random.Generator
) -> MagneticBearingParams:
    """Axis 0 (outer), 1 (middle) or 2 (inner) of ``bearing.magnetic``; ``rotor_mass`` (kg) is
    what the suspension carries; the runout phase is uniform on [0, 2 pi) from ``rng``."""
    _check_axis(axis)
    if not rotor_mass > 0.0:
        raise ValueError(f"rotor_mass must be positive (kg), got {rotor_mass!r}")
    mb = MAGNETIC.section(design)
    return MagneticBearingParams(
        period=design.simulation.servo_period,
        running_torque=mb.running_torque[axis],
        linear_range=2.0 * mb.airgap / mb.journal_radius[axis],
        rotor_mass=float(rotor_mass),
        natural_frequency=2.0 * math.pi * mb.natural_frequency,
        damping_ratio=mb.damping_ratio,
        integral_corner=2.0 * math.pi * mb.integral_corner,
        runout=mb.runout,
        span=mb.bearing_span[axis],
        runout_phase=float(rng.uniform(0.0, 2.0 * math.pi)),
    )


def air_bearing_params(design: Design, axis: int) -> AirBearingParams:
    """Axis 0 (outer), 1 (middle) or 2 (inner) of ``bearing.air``."""
    _check_axis(axis)
    ab = AIR.section(design)
    return AirBearingParams(design.simulation.servo_period, ab.viscous, ab.wobble[axis], ab.stiffness)


class MagneticBearingKind(BearingKind):
    """The active magnetic bearing (Table 6: complex support, wobble regulated)."""

    name = "magnetic"
    label = "magnetic bearing"
    words = "Active magnetic"
    fast_input = "true_angle"
    provenance: ClassVar[Mapping[str, str]] = {
        "wobble_arcsec": "paper, Table 6 (0.04 down to 0.02 arcsec)",
        "orthogonality_arcsec": "paper, Table 6 (regulated to 0.01 arcsec)",
    }

    def params(self, design: Design, axis: int, supported_mass: float, rng: np.random.Generator) -> Any:
        return magnetic_bearing_params(design, axis, supported_mass, rng)

    def system(self, params: MagneticBearingParams) -> Any:
        return MagneticBearing(params)

    def fast_system(self, params: MagneticBearingParams) -> Any:
        return FastMagneticBearing(params)

    def natural_frequency(self, design: Design, supported_mass: float) -> float:
        """The suspension servo's (Fig. 14, about 100 Hz), whatever it carries."""
        return self.section(design).natural_frequency

    def radial_stiffness(self, design: Design, supported_mass: float) -> float:
        """The suspension's dynamic stiffness at :data:`STIFFNESS_AT_HZ` on the inner axis."""
        params = magnetic_bearing_params(design, 2, supported_mass, np.random.default_rng(0))
        return float(np.abs(dynamic_stiffness(np.array([STIFFNESS_AT_HZ]), params))[0])

    def drag_words(self, design: Design) -> str:
        torque = ", ".join(f"{v / units.IN_LB:.3g}" for v in self.section(design).running_torque)
        return f"hysteresis {torque} in-lb, rate independent"

    def cost(self, design: Design) -> float:
        return design.cost.magnetic_bearing


class AirBearingKind(BearingKind):
    """The externally pressurised air bearing (Table 6: simple support)."""

    name = "air"
    label = "air bearing"
    words = "Air (aerostatic)"
    fast_input = "true_rate"
    provenance: ClassVar[Mapping[str, str]] = {"": "paper, Table 6"}

    def params(self, design: Design, axis: int, supported_mass: float, rng: np.random.Generator) -> Any:
        return air_bearing_params(design, axis)

    def system(self, params: AirBearingParams) -> Any:
        return AirBearing(params)

    def fast_system(self, params: AirBearingParams) -> Any:
        return FastAirBearing(params)

    def natural_frequency(self, design: Design, supported_mass: float) -> float:
        """The radial stiffness on the mass it carries."""
        return math.sqrt(self.section(design).stiffness / supported_mass) / (2 * math.pi)

    def radial_stiffness(self, design: Design, supported_mass: float) -> float:
        return self.section(design).stiffness

    def drag_words(self, design: Design) -> str:
        return f"viscous {self.section(design).viscous / units.IN_LB:.3g} in-lb/(rad/s)"

    def cost(self, design: Design) -> float:
        return design.cost.air_bearing


MAGNETIC = register(MagneticBearingKind())
AIR = register(AirBearingKind())
