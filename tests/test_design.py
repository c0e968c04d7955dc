"""Design files: defaults, overlay, --set overrides and one clear error per bad value."""

import math
import tomllib

import pytest

from ttdesign.design import (
    DesignError,
    default_design_text,
    design_from_dict,
    design_to_dict,
    load_design,
    to_toml,
    units,
)
from ttdesign.design.schema import leaf_specs


def test_default_is_the_table10_design(design, paper):
    t10 = paper["table10"]
    for field, key in (
        ("encoder", "encoder_accuracy_arcsec"),
        ("orthogonality", "axes_orthogonality_arcsec"),
        ("wobble", "axis_wobble_arcsec"),
    ):
        assert getattr(design.pointing, field) == pytest.approx((t10[key] * units.ARCSEC,) * 3)
    assert design.pointing.goal == pytest.approx(t10["pointing_accuracy_arcsec"] * units.ARCSEC)
    assert design.structure.test_package_mass == pytest.approx(t10["test_package_mass_lb"] * units.LB)
    assert design.structure.gimbal_material == "cfrp"


def test_round_trip(design):
    data = design_to_dict(design)
    assert design_from_dict(tomllib.loads(to_toml(data))) == design


def test_default_text_parses_to_the_same_design(design):
    assert design_from_dict(tomllib.loads(default_design_text())) == design


def test_overlay_file(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text('name = "mine"\n[pointing]\nwobble_arcsec = [0.01, 0.02, 0.03]\n')
    d = load_design(path)
    assert d.name == "mine"
    assert d.pointing.wobble == pytest.approx(tuple(v * units.ARCSEC for v in (0.01, 0.02, 0.03)))
    assert d.pointing.encoder == load_design().pointing.encoder


def test_set_overrides():
    d = load_design(
        overrides=[
            "pointing.encoder_arcsec=0.01,0.02,0.03",
            'pointing.goal_arcsec="0.5 urad"',
            "structure.gimbal_material=aluminum",
        ]
    )
    assert d.pointing.encoder[2] == pytest.approx(0.03 * units.ARCSEC)
    assert d.pointing.goal == pytest.approx(0.5e-6)
    assert d.material.density == pytest.approx(2700.0)


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("pointing.wobble_arcsec=-0.01", r"pointing\.wobble_arcsec: got -0\.01; allowed: .*>= 0 arcsec"),
        ("pointing.wobble_arcsec=nan", r"pointing\.wobble_arcsec: got nan"),
        ("pointing.encoder_arcsec=0.01,nan,0.01", r"pointing\.encoder_arcsec\[middle\]: got nan"),
        ("pointing.encoder_arcsec=0.01,0.02", r"pointing\.encoder_arcsec: got 2 values"),
        (
            "pointing.wobbel_arcsec=0.01",
            r"unknown key pointing\.wobbel_arcsec; allowed keys here: .*wobble_arcsec",
        ),
        ("pointnig.wobble_arcsec=0.01", r"unknown key pointnig; allowed keys here: .*pointing"),
        ('pointing.wobble_arcsec="0.01 ft-lb"', r"pointing\.wobble_arcsec: wrong unit 'ft-lb' \(a torque\)"),
        ("pointing.orthogonality_convention=other", r"allowed: one of 'table3', 'k2_fixed', 'k3_base'"),
        ("structure.skin_thickness_in=0", r"structure\.skin_thickness_in: got 0; allowed: .*>= 0\.01 in"),
        ("pointing=3", r"pointing: expected a table"),
        ("novalue", r"expected KEY=VALUE"),
    ],
)
def test_bad_values_name_the_key_and_range(override, match):
    with pytest.raises(DesignError, match=match):
        load_design(overrides=[override])


def test_bad_files(tmp_path):
    with pytest.raises(DesignError, match="does not exist"):
        load_design(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[pointing\nwobble_arcsec = 1\n")
    with pytest.raises(DesignError, match="not valid TOML"):
        load_design(broken)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[pointing]\nwobble = 0.02\n")
    with pytest.raises(DesignError, match=r"unknown key pointing\.wobble;"):
        load_design(unknown)


def test_toml_writer_keeps_floats_exact():
    d = load_design(overrides=["pointing.wobble_arcsec=0.1234567890123"])
    again = design_from_dict(tomllib.loads(to_toml(design_to_dict(d))))
    assert math.isclose(again.pointing.wobble[0], d.pointing.wobble[0], rel_tol=1e-14)


def test_leaf_specs_are_the_design_file_keys():
    """Every leaf of a design with its spec: the keys of the design as written to a file,
    each spec named as the last part of its dotted key."""

    def flat(table: dict, prefix: str = ""):
        for k, v in table.items():
            yield from flat(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]

    design = load_design()
    specs = leaf_specs(design)
    assert sorted(specs) == sorted(flat(design_to_dict(design)))
    assert all(spec is None or key.rsplit(".", 1)[-1] == spec.key for key, spec in specs.items())
