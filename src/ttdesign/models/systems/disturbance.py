"""What a component injects into the loop (Eq. 7-10), described once by the component itself.

Each system that adds a broadband or a harmonic term to its signal says so through a
``disturbances()`` method of its parameters, returning :class:`Disturbance` records: the
closed-form rate stability consumes those records (it never restates a component's physics),
and the simulation runs the same terms inside the systems.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["Disturbance", "sine_phasor"]


@dataclasses.dataclass(frozen=True)
class Disturbance:
    """One disturbance term of a component, SI.

    ``kind="broadband"``: white noise sampled and held at the servo period with rms ``rms``
    (the noise sources feed it to ``port``). ``kind="harmonic"``: ``Re(phasor exp(j order
    angle))`` of the axis angle, ``order`` cycles per revolution. ``port`` names the
    component's input port whose signal the term adds to (``sensor_noise``: the measured
    angle; ``torque_noise``: the axis torque; ``command_noise``: the commanded angle).
    ``name`` is the paper's symbol where it has one (phi1-phi3, B, A0-A2, C1-C3)."""

    name: str
    kind: str
    port: str
    rms: float = 0.0
    order: float = 0.0
    phasor: complex = 0j
    description: str = ""

    @property
    def amplitude(self) -> float:
        """Peak amplitude of a harmonic (SI)."""
        return abs(self.phasor)


def sine_phasor(amplitude: float, phase: float) -> complex:
    """The phasor of ``amplitude sin(order angle + phase)``: ``Re(P exp(j order angle))``."""
    return complex(amplitude * math.sin(phase), -amplitude * math.cos(phase))
