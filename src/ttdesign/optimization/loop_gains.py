"""One axis's loop as the tuner's knobs: the servo's position and rate bandwidths, its
integral corner, the estimator's process-noise scale (and, three-state, the disturbance's
random walk), read from a design and written back (file units: Hz, weights, ft-lb/sqrt(s))."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ttdesign.design import Design, units

__all__ = ["LoopGains", "gains_of", "with_gains"]


@dataclasses.dataclass(frozen=True)
class LoopGains:
    """One axis's tuning knobs (file units: Hz, weights, ft-lb per sqrt(s))."""

    position_bandwidth_hz: float
    rate_bandwidth_hz: float
    integral_hz: float
    process_noise_scale: float
    disturbance_noise_ftlb_per_s: float | None = None  # three-state estimator only

    def names(self) -> list[str]:
        keys = ["position_bandwidth_hz", "rate_bandwidth_hz", "integral_hz", "process_noise_scale"]
        return keys + (["disturbance_noise_ftlb_per_s"] if self.disturbance_noise_ftlb_per_s is not None else [])

    def vector(self) -> np.ndarray:
        """The knobs as the program's decision variables (natural logs)."""
        return np.log([getattr(self, k) for k in self.names()])

    @classmethod
    def from_vector(cls, x: Sequence[float], three_state: bool) -> LoopGains:
        v = np.exp(np.asarray(x, dtype=float))
        return cls(float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4]) if three_state else None)

    def as_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in self.names()}

    def within(self, box: dict[str, tuple[float, float]]) -> LoopGains:
        """The knobs clipped into ``box`` (file units): ``exp(log(x))`` may step past a bound."""
        return dataclasses.replace(self, **{k: min(max(getattr(self, k), box[k][0]), box[k][1]) for k in self.names()})


def gains_of(design: Design, axis: int) -> LoopGains:
    """The knobs ``design`` has on ``axis``."""
    s, e = design.servo, design.estimator
    return LoopGains(
        s.position_bandwidth[axis],
        s.rate_bandwidth[axis],
        s.integral_corner[axis],
        e.process_noise_scale[axis],
        e.disturbance_rate_noise[axis] / units.FT_LB if e.kind == "three_state" else None,
    )


def _put(values: tuple, axis: int, value: float) -> tuple:
    out = list(values)
    out[axis] = value
    return tuple(out)


def with_gains(design: Design, axis: int, gains: LoopGains, kind: str | None = None) -> Design:
    """``design`` with ``axis``'s loop set to ``gains`` (and the estimator ``kind``, if given)."""
    s, e = design.servo, design.estimator
    servo = dataclasses.replace(
        s,
        position_bandwidth=_put(s.position_bandwidth, axis, gains.position_bandwidth_hz),
        rate_bandwidth=_put(s.rate_bandwidth, axis, gains.rate_bandwidth_hz),
        integral_corner=_put(s.integral_corner, axis, gains.integral_hz),
    )
    estimator = dataclasses.replace(
        e,
        kind=kind or e.kind,
        process_noise_scale=_put(e.process_noise_scale, axis, gains.process_noise_scale),
    )
    if gains.disturbance_noise_ftlb_per_s is not None:
        estimator = dataclasses.replace(
            estimator,
            disturbance_rate_noise=_put(
                e.disturbance_rate_noise, axis, gains.disturbance_noise_ftlb_per_s * units.FT_LB
            ),
        )
    return dataclasses.replace(design, servo=servo, estimator=estimator)
