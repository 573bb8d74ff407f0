"""The MSS as a URDF reversed tree (paper sec. 2.1), and the joint values that close its loops.

URDF cannot hold the closed chains of a cable robot, so the tree starts at the lab and runs
through D out to each pulley: world -> prismatic d_x, d_y, d_z -> link D (sphere) -> per cable a
revolute azimuth (about z) and inclination (about -y, so positive is up) -> link cable_<i>
(cylinder along its x axis, fixed length as in the paper, protruding past the pulley) -> prismatic
cable_<i>_length along x -> link pulley_<i>. `joint_configuration` is the external inverse
kinematics that makes every pulley link land on its pulley.

Beside the tree, each pulley of the layout is a fixed frame `pulley_<i>_anchor` (child of
`world`, a small visual sphere) so that the file carries the layout and a viewer shows where the
cables go; closing the loops means `pulley_<i>` lands on `pulley_<i>_anchor`.

The kinematic model treats the moving parts as massless; robot tools need mass (MuJoCo refuses
moving bodies without it, pinocchio reads zero), so every moving link carries the inertia of its
own geometry at a nominal density: the platform sphere as aluminium, the cable cylinder as a
UHMWPE rope, and the geometry-less joint links as a 1 cm, 1 g sphere. The `<mujoco>` element
keeps MuJoCo from fusing the fixed anchor frames into the world body.
"""

from xml.sax.saxutils import quoteattr

import numpy as np

from .kinematics import cable_geometry
from .scene import Scene

_EFFORT, _VELOCITY = "1000.0", "10.0"
PLATFORM_DENSITY = 2700.0  # kg/m^3, aluminium
CABLE_DENSITY = 970.0  # kg/m^3, UHMWPE (Dyneema) rope
JOINT_LINK_MASS, JOINT_LINK_RADIUS = 1e-3, 0.01  # kg, m: links that only separate two joints
ANCHOR_MARKER_RADIUS = 0.03  # m, visual sphere at each pulley anchor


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
    lines = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr('mss_' + scene.name)}>",
        '  <mujoco><compiler fusestatic="false"/></mujoco>',
        '  <link name="world"/>',
    ]
    joint_link = _sphere_inertial(JOINT_LINK_MASS, JOINT_LINK_RADIUS)
    parent = "world"
    for axis, name, low, high in zip(("1 0 0", "0 1 0", "0 0 1"), ("d_x", "d_y", "d_z"), ws.min, ws.max):
        child = "D" if name == "d_z" else f"{name}_link"
        lines += _joint(name, "prismatic", parent, child, axis, low, high)
        if child != "D":
            lines.append(f'  <link name="{child}">{joint_link}</link>')
        parent = child
    sphere = f'<sphere radius="{mss.platform_radius!r}"/>'
    platform_mass = PLATFORM_DENSITY * 4 / 3 * np.pi * mss.platform_radius**3
    lines.append(f'  <link name="D">{_sphere_inertial(platform_mass, mss.platform_radius)}{_geometry_block(sphere)}</link>')
    cylinder = f'<cylinder radius="{mss.cable_radius!r}" length="{cable_length!r}"/>'
    cable_origin = f'<origin xyz="{cable_length / 2!r} 0 0" rpy="0 {np.pi / 2!r} 0"/>'
    cable_inertial = _cable_inertial(mss.cable_radius, cable_length)
    for i, pulley in enumerate(mss.pulleys, start=1):
        azimuth_link = f"cable_{i}_azimuth_link"
        lines += _joint(f"cable_{i}_azimuth", "revolute", "D", azimuth_link, "0 0 1", -np.pi, np.pi)
        lines.append(f'  <link name="{azimuth_link}">{joint_link}</link>')
        lines += _joint(f"cable_{i}_inclination", "revolute", azimuth_link, f"cable_{i}", "0 -1 0", -np.pi / 2, np.pi / 2)
        lines.append(f'  <link name="cable_{i}">{cable_inertial}{_geometry_block(cylinder, cable_origin)}</link>')
        lines += _joint(f"cable_{i}_length", "prismatic", f"cable_{i}", f"pulley_{i}", "1 0 0", *length_limits)
        lines.append(f'  <link name="pulley_{i}">{joint_link}</link>  <!-- scene pulley {pulley.name} -->')
    marker = f'<visual><geometry><sphere radius="{ANCHOR_MARKER_RADIUS!r}"/></geometry></visual>'
    for i, pulley in enumerate(mss.pulleys, start=1):
        x, y, z = (float(c) for c in pulley.position)
        lines += [
            f'  <joint name="pulley_{i}_anchor_joint" type="fixed">',
            '    <parent link="world"/>',
            f'    <child link="pulley_{i}_anchor"/>',
            f'    <origin xyz="{x!r} {y!r} {z!r}" rpy="0 0 0"/>',
            "  </joint>",
            f'  <link name="pulley_{i}_anchor">{marker}</link>  <!-- scene pulley {pulley.name} -->',
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _sphere_inertial(mass: float, radius: float) -> str:
    moment = 2 / 5 * mass * radius**2
    return _inertial(mass, (moment, moment, moment))


def _cable_inertial(radius: float, length: float) -> str:
    """A solid rope cylinder along the link's x axis from 0 to `length`, centre of mass halfway."""
    mass = CABLE_DENSITY * np.pi * radius**2 * length
    axial = mass * radius**2 / 2
    transverse = mass * (3 * radius**2 + length**2) / 12
    return _inertial(mass, (axial, transverse, transverse), f'<origin xyz="{length / 2!r} 0 0" rpy="0 0 0"/>')


def _inertial(mass: float, moments, origin: str = "") -> str:
    ixx, iyy, izz = (float(m) for m in moments)
    return (
        f'<inertial>{origin}<mass value="{float(mass)!r}"/>'
        f'<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>'
    )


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
