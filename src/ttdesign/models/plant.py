"""The gimbal MultibodyPlant, loaded from ``sdf/three_axis_table.sdf``.

One function, :func:`load_plant`, parses the SDF into a MultibodyPlant. It rewrites the SDF's
inertial blocks from :func:`ttdesign.models.structure.mass_properties` for the given design (so a
material or geometry change reaches the dynamics), and it can build the *as-built* plant: the
orthogonality and wobble errors of a :class:`~ttdesign.models.kinematics.Convention` written into the
joint frames (a fixed rotation of the joint frame on the parent, a tilted joint axis, a fixed
rotation of the child link on the joint). Encoder errors are not part of the plant; they are
added to the joint angles by whoever reads them.
"""

from __future__ import annotations

import importlib.resources
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from ttdesign.design import Design
from ttdesign.design.units import G0
from ttdesign.models.kinematics import JOINT_AXES, Convention, rotation
from ttdesign.models.structure import mass_properties

__all__ = [
    "BODY_NAMES",
    "JOINT_NAMES",
    "PlantError",
    "build_plant",
    "build_simulation_plant",
    "load_plant",
    "package_rotation_in_table",
    "sdf_path",
    "sdf_text",
]

JOINT_NAMES = ("outer_axis", "middle_axis", "inner_axis")
BODY_NAMES = ("base", "outer_gimbal", "middle_gimbal", "inner_gimbal", "test_package")
CHILD_OF_JOINT = dict(zip(JOINT_NAMES, BODY_NAMES[1:4], strict=True))
SDF_NAME = "three_axis_table.sdf"


class PlantError(ValueError):
    """The SDF cannot be read or lacks a body or joint the models need."""


def sdf_path() -> Path:
    """The gimbal SDF: inside the installed package (wheel) or the source tree's ``sdf/``."""
    packaged = importlib.resources.files("ttdesign") / "sdf" / SDF_NAME
    if packaged.is_file():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[3] / "sdf" / SDF_NAME


def _rpy_text(rot: np.ndarray) -> str:
    rpy = RollPitchYaw(RotationMatrix(rot)).vector()
    return " ".join(repr(float(v)) for v in rpy)


def _set_pose_rotation(element: ET.Element, rot: np.ndarray, where: str) -> None:
    pose = element.find("pose")
    if pose is None:
        pose = ET.SubElement(element, "pose")
        pose.text = "0 0 0 0 0 0"
    numbers = (pose.text or "").split()
    if len(numbers) != 6:
        raise PlantError(f"{where}: <pose> must hold six numbers, got {pose.text!r}")
    pose.text = " ".join(numbers[:3]) + " " + _rpy_text(rot)


def _write_inertial(link: ET.Element, props) -> None:
    inertial = link.find("inertial")
    if inertial is None:
        inertial = ET.SubElement(link, "inertial")
    for child in list(inertial):
        inertial.remove(child)
    pose = ET.SubElement(inertial, "pose")
    pose.text = " ".join(repr(float(v)) for v in props.com) + " 0 0 0"
    ET.SubElement(inertial, "mass").text = repr(float(props.mass))
    inertia = ET.SubElement(inertial, "inertia")
    i_com = props.inertia_about_com
    for name, (r, c) in {
        "ixx": (0, 0),
        "ixy": (0, 1),
        "ixz": (0, 2),
        "iyy": (1, 1),
        "iyz": (1, 2),
        "izz": (2, 2),
    }.items():
        ET.SubElement(inertia, name).text = repr(float(i_com[r, c]))


def sdf_text(
    design: Design | None = None,
    signed_errors: Sequence[float] | None = None,
    conv: Convention | None = None,
    path: str | Path | None = None,
) -> str:
    """The SDF text for ``design`` (inertials rewritten) and, if given, the as-built errors.

    ``signed_errors`` are the 9 signed errors of :mod:`ttdesign.models.kinematics` (rad); their
    orthogonality and wobble entries are written into the joint frames as ``conv`` places
    them, the encoder entries are ignored.
    """
    path = Path(path) if path is not None else sdf_path()
    try:
        root = ET.fromstring(path.read_text())
    except FileNotFoundError:
        raise PlantError(f"SDF file {path} does not exist") from None
    except ET.ParseError as exc:
        raise PlantError(f"SDF file {path} is not well-formed XML: {exc}") from None
    model = root.find("model")
    if model is None:
        raise PlantError(f"SDF file {path}: no <model> element")
    links = {link.get("name"): link for link in model.findall("link")}
    joints = {joint.get("name"): joint for joint in model.findall("joint")}
    missing = [n for n in BODY_NAMES if n not in links] + [n for n in JOINT_NAMES if n not in joints]
    if missing:
        raise PlantError(
            f"SDF file {path}: missing {', '.join(missing)}; the model needs links {', '.join(BODY_NAMES)}"
            f" and revolute joints {', '.join(JOINT_NAMES)}"
        )
    if design is not None:
        for name, props in mass_properties(design).items():
            _write_inertial(links[name], props)
    if signed_errors is not None:
        if conv is None:
            raise ValueError("an as-built plant needs the error convention")
        e = np.asarray(signed_errors, dtype=float)
        for i, joint_name in enumerate(JOINT_NAMES):
            spec = conv.joints[i]
            pre, tilt, post = np.eye(3), np.eye(3), np.eye(3)
            for f in spec.pre:
                pre = pre @ rotation(f.direction, e[f.index])
            for f in spec.tilt:
                tilt = tilt @ rotation(f.direction, e[f.index])
            for f in spec.post:
                post = post @ rotation(f.direction, e[f.index])
            joint = joints[joint_name]
            _set_pose_rotation(joint, pre, f"joint {joint_name}")
            axis = tilt[:, JOINT_AXES[i]]
            xyz = joint.find("axis/xyz")
            if xyz is None:
                raise PlantError(f"SDF file {path}: joint {joint_name} has no <axis><xyz>")
            xyz.text = " ".join(repr(float(v)) for v in axis)
            _set_pose_rotation(links[CHILD_OF_JOINT[joint_name]], post, f"link {CHILD_OF_JOINT[joint_name]}")
    return ET.tostring(root, encoding="unicode")


def load_plant(
    plant: MultibodyPlant,
    design: Design | None = None,
    signed_errors: Sequence[float] | None = None,
    conv: Convention | None = None,
    path: str | Path | None = None,
) -> ModelInstanceIndex:
    """Add the three-axis table to ``plant`` (not finalized); return its model instance.

    Sets the plant's gravity to standard gravity (9.80665 m/s^2, Drake's default is 9.81), the
    value in which the test package's in-lb unbalance is defined. Raises :class:`PlantError`
    with one line naming the file and the problem when the SDF is broken, instead of the
    parser's traceback.
    """
    return _parse(plant, sdf_text(design, signed_errors, conv, path), path)


def _parse(plant: MultibodyPlant, text: str, path: str | Path | None) -> ModelInstanceIndex:
    try:
        (instance,) = Parser(plant).AddModelsFromString(text, "sdf")
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PlantError(f"SDF file {path or sdf_path()} cannot be loaded: {first}") from None
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -G0])
    for i, name in enumerate(JOINT_NAMES):
        joint = plant.GetJointByName(name, instance)
        if joint.num_positions() != 1 or joint.type_name() != "revolute":
            raise PlantError(f"SDF joint {name} must be revolute (axis {i})")
    return instance


def build_plant(
    design: Design | None = None,
    signed_errors: Sequence[float] | None = None,
    conv: Convention | None = None,
    path: str | Path | None = None,
) -> MultibodyPlant:
    """A finalized continuous-time plant holding only the table (for kinematics)."""
    plant = MultibodyPlant(time_step=0.0)
    load_plant(plant, design, signed_errors, conv, path)
    plant.Finalize()
    return plant


def build_simulation_plant(design: Design) -> MultibodyPlant:
    """The nominal plant of :func:`build_plant` with the test package merged into the inner
    gimbal: the mount is a weld, so the two are one rigid body (mass, centre of mass and
    inertia summed, :class:`~ttdesign.models.structure.MassProperties`), the same dynamics
    with one body fewer for the articulated-body algorithm each simulation step runs. No
    ``test_package`` body: for the simulation's gimbals, not for kinematics."""
    root = ET.fromstring(sdf_text(design))
    model = root.find("model")
    if model is None:
        raise PlantError("the SDF has no <model>")
    links = {link.get("name"): link for link in model.findall("link")}
    pose = links["test_package"].find("pose")
    numbers = [float(v) for v in (pose.text or "").split()] if pose is not None else [0.0] * 6
    if pose is None or pose.get("relative_to") != "inner_gimbal" or any(numbers):
        return build_plant(design)  # mounted elsewhere than at the gimbal's origin: not merged
    props = mass_properties(design)
    _write_inertial(links["inner_gimbal"], props["inner_gimbal"] + props["test_package"])
    model.remove(links["test_package"])
    for joint in model.findall("joint"):
        if joint.findtext("child") == "test_package":
            model.remove(joint)
    plant = MultibodyPlant(time_step=0.0)
    _parse(plant, ET.tostring(root, encoding="unicode"), None)
    plant.Finalize()
    return plant


def package_rotation_in_table(plant: MultibodyPlant, angles: Sequence[float], context=None) -> np.ndarray:
    """Rotation of the test package in the table frame T at joint angles (outer, middle, inner), rad."""
    context = context or plant.CreateDefaultContext()
    for name, q in zip(JOINT_NAMES, angles, strict=True):
        plant.GetJointByName(name).set_angle(context, float(q))
    table = plant.GetFrameByName("table")
    package = plant.GetBodyByName("test_package").body_frame()
    return package.CalcPose(context, table).rotation().matrix()
