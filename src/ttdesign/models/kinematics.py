"""Gimbal kinematics of the three-axis table with its static errors (Eq. 1-3).

Gimbal kinematics in the table frame T (outer axis = z_T, horizontal in the world):
``R0 = Rz(alpha) Ry(beta) Rx(gamma)`` (outer, middle, inner). The as-built rotation R' carries
nine signed peak errors: an encoder error per axis (the joint turns by angle + eps), three
orthogonality errors and a wobble tilt per rotating member, placed in the chain by a
:class:`Convention`. All angles and errors are in rad.

The exact rotation product (:func:`as_built_rotation`) and the small-angle (first-order) error
vectors (:func:`error_vectors`, ``e = sum_j s_j m_j u_j(angles)``) are what the certified worst
case of :mod:`ttdesign.analysis.pointing` searches; Drake's kinematics of the as-built
MultibodyPlant (:mod:`ttdesign.models.plant`) check both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ttdesign.design.schema import AXES

__all__ = [
    "AXIS_NAMES",
    "ERROR_KINDS",
    "JOINT_AXES",
    "Convention",
    "ErrorSet",
    "Factor",
    "JointErrors",
    "as_built_rotation",
    "convention",
    "error_vectors",
    "from_section",
    "nominal_rotation",
    "pointing_error_exact",
    "pointing_error_linear",
    "rotation",
    "skew",
]

AXIS_NAMES = AXES  # outer, middle, inner (the design's order of per-axis values)
ERROR_KINDS = ("encoder", "orthogonality", "wobble")
#: Principal axis (0 = x, 1 = y, 2 = z of the table frame) of each joint at zero angles.
JOINT_AXES = (2, 1, 0)


@dataclasses.dataclass(frozen=True)
class Factor:
    """One small error rotation in the chain: ``kind`` entry ``axis`` about principal axis ``direction``."""

    kind: str
    axis: int
    direction: int

    @property
    def index(self) -> int:
        """Index in the 9-vector: (encoder, orthogonality, wobble) x (outer, middle, inner)."""
        return ERROR_KINDS.index(self.kind) * 3 + self.axis


@dataclasses.dataclass(frozen=True)
class JointErrors:
    """Errors around one joint: ``pre`` (fixed, parent side), ``tilt`` (conjugating the joint
    rotation, i.e. tilting the joint axis) and ``post`` (fixed, child side)."""

    pre: tuple[Factor, ...] = ()
    tilt: tuple[Factor, ...] = ()
    post: tuple[Factor, ...] = ()


@dataclasses.dataclass(frozen=True)
class Convention:
    """Where each error enters the gimbal chain (the paper leaves this open)."""

    name: str
    joints: tuple[JointErrors, JointErrors, JointErrors]

    def pieces(self) -> list[tuple[int, int, int, float]]:
        """First-order pieces ``(error index, position, direction, coefficient)``.

        Position p means the error rotation sits just before joint p (p = 3: after the inner
        joint); its effect in the inner-body frame is ``M_p^T e_direction`` with ``M_p`` the
        product of the nominal joint rotations from joint p on.
        """
        out = []
        for i, joint in enumerate(self.joints):
            for f in joint.pre:
                out.append((f.index, i, f.direction, 1.0))
            for f in joint.tilt:
                out.append((f.index, i, f.direction, 1.0))
                out.append((f.index, i + 1, f.direction, -1.0))
            out.append((ERROR_KINDS.index("encoder") * 3 + i, i + 1, JOINT_AXES[i], 1.0))
            for f in joint.post:
                out.append((f.index, i + 1, f.direction, 1.0))
        return out


def convention(orthogonality: str = "table3", wobble: str = "table3") -> Convention:
    """The error convention named in the design file (``pointing.*_convention``).

    ``orthogonality``: ``table3`` (K1, K2 tilt the middle and inner axes, K3 a fixed offset
    between the middle and inner rotations), ``k2_fixed`` (K2 a fixed offset instead of a tilt)
    or ``k3_base`` (K3 tilts the outer axis against the base). ``wobble``: ``table3`` (tilts
    about body y, x, y of outer, middle, inner) or ``alternate`` (x, z, z).
    """
    x, y, z = 0, 1, 2
    w_dirs = {"table3": (y, x, y), "alternate": (x, z, z)}[wobble]
    wob = [Factor("wobble", i, w_dirs[i]) for i in range(3)]
    k3, k1, k2 = (Factor("orthogonality", 0, y), Factor("orthogonality", 1, x), Factor("orthogonality", 2, z))
    if orthogonality == "table3":
        joints = (
            JointErrors(post=(wob[0],)),
            JointErrors(tilt=(k1,), post=(wob[1],)),
            JointErrors(pre=(k3,), tilt=(k2,), post=(wob[2],)),
        )
    elif orthogonality == "k2_fixed":
        joints = (
            JointErrors(post=(wob[0],)),
            JointErrors(tilt=(k1,), post=(wob[1],)),
            JointErrors(pre=(k3, k2), post=(wob[2],)),
        )
    elif orthogonality == "k3_base":
        joints = (
            JointErrors(tilt=(k3,), post=(wob[0],)),
            JointErrors(tilt=(k1,), post=(wob[1],)),
            JointErrors(tilt=(k2,), post=(wob[2],)),
        )
    else:
        raise ValueError(f"unknown orthogonality convention {orthogonality!r}")
    return Convention(f"{orthogonality}/{wobble}", joints)


@dataclasses.dataclass(frozen=True)
class ErrorSet:
    """Peak error magnitudes per axis (outer, middle, inner), rad, all >= 0."""

    encoder: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orthogonality: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wobble: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def vector(self) -> np.ndarray:
        """The 9 magnitudes in :attr:`Factor.index` order."""
        v = np.array([*self.encoder, *self.orthogonality, *self.wobble], dtype=float)
        if np.any(~np.isfinite(v)) or np.any(v < 0):
            raise ValueError("error magnitudes must be finite and >= 0")
        return v

    @classmethod
    def from_vector(cls, v: Sequence[float] | np.ndarray) -> ErrorSet:
        """The errors of a 9-vector in :attr:`Factor.index` order (rad)."""
        x = [float(value) for value in v]
        return cls((x[0], x[1], x[2]), (x[3], x[4], x[5]), (x[6], x[7], x[8]))

    @classmethod
    def uniform(cls, encoder: float = 0.0, orthogonality: float = 0.0, wobble: float = 0.0) -> ErrorSet:
        return cls((encoder,) * 3, (orthogonality,) * 3, (wobble,) * 3)


def rotation(direction: int, angle: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about principal axis ``direction`` by ``angle`` (any shape, rad)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    if direction == 0:
        rows = [[o, z, z], [z, c, -s], [z, s, c]]
    elif direction == 1:
        rows = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        rows = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def nominal_rotation(angles: np.ndarray) -> np.ndarray:
    """``R0 = Rz(alpha) Ry(beta) Rx(gamma)`` for angles ``(..., 3)`` (outer, middle, inner)."""
    angles = np.asarray(angles, dtype=float)
    out = rotation(JOINT_AXES[0], angles[..., 0])
    for i in (1, 2):
        out = out @ rotation(JOINT_AXES[i], angles[..., i])
    return out


def as_built_rotation(angles: np.ndarray, signed_errors: np.ndarray, conv: Convention) -> np.ndarray:
    """The exact as-built rotation R'(Omega, E) for angles ``(..., 3)`` and 9 signed errors."""
    angles = np.asarray(angles, dtype=float)
    e = np.asarray(signed_errors, dtype=float)
    out = np.broadcast_to(np.eye(3), (*angles.shape[:-1], 3, 3))
    for i, joint in enumerate(conv.joints):
        for f in joint.pre:
            out = out @ rotation(f.direction, e[f.index])
        tilt = np.eye(3)
        for f in joint.tilt:
            tilt = tilt @ rotation(f.direction, e[f.index])
        q = angles[..., i] + e[ERROR_KINDS.index("encoder") * 3 + i]
        out = out @ tilt @ rotation(JOINT_AXES[i], q) @ tilt.T
        for f in joint.post:
            out = out @ rotation(f.direction, e[f.index])
    return out


def pointing_error_exact(angles: np.ndarray, signed_errors: np.ndarray, conv: Convention) -> np.ndarray:
    """Worst pointing error over directions, ``sqrt(tr(dR^T dR) / 2)``, from exact rotations (rad)."""
    d = nominal_rotation(angles) - as_built_rotation(angles, signed_errors, conv)
    return np.sqrt(np.einsum("...ij,...ij->...", d, d) / 2.0)


def skew(direction: int) -> np.ndarray:
    k = np.zeros((3, 3))
    i, j = (direction + 1) % 3, (direction + 2) % 3
    k[j, i], k[i, j] = 1.0, -1.0
    return k


def _after_transposes(angles: np.ndarray, derivative: int | None = None) -> list[np.ndarray]:
    """``M_p^T`` for p = 0..3 (or its derivative by joint angle ``derivative``), shape (N,3,3)."""
    n = angles.shape[0]
    out: list[np.ndarray] = [np.zeros((n, 3, 3))] * 4
    out[3] = np.broadcast_to(np.eye(3), (n, 3, 3)) if derivative is None else np.zeros((n, 3, 3))
    inverse = [rotation(JOINT_AXES[k], -angles[:, k]) for k in range(3)]
    # M_p^T = R_2(-g) R_1(-b) R_0(-a) truncated to k >= p; d/dtheta R(-theta) = -R(-theta) [e]x.
    for p in (2, 1, 0):
        value: np.ndarray | None = None
        for k in range(2, p - 1, -1):
            factor = inverse[k]
            if derivative == k:
                factor = -factor @ skew(JOINT_AXES[k])
            value = factor if value is None else value @ factor
        if derivative is not None and derivative < p:
            value = np.zeros((n, 3, 3))
        assert value is not None  # p <= 2: at least one factor
        out[p] = value
    return out


def error_vectors(angles: np.ndarray, conv: Convention, derivative: int | None = None) -> np.ndarray:
    """First-order error-rotation vectors ``u_j`` (inner-body frame) per unit error, (N, 3, 9).

    The small-angle model is ``e = sum_j s_j m_j u_j(angles)``. With ``derivative = k`` the
    partial derivative by joint angle k is returned instead.
    """
    angles = np.atleast_2d(np.asarray(angles, dtype=float))
    mts = _after_transposes(angles, derivative)
    u = np.zeros((angles.shape[0], 3, 9))
    for index, position, direction, coef in conv.pieces():
        u[:, :, index] += coef * mts[position][:, :, direction]
    return u


def pointing_error_linear(angles: np.ndarray, signed_errors: np.ndarray, conv: Convention) -> np.ndarray:
    """Small-angle pointing error ``|sum_j e_j u_j(angles)|`` (rad) for angles (N, 3)."""
    u = error_vectors(angles, conv)
    return np.linalg.norm(u @ np.asarray(signed_errors, dtype=float), axis=-1)


def from_section(section) -> tuple[ErrorSet, Convention]:
    """The error set and convention of a design's ``[pointing]`` section."""
    errors = ErrorSet(tuple(section.encoder), tuple(section.orthogonality), tuple(section.wobble))
    return errors, convention(section.orthogonality_convention, section.wobble_convention)
