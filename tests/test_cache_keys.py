"""The report cache's keys come from what each section reads: the recording view notes every
value read, and perturbing any key either changes a section's key (it is recomputed) or leaves
its output unchanged."""

from __future__ import annotations

import dataclasses
import pickle

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ttdesign.design import design_to_dict, load_design, with_overrides
from ttdesign.design.files import value_at
from ttdesign.design.schema import leaf_specs
from ttdesign.report import sections
from ttdesign.report.pipeline import _Cache
from ttdesign.report.recording import Reads, leaf_keys, recording, unwrap


def test_view_records_each_value_read_as_its_file_key(design):
    reads = Reads()
    view = recording(design, reads)
    assert view.pointing.wobble == design.pointing.wobble
    assert view.material.density == 1600.0  # a property reads through the view too
    assert reads == {"pointing.wobble_arcsec", "structure.gimbal_material", "materials.cfrp.density_kg_per_m3"}


def test_view_is_the_design_for_everything_else(design):
    reads = Reads()
    view = recording(design, reads)
    assert isinstance(view, type(design)) and view == design and design == view and hash(view) == hash(design)
    assert reads == set(leaf_keys(design))  # == and hash read everything
    again = pickle.loads(pickle.dumps(recording(design, Reads()).servo))
    assert type(again) is type(design.servo) and again == design.servo


def test_replace_and_overrides_keep_recording(design):
    reads = Reads()
    view = recording(design, reads)
    variant = dataclasses.replace(view, estimator=dataclasses.replace(view.estimator, kind="three_state"))
    reads.clear()
    assert variant.servo.rate_bandwidth == design.servo.rate_bandwidth
    assert reads == {"servo.rate_bandwidth_hz"}
    reads.clear()
    trade = with_overrides(view, ["bearing.type=air"])
    assert unwrap(trade) == with_overrides(design, ["bearing.type=air"])
    assert trade.bearing.variants["air"].stiffness == design.bearing.variants["air"].stiffness
    assert "bearing.air.stiffness_lb_per_in" in reads and "pointing.wobble_arcsec" not in reads


LEAVES = leaf_specs(load_design())
KEYS = sorted(LEAVES)


def _perturbed(key: str, data: dict, pick) -> dict | None:
    """``data`` with ``key`` set to another valid value (None if the key's range has none);
    ``pick`` chooses one of a list of candidates."""
    spec = LEAVES[key]
    value = value_at(data, key)
    if spec.kind == "choice":
        others = [c for c in spec.choices if c != value]
        new = pick(others) if others else None
    elif spec.kind == "flag":
        new = not value
    elif spec.kind == "text":
        new = value + " (variant)"
    elif spec.kind == "integer":
        new = value + 1 if spec.hi is None or value + 1 <= spec.hi else value - 1
    else:
        factor = pick([0.5, 0.9, 1.1, 2.0])

        def scaled(x):
            y = x * factor if x != 0 else (spec.hi or 1.0) * 0.01
            return min(max(y, spec.lo if spec.lo is not None else y), spec.hi if spec.hi is not None else y)

        new = [scaled(x) for x in value] if isinstance(value, list) else scaled(value)
    if new is None or new == value:
        return None
    out = pickle.loads(pickle.dumps(data))
    target = out
    *path, last = key.split(".")
    for part in path:
        target = target[part]
    target[last] = new
    try:
        load_design_dict(out)
    except Exception:
        return None  # a rule between keys refuses it
    return out


def load_design_dict(data: dict):
    from ttdesign.design import design_from_dict

    return design_from_dict(data)


def _tables(result) -> list:
    return [(t.name, t.columns, t.rows, t.notes) for t in result.tables]


#: Sections (and options) that take well under a second each; the others run through the same
#: recording code (tests/test_report.py checks which the report recomputes).
CHEAP = {"pointing": {}, "montecarlo": {"samples": 2000, "seed": 0}}


@pytest.fixture(scope="module")
def recorded():
    data = design_to_dict(load_design())
    out = {}
    for name, options in CHEAP.items():
        reads, payload = sections.run_task((name, data, options))
        out[name] = (set(reads), _tables(pickle.loads(payload)))
    return data, out


def test_reads_of_the_cheap_sections(recorded):
    _, out = recorded
    pointing, _ = out["pointing"]
    assert {"pointing.wobble_arcsec", "pointing.encoder_arcsec", "pointing.orthogonality_arcsec"} <= pointing
    assert not any(k.startswith(("servo.", "structure.", "motor.")) for k in pointing)
    montecarlo, _ = out["montecarlo"]
    assert montecarlo <= {k for k in KEYS if k.startswith("pointing.")}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_a_key_a_section_did_not_read_leaves_its_output_unchanged(recorded, data):
    """The property behind the cache: for a key outside a section's recorded reads, the
    section's output with that key perturbed is the same, table for table."""
    base, out = recorded
    name = data.draw(st.sampled_from(sorted(CHEAP)), label="section")
    reads, tables = out[name]
    key = data.draw(st.sampled_from([k for k in KEYS if k not in reads]), label="key")
    changed = _perturbed(key, base, lambda options: data.draw(st.sampled_from(options)))
    if changed is None:
        return
    again = sections.run_section(name, changed, CHEAP[name])
    assert _tables(again) == tables, key


def test_a_key_a_section_read_changes_its_cache_key(tmp_path, recorded):
    """The writer's cache: a hit for the same values, a miss when any read key changes, a hit
    again when only keys it did not read change."""
    base, out = recorded
    reads, _ = out["pointing"]
    cache = _Cache(tmp_path, base, "code")
    payload = pickle.dumps(sections.run_section("pointing", base, {}))
    cache.store("pointing", {}, tuple(sorted(reads)), payload)
    assert cache.load("pointing", {}) is not None
    for key in sorted(reads):
        changed = _perturbed(key, base, lambda options: options[-1])
        if changed is None:
            continue
        assert _Cache(tmp_path, changed, "code").load("pointing", {}) is None, key
    unread = with_overrides(load_design(), ["servo.rate_bandwidth_hz=9"])
    assert _Cache(tmp_path, design_to_dict(unread), "code").load("pointing", {}) is not None
    assert _Cache(tmp_path, base, "other code").load("pointing", {}) is None
