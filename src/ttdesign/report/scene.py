"""The table in 3D: visual geometry of the gimbal SDF, and a self-contained Meshcat page.

The visual geometry is made from the structure section's dimensions (:func:`visual_elements`):
the granite base block with two pedestals holding the outer axis; each gimbal as a band of its
spherical shell (outer and inner radii of the shell, a band 0.26 radius wide, generated as an
OBJ mesh, :func:`band_mesh`) in the plane of the two axes it carries, with the axle stubs of
the next axis; the inner gimbal's square tube (translucent) and the test package cube with a
mark on its +z face (the unbalance side). The SDF in ``sdf/`` holds these visuals for the
default design (``tests/test_scene.py`` checks they agree); the page rebuilds them for the
design it shows. Visuals do not enter the dynamics: a MultibodyPlant without a SceneGraph
ignores them, so every dynamic result is unchanged.

:func:`animation_html` loads the plant with a SceneGraph, attaches Drake's Meshcat
(``MeshcatVisualizer``, listening on localhost only), records an animation of given joint
angles and returns ``Meshcat.StaticHtml()``: one HTML file with the three.js viewer and the
meshes inlined, which opens with the network off.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from ttdesign.design import Design, units
from ttdesign.models.plant import JOINT_NAMES, sdf_path, sdf_text
from ttdesign.report.outputs import atomic_write

__all__ = [
    "MESH_FOLDER",
    "Animation",
    "animation_html",
    "band_mesh",
    "mesh_texts",
    "report_animation",
    "visual_elements",
    "with_visuals",
    "write_sdf_assets",
]

#: Mesh files beside the SDF, referenced by relative URIs.
MESH_FOLDER = "meshes"
#: Half the width of a gimbal's band, as a fraction of its outer radius.
BAND_HALF_WIDTH = 0.13
#: Facets around a band and along each of its spherical surfaces.
BAND_SEGMENTS, ARC_POINTS = 48, 4
_IN = units.INCH

_COLORS = {
    "granite": (0.42, 0.42, 0.45, 1.0),
    "pedestal": (0.58, 0.6, 0.64, 1.0),
    "outer_gimbal": (0.2, 0.4, 0.78, 1.0),
    "middle_gimbal": (0.22, 0.62, 0.34, 1.0),
    "inner_gimbal": (0.86, 0.42, 0.14, 1.0),
    "tube": (0.86, 0.42, 0.14, 0.35),
    "test_package": (0.96, 0.78, 0.14, 1.0),
    "mark": (0.1, 0.1, 0.1, 1.0),
    "axle": (0.3, 0.3, 0.32, 1.0),
}
#: Each gimbal's band: the body axis it is revolved about (normal to the plane of the axes it
#: carries: outer carries z and y, middle y and x, inner x and z).
_BAND_AXIS = {"outer_gimbal": 0, "middle_gimbal": 2, "inner_gimbal": 1}


def _radii(design: Design) -> dict[str, tuple[float, float]]:
    """Outer and inner radius (m) of each gimbal's shell."""
    s = design.structure
    return {
        "outer_gimbal": (s.outer_od / 2, s.outer_id / 2),
        "middle_gimbal": (s.middle_od / 2, s.middle_id / 2),
        "inner_gimbal": (s.inner_od / 2, s.inner_od / 2 - s.skin_thickness),
    }


def _surface(points: Sequence[tuple[float, float]], normals: Sequence[tuple[float, float]], axis: int):
    """Vertices and normals of a profile ``(u, rho)`` revolved about body axis ``axis``."""
    others = [k for k in range(3) if k != axis]
    verts, norms = [], []
    for i in range(BAND_SEGMENTS):
        phi = 2 * math.pi * i / BAND_SEGMENTS
        c, s = math.cos(phi), math.sin(phi)
        for (u, rho), (nu, nrho) in zip(points, normals, strict=True):
            v, n = [0.0] * 3, [0.0] * 3
            v[axis], v[others[0]], v[others[1]] = u, rho * c, rho * s
            n[axis], n[others[0]], n[others[1]] = nu, nrho * c, nrho * s
            verts.append(v)
            norms.append(n)
    return verts, norms


def _faces(verts: Sequence[Sequence[float]], norms: Sequence[Sequence[float]]) -> list[list[int]]:
    """Triangles (local vertex indices) of a revolved surface, wound so that each face normal
    agrees with the vertex normals (outward)."""
    n = len(verts) // BAND_SEGMENTS
    out = []
    for i in range(BAND_SEGMENTS):
        j = (i + 1) % BAND_SEGMENTS
        for k in range(n - 1):
            quad = [i * n + k, i * n + k + 1, j * n + k + 1, j * n + k]
            p = [np.asarray(verts[q]) for q in quad]
            normal = np.cross(p[1] - p[0], p[2] - p[0]) + np.cross(p[2] - p[0], p[3] - p[0])
            if normal @ np.asarray(norms[quad[0]]) < 0:
                quad = quad[::-1]
            out += [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]]
    return out


def band_mesh(outer_radius: float, inner_radius: float, half_width: float, axis: int) -> str:
    """OBJ text of a band of a thick spherical shell: the solid between radii ``inner_radius``
    and ``outer_radius`` (m) within ``half_width`` of the plane through the centre normal to
    body axis ``axis`` (0, 1, 2 = x, y, z), with outward normals."""
    w = min(half_width, 0.95 * inner_radius)
    us = np.linspace(-w, w, ARC_POINTS)
    surfaces = []
    for radius, sign in ((outer_radius, 1.0), (inner_radius, -1.0)):
        rho = np.sqrt(radius**2 - us**2)
        normals = zip(sign * us / radius, sign * rho / radius, strict=True)
        surfaces.append(_surface(list(zip(us, rho, strict=True)), list(normals), axis))
    for u in (-w, w):  # the flat faces, from the inner to the outer surface
        inner, outer = math.sqrt(inner_radius**2 - u * u), math.sqrt(outer_radius**2 - u * u)
        surfaces.append(_surface([(u, inner), (u, outer)], [(math.copysign(1.0, u), 0.0)] * 2, axis))
    lines = [f"# band of a spherical shell: radii {inner_radius:.4f}-{outer_radius:.4f} m, half-width {w:.4f} m"]
    faces, offset = [], 0
    for verts, norms in surfaces:
        lines += ["v " + " ".join(_num(x, 5) for x in v) for v in verts]
        lines += ["vn " + " ".join(_num(x, 4) for x in v) for v in norms]
        faces += [[offset + a for a in face] for face in _faces(verts, norms)]
        offset += len(verts)
    lines += ["f " + " ".join(f"{a + 1}//{a + 1}" for a in face) for face in faces]
    return "\n".join(lines) + "\n"


def _num(x: float, decimals: int) -> str:
    """``x`` to ``decimals`` decimals, trailing zeros dropped (``0``, ``0.8636``)."""
    text = f"{x:.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def mesh_texts(design: Design) -> dict[str, str]:
    """The OBJ text of each gimbal's band for ``design``, by file name."""
    return {
        f"{name}.obj": band_mesh(ro, ri, BAND_HALF_WIDTH * ro, _BAND_AXIS[name])
        for name, (ro, ri) in _radii(design).items()
    }


def _visual(name: str, geometry: ET.Element, color: str, pose: Sequence[float] = (0, 0, 0, 0, 0, 0)) -> ET.Element:
    visual = ET.Element("visual", name=name)
    full = [*pose, 0.0, 0.0, 0.0][:6] if len(pose) == 3 else list(pose)
    ET.SubElement(visual, "pose").text = " ".join(_num(float(v), 5) for v in full)
    wrapper = ET.SubElement(visual, "geometry")
    wrapper.append(geometry)
    material = ET.SubElement(visual, "material")
    ET.SubElement(material, "diffuse").text = " ".join(f"{c:g}" for c in _COLORS[color])
    return visual


def _box(size: Sequence[float]) -> ET.Element:
    box = ET.Element("box")
    ET.SubElement(box, "size").text = " ".join(_num(float(v), 5) for v in size)
    return box


def _cylinder(radius: float, length: float) -> ET.Element:
    cylinder = ET.Element("cylinder")
    ET.SubElement(cylinder, "radius").text = _num(radius, 5)
    ET.SubElement(cylinder, "length").text = _num(length, 5)
    return cylinder


def _mesh(file: str) -> ET.Element:
    mesh = ET.Element("mesh")
    ET.SubElement(mesh, "uri").text = f"{MESH_FOLDER}/{file}"
    return mesh


#: rpy turning a cylinder's z axis onto body x, y, z.
_ALONG = {0: (0.0, math.pi / 2, 0.0), 1: (math.pi / 2, 0.0, 0.0), 2: (0.0, 0.0, 0.0)}


def _axles(name: str, axis: int, radius: float, start: float, end: float, color: str = "axle") -> list[ET.Element]:
    """Two axle stubs along body ``axis`` from ``start`` to ``end`` (m) on either side."""
    out = []
    for side, label in ((1.0, "pos"), (-1.0, "neg")):
        xyz = [0.0, 0.0, 0.0]
        xyz[axis] = side * (start + end) / 2
        out.append(_visual(f"{name}_{label}", _cylinder(radius, end - start), color, (*xyz, *_ALONG[axis])))
    return out


def _base_visuals(design: Design, outer_radius: float) -> list[ET.Element]:
    """The granite block (base link origin at its centre) and the pedestals of the outer axis
    (world x at the centre height)."""
    s = design.structure
    block = tuple(s.base_block)
    axis_z = s.center_height - block[2] / 2  # the axes intersection in the base frame
    gap, thick = 2 * _IN, 4 * _IN
    top = axis_z + 5 * _IN
    x = outer_radius + gap + thick / 2
    height = top - block[2] / 2
    out = [_visual("granite_block", _box(block), "granite")]
    for side, label in ((1.0, "pos"), (-1.0, "neg")):
        out.append(
            _visual(f"pedestal_{label}", _box((thick, 16 * _IN, height)), "pedestal", (side * x, 0, top - height / 2))
        )
        out.append(
            _visual(
                f"housing_{label}",
                _cylinder(5 * _IN, thick + 2 * _IN),
                "pedestal",
                (side * x, 0, axis_z, *_ALONG[0]),
            )
        )
    return out


def visual_elements(design: Design) -> dict[str, list[ET.Element]]:
    """The ``<visual>`` elements of every link for ``design`` (dimensions from its structure
    section, SI), by link name; gimbal bands reference :data:`MESH_FOLDER` files of
    :func:`mesh_texts`."""
    s = design.structure
    radii = _radii(design)
    (ro, ri), (mo, mi), (io, _) = radii["outer_gimbal"], radii["middle_gimbal"], radii["inner_gimbal"]
    a, t = s.inner_hole, s.skin_thickness
    length = 2 * math.sqrt(max(io * io - (a / 2) ** 2, 0.0))
    tube = []  # the square tube's four walls: two normal to y, two normal to z between them
    for axis, label, size in ((1, "y", (length, t, a + 2 * t)), (2, "z", (length, a, t))):
        for side, end in ((1.0, "pos"), (-1.0, "neg")):
            xyz = [0.0, 0.0, 0.0]
            xyz[axis] = side * (a + t) / 2
            tube.append(_visual(f"tube_{label}_{end}", _box(size), "tube", xyz))
    cube = s.test_package_cube - 0.2 * _IN  # inside the tube's faces, not on them
    return {
        "base": _base_visuals(design, ro),
        "outer_gimbal": [
            _visual("band", _mesh("outer_gimbal.obj"), "outer_gimbal"),
            *_axles("outer_axle", 2, 2.5 * _IN, ro - _IN, ro + 8 * _IN),
        ],
        "middle_gimbal": [
            _visual("band", _mesh("middle_gimbal.obj"), "middle_gimbal"),
            *_axles("middle_axle", 1, 2.0 * _IN, mo - _IN, ri + _IN),
        ],
        "inner_gimbal": [
            _visual("band", _mesh("inner_gimbal.obj"), "inner_gimbal"),
            *_axles("inner_axle", 0, 1.5 * _IN, io - _IN, mi + _IN),
            *tube,
        ],
        "test_package": [
            _visual("cube", _box((cube,) * 3), "test_package"),
            _visual("mark", _box((0.4 * cube, 0.4 * cube, 0.3 * _IN)), "mark", (0, 0, cube / 2)),
        ],
    }


def with_visuals(text: str, design: Design) -> str:
    """The SDF ``text`` with every link's visuals replaced by those of ``design``."""
    root = ET.fromstring(text)
    model = root.find("model")
    assert model is not None
    visuals = visual_elements(design)
    for link in model.findall("link"):
        for old in link.findall("visual"):
            link.remove(old)
        for visual in visuals.get(link.get("name", ""), []):
            link.append(visual)
    return ET.tostring(root, encoding="unicode")


def _replace_visuals(text: str, link: str, visuals: Sequence[ET.Element]) -> str:
    """``text`` with the ``<visual>`` blocks of ``link`` replaced, the rest kept as written."""
    pattern = re.compile(rf'(<link name="{re.escape(link)}">)(.*?)(\n?[ \t]*</link>)', re.DOTALL)
    match = pattern.search(text)
    if match is None:
        raise ValueError(f"the SDF has no link {link!r}")
    body = re.sub(r"\n?[ \t]*<visual .*?</visual>", "", match.group(2), flags=re.DOTALL)
    blocks = []
    for visual in visuals:
        ET.indent(visual, space="  ", level=2)
        blocks.append("\n    " + ET.tostring(visual, encoding="unicode").rstrip())
    return text[: match.start()] + match.group(1) + body + "".join(blocks) + match.group(3) + text[match.end() :]


def write_sdf_assets(design: Design, sdf_file: str | Path | None = None) -> list[Path]:
    """Rewrite the visuals of ``sdf_file`` (default the package's SDF) and its meshes for
    ``design``, everything else in the file kept as written: how the committed ``sdf/`` is
    regenerated after a change of the geometry (docs/development.md)."""
    path = Path(sdf_file) if sdf_file is not None else sdf_path()
    text = path.read_text()
    for link, visuals in visual_elements(design).items():
        text = _replace_visuals(text, link, visuals)
    written = [atomic_write(path, text)]
    for name, mesh in mesh_texts(design).items():
        written.append(atomic_write(path.parent / MESH_FOLDER / name, mesh))
    return written


@dataclasses.dataclass(frozen=True)
class Animation:
    """Joint angles (outer, middle, inner; rad) at times (s) for the 3D page, and the caption
    of each phase (start time s -> text)."""

    time: tuple[float, ...]
    angles: tuple[tuple[float, ...], ...]  #: (outer, middle, inner) per frame, rad
    phases: tuple[tuple[float, str], ...] = ()


def _caption(phases: Sequence[tuple[float, str]], title: str) -> str:
    items = "".join(f"<li>{t:g} s: {text}</li>" for t, text in phases)
    return (
        '<div style="position:absolute;left:10px;top:10px;max-width:420px;padding:6px 10px;'
        "background:rgba(255,255,255,0.85);font:13px sans-serif;color:#222;border-radius:4px;"
        f'z-index:10" id="ttdesign-caption"><b>{title}</b><ul style="margin:4px 0 0 16px;padding:0">{items}</ul></div>'
    )


def animation_html(design: Design, animation: Animation, title: str = "") -> str:
    """A self-contained HTML page (Meshcat's ``StaticHtml``: the viewer and the meshes inlined,
    no network needed) showing the table of ``design`` moving through ``animation``."""
    with tempfile.TemporaryDirectory(prefix="ttdesign-scene-") as tmp:
        folder = Path(tmp)
        (folder / MESH_FOLDER).mkdir()
        for name, mesh in mesh_texts(design).items():
            (folder / MESH_FOLDER / name).write_text(mesh)
        sdf = folder / "table.sdf"
        sdf.write_text(with_visuals(sdf_text(design), design))
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        Parser(plant).AddModels(str(sdf))
        plant.Finalize()
        meshcat = _quiet_meshcat()
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
        diagram = builder.Build()
        html = _record(diagram, plant, visualizer, meshcat, design, animation)
    caption = _caption(animation.phases, title) if animation.phases else ""
    return html.replace("<body>", "<body>" + caption, 1) if caption else html


def _quiet_meshcat() -> Meshcat:
    """Meshcat on localhost only, without its "listening at" log line (the page is static)."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(host="localhost", show_stats_plot=False))
    finally:
        logger.setLevel(level)


def _record(diagram, plant, visualizer, meshcat: Meshcat, design: Design, animation: Animation) -> str:
    height = design.structure.center_height
    meshcat.SetCamera(Meshcat.PerspectiveCamera(fov=40.0))
    meshcat.SetCameraPose(np.array([3.3, -3.9, height + 1.9]), np.array([0.0, 0.0, height - 0.35]))
    meshcat.SetProperty("/Axes", "visible", False)
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    joints = [plant.GetJointByName(n) for n in JOINT_NAMES]
    visualizer.StartRecording(set_transforms_while_recording=False)
    for t, q in zip(animation.time, animation.angles, strict=True):
        context.SetTime(float(t))
        for joint, angle in zip(joints, q, strict=True):
            joint.set_angle(plant_context, float(angle))
        diagram.ForcedPublish(context)
    visualizer.StopRecording()
    visualizer.PublishRecording()
    return meshcat.StaticHtml()


def _ease(start: Sequence[float], end: Sequence[float], steps: int) -> list[tuple[float, ...]]:
    """Joint angles easing from ``start`` to ``end`` (rad) in ``steps`` steps (cosine)."""
    out = []
    for k in range(steps + 1):
        s = 0.5 - 0.5 * math.cos(math.pi * k / steps)
        out.append(tuple(a + s * (b - a) for a, b in zip(start, end, strict=True)))
    return out


def report_animation(
    worst_angles: Sequence[float],
    run_time: Sequence[float],
    run_angles: Sequence[Sequence[float]],
    words: tuple[str, str],
    fps: float = 32.0,
    move_seconds: float = 3.0,
    hold_seconds: float = 2.0,
) -> Animation:
    """The report's animation: from zero to the worst-case pointing attitude ``worst_angles``
    (rad) in ``move_seconds``, held for ``hold_seconds``, then the rate run (``run_time`` s
    from 0, ``run_angles`` rad, starting at that attitude). ``words``: the two phases' captions."""
    move = _ease((0.0, 0.0, 0.0), worst_angles, max(round(move_seconds * fps), 1))
    times = [k / fps for k in range(len(move))]
    angles = list(move)
    hold_end = move_seconds + hold_seconds
    times.append(hold_end)
    angles.append(tuple(worst_angles))
    for t, q in zip(run_time, run_angles, strict=True):
        times.append(hold_end + float(t))
        angles.append(tuple(float(a) for a in q))
    return Animation(tuple(times), tuple(angles), ((0.0, words[0]), (hold_end, words[1])))
