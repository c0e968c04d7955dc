"""The SDF plant: inertias, gravity unbalance, as-built kinematics against the pointing model."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from ttdesign.design import units
from ttdesign.models.kinematics import convention, pointing_error_exact, pointing_error_linear
from ttdesign.models.plant import PlantError, build_plant, package_rotation_in_table, sdf_path
from ttdesign.models.structure import mass_properties

A = units.ARCSEC


def test_sdf_inertials_match_the_structure_model(design):
    """The committed SDF holds the default design's mass properties (to its 9 printed digits)."""
    plant = build_plant(path=sdf_path())  # no rewrite: the file's own numbers
    context = plant.CreateDefaultContext()
    for name, props in mass_properties(design).items():
        body = plant.GetBodyByName(name)
        assert body.get_mass(context) == pytest.approx(props.mass, rel=1e-8)
        com = body.CalcCenterOfMassInBodyFrame(context)
        assert np.allclose(com, props.com, atol=1e-9)
        inertia = body.CalcSpatialInertiaInBodyFrame(context).CalcRotationalInertia().CopyToFullMatrix3()
        assert np.allclose(inertia, props.inertia_matrix, rtol=1e-8, atol=1e-9)


def test_outer_axis_horizontal_and_gimbal_order(design):
    plant = build_plant(design)
    context = plant.CreateDefaultContext()
    x_wt = plant.GetFrameByName("table").CalcPoseInWorld(context)
    assert abs(x_wt.rotation().matrix()[2, 2]) < 1e-12  # table z (outer axis) is horizontal
    for name, axis in (("outer_axis", [0, 0, 1]), ("middle_axis", [0, 1, 0]), ("inner_axis", [1, 0, 0])):
        assert np.allclose(plant.GetJointByName(name).revolute_axis(), axis)


def test_gravity_torque_of_the_unbalance(design):
    """Only the test package is unbalanced (1 in-lb = m g d): with the inner axis horizontal the
    inner-axis gravity torque is m g d sin(gamma - gamma0), whose amplitude two quadrature
    evaluations give exactly; no configuration exceeds m g d on any axis (Drake's dynamics)."""
    plant = build_plant(design)
    context = plant.CreateDefaultContext()
    expected = design.structure.test_package_unbalance
    assert expected == pytest.approx(units.IN_LB)

    def gravity_torque(angles):
        plant.SetPositions(context, angles)
        return -plant.CalcGravityGeneralizedForces(context)

    quadrature = [gravity_torque([0.3, math.pi / 2, g])[2] for g in (0.0, math.pi / 2)]
    assert math.hypot(*quadrature) == pytest.approx(expected, rel=1e-9)
    rng = np.random.default_rng(0)
    for angles in rng.uniform(-math.pi, math.pi, (50, 3)):
        assert np.abs(gravity_torque(angles)).max() <= expected * (1 + 1e-9)


@pytest.mark.parametrize(
    "conv", [convention(), convention("k2_fixed"), convention("k3_base", "alternate")], ids=lambda c: c.name
)
def test_as_built_kinematics_match_the_pointing_model(design, conv):
    """Drake's forward kinematics of the as-built plant against the exact rotation product (to
    roundoff, 1e-14 rad) and the small-angle model (to the second-order bound (sum |e|)^2)."""
    rng = np.random.default_rng(42)
    nominal = build_plant(design)
    for _ in range(4):
        signed = rng.uniform(-3, 3, 9) * A
        as_built = build_plant(design, signed, conv)
        angles = rng.uniform(-math.pi, math.pi, 3)
        r0 = package_rotation_in_table(nominal, angles)
        r1 = package_rotation_in_table(as_built, angles + signed[:3])
        d = r0 - r1
        fk = math.sqrt(np.trace(d.T @ d) / 2)
        # Rotation entries are O(1): their difference carries roundoff of a few machine epsilons.
        assert fk == pytest.approx(pointing_error_exact(angles, signed, conv), abs=50 * np.finfo(float).eps)
        second_order = (2 * np.abs(signed).sum()) ** 2
        assert abs(fk - pointing_error_linear(angles[None], signed, conv)[0]) <= second_order


def test_broken_sdf_files(tmp_path, design):
    bad_xml = tmp_path / "bad.sdf"
    bad_xml.write_text("<sdf><model name='x'>")
    with pytest.raises(PlantError, match="not well-formed XML"):
        build_plant(design, path=bad_xml)
    with pytest.raises(PlantError, match="does not exist"):
        build_plant(design, path=tmp_path / "none.sdf")
    root = ET.fromstring(sdf_path().read_text())
    model = root.find("model")
    model.remove(next(j for j in model.findall("joint") if j.get("name") == "middle_axis"))
    missing = tmp_path / "missing.sdf"
    missing.write_text(ET.tostring(root, encoding="unicode"))
    with pytest.raises(PlantError, match="missing middle_axis"):
        build_plant(design, path=missing)
    text = sdf_path().read_text().replace("<child>middle_gimbal</child>", "<child>no_such_link</child>")
    dangling = tmp_path / "dangling.sdf"
    dangling.write_text(text)
    with pytest.raises(PlantError, match="cannot be loaded"):
        build_plant(design, path=dangling)
