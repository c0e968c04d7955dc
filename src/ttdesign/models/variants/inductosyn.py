"""The Inductosyn (Eq. 10), as a kind of angle transducer: its parameters from
``[sensor.inductosyn]`` in both views, its system, its Table 10 encoding lines, its cost and
the synthesis's choices (raw or calibrated, the drive noise bought down)."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ttdesign.design import Design
from ttdesign.models.systems.inductosyn import (
    N_LOW,
    N_SPEED,
    Inductosyn,
    InductosynParams,
    calibration_fit_rms,
    calibration_point_noise,
    coefficients_from_amplitudes,
    eq9_coefficients,
    eq10_error,
)
from ttdesign.models.variants.base import KnobSpec, Option, SensorKind, TunableNoise, register

__all__ = ["INDUCTOSYN", "InductosynKind", "calibration_fit_error", "inductosyn_budget_params", "inductosyn_params"]

#: Angles the peak of the Eq. 10 residual is taken over (a grid finer than its 4n harmonic).
PEAK_GRID = 2**18


@functools.lru_cache(maxsize=256)
def _grid_peak(residual: tuple[float, ...], speed: int) -> float:
    """The peak of Eq. 10 with coefficients ``residual`` (rad) over :data:`PEAK_GRID` angles
    (rad). Cached: 0.16 s a call, and the synthesis's screen asks it of hundreds of candidates
    that share one Inductosyn."""
    theta = np.linspace(0.0, 2 * math.pi, PEAK_GRID, endpoint=False)
    return float(np.abs(eq10_error(theta, np.asarray(residual), speed)).max())


def inductosyn_params(design: Design, rng: np.random.Generator) -> InductosynParams:
    """Components view of the Inductosyn (Eq. 10): the raw error with random phases (uniform on
    [0, 2 pi) from ``rng``); if ``sensor.inductosyn.calibrated``, a calibration equal to it up
    to the coefficients' long-term drift (random, of the stated peak size) and, with
    ``calibration_points`` N > 0, the fit's error (:func:`calibration_fit_error`).

    Parameters
    ----------
    design : Design
        The design (``sensor.inductosyn``).
    rng : numpy.random.Generator
        Draws the phases of the raw error and of the drift (the fit error from a generator
        spawned from it).

    Returns
    -------
    InductosynParams
        The sensor (rad): raw coefficients, calibration or None, noise (rad rms), resolution.
    """
    s = INDUCTOSYN.section(design)
    phases = rng.uniform(0.0, 2 * math.pi, N_LOW + N_SPEED)
    raw = coefficients_from_amplitudes(np.array(s.low_harmonics), np.array(s.speed_harmonics), phases)
    noise = math.hypot(s.drive_noise, s.thermal_noise)
    calibration = None
    if s.calibrated:
        drift_phase = rng.uniform(0.0, 2 * math.pi, N_LOW + N_SPEED)
        amps = np.where(np.r_[s.low_harmonics, s.speed_harmonics] > 0, s.long_term_stability, 0.0)
        drift = coefficients_from_amplitudes(amps[:N_LOW], amps[N_LOW:], drift_phase)
        if s.calibration_points:
            # A generator of its own (spawned: the stream of ``rng`` is left as it was), so the
            # number of points changes the fit error alone, not the other components' phases.
            drift = drift + calibration_fit_error(design, noise, rng.spawn(1)[0])
        calibration = tuple(raw - drift)
    return InductosynParams(s.speed, tuple(raw), calibration, noise, s.resolution)


def calibration_fit_error(design: Design, sensor_noise: float, rng: np.random.Generator) -> np.ndarray:
    """The Eq. 10 coefficients (rad) of what the divided-circle calibration's fit gets wrong
    with ``sensor.inductosyn.calibration_points`` N points: every one of the 20 harmonics with
    the fit's rms amplitude ``2 sigma / sqrt(N)`` (sigma: one point's error, the reference noise
    and the Inductosyn's ``sensor_noise`` (rad rms) averaged over ``calibration_readings``) and a
    random phase from ``rng``; their rms over the circle is ``sigma sqrt(40 / N)``.

    Parameters
    ----------
    design : Design
        The design (``sensor.inductosyn``'s calibration keys).
    sensor_noise : float
        The Inductosyn's own noise (rad rms).
    rng : numpy.random.Generator
        Draws the 20 phases.

    Returns
    -------
    numpy.ndarray
        The 40 coefficients (rad).
    """
    s = INDUCTOSYN.section(design)
    sigma = calibration_point_noise(s.calibration_reference_noise, sensor_noise, s.calibration_readings)
    # 20 harmonics of amplitude a: mean square 20 a^2 / 2 = the fit's sigma^2 40 / N.
    amplitude = calibration_fit_rms(sigma, s.calibration_points) / math.sqrt((N_LOW + N_SPEED) / 2)
    phase = rng.uniform(0.0, 2 * math.pi, N_LOW + N_SPEED)
    return coefficients_from_amplitudes(np.full(N_LOW, amplitude), np.full(N_SPEED, amplitude), phase)


def inductosyn_budget_params(design: Design, psi2: float, psi3: float) -> InductosynParams:
    """Budget view of the Inductosyn (Table 4): the residual harmonics of Eq. 9 with phases
    psi2, psi3 (rad), broadband noise phi3; the quantization is part of phi3 (no quantizer).

    Parameters
    ----------
    design : Design
        The design (``rate_budget``: A0-A2, C1-C3, phi3; the Inductosyn's speed).
    psi2 : float
        Phase of A0 and the C's (rad).
    psi3 : float
        Phase of A1 and A2 (rad).

    Returns
    -------
    InductosynParams
        The sensor (rad), no calibration.
    """
    b = design.rate_budget
    amplitudes = {"A0": b.A0, "A1": b.A1, "A2": b.A2, "C1": b.C1, "C2": b.C2, "C3": b.C3}
    c = eq9_coefficients(amplitudes, psi2, psi3)
    return InductosynParams(INDUCTOSYN.section(design).speed, tuple(c), None, b.phi3, 0.0)


class InductosynKind(SensorKind):
    """The Inductosyn of ``[sensor.inductosyn]`` (Eq. 10; Table 7: cost Low)."""

    name = "inductosyn"
    label = "Inductosyn"
    accuracy_keys = (
        "calibrated",
        "long_term_stability_arcsec",
        "low_harmonic_amplitudes_arcsec",
        "speed_harmonic_amplitudes_arcsec",
    )
    noise_keys = ("drive_noise_arcsec_rms", "thermal_noise_arcsec_rms")
    resolution_keys = ("resolution_arcsec",)
    noise_knobs = (KnobSpec("drive_noise_arcsec_rms", "lower", 0.0),)
    source_keys = (
        "drive_noise_arcsec_rms",
        "thermal_noise_arcsec_rms",
        "low_harmonic_amplitudes_arcsec",
        "speed_harmonic_amplitudes_arcsec",
        "long_term_stability_arcsec",
        "resolution_arcsec",
        "calibrated",
        "calibration_points",
        "calibration_reference_noise_arcsec_rms",
        "calibration_readings",
    )
    static_reading = True
    provenance: ClassVar[Mapping[str, str]] = {
        "drive_noise_arcsec_rms": "paper (0.01 arcsec rms drive noise)",
        "thermal_noise_arcsec_rms": "paper (0.0003 arcsec rms)",
        "long_term_stability_arcsec": "paper (0.001 arcsec peak)",
        "resolution_arcsec": "paper, Table 10",
        "": "paper, Eq. 10 (amplitudes: assumption, two sources of about 0.5 arcsec)",
    }

    def params(self, design: Design, rng: np.random.Generator) -> InductosynParams:
        return inductosyn_params(design, rng)

    def budget_params(self, design: Design, psi: tuple[float, float], rng: np.random.Generator) -> InductosynParams:
        return inductosyn_budget_params(design, *psi)

    def system(self, params: InductosynParams) -> Any:
        return Inductosyn(params)

    def peak_error(self, design: Design) -> float:
        """The Eq. 10 residual's peak (raw, or the coefficients' drift and the fit's error when
        calibrated) for the phases of ``simulation.seed``, over :data:`PEAK_GRID` angles.

        Parameters
        ----------
        design : Design
            The design.

        Returns
        -------
        float
            Peak static error (rad).
        """
        params = inductosyn_params(design, np.random.default_rng(design.simulation.seed))
        return _grid_peak(tuple(params.residual().tolist()), params.speed)

    def accuracy_model(self, design: Design) -> str:
        s = self.section(design)
        model = f"{self.name} model, peak over 2^18 angles (Eq. 10)"
        if s.calibrated and s.calibration_points:
            model += f"; drift and the fit of a {s.calibration_points}-point divided-circle calibration"
        return model

    def noise(self, design: Design) -> float:
        s = self.section(design)
        return math.hypot(s.drive_noise, s.thermal_noise)

    def resolution(self, design: Design) -> float:
        return self.section(design).resolution

    def describe(self, design: Design) -> str:
        s = self.section(design)
        state = "calibrated (Eq. 10)" if s.calibrated else "raw"
        return f"Inductosyn, {s.speed}-speed, {state}"

    def cost(self, design: Design) -> float:
        c = design.cost
        return c.inductosyn + (c.inductosyn_calibration if self.section(design).calibrated else 0.0)

    def options(self, design: Design) -> list[Option]:
        c = design.cost
        return [
            Option((("calibrated", cal),), c.inductosyn + (c.inductosyn_calibration if cal else 0.0))
            for cal in (False, True)
        ]

    def option_label(self, settings: Mapping[str, Any]) -> str:
        return "Inductosyn" + (" calibrated" if settings[self.key("calibrated")] else " raw")

    def tunable_noise(self, design: Design) -> TunableNoise:
        s = self.section(design)
        return TunableNoise(
            "drive_noise_arcsec_rms", s.drive_noise, s.thermal_noise, design.cost.inductosyn_drive_noise
        )


INDUCTOSYN = register(InductosynKind())
