"""The ring technologies as kinds of ``signal_transmission.type``: roll rings and slip rings,
each with the friction of its ``[signal_transmission.<name>]`` section (the LuGre model is one,
:class:`~ttdesign.models.systems.transmission.SignalTransmission`); words and cost."""

from __future__ import annotations

from ttdesign.design import Design
from ttdesign.models.variants.base import RingKind, register

__all__ = ["RING_TECHNOLOGIES", "Rings"]


class Rings(RingKind):
    """One ring technology; its cost is ``[cost]``'s entry of the same name."""

    def __init__(self, name: str, label: str, words: str) -> None:
        self.name = name
        self.label = label
        self.words = words

    def cost(self, design: Design) -> float:
        return float(getattr(design.cost, self.name))


RING_TECHNOLOGIES = (
    register(Rings("roll_rings", "roll rings", "Roll rings")),
    register(Rings("slip_rings", "slip rings", "Slip rings")),
)
