"""The MSS as a URDF reversed tree (paper sec. 2.1), and the joint values that close its loops.

URDF cannot hold the closed chains of a cable robot, so the tree starts at the lab and runs
through D out to each pulley: world -> prismatic d_x, d_y, d_z -> link D (sphere) -> per cable a
revolute azimuth (about z) and inclination (about -y, so positive is up) -> link cable_<i>
(cylinder along its x axis, fixed length as in the paper, protruding past the pulley) -> prismatic
cable_<i>_length along x -> link pulley_<i>. `joint_configuration` is the external inverse
kinematics that makes every pulley link land on its pulley.
"""

from xml.sax.saxutils import quoteattr

import numpy as np

from .kinematics import cable_geometry
from .scene import Scene

_EFFORT, _VELOCITY = "1000.0", "10.0"


def _cable_link_length(scene: Scene) -> float:
    """[m]: the longest cable the workspace box can need (or the length limit, if given)."""
    if scene.mss.cable_length_limits is not None:
        return scene.mss.cable_length_limits[1]
    corners = np.array(np.meshgrid(*zip(scene.workspace.min, scene.workspace.max), indexing="ij")).reshape(3, -1).T
    return float(cable_geometry(scene.mss.pulley_positions, corners).lengths.max())


def build_urdf(scene: Scene) -> str:
    """URDF XML of the MSS of `scene`, cables numbered from 1 in scene order."""
    mss, ws = scene.mss, scene.workspace
    cable_length = _cable_link_length(scene)
    length_limits = mss.cable_length_limits or (0.0, cable_length)
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr('mss_' + scene.name)}>", '  <link name="world"/>']
    parent = "world"
    for axis, name, low, high in zip(("1 0 0", "0 1 0", "0 0 1"), ("d_x", "d_y", "d_z"), ws.min, ws.max):
        child = "D" if name == "d_z" else f"{name}_link"
        lines += _joint(name, "prismatic", parent, child, axis, low, high)
        if child != "D":
            lines.append(f'  <link name="{child}"/>')
        parent = child
    sphere = f'<sphere radius="{mss.platform_radius!r}"/>'
    lines.append(f'  <link name="D">{_geometry_block(sphere)}</link>')
    cylinder = f'<cylinder radius="{mss.cable_radius!r}" length="{cable_length!r}"/>'
    cable_origin = f'<origin xyz="{cable_length / 2!r} 0 0" rpy="0 {np.pi / 2!r} 0"/>'
    for i, pulley in enumerate(mss.pulleys, start=1):
        azimuth_link = f"cable_{i}_azimuth_link"
        lines += _joint(f"cable_{i}_azimuth", "revolute", "D", azimuth_link, "0 0 1", -np.pi, np.pi)
        lines.append(f'  <link name="{azimuth_link}"/>')
        lines += _joint(f"cable_{i}_inclination", "revolute", azimuth_link, f"cable_{i}", "0 -1 0", -np.pi / 2, np.pi / 2)
        lines.append(f'  <link name="cable_{i}">{_geometry_block(cylinder, cable_origin)}</link>')
        lines += _joint(f"cable_{i}_length", "prismatic", f"cable_{i}", f"pulley_{i}", "1 0 0", *length_limits)
        lines.append(f'  <link name="pulley_{i}"/>  <!-- scene pulley {pulley.name} -->')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _joint(name, kind, parent, child, axis, lower, upper) -> list[str]:
    return [
        f'  <joint name="{name}" type="{kind}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'    <axis xyz="{axis}"/>',
        f'    <limit lower="{float(lower)!r}" upper="{float(upper)!r}" effort="{_EFFORT}" velocity="{_VELOCITY}"/>',
        "  </joint>",
    ]


def _geometry_block(geometry: str, origin: str = "") -> str:
    return "".join(
        f"<{tag}>{origin}<geometry>{geometry}</geometry></{tag}>" for tag in ("visual", "collision")
    )


def joint_configuration(scene: Scene, d) -> dict[str, float]:
    """Every non-fixed joint of `build_urdf(scene)` -> its value for the D position `d` [m].

    Valid for any `d` that is not on a pulley, inside the workspace box or not.
    """
    d = np.asarray(d, dtype=float).reshape(3)
    cables = cable_geometry(scene.mss.pulley_positions, d[None, :])
    config = {"d_x": d[0], "d_y": d[1], "d_z": d[2]}
    for i in range(len(scene.mss.pulleys)):
        config[f"cable_{i + 1}_azimuth"] = cables.azimuth[0, i]
        config[f"cable_{i + 1}_inclination"] = cables.inclination[0, i]
        config[f"cable_{i + 1}_length"] = cables.lengths[0, i]
    return {name: float(value) for name, value in config.items()}
