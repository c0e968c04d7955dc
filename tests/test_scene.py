"""The table in 3D: the SDF's visual geometry against the structure section, the gimbal band
meshes against the closed-form volume of a spherical zone, visuals that leave the dynamics
alone, the 3D page self-contained, and its rate run turning every axis at its command."""

from __future__ import annotations

import math
import re
import shutil

import numpy as np
import pytest
from pydrake.geometry import SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from ttdesign.design import units
from ttdesign.models.plant import JOINT_NAMES, build_plant, sdf_path
from ttdesign.report import scene, sections


def _mesh(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (m) and triangles (0-based) of an OBJ text."""
    verts = [[float(v) for v in line.split()[1:]] for line in text.splitlines() if line.startswith("v ")]
    faces = [
        [int(c.split("//")[0]) - 1 for c in line.split()[1:]] for line in text.splitlines() if line.startswith("f ")
    ]
    return np.array(verts), np.array(faces)


def test_committed_sdf_visuals_are_the_generated_ones(design, tmp_path):
    """Regenerating the visuals and meshes of a copy of sdf/ for the default design changes
    nothing: the committed geometry is the structure section's."""
    folder = tmp_path / "sdf"
    shutil.copytree(sdf_path().parent, folder)
    copy = folder / sdf_path().name
    scene.write_sdf_assets(design, copy)
    assert copy.read_text() == sdf_path().read_text()
    for name in scene.mesh_texts(design):
        assert (folder / scene.MESH_FOLDER / name).read_text() == (
            sdf_path().parent / scene.MESH_FOLDER / name
        ).read_text()


@pytest.mark.parametrize("link", ["outer_gimbal", "middle_gimbal", "inner_gimbal"])
def test_band_mesh_is_a_closed_zone_of_the_shell(design, link):
    """Every vertex lies on the shell's inner or outer sphere (structure section's diameters)
    within the band; the mesh is closed and outward (positive volume by the divergence
    theorem) and its volume is the zone's, 2 pi w (Ro^2 - Ri^2), less the facets' chord loss."""
    s = design.structure
    outer, inner = {
        "outer_gimbal": (s.outer_od / 2, s.outer_id / 2),
        "middle_gimbal": (s.middle_od / 2, s.middle_id / 2),
        "inner_gimbal": (s.inner_od / 2, s.inner_od / 2 - s.skin_thickness),
    }[link]
    verts, faces = _mesh(scene.mesh_texts(design)[f"{link}.obj"])
    radius = np.linalg.norm(verts, axis=1)
    on_sphere = np.isclose(radius, outer, atol=2e-5) | np.isclose(radius, inner, atol=2e-5)
    assert on_sphere.all()
    half = scene.BAND_HALF_WIDTH * outer
    a, b, c = (verts[faces[:, k]] for k in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    zone = 2 * math.pi * half * (outer**2 - inner**2)
    # A regular 48-gon keeps sin(2 pi/48) 48/(2 pi) of its circle's area; the 4-point arcs lose less.
    polygon = scene.BAND_SEGMENTS / (2 * math.pi) * math.sin(2 * math.pi / scene.BAND_SEGMENTS)
    assert volume == pytest.approx(zone * polygon, rel=2e-3)
    # Closed and consistently wound: every edge (vertices joined by position; the surfaces keep
    # their own copies for their own normals) is run once in each direction.
    _, point = np.unique(np.round(verts, 5), axis=0, return_inverse=True)
    edges: dict[tuple[int, int], int] = {}
    for tri in point.ravel()[faces]:
        for i in range(3):
            edge = (int(tri[i]), int(tri[(i + 1) % 3]))
            edges[edge] = edges.get(edge, 0) + 1
    assert all(n == 1 and edges.get((j, i)) == 1 for (i, j), n in edges.items())


def test_visuals_leave_the_dynamics_alone(design):
    """With a SceneGraph the plant registers the visuals, and every body's mass properties are
    those of the plant without one (which ignores them)."""
    plain = build_plant(path=sdf_path())
    plant = MultibodyPlant(0.0)
    graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(graph)
    Parser(plant).AddModels(str(sdf_path()))
    plant.Finalize()
    assert graph.model_inspector().num_geometries() >= 20
    a, b = plain.CreateDefaultContext(), plant.CreateDefaultContext()
    for name in ("outer_gimbal", "middle_gimbal", "inner_gimbal", "test_package"):
        ia = plain.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(a).CopyToFullMatrix6()
        ib = plant.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(b).CopyToFullMatrix6()
        assert np.array_equal(ia, ib)


def test_package_fits_the_tube_and_the_tube_the_inner_shell(design):
    """The test-package cube is inside the inner gimbal's square hole, and the tube's walls end
    where their inner faces meet the inner shell's outer sphere."""
    visuals = scene.visual_elements(design)
    size = {
        v.get("name"): [float(x) for x in v.find("geometry/box/size").text.split()] for v in visuals["test_package"]
    }
    assert max(size["cube"]) < design.structure.inner_hole
    tube = {v.get("name"): v for v in visuals["inner_gimbal"] if v.get("name").startswith("tube")}
    wall = [float(x) for x in tube["tube_y_pos"].find("geometry/box/size").text.split()]
    y = float(tube["tube_y_pos"].find("pose").text.split()[1])
    assert y - wall[1] / 2 == pytest.approx(design.structure.inner_hole / 2, abs=1e-5)
    corner = math.hypot(wall[0] / 2, design.structure.inner_hole / 2)
    assert corner == pytest.approx(design.structure.inner_od / 2, abs=1e-5)  # 5-decimal SDF text


def test_page_is_self_contained(design):
    """StaticHtml of a short animation: no script or stylesheet fetched from anywhere, the
    viewer inlined, the frames recorded."""
    times = tuple(i / 8 for i in range(9))
    angles = tuple((0.1 * t, 0.2 * t, 0.3 * t) for t in times)
    page = scene.animation_html(design, scene.Animation(times, angles, ((0.0, "turning"),)), "test page")
    assert not re.findall(r"<script[^>]+src=", page) and not re.findall(r"<link[^>]+href=", page)
    assert "http://" not in page.split("<body>")[0] and len(page) > 500_000  # three.js inlined
    assert "test page" in page and "turning" in page


def test_rate_run_turns_every_axis_at_its_command(design):
    """The scene's run starts at the compliance's worst-case pointing attitude and, after the
    loop settles, each joint turns at its commanded rate (the rate loop tracks its command)."""
    result = sections.SECTIONS["scene"].compute(design, seconds=3.0)
    data = result.data
    assert data.how == "simulated" and len(data.time) == len(data.angles)
    time, angles = np.array(data.time), np.array(data.angles)
    assert np.allclose(angles[0], data.worst_angles, atol=1e-3)
    late = time > 1.5
    for k, name in enumerate(JOINT_NAMES):
        slope = np.polyfit(time[late], angles[late, k], 1)[0]
        assert slope == pytest.approx(data.rates_dps[k] * units.DEG, rel=2e-3), name
