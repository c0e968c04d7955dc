"""Static pointing error of the three-axis table (Eq. 1-4, Table 3, Fig. 3): the certified worst case.

Gimbal kinematics in the table frame T (outer axis = z_T, horizontal in the world):
``R0 = Rz(alpha) Ry(beta) Rx(gamma)`` (outer, middle, inner). The as-built rotation R' carries
nine signed peak errors: an encoder error per axis (the joint turns by angle + eps), three
orthogonality errors and a wobble tilt per rotating member, placed in the chain by a
:class:`Convention`. All angles and errors are in rad.

Two measures of the error rotation ``dR = R0 - R'`` are reported:

- the *worst pointing error over directions*, ``max |dR eta0| = sqrt(tr(dR^T dR) / 2)``, the
  quantity Table 3 was evidently computed with (``max_average_pointing_error``);
- the literal Eq. 3-4 value ``sqrt(tr(dR^T dR) / 3)``, smaller by ``sqrt(2/3)``.

The worst case over gimbal angles and error signs is found by a branch-and-bound search on the
small-angle (first-order) model ``e = sum_j s_j m_j u_j(angles)``, with a second-order Taylor
bound on every cell: the result is a global maximum with a certified upper bound, not a sample.
The exact rotation product (:func:`as_built_rotation`) and Drake's kinematics of the as-built
MultibodyPlant (:mod:`ttdesign.models.plant`) check the small-angle model.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Sequence

import numpy as np

from ttdesign.design import Design
from ttdesign.models.kinematics import (
    AXIS_NAMES,
    Convention,
    ErrorSet,
    convention,
    error_vectors,
    from_section,
    pointing_error_exact,
    rotation,
    skew,
)

__all__ = [
    "design_worst_case",
    "worst_case_with",
    "WorstCase",
    "brute_force_worst_case",
    "closed_form_encoders_only",
    "closed_form_wobble_only",
    "rss_figure_of_merit",
    "worst_case",
]


@dataclasses.dataclass(frozen=True)
class WorstCase:
    """The certified worst case of Eq. 4 over gimbal angles and error signs (rad)."""

    value: float  #: attained worst pointing error over directions, exact rotations
    value_linear: float  #: the same point in the small-angle model
    upper_bound: float  #: certified: no angles and signs give more (exact model)
    upper_bound_linear: float  #: certified bound of the small-angle model
    linearization_bound: float  #: max ``|exact - small-angle|`` for these magnitudes
    angles: tuple[float, float, float]  #: worst-case gimbal angles (outer, middle, inner), rad
    signs: tuple[int, ...]  #: signs of the 9 errors at the worst case (0 where magnitude is 0)
    sensitivity: tuple[float, ...]  #: d(worst)/d(magnitude_j), 9 values (rad/rad)
    contributions: tuple[float, ...]  #: m_j * sensitivity_j / value_linear; sums to 1
    searched_angles: tuple[str, ...]  #: angles searched by branch and bound (inner is analytic)
    cells: int  #: branch-and-bound cells evaluated
    seconds: float

    @property
    def eq4_literal(self) -> float:
        """Eq. 4 as printed: ``sqrt(max tr(dR^T dR) / 3) = sqrt(2/3) * value``."""
        return math.sqrt(2.0 / 3.0) * self.value


def _sign_patterns(k: int) -> np.ndarray:
    """All sign vectors of length k with the first sign +1 (the global sign does not matter)."""
    if k <= 1:
        return np.ones((k, 1))
    rest = np.array(list(itertools.product((1.0, -1.0), repeat=k - 1)))
    return np.hstack([np.ones((rest.shape[0], 1)), rest]).T


def _active_angles(conv: Convention, mask: np.ndarray) -> list[int]:
    """Gimbal angles the error vectors depend on (the outer one only if an error sits in the base)."""
    positions = [p for index, p, _, _ in conv.pieces() if mask[index]]
    lowest = min(positions) if positions else 3
    return list(range(lowest, 3))


def _position_sums(conv: Convention, m: np.ndarray, signs_full: np.ndarray) -> list[np.ndarray]:
    """``c_p`` (3, P): the signed error rotations sitting at chain position p, per sign pattern."""
    c = [np.zeros((3, signs_full.shape[1])) for _ in range(4)]
    for index, position, direction, coef in conv.pieces():
        if m[index] > 0:
            c[position][direction] += coef * m[index] * signs_full[index]
    return c


def _distinct_patterns(conv: Convention, m: np.ndarray) -> np.ndarray:
    """Sign patterns (9, P) that can give different pointing errors.

    Errors entering the chain identically (same pieces) are merged (their worst case is the
    sum of magnitudes with equal signs); patterns that differ only in signs the analytic
    maximum over the inner angle cannot see (``|c3_yz|``) are dropped. The global sign never
    matters.
    """
    groups: dict[tuple, list[int]] = {}
    for index in np.flatnonzero(m > 0):
        key = tuple(sorted((p, d, c) for i, p, d, c in conv.pieces() if i == index))
        groups.setdefault(key, []).append(int(index))
    leaders = [members for members in groups.values()]
    signs = _sign_patterns(len(leaders))
    full = np.zeros((9, signs.shape[1]))
    for row, members in zip(signs, leaders, strict=True):
        full[members] = row
    c0, c1, c2, c3 = _position_sums(conv, m, full)
    features = np.vstack([c0, c1, c2, c3[0], np.hypot(c3[1], c3[2])])
    _, first = np.unique(np.round(features / max(m.max(), 1e-300), 12), axis=1, return_index=True)
    return full[:, np.sort(first)]


def _phi_norm(b: np.ndarray, c3: np.ndarray) -> np.ndarray:
    """``max over gamma |b + Rx(gamma) c3| = |(b_x + c3_x, |b_yz| + |c3_yz|)|`` along axis -2."""
    along = b[..., 0, :] + c3[0]
    across = np.hypot(b[..., 1, :], b[..., 2, :]) + np.hypot(c3[1], c3[2])
    return np.hypot(along, across)


@dataclasses.dataclass
class _Best:
    """The best point found so far: value (rad), searched angles, sign pattern."""

    value: float
    point: np.ndarray
    pattern: int = 0


class _Search:
    """The branch-and-bound search of :func:`worst_case` over the searched angles, for one set
    of magnitudes ``m`` (rad) and their distinct sign patterns."""

    def __init__(self, conv: Convention, m: np.ndarray, mask: np.ndarray):
        self.signs = _distinct_patterns(conv, m)
        self.c0, self.c1, self.c2, self.c3 = _position_sums(conv, m, self.signs)
        self.active = [a for a in _active_angles(conv, mask) if a < 2]
        self.d = len(self.active)
        self.best = _Best(-1.0, np.zeros(self.d))
        self._ky, self._kz = skew(1), skew(2)

    def b_and_derivatives(self, points: np.ndarray, want: bool):
        """``b`` at ``points`` (N, d) for every pattern, and its derivatives in each angle."""
        d, c0, c1 = self.d, self.c0, self.c1
        beta = points[:, -1] if d else np.zeros(points.shape[0])
        ry = rotation(1, -beta)  # (N,3,3)
        inner = c1[None] if d < 2 else rotation(2, -points[:, 0]) @ c0 + c1
        b = ry @ inner + self.c2
        if not want:
            return b, []
        derivs = []
        if d == 2:
            derivs.append(-ry @ (rotation(2, -points[:, 0]) @ (self._kz @ c0)))
        derivs.append(-ry @ (self._ky @ inner))
        return b, derivs

    def consider(self, points: np.ndarray, norms: np.ndarray) -> None:
        i, p = divmod(int(np.argmax(norms)), norms.shape[1])
        if norms[i, p] > self.best.value:
            self.best = _Best(float(norms[i, p]), points[i].copy(), p)

    def branch_and_bound(self, gap: float, initial_cells: int, max_cells: int) -> tuple[float, int, float]:
        """Search the cells; returns the certified bound of the small-angle model, the cells
        evaluated and the last cell half-width."""
        d = self.d
        if d == 0:
            self.consider(np.zeros((1, 0)), _phi_norm(self.c2[None], self.c3))
            return self.best.value, 1, 0.0
        r0 = np.linalg.norm(self.c0, axis=0).max()
        r1 = np.linalg.norm(self.c1, axis=0).max()
        h = math.pi / initial_cells
        grid = -math.pi + h + 2 * h * np.arange(initial_cells)
        centers = np.array(list(itertools.product(grid, repeat=d)))
        corners = np.array(list(itertools.product((-1.0, 1.0), repeat=d)))
        discarded = 0.0
        cells = 0
        bound = np.zeros(0)
        keep = np.zeros(0, dtype=bool)
        while centers.shape[0] and cells + centers.shape[0] <= max_cells:
            cells += centers.shape[0]
            b, derivs = self.b_and_derivatives(centers, True)
            self.consider(centers, _phi_norm(b, self.c3))
            bound = np.zeros(centers.shape[0])
            for corner in corners:
                shifted = b + h * sum(c * dv for c, dv in zip(corner, derivs, strict=True))
                bound = np.maximum(bound, _phi_norm(shifted, self.c3).max(axis=1))
            bound += 0.5 * (r0 * (d * h) ** 2 + r1 * h * h)
            keep = bound > self.best.value + gap
            if (~keep).any():
                discarded = max(discarded, float(bound[~keep].max()))
            centers = centers[keep]
            if centers.shape[0]:
                h /= 2.0
                centers = (centers[:, None, :] + h * corners[None, :, :]).reshape(-1, d)
        upper = max(discarded, self.best.value)
        if centers.shape[0]:  # budget spent: the cells left still bound the maximum
            upper = max(upper, float(bound[keep].max()))
        return upper, cells, h

    def refine(self, h: float) -> None:
        """One parabolic step in each searched angle sharpens the attained value."""
        best = self.best
        for axis in range(self.d):
            step = np.zeros(self.d)
            step[axis] = h
            pts = np.array([best.point - step, best.point, best.point + step])
            vals = _phi_norm(self.b_and_derivatives(pts, False)[0], self.c3)[:, best.pattern]
            denom = vals[0] - 2 * vals[1] + vals[2]
            if denom < 0:
                cand = best.point + step * 0.5 * (vals[0] - vals[2]) / denom
                val = _phi_norm(self.b_and_derivatives(cand[None], False)[0], self.c3)[0, best.pattern]
                if val > best.value:
                    best.value, best.point = float(val), cand

    def angles(self) -> np.ndarray:
        """The gimbal angles of the best point, the inner one from its analytic maximum."""
        best = self.best
        point = np.zeros(3)
        point[self.active] = best.point
        b = self.b_and_derivatives(best.point[None], False)[0][0][:, best.pattern]
        c3p = self.c3[:, best.pattern]
        point[2] = math.atan2(b[2], b[1]) - math.atan2(c3p[2], c3p[1])
        return (point + math.pi) % (2 * math.pi) - math.pi


def worst_case(
    errors: ErrorSet,
    conv: Convention | None = None,
    gap: float = 1e-5 * math.pi / 648000.0,
    initial_cells: int = 48,
    max_cells: int = 200_000,
) -> WorstCase:
    """Certified worst case of the pointing error (Table 3's 0.1 arcsec goal) over all gimbal angles
    and error signs.

    In the inner-gimbal frame rotated by the inner angle, the small-angle error vector is
    ``b(alpha, beta) + Rx(gamma) c3`` with ``c3`` the errors after the inner joint, so the
    maximum over the inner angle is analytic: ``|(b_x + c3_x, |b_yz| + |c3_yz|)|``. What is
    left (the middle angle; the outer one too if an error sits in the base) is searched by
    branch and bound: on a cell of half-width h the bound is the largest value of the
    linearised ``b`` at the cell's corners (the analytic maximum is convex in ``b``) plus the
    Taylor remainder ``0.5 (|c0| (h_a + h_b)^2 + |c1| h_b^2)``. Cells whose bound is within
    ``gap`` of the best value are discarded; the certified bound is the largest bound among them.

    Parameters
    ----------
    errors : ErrorSet
        Peak encoder, orthogonality and wobble errors per axis (rad).
    conv : Convention, optional
        Where each error acts (default the ``table3`` convention).
    gap : float, optional
        Certificate gap (rad; default 1e-5 arcsec).
    initial_cells : int, optional
        Cells of the first grid.
    max_cells : int, optional
        At most this many cells.

    Returns
    -------
    WorstCase
        The worst value found, its angles and signs, and the certified upper bound (rad).
    """
    t0 = time.perf_counter()
    conv = conv or convention()
    m = errors.vector()
    mask = m > 0
    if not mask.any():
        zeros = (0.0,) * 9
        return WorstCase(0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0,) * 9, zeros, zeros, (), 0, 0.0)
    search = _Search(conv, m, mask)
    upper_lin, cells, h = search.branch_and_bound(gap, initial_cells, max_cells)
    if search.d:
        search.refine(h)
    point = search.angles()
    s_full = search.signs[:, search.best.pattern]
    signed = s_full * m
    u = error_vectors(point[None, :], conv)[0]
    e = u @ signed
    value_linear = float(np.linalg.norm(e))
    # Sensitivity by the envelope theorem: d|e|/dm_j = |u_j . e| / |e| at the optimum (for an
    # error in play this is s_j u_j . e; for an absent one, the rate with its worse sign).
    if value_linear > 0:
        sens = np.abs(u.T @ e) / value_linear
        shares = m * sens / value_linear
    else:
        sens = shares = np.zeros(9)
    # Exact minus small-angle (BCH): second order <= 0.5 sum_{i<j} |d_i||d_j| over the factor
    # rotations of the chain; (sum |d|)^3 covers the higher orders.
    sizes = np.array([m[index] * abs(coef) for index, _, _, coef in conv.pieces() if mask[index]])
    total = sizes.sum()
    lin_bound = 0.25 * (total**2 - (sizes**2).sum()) + total**3
    return WorstCase(
        value=float(pointing_error_exact(point, signed, conv)),
        value_linear=value_linear,
        upper_bound=upper_lin + lin_bound,
        upper_bound_linear=upper_lin,
        linearization_bound=lin_bound,
        angles=(float(point[0]), float(point[1]), float(point[2])),
        signs=tuple(int(v) for v in s_full),
        sensitivity=tuple(float(v) for v in sens),
        contributions=tuple(float(v) for v in shares),
        searched_angles=tuple(AXIS_NAMES[a] for a in search.active),
        cells=cells,
        seconds=time.perf_counter() - t0,
    )


def brute_force_worst_case(
    errors: ErrorSet, conv: Convention | None = None, step: float = math.radians(2.0), chunk: int = 4096
) -> tuple[float, np.ndarray]:
    """Reference search: a full grid of ``step`` over the angles the errors depend on, every sign
    pattern, small-angle model.

    Parameters
    ----------
    errors : ErrorSet
        Peak errors (rad).
    conv : Convention, optional
        Where each error acts.
    step : float, optional
        Grid step (rad).
    chunk : int, optional
        Grid points per vectorised batch.

    Returns
    -------
    value : float
        The largest error on the grid (rad).
    angles : numpy.ndarray
        Its gimbal angles (rad).
    """
    conv = conv or convention()
    m = errors.vector()
    mask = m > 0
    cols = np.flatnonzero(mask)
    signs = _sign_patterns(cols.size)
    active = _active_angles(conv, mask)
    grid_1d = np.arange(-math.pi, math.pi, step)
    grid = np.array(list(itertools.product(grid_1d, repeat=len(active)))).reshape(-1, len(active))
    best, where = -1.0, np.zeros(3)
    for start in range(0, grid.shape[0], chunk):
        full = np.zeros((min(chunk, grid.shape[0] - start), 3))
        full[:, active] = grid[start : start + chunk]
        w = error_vectors(full, conv)[:, :, cols] * m[cols]
        norms = np.linalg.norm(w @ signs, axis=1).max(axis=1)
        i = int(np.argmax(norms))
        if norms[i] > best:
            best, where = float(norms[i]), full[i].copy()
    return best, where


def closed_form_encoders_only(encoder: Sequence[float]) -> float:
    """Worst case with encoder errors alone (any convention): ``sqrt((e1 + e3)^2 + e2^2)``, reached
    at middle angle +-90 deg where the outer and inner axes line up.

    Parameters
    ----------
    encoder : sequence of float
        The three encoder errors (rad).

    Returns
    -------
    float
        The worst case (rad).
    """
    e1, e2, e3 = (abs(float(v)) for v in encoder)
    return math.hypot(e1 + e3, e2)


def closed_form_wobble_only(wobble: Sequence[float]) -> float:
    """Worst case with wobble alone (``table3`` wobble convention): ``sqrt((w1 + w3)^2 + w2^2)``.

    Parameters
    ----------
    wobble : sequence of float
        The three wobbles (rad).

    Returns
    -------
    float
        The worst case (rad).
    """
    w1, w2, w3 = (abs(float(v)) for v in wobble)
    return math.hypot(w1 + w3, w2)


def rss_figure_of_merit(values: Sequence[float]) -> float:
    """Table 1's pointing-error figure of merit: the plain root sum square of the listed errors.

    Parameters
    ----------
    values : sequence of float
        The errors (any one unit).

    Returns
    -------
    float
        Their root sum square (that unit).
    """
    return math.sqrt(sum(float(v) ** 2 for v in values))


def design_worst_case(design: Design) -> tuple[WorstCase, ErrorSet, Convention]:
    """The certified worst case of a design's ``[pointing]`` errors.

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    worst : WorstCase
        The certified worst case (rad).
    errors : ErrorSet
        The design's errors (rad).
    conv : Convention
        Its conventions.
    """
    errors, conv = from_section(design.pointing)
    return worst_case(errors, conv, gap=design.pointing.certificate_gap), errors, conv


def worst_case_with(design: Design, errors: ErrorSet) -> WorstCase:
    """The certified worst case of other peak errors under the design's conventions and
    certificate gap (the trades' candidates, the compliance's component values).

    Parameters
    ----------
    design : Design
        The design (its conventions and gap only: the errors are the caller's).
    errors : ErrorSet
        Peak errors (rad).

    Returns
    -------
    WorstCase
        The certified worst case (rad).
    """
    p = design.pointing
    return worst_case(errors, convention(p.orthogonality_convention, p.wobble_convention), gap=p.certificate_gap)
