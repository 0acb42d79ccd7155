"""Write a robot's kinematic chain as URDF (the inverse of :func:`stiffmill.core.robot.kinematics_from_urdf`)."""
from __future__ import annotations

import numpy as np

from stiffmill.core.frames import rpy_from_matrix
from stiffmill.core.robot import Kinematics

__all__ = ["kinematics_to_urdf"]


def _xyz_rpy(t: np.ndarray) -> tuple[str, str]:
    return (" ".join(repr(float(x)) for x in t[:3, 3]), " ".join(repr(float(x)) for x in rpy_from_matrix(t[:3, :3])))


def kinematics_to_urdf(kin: Kinematics, name: str, flange_link: str = "tool0") -> str:
    """URDF text with the chain, axes, limits and speeds of ``kin`` (no inertials: stiffmill keeps masses apart)."""
    from lxml import etree

    robot = etree.Element("robot", name=name)
    links = ["base_link"] + [f"link_{i + 1}" for i in range(6)] + [flange_link]
    for ln in links:
        etree.SubElement(robot, "link", name=ln)
    for i in range(6):
        j = etree.SubElement(robot, "joint", name=kin.joint_names[i], type="revolute")
        etree.SubElement(j, "parent", link=links[i])
        etree.SubElement(j, "child", link=links[i + 1])
        xyz, rpy = _xyz_rpy(kin.placements[i])
        etree.SubElement(j, "origin", xyz=xyz, rpy=rpy)
        etree.SubElement(j, "axis", xyz=" ".join(repr(float(x)) for x in kin.axes[i]))
        etree.SubElement(j, "limit", lower=repr(float(kin.lower[i])), upper=repr(float(kin.upper[i])), effort="0",
                         velocity=repr(float(kin.velocity[i])))
    f = etree.SubElement(robot, "joint", name=f"{kin.joint_names[5]}-{flange_link}", type="fixed")
    etree.SubElement(f, "parent", link=links[6])
    etree.SubElement(f, "child", link=flange_link)
    xyz, rpy = _xyz_rpy(kin.flange)
    etree.SubElement(f, "origin", xyz=xyz, rpy=rpy)
    return etree.tostring(robot, xml_declaration=True, encoding="UTF-8", pretty_print=True).decode()
