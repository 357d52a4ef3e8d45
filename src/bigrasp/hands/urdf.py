"""Write a ``HandModel`` as URDF (capsule phalanges, a box palm, inertials, limits) for PyBullet.

PyBullet places a body's *base* at its inertial frame: ``resetBasePositionAndOrientation`` and
``getBasePositionAndOrientation`` talk about the palm's centre of mass, not the URDF palm frame
that ``HandGrasp.position`` uses. ``palm_frame_to_pybullet_base`` / ``pybullet_base_to_palm_frame``
convert between the two.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
from scipy.spatial.transform import Rotation

from bigrasp.hands.model import HandModel

JOINT_EFFORT = 5.0     # N m, about a human finger's MCP flexion torque
JOINT_VELOCITY = 3.0   # rad/s


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def _origin(parent: ET.Element, xyz, rpy=(0.0, 0.0, 0.0)) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))


def _capsule_geometry(el: ET.Element, p0: np.ndarray, p1: np.ndarray, radius: float) -> None:
    """URDF capsules run along local z, centred: rotate z onto the segment p0 -> p1."""
    d = p1 - p0
    length = float(np.linalg.norm(d))
    z = np.array([0.0, 0.0, 1.0])
    rot, _ = Rotation.align_vectors([d / length], [z])
    with warnings.catch_warnings():  # z -> x is a gimbal-locked rpy; any aligning rotation is fine
        warnings.simplefilter("ignore", UserWarning)
        rpy = rot.as_euler("xyz")
    _origin(el, (p0 + p1) / 2.0, rpy)
    geom = ET.SubElement(el, "geometry")
    ET.SubElement(geom, "capsule", radius=_fmt(radius), length=_fmt(length))


def _link_element(robot: ET.Element, model: HandModel, link) -> None:
    el = ET.SubElement(robot, "link", name=link.name)
    inertial = ET.SubElement(el, "inertial")
    _origin(inertial, link.com)
    ET.SubElement(inertial, "mass", value=_fmt(link.mass))
    ixx, iyy, izz = link.inertia
    ET.SubElement(inertial, "inertia", ixx=_fmt(ixx), iyy=_fmt(iyy), izz=_fmt(izz), ixy="0", ixz="0", iyz="0")
    if link.name == model.base_link:
        for tag in ("visual", "collision"):
            sub = ET.SubElement(el, tag)
            _origin(sub, model.palm_box_center)
            ET.SubElement(ET.SubElement(sub, "geometry"), "box", size=_fmt(2 * model.palm_half_extents))
    for cap in (c for c in model.capsules if c.link == link.name):
        for tag in ("visual", "collision"):
            _capsule_geometry(ET.SubElement(el, tag), cap.p0, cap.p1, cap.radius)


def urdf_string(model: HandModel) -> str:
    robot = ET.Element("robot", name=f"bigrasp_{model.side}_hand")
    for link in model.links:
        _link_element(robot, model, link)
    for j in model.joints:
        el = ET.SubElement(robot, "joint", name=j.name, type="revolute")
        ET.SubElement(el, "parent", link=j.parent)
        ET.SubElement(el, "child", link=j.child)
        _origin(el, j.xyz, j.rpy)
        ET.SubElement(el, "axis", xyz=_fmt(j.axis))
        ET.SubElement(el, "limit", lower=_fmt(j.lower), upper=_fmt(j.upper), effort=_fmt(JOINT_EFFORT),
                      velocity=_fmt(JOINT_VELOCITY))
        ET.SubElement(el, "dynamics", damping="0.05", friction="0.0")
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")


def write_urdf(model: HandModel, path: str | Path) -> Path:
    """Write the URDF file and return its path (parent folders are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('<?xml version="1.0"?>\n' + urdf_string(model) + "\n")
    return path


def palm_frame_to_pybullet_base(model: HandModel, position, quaternion) -> tuple[np.ndarray, np.ndarray]:
    """Pose for ``resetBasePositionAndOrientation`` given the palm (URDF base link) frame pose."""
    com = model.links[0].com
    rot = Rotation.from_quat(quaternion)
    return np.asarray(position, float) + rot.apply(com), np.asarray(quaternion, float)


def pybullet_base_to_palm_frame(model: HandModel, position, quaternion) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``palm_frame_to_pybullet_base``."""
    com = model.links[0].com
    rot = Rotation.from_quat(quaternion)
    return np.asarray(position, float) - rot.apply(com), np.asarray(quaternion, float)
