"""Mass properties of the gimbal shells and test package (paper: Mechanical Structure).

The paper gives the shell geometry but no masses. ttdesign models each gimbal as thin skins of
the gimbal material (``structure.skin_thickness_in``):

- outer gimbal: two concentric spherical skins, o.d. 60 in and i.d. 48 in (the double wall,
  6 in apart); the discus-shaped inner surface is taken as a sphere;
- middle gimbal: two concentric spherical skins, o.d. 40 in and i.d. 28 in (the oval taken as
  a sphere);
- inner gimbal: one spherical skin of 26 in o.d. with two square openings, and a square tube
  (12 in inside) through it along the inner axis;
- test package: a uniform 12 in cube of 100 lb whose centre of mass sits ``unbalance / weight``
  off the axes intersection, along the inner body z axis (1 in-lb: 0.01 in).

Webs, access holes, bearings and motors are not modelled. Each body's inertia is about its
own origin at the axes intersection, in its body frame (x along the inner axis for the inner
gimbal, SI units throughout).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ttdesign.design import Design
from ttdesign.design.units import G0

__all__ = ["MassProperties", "mass_properties", "solid_box", "spherical_skin", "square_tube"]


@dataclasses.dataclass(frozen=True)
class MassProperties:
    """Mass (kg), centre of mass (m) and rotational inertia about the body origin (kg m^2)."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]  # 3x3, about the body origin

    def __add__(self, other: MassProperties) -> MassProperties:
        mass = self.mass + other.mass
        com = (np.array(self.com) * self.mass + np.array(other.com) * other.mass) / mass
        inertia = np.array(self.inertia) + np.array(other.inertia)
        return MassProperties(mass, tuple(com), tuple(map(tuple, inertia)))

    @property
    def inertia_matrix(self) -> np.ndarray:
        """Rotational inertia about the body origin (kg m^2)."""
        return np.array(self.inertia)

    @property
    def inertia_about_com(self) -> np.ndarray:
        """Rotational inertia about the centre of mass (what SDF's ``<inertia>`` holds)."""
        c = np.array(self.com)
        return self.inertia_matrix - self.mass * (c @ c * np.eye(3) - np.outer(c, c))


def _about_origin(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> MassProperties:
    # Parallel-axis theorem: I_o = I_c + m (|c|^2 I - c c^T).
    c = np.asarray(com, dtype=float)
    inertia = inertia_com + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return MassProperties(mass, tuple(c), tuple(map(tuple, inertia)))


def spherical_skin(outer_radius: float, thickness: float, density: float, opening_area: float = 0.0) -> MassProperties:
    """A spherical shell of given outer radius and wall thickness (exact thick-shell inertia).

    ``opening_area`` (m^2) of skin removed is taken off the mass with the shell's mean inertia
    per unit mass (the openings are small against the sphere).
    """
    ro, ri = outer_radius, outer_radius - thickness
    volume = 4.0 / 3.0 * math.pi * (ro**3 - ri**3)
    mass = density * volume
    i_full = 0.4 * mass * (ro**5 - ri**5) / (ro**3 - ri**3)
    area = 4.0 * math.pi * ((ro + ri) / 2) ** 2
    keep = 1.0 - opening_area / area
    return MassProperties(mass * keep, (0.0, 0.0, 0.0), tuple(map(tuple, np.eye(3) * i_full * keep)))


def solid_box(
    size: tuple[float, float, float],
    density: float | None = None,
    mass: float | None = None,
    com: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> MassProperties:
    """A uniform box with edges ``size`` (m) along the body axes; give density or mass."""
    a, b, c = size
    if mass is None:
        assert density is not None
        mass = density * a * b * c
    inertia = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    return _about_origin(mass, np.array(com), inertia)


def square_tube(inside: float, thickness: float, length: float, density: float) -> MassProperties:
    """A square tube along body x: ``inside`` (m) square hole, wall ``thickness``, ``length``."""
    outside = inside + 2.0 * thickness
    full = solid_box((length, outside, outside), density)
    hole = solid_box((length, inside, inside), density)
    inertia = full.inertia_matrix - hole.inertia_matrix
    return MassProperties(full.mass - hole.mass, (0.0, 0.0, 0.0), tuple(map(tuple, inertia)))


def mass_properties(design: Design) -> dict[str, MassProperties]:
    """Mass properties of ``base``, ``outer_gimbal``, ``middle_gimbal``, ``inner_gimbal`` and
    ``test_package`` for ``design`` (its structure section and selected material)."""
    s = design.structure
    rho = design.material.density
    t = s.skin_thickness
    outer = spherical_skin(s.outer_od / 2, t, rho) + spherical_skin(s.outer_id / 2 + t, t, rho)
    middle = spherical_skin(s.middle_od / 2, t, rho) + spherical_skin(s.middle_id / 2 + t, t, rho)
    r = s.inner_od / 2
    a = s.inner_hole
    tube_length = 2.0 * math.sqrt(max(r * r - (a / 2) ** 2, 0.0))
    inner = spherical_skin(r, t, rho, opening_area=2 * (a + 2 * t) ** 2) + square_tube(a, t, tube_length, rho)
    offset = s.test_package_unbalance / (s.test_package_mass * G0) if s.test_package_mass > 0 else 0.0
    package = solid_box((s.test_package_cube,) * 3, mass=max(s.test_package_mass, 1e-9), com=(0.0, 0.0, offset))
    base = solid_box(tuple(s.base_block), s.base_density)
    return {
        "base": base,
        "outer_gimbal": outer,
        "middle_gimbal": middle,
        "inner_gimbal": inner,
        "test_package": package,
    }
