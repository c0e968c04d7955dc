"""The design-file sections of the cost models: the pointing budget's (``ttdesign budget
pointing --objective cost``: :class:`PointingCost`) and the synthesis's (``ttdesign
synthesize``: :class:`CostSection` and its tightening costs)."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

from ttdesign.design.schema import Rule, quantity, rule, subsection

__all__ = [
    "CostSection",
    "FractionTightening",
    "NoiseTightening",
    "PointingCost",
    "ThicknessCost",
]


@dataclasses.dataclass(frozen=True)
class PointingCost:
    """Cost model of one kind of pointing error: ``weight * reference / tolerance`` (halving a
    tolerance doubles its cost), never tighter than the technology ``floor`` (rad)."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Weight of this error in the cost model.")
    reference: float = quantity(
        "reference_arcsec", "arcsec", 1e-6, 3600.0, doc="Tolerance at which the cost equals the weight, arcsec."
    )
    floor: float = quantity(
        "floor_arcsec", "arcsec", 0.0, 3600.0, doc="Tightest tolerance the technology reaches, arcsec."
    )


def _cost(key: str, doc: str) -> Any:
    """A relative cost (cost units) of one discrete choice of the synthesis."""
    return quantity(key, "1", 0.0, 1e6, doc=doc)


@dataclasses.dataclass(frozen=True)
class NoiseTightening:
    """Cost of lowering a noise below its reference: ``weight * (reference / value - 1)``
    (nothing at the reference; each halving adds the weight times the previous ratio), never
    below ``floor``, which the technology cannot pass (rad rms)."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Cost at half the reference (cost units).")
    reference: float = quantity(
        "reference_arcsec_rms", "arcsec", 1e-9, 3600.0, doc="Noise that costs nothing, arcsec rms."
    )
    floor: float = quantity("floor_arcsec_rms", "arcsec", 1e-9, 3600.0, doc="Lowest noise reachable, arcsec rms.")

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule("floor_arcsec_rms reference_arcsec_rms", lambda f, r: f <= r, "floor_arcsec_rms <= reference_arcsec_rms"),
    )


@dataclasses.dataclass(frozen=True)
class FractionTightening:
    """Cost of a residual fraction below its reference, ``weight * (reference / value - 1)``,
    never below ``floor`` (both fractions, 0 to 1)."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Cost at half the reference (cost units).")
    reference: float = quantity("reference", "1", 1e-9, 1.0, doc="Residual that costs nothing.")
    floor: float = quantity("floor", "1", 1e-9, 1.0, doc="Smallest residual reachable.")

    __rules__: ClassVar[tuple[Rule, ...]] = (rule("floor reference", lambda f, r: f <= r, "floor <= reference"),)


@dataclasses.dataclass(frozen=True)
class ThicknessCost:
    """Cost of a thicker gimbal skin: ``weight * (thickness / reference - 1)`` above the
    reference (material and mass; doubling the skin costs the weight), at most ``max``."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Cost of doubling the skin (cost units).")
    reference: float = quantity("reference_in", "in", 1e-3, 100.0, doc="Skin that costs nothing, in.")
    max: float = quantity("max_in", "in", 1e-3, 100.0, doc="Thickest skin the shells can take, in.")

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule("reference_in max_in", lambda r, m: r <= m, "reference_in <= max_in"),
    )


@dataclasses.dataclass(frozen=True)
class CostSection:
    """The synthesis's cost model (``ttdesign synthesize``): relative costs, in cost units, of
    each discrete choice and of tightening each continuous value. Every default is an
    assumption, anchored where the paper ranks the options (Table 6, Table 7's "Low" and
    "High", the text on calibration effort); change them to your own quotes."""

    inductosyn: float = _cost("inductosyn", "Inductosyn transducers of the three axes (Table 7: cost Low).")
    inductosyn_calibration: float = _cost(
        "inductosyn_calibration", "A divided-circle calibration of the three Inductosyns (Eq. 10 coefficients)."
    )
    optical_encoder: float = _cost("optical_encoder", "25-bit optical encoders, one head (Table 7: cost High).")
    encoder_head: float = _cost("encoder_head", "Each optical-encoder readhead beyond the first, three axes.")
    encoder_bit: float = _cost("encoder_bit", "Each output bit beyond the 25 of the paper's encoder (interpolation).")
    magnetic_bearing: float = _cost("magnetic_bearing", "Active magnetic bearings (Table 6: complex support).")
    air_bearing: float = _cost("air_bearing", "Air bearings (Table 6: simple support).")
    synchronous_surface_wound: float = _cost("synchronous_surface_wound", "Table 8 motor and drive, three axes.")
    synchronous_ironless: float = _cost("synchronous_ironless", "Table 8 motor and drive, three axes.")
    induction_laminated_copper: float = _cost("induction_laminated_copper", "Table 8 motor and drive, three axes.")
    induction_ironless_drag_cup: float = _cost("induction_ironless_drag_cup", "Table 8 motor and drive, three axes.")
    roll_rings: float = _cost("roll_rings", "Roll rings, three axes.")
    slip_rings: float = _cost("slip_rings", "Slip rings, three axes.")
    cfrp: float = _cost("cfrp", "CFRP gimbal shells (Table 5).")
    aluminum: float = _cost("aluminum", "Aluminum gimbal shells (Table 5).")
    three_state_estimator: float = _cost("three_state_estimator", "The three-state estimator (software).")
    inductosyn_drive_noise: NoiseTightening = subsection()
    unbalance_residual: FractionTightening = subsection()
    ripple_residual: FractionTightening = subsection()
    skin_thickness: ThicknessCost = subsection()
