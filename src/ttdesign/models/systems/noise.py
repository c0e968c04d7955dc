"""Band-limited white noise sources (Eq. 7-9: delta_c, N2, N3), seeded and reproducible.

Each channel is white Gaussian noise sampled and held over the servo period (the natural
reading of "band-limited white noise with finite variance": bandwidth the Nyquist frequency
1/(2T), variance rms^2). Samples are a pure function of (seed, source, sample index): each
block of 1024 samples comes from its own generator seeded by (seed, source, block), so a run is
reproducible whatever else happens in the process.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer

__all__ = ["NoiseParams", "BroadbandNoise", "noise_samples"]

BLOCK = 1024


@dataclasses.dataclass(frozen=True)
class NoiseParams:
    """Sample period (s), seed, the channel names and their rms values (SI units of each)."""

    period: float
    seed: int
    channels: tuple[str, ...]
    rms: tuple[float, ...]
    stream: int = 0  #: distinguishes sources sharing a seed (one per axis)


def noise_samples(params: NoiseParams, start: int, count: int) -> np.ndarray:
    """Samples ``start .. start + count - 1`` of every channel (Eq. 7-9 broadband noises), scaled by
    their rms; a pure function of (seed, stream, sample index).

    Parameters
    ----------
    params : NoiseParams
        The sources: period, seed, channels and their rms (SI).
    start : int
        Index of the first sample.
    count : int
        Number of samples.

    Returns
    -------
    numpy.ndarray
        Shape (count, channels), each channel in its SI unit.
    """
    out = np.empty((count, len(params.channels)))
    first_block, last_block = start // BLOCK, (start + count - 1) // BLOCK
    row = 0
    for block in range(first_block, last_block + 1):
        data = _block(params, block)
        lo = max(start - block * BLOCK, 0)
        hi = min(start + count - block * BLOCK, BLOCK)
        out[row : row + hi - lo] = data[lo:hi]
        row += hi - lo
    return out


def _block(params: NoiseParams, block: int) -> np.ndarray:
    # An independent stream per (seed, source, block): SeedSequence spawns non-overlapping
    # PCG64 states, so any sample can be regenerated without running the ones before it.
    rng = np.random.default_rng([params.seed, params.stream, block])
    return rng.standard_normal((BLOCK, len(params.channels))) * np.array(params.rms)


class _Sampler(LeafSystem):
    """All channels in one held state vector (one Python call and one write per period)."""

    def __init__(self, params: NoiseParams):
        super().__init__()
        self.params = params
        self._group = self.DeclareDiscreteState(len(params.channels))
        self.DeclareStateOutputPort("samples", self._group)
        self.DeclarePeriodicDiscreteUpdateEvent(params.period, 0.0, self._update)
        self._cache_block = -1
        self._cache = np.zeros((BLOCK, len(params.channels)))

    def _update(self, context, discrete_state):
        k = round(context.get_time() / self.params.period)
        block, row = divmod(k, BLOCK)
        if block != self._cache_block:
            self._cache = _block(self.params, block)
            self._cache_block = block
        discrete_state.get_mutable_value(self._group)[:] = self._cache[row]


class BroadbandNoise(Diagram):
    """Noise sources: one output port per channel (held over the period, SI).

    At the tick k T the outputs take sample k (the value held over ``[kT, (k+1)T)``).
    """

    def __init__(self, params: NoiseParams):
        super().__init__()
        self.params = params
        builder = DiagramBuilder()
        sampler = builder.AddNamedSystem("seeded sampler", _Sampler(params))
        split = builder.AddNamedSystem("channels", Demultiplexer(len(params.channels), 1))
        builder.Connect(sampler.get_output_port(), split.get_input_port())
        for i, name in enumerate(params.channels):
            builder.ExportOutput(split.get_output_port(i), name)
        builder.BuildInto(self)
