"""The absolute optical encoder with multi-head averaging (Table 7), as a kind of angle
transducer: its parameters from ``[sensor.optical_encoder]``, its system, its Table 10
encoding lines, its cost and the synthesis's choices (heads and bits)."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ttdesign.design import Design
from ttdesign.models.systems.encoder import OpticalEncoder, OpticalEncoderParams, peak_error_bound
from ttdesign.models.variants.base import KnobSpec, Option, SensorKind, register

__all__ = ["ENCODER_BITS", "ENCODER_HEADS", "OPTICAL_ENCODER", "OpticalEncoderKind", "encoder_params"]

#: Read heads and output bits the synthesis tries.
ENCODER_HEADS = (1, 2, 4, 8, 16, 32)
ENCODER_BITS = (25, 26, 27, 28)
#: The word length the cost of one encoder is quoted at (the paper's 25 bits).
BASE_BITS = 25


def encoder_params(design: Design, rng: np.random.Generator) -> OpticalEncoderParams:
    """The optical encoder (Table 7): track harmonics k = 1..``systematic_harmonics`` with
    amplitude proportional to ``k**-harmonic_decay``, scaled so the amplitudes sum to
    ``systematic_error`` (the peak bound, rad), each with a random phase uniform on [0, 2 pi)
    from ``rng``; the head noise averaged over the heads (``/ sqrt(heads)``)."""
    s = OPTICAL_ENCODER.section(design)
    k = np.arange(1, s.systematic_harmonics + 1, dtype=float)
    shape = k**-s.harmonic_decay
    amplitude = s.systematic_error * shape / shape.sum()
    phase = rng.uniform(0.0, 2.0 * math.pi, k.size)
    # amplitude sin(k theta + phase) = a sin(k theta) + b cos(k theta)
    a = amplitude * np.cos(phase)
    b = amplitude * np.sin(phase)
    orders = tuple(range(1, s.systematic_harmonics + 1))
    noise = s.head_noise / math.sqrt(s.heads)
    return OpticalEncoderParams(s.bits, s.heads, orders, tuple(a.tolist()), tuple(b.tolist()), noise)


class OpticalEncoderKind(SensorKind):
    """The optical encoder of ``[sensor.optical_encoder]`` (Table 7: cost High)."""

    name = "optical_encoder"
    label = "optical encoder"
    accuracy_keys = ("systematic_error_arcsec_peak", "heads")
    noise_keys = ("head_noise_arcsec_rms", "heads")
    resolution_keys = ("bits",)
    noise_knobs = (KnobSpec("head_noise_arcsec_rms", "lower", 0.0),)
    source_keys = ("head_noise_arcsec_rms", "systematic_error_arcsec_peak")
    provenance: ClassVar[Mapping[str, str]] = {"": "paper (25 bits, 32 heads, 0.005 arcsec rms quantization)"}

    def params(self, design: Design, rng: np.random.Generator) -> OpticalEncoderParams:
        return encoder_params(design, rng)

    def budget_params(self, design: Design, psi: tuple[float, float], rng: np.random.Generator) -> OpticalEncoderParams:
        """The track's own harmonics (Table 4 describes an Inductosyn's), noise phi3."""
        return dataclasses.replace(encoder_params(design, rng), noise_rms=design.rate_budget.phi3)

    def system(self, params: OpticalEncoderParams) -> Any:
        return OpticalEncoder(params)

    def peak_error(self, design: Design) -> float:
        """The harmonic bound after head averaging (:func:`peak_error_bound`)."""
        params = encoder_params(design, np.random.default_rng(design.simulation.seed))
        return peak_error_bound(params, averaged=params.heads > 1)

    def accuracy_model(self, design: Design) -> str:
        heads = self.section(design).heads
        return f"optical encoder model: sum of the track harmonics {heads} heads averaged leave (peak bound)"

    def noise(self, design: Design) -> float:
        s = self.section(design)
        return s.head_noise / math.sqrt(s.heads)

    def resolution(self, design: Design) -> float:
        return 2.0 * math.pi / 2 ** self.section(design).bits

    def describe(self, design: Design) -> str:
        s = self.section(design)
        return f"Absolute optical encoder, {s.bits} bits, {s.heads} heads averaged"

    def cost(self, design: Design) -> float:
        s = self.section(design)
        return _cost(design, s.heads, s.bits)

    def options(self, design: Design) -> list[Option]:
        return [
            Option((("heads", heads), ("bits", bits)), _cost(design, heads, bits))
            for heads, bits in itertools.product(ENCODER_HEADS, ENCODER_BITS)
        ]

    def option_label(self, settings: Mapping[str, Any]) -> str:
        return f"optical encoder {settings[self.key('heads')]} heads {settings[self.key('bits')]} bits"


def _cost(design: Design, heads: int, bits: int) -> float:
    """One encoder per axis with ``heads`` read heads and a ``bits`` word (``[cost]``)."""
    c = design.cost
    return c.optical_encoder + c.encoder_head * (heads - 1) + c.encoder_bit * max(bits - BASE_BITS, 0)


OPTICAL_ENCODER = register(OpticalEncoderKind())
