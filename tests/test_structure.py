"""Mass properties against closed forms and the paper's inner-axis weight."""

import math

import numpy as np
import pytest

from ttdesign.design import units
from ttdesign.models.structure import mass_properties, solid_box, spherical_skin, square_tube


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
