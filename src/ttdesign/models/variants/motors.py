"""The motors and drives of Table 8 as kinds of ``motor.type``: each row's cogging and ripple
is its ``[motor.types.<name>]`` section (the drive model is one,
:class:`~ttdesign.models.systems.motor.InductionMotorDrive`); its words and its cost."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from ttdesign.design import Design
from ttdesign.models.variants.base import MotorKind, register

__all__ = ["TABLE8", "Table8Motor"]


class Table8Motor(MotorKind):
    """One row of Table 8; its cost is ``[cost]``'s entry of the same name."""

    provenance: ClassVar[Mapping[str, str]] = {"": "paper, Table 8"}

    def __init__(self, name: str, words: str) -> None:
        self.name = name
        self.label = words

    def cost(self, design: Design) -> float:
        return float(getattr(design.cost, self.name))

    def option_label(self, settings: Mapping[str, Any]) -> str:
        return self.name


#: Table 8's rows, in its order.
TABLE8 = tuple(
    register(Table8Motor(name, words))
    for name, words in (
        ("synchronous_surface_wound", "ac synchronous motor, surface wound"),
        ("synchronous_ironless", "ac synchronous motor, ironless"),
        ("induction_laminated_copper", "ac induction motor, laminated iron rotor with a copper conducting sheet"),
        ("induction_ironless_drag_cup", "ac induction motor, ironless drag cup"),
    )
)
