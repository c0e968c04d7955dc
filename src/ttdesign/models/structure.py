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

**Deflection** (:func:`gimbal_deflection`): Table 5's finite-element rotations of the test
package under gravity hold for the material and a reference skin thickness
(``structure.deflection_reference_thickness_in``). At another thickness they scale by the
bending compliance of the shells, ``sum_i L_i / I_i(t)`` (:func:`bending_compliance`): each
gimbal carries the package's moment from its inner bearings to its outer ones like a beam of
its shell's section, I of the annulus of each spherical skin's great circle (and of the inner
gimbal's square tube), over its radius L. For thin skins ``I ~ pi r^3 t``: the rotation goes as
``1 / (E t)``. The gravity rotations are linear in the load, so the 1 in-lb case also scales
with the package's unbalance.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ttdesign.design import Design
from ttdesign.design.units import G0, IN_LB

__all__ = [
    "Deflection",
    "MassProperties",
    "annulus_second_moment",
    "bending_compliance",
    "gimbal_deflection",
    "mass_properties",
    "solid_box",
    "spherical_skin",
    "square_tube",
    "square_tube_second_moment",
]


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
    x, y, z = s.base_block
    base = solid_box((x, y, z), s.base_density)
    return {
        "base": base,
        "outer_gimbal": outer,
        "middle_gimbal": middle,
        "inner_gimbal": inner,
        "test_package": package,
    }


# -- deflection ------------------------------------------------------------------------------------

#: Table 5's first gravity case: the test package unbalanced by 1 in-lb (N m).
TABLE5_UNBALANCE = 1.0 * IN_LB


def annulus_second_moment(outer_radius: float, thickness: float) -> float:
    """Second moment of area (m^4) of an annulus about a diameter: the great-circle section of
    a spherical skin, ``pi / 4 (r_o^4 - r_i^4)``."""
    inner = outer_radius - thickness
    return math.pi / 4.0 * (outer_radius**4 - inner**4)


def square_tube_second_moment(inside: float, thickness: float) -> float:
    """Second moment of area (m^4) of a square tube's section about a central axis parallel to
    a side: ``((a + 2 t)^4 - a^4) / 12``."""
    outside = inside + 2.0 * thickness
    return (outside**4 - inside**4) / 12.0


def bending_compliance(design: Design, thickness: float | None = None) -> float:
    """``sum_i L_i / I_i`` (m^-3) over the three gimbals at skin ``thickness`` (m; default the
    design's): the outer and middle gimbals' two spherical skins (the double wall, both skins
    bending together), the inner gimbal's skin and square tube, each over its outer radius
    L_i. Times ``moment / E`` it is the beam rotation of the chain; ttdesign uses it only in
    ratios, calibrated to Table 5."""
    s = design.structure
    t = s.skin_thickness if thickness is None else thickness
    if not t > 0.0:
        raise ValueError(f"skin thickness must be positive (m), got {t!r}")
    outer = annulus_second_moment(s.outer_od / 2, t) + annulus_second_moment(s.outer_id / 2 + t, t)
    middle = annulus_second_moment(s.middle_od / 2, t) + annulus_second_moment(s.middle_id / 2 + t, t)
    inner = annulus_second_moment(s.inner_od / 2, t) + square_tube_second_moment(s.inner_hole, t)
    return s.outer_od / 2 / outer + s.middle_od / 2 / middle + s.inner_od / 2 / inner


@dataclasses.dataclass(frozen=True)
class Deflection:
    """Test-package rotations (rad) of the structural model (Table 5's three load cases) and
    the factor the skin thickness applied to the gravity ones."""

    gravity_unbalance: float  #: gravity, the package's own unbalance (Table 5: 1 in-lb)
    gravity_counterweighted: float  #: gravity, 100 in-lb balanced by counterweights
    thermal_offaxis: float  #: 1 W of off-axis heating (not scaled: thermal, not elastic)
    thickness_factor: float  #: compliance at the design's skin over that at the reference skin


def gimbal_deflection(design: Design, thickness: float | None = None) -> Deflection:
    """Test-package rotations (rad) for the design's material at skin ``thickness`` (m;
    default the design's): Table 5's finite-element values, which hold at
    ``structure.deflection_reference_thickness_in``, times the ratio of the bending compliances
    (:func:`bending_compliance`); the 1 in-lb case also times the package's unbalance over
    1 in-lb. The thermal rotation is Table 5's (the paper found it the same for both
    materials: it is set by the heat path, not the stiffness)."""
    s = design.structure
    m = design.material
    t = s.skin_thickness if thickness is None else thickness
    factor = bending_compliance(design, t) / bending_compliance(design, s.deflection_reference_thickness)
    load = s.test_package_unbalance / TABLE5_UNBALANCE
    return Deflection(
        m.gravity_unbalance_rotation * load * factor,
        m.gravity_counterweighted_rotation * factor,
        m.thermal_offaxis_rotation,
        factor,
    )
