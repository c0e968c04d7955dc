"""Mass properties against closed forms and the paper's inner-axis weight."""

import math

import numpy as np
import pytest

from ttdesign.design import units
from ttdesign.models.structure import (
    bending_compliance,
    gimbal_deflection,
    mass_properties,
    solid_box,
    spherical_skin,
    square_tube,
)

A = units.ARCSEC


def test_thin_spherical_skin_limit():
    """A thin shell: m = 4 pi r^2 t rho and I = (2/3) m r^2."""
    r, t, rho = 0.5, 1e-5, 1600.0
    s = spherical_skin(r, t, rho)
    assert s.mass == pytest.approx(4 * math.pi * r * r * t * rho, rel=1e-4)
    assert s.inertia[0][0] == pytest.approx(2 / 3 * s.mass * r * r, rel=1e-4)


def test_solid_sphere_limit():
    """Thickness equal to the radius: a solid sphere, I = (2/5) m r^2."""
    s = spherical_skin(0.3, 0.3, 1000.0)
    assert s.mass == pytest.approx(4 / 3 * math.pi * 0.027 * 1000.0)
    assert s.inertia[1][1] == pytest.approx(0.4 * s.mass * 0.09)


def test_box_and_tube():
    b = solid_box((1.0, 2.0, 3.0), density=2.0)
    assert b.mass == pytest.approx(12.0)
    assert np.diag(b.inertia_matrix) == pytest.approx([12 / 12 * 13, 12 / 12 * 10, 12 / 12 * 5])
    tube = square_tube(0.3, 0.01, 0.5, 1600.0)
    assert tube.mass == pytest.approx(1600.0 * 0.5 * (0.32**2 - 0.3**2))
    # Thin-walled square tube about its axis: m a^2 / 3 with the mid-wall width a.
    assert tube.inertia[0][0] == pytest.approx(tube.mass * 0.31**2 / 3, rel=2e-3)


def test_parallel_axis_for_offset_package(design):
    pkg = mass_properties(design)["test_package"]
    offset = pkg.com[2]
    # 1 in-lb of unbalance on a 100 lb package: 0.01 in.
    assert offset == pytest.approx(0.01 * units.INCH, rel=1e-12)
    assert pkg.inertia_matrix[0, 0] - pkg.inertia_about_com[0, 0] == pytest.approx(pkg.mass * offset**2)


def test_inner_axis_carries_about_200_lb(design):
    """The magnetic-bearing text: the inner axis carries about 200 lb (gimbal and package)."""
    mp = mass_properties(design)
    weight_lb = (mp["inner_gimbal"].mass + mp["test_package"].mass) / units.LB
    assert 160.0 <= weight_lb <= 240.0


def test_aluminum_scales_with_density(design):
    from ttdesign.design import load_design

    al = mass_properties(load_design(overrides=["structure.gimbal_material=aluminum"]))
    cf = mass_properties(design)
    ratio = design.materials.aluminum.density / design.materials.cfrp.density
    assert al["outer_gimbal"].mass == pytest.approx(ratio * cf["outer_gimbal"].mass)
    assert al["test_package"].mass == pytest.approx(cf["test_package"].mass)


# -- the structural model of the gimbal deflection ---------------------------------------------------

#: Table 5, test-package rotation (arcsec), aluminum and CFRP: gravity with 1 in-lb unbalance,
#: gravity with 100 in-lb counterweighted, 1 W off-axis heating.
TABLE5 = {"aluminum": (0.002, 0.03, 0.01), "cfrp": (0.0013, 0.01, 0.01)}
IN = units.INCH
#: The paper's shells (in): outer 60/48, middle 40/28 o.d./i.d., inner 26 o.d. with a 12 in hole.
SHELLS = {"outer": (30.0, 24.0), "middle": (20.0, 14.0)}


def _thin_wall_compliance(t_in: float) -> float:
    """``sum L / I`` (in^-3) of the paper's shells by the thin-wall formulas on mid-wall
    dimensions: a ring of mid radius r, ``I = pi r^3 t (1 + t^2 / (4 r^2))``, a square tube of
    mid side b, ``I = (2/3)(b^3 t + b t^3)`` (both exact for these sections)."""

    def ring(r_mid):
        return math.pi * r_mid**3 * t_in * (1 + t_in**2 / (4 * r_mid**2))

    total = 0.0
    for r_out, r_in in SHELLS.values():
        total += r_out / (ring(r_out - t_in / 2) + ring(r_in + t_in / 2))
    b = 12.0 + t_in
    return total + 13.0 / (ring(13.0 - t_in / 2) + 2 / 3 * (b**3 * t_in + b * t_in**3))


@pytest.mark.parametrize("material", ["cfrp", "aluminum"])
def test_deflection_at_the_reference_skin_is_table5(material):
    """The calibration: at the reference skin (the default 0.5 in) and 1 in-lb, Table 5's values."""
    from ttdesign.design import load_design

    d = gimbal_deflection(load_design(overrides=[f"structure.gimbal_material={material}"]))
    assert d.thickness_factor == 1.0
    assert (d.gravity_unbalance / A, d.gravity_counterweighted / A, d.thermal_offaxis / A) == pytest.approx(
        TABLE5[material], rel=1e-12
    )


@pytest.mark.parametrize("t_in", [0.05, 0.25, 0.5, 1.0, 2.0])
def test_bending_compliance_is_the_thin_wall_sum(design, t_in):
    """The section properties against the thin-wall formulas of the same sections (mid-wall
    dimensions, the paper's shells): equal to roundoff at every thickness."""
    model = bending_compliance(design, t_in * IN) * IN**3
    assert model == pytest.approx(_thin_wall_compliance(t_in), rel=1e-12)


def test_rotation_goes_as_one_over_the_skin(design):
    """Thin skins: I ~ pi r^3 t, so the rotation goes as 1/t (twice the skin, half the
    rotation, to O(t/r)); at the reference skin the log-slope from a finite difference of the
    model equals the one from the analytic derivatives of the section properties
    (dI/dt = pi r_i^3 for a skin whose outer radius is fixed, pi r_o^3 for one whose inner
    radius is, (2/3)(a + 2t)^3 for the tube), about -1 less the thick-wall correction."""
    from ttdesign.design import with_overrides

    def rotation(t_in):
        return gimbal_deflection(with_overrides(design, [f"structure.skin_thickness_in={t_in}"])).gravity_unbalance

    assert rotation(0.01) / rotation(0.02) == pytest.approx(2.0, rel=2e-3)
    t, h = 0.5, 1e-4
    slope = (math.log(rotation(t + h)) - math.log(rotation(t - h))) / (math.log(t + h) - math.log(t - h))
    parts = []  # (L, I, dI/dt) per gimbal, in
    for r_out, r_in in SHELLS.values():
        i = math.pi / 4 * (r_out**4 - (r_out - t) ** 4) + math.pi / 4 * ((r_in + t) ** 4 - r_in**4)
        parts.append((r_out, i, math.pi * (r_out - t) ** 3 + math.pi * (r_in + t) ** 3))
    i_inner = math.pi / 4 * (13.0**4 - (13.0 - t) ** 4) + ((12.0 + 2 * t) ** 4 - 12.0**4) / 12
    parts.append((13.0, i_inner, math.pi * (13.0 - t) ** 3 + 2 / 3 * (12.0 + 2 * t) ** 3))
    compliance = sum(length / i for length, i, _ in parts)
    analytic = -sum(length / i**2 * di for length, i, di in parts) * t / compliance
    assert slope == pytest.approx(analytic, rel=1e-6)
    assert -1.0 < analytic < -0.95


def test_material_ratio_is_table5s_at_every_skin(design):
    """The thickness law is the same for both materials, so their ratio stays Table 5's
    (0.002 / 0.0013 = 1.54) at every skin. For a 1/E law that is the moduli ratio: with
    aluminum's 69 GPa the finite-element model's CFRP is about 106 GPa, a high-modulus
    quasi-isotropic laminate (CFRP stiffer than aluminum: the rotation ratio above 1)."""
    from ttdesign.design import with_overrides

    for t_in in (0.2, 0.5, 1.5):
        rot = {
            m: gimbal_deflection(
                with_overrides(design, [f"structure.gimbal_material={m}", f"structure.skin_thickness_in={t_in}"])
            )
            for m in ("aluminum", "cfrp")
        }
        assert rot["aluminum"].gravity_unbalance / rot["cfrp"].gravity_unbalance == pytest.approx(0.002 / 0.0013)
        assert rot["aluminum"].gravity_counterweighted / rot["cfrp"].gravity_counterweighted == pytest.approx(3.0)
        assert rot["aluminum"].thermal_offaxis == rot["cfrp"].thermal_offaxis  # Table 5: same for both


def test_a_thicker_skin_costs_mass_and_inertia(design):
    """Mass and inertia of the shells grow with the skin (about linearly for thin skins), so
    deflection is bought with the rate loop's inertia and the bearings' load; the 1 in-lb case
    also scales with the package's unbalance (linear elasticity), the counterweighted one not."""
    from ttdesign.design import with_overrides
    from ttdesign.models.params import axis_inertias

    base, thick = design, with_overrides(design, ["structure.skin_thickness_in=1.0"])
    for name in ("outer_gimbal", "middle_gimbal", "inner_gimbal"):
        ratio = mass_properties(thick)[name].mass / mass_properties(base)[name].mass
        assert 1.8 < ratio < 2.1, name
    assert (axis_inertias(thick) > 1.5 * axis_inertias(base)).all()
    heavy = gimbal_deflection(with_overrides(design, ["structure.test_package_unbalance_inlb=2"]))
    assert heavy.gravity_unbalance == pytest.approx(2 * gimbal_deflection(design).gravity_unbalance, rel=1e-12)
    assert heavy.gravity_counterweighted == gimbal_deflection(design).gravity_counterweighted
