"""Regenerate uavm_sitl/contracts/models/uavm.urdf from the airframe numbers below.

The URDF is the source of truth at run time; this script records where its
numbers come from and lets them be changed consistently. Run:
    python tools/make_urdf.py > uavm_sitl/contracts/models/uavm.urdf

The visual geometry (primitives, for the 3D view: gcs/view/scene.py) is only drawn: Pinocchio
builds the dynamics from the inertials and joints, so the visuals change no simulated number.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from uavm_sitl.contracts.params import PARAMETERS

# UAV (paper, Section IV): 37.6 kg, diag{1.46, 0.36, 1.46} kg m^2 about its CoM = {f}.
UAV_MASS = 37.6
UAV_INERTIA = (1.46, 0.36, 1.46)

# Arm mount on the fuselage: base pitched by MOUNT_PITCH, rolled by MOUNT_ROLL and
# turned about its own axis by MOUNT_SPIN (R = Ry(pitch) Rx(roll) Rz(spin), in {f}).
# Redesigned so that the three scenarios' end-effector paths relative to {f}
# (x_e,x from -0.55 to 0.6 m, up to (0.55, 0.24, -0.86) in Task 2) stay inside the
# joint limits with >= 10 deg margin and away from a4 = 0: the base hangs under the
# fuselage, rolled ~141 deg so the shoulder sits left of and above the path.
MOUNT_XYZ = (-0.0697, 0.0868, -0.1389)
MOUNT_ROLL = -2.4559  # rad, -140.7 deg
MOUNT_PITCH = -0.0190  # rad, -1.1 deg
MOUNT_SPIN = 0.0892  # rad, 5.1 deg

# Tool: a short rigid probe on the flange. {e} = flange * (R_tool, [0, 0, TOOL_LENGTH]).
TOOL_LENGTH = 0.03
TOOL_PITCH = -1.8561  # rad, -106.4 deg
TOOL_YAW = -2.3775  # rad, -136.2 deg
TOOL_MASS = 0.2

# KUKA LWR 4 kinematics (DH lengths 0.3105 / 0.4 / 0.39 / 0.078 m) and link masses and
# CoM heights from the CAD export in kuka-isir/rtt_lwr, lwr_description/urdf/lwr.urdf.xacro.
# Inertias: uniform solid cylinders of radius LINK_RADIUS and the segment length, because
# several CAD inertias there are not physically consistent (link_7: 0.11 kg with
# I_xx = 0.042 kg m^2 means a 0.62 m radius of gyration on a 0.08 m part).
LINK_RADIUS = 0.06
# (name, joint offset along parent z, mass kg, CoM height m, cylinder length m)
LINKS = (
    ("link_0", 0.0, 1.210, 0.048, 0.102),
    ("link_1", 0.102, 2.303, 0.118, 0.2085),
    ("link_2", 0.2085, 2.303, 0.074, 0.1915),
    ("link_3", 0.1915, 2.303, 0.118, 0.2085),
    ("link_4", 0.2085, 2.303, 0.074, 0.1915),
    ("link_5", 0.1915, 1.601, 0.086, 0.1985),
    ("link_6", 0.1985, 1.493, -0.003, 0.078),
    ("link_7", 0.078, 0.109, -0.016, 0.03),
)
# Revolute joints a1..a6 (a7 is fixed, Assumption 1): axis and limit (deg), KUKA LWR 4 data sheet.
JOINTS = (("a1", "0 0 1", 170), ("a2", "0 1 0", 120), ("a3", "0 0 1", 170),
          ("a4", "0 1 0", 120), ("a5", "0 0 1", 170), ("a6", "0 1 0", 120))
EFFORT = (176, 176, 100, 100, 100, 38)  # N m, LWR 4 maximum joint torques
VELOCITY = (1.92, 1.92, 2.23, 2.23, 3.56, 3.21)  # rad/s


# Visual geometry, metres in each link's frame (drawn only). The fuselage box has the proportions of
# the uniform box with the paper's inertia (a^2+c^2 : b^2+c^2 : a^2+b^2 = 0.36 : 1.46 : 1.46, so it is
# long along y); the rotor disc marks the rotor plane, not the real blade radius (which would reach
# through the wall the tool pushes, 0.4 m ahead of {f}); the landing gear's skids run between the ground contact's skid ends
# (+-GEAR_X, +-GEAR_Y, -GEAR_H) of the registry (firmware_sim/core/ground.py), struts up to the body.
FUSELAGE_BOX = (0.3, 0.75, 0.22)
ROTOR_RADIUS, ROTOR_THICKNESS, ROTOR_HEIGHT = 0.35, 0.01, 0.3
ROTOR_MAST = (0.02, ROTOR_HEIGHT - FUSELAGE_BOX[2] / 2)  # radius, length
GEAR_X, GEAR_Y, GEAR_H = (PARAMETERS[name].default for name in ("GEAR_X", "GEAR_Y", "GEAR_H"))
SKID_RADIUS = 0.02
STRUT_X = 0.8 * GEAR_X  # the struts from the fuselage to the skids, at x = +-STRUT_X
TOOL_TIP_RADIUS = 0.02
COLOURS = {"body": "0.25 0.32 0.42 1", "rotor": "0.6 0.6 0.65 0.35", "gear": "0.15 0.15 0.15 1",
           "arm": "0.95 0.55 0.1 1", "joint": "0.85 0.85 0.85 1", "tool": "0.85 0.1 0.1 1"}


def cylinder(mass: float, length: float, radius: float = LINK_RADIUS) -> tuple[float, float, float]:
    side = mass * (3 * radius**2 + length**2) / 12
    return side, side, 0.5 * mass * radius**2


def rpy_of(rotation: np.ndarray) -> str:
    return " ".join(f"{a:.9f}" for a in pin.rpy.matrixToRpy(rotation))


def inertial(mass: float, com_z: float, ixx: float, iyy: float, izz: float) -> str:
    return (f'    <inertial><origin xyz="0 0 {com_z}" rpy="0 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/></inertial>')


def visual(shape: str, xyz: tuple[float, float, float] = (0.0, 0.0, 0.0), rpy: str = "0 0 0",
           colour: str = "arm") -> str:
    """One ``<visual>`` element: a primitive ``shape`` at ``xyz``/``rpy`` of the link frame."""
    origin = " ".join(f"{c:.9g}" for c in xyz)
    return (f'    <visual><origin xyz="{origin}" rpy="{rpy}"/><geometry>{shape}</geometry>'
            f'<material name="{colour}"><color rgba="{COLOURS[colour]}"/></material></visual>')


def fuselage_visuals() -> list[str]:
    """Body box, rotor mast and disc, landing gear (two skids along x, four struts)."""
    box = " ".join(str(c) for c in FUSELAGE_BOX)
    mast_radius, mast_length = ROTOR_MAST
    out = [visual(f'<box size="{box}"/>', colour="body"),
           visual(f'<cylinder radius="{mast_radius}" length="{mast_length}"/>',
                  (0.0, 0.0, FUSELAGE_BOX[2] / 2 + mast_length / 2), colour="gear"),
           visual(f'<cylinder radius="{ROTOR_RADIUS}" length="{ROTOR_THICKNESS}"/>', (0.0, 0.0, ROTOR_HEIGHT), colour="rotor")]
    along_x = f"0 {math.pi / 2:.9f} 0"
    skid_z = -GEAR_H + SKID_RADIUS  # the skid's underside on the contact points
    strut = skid_z + FUSELAGE_BOX[2] / 2
    for y in (-GEAR_Y, GEAR_Y):
        out.append(visual(f'<cylinder radius="{SKID_RADIUS}" length="{2 * GEAR_X}"/>', (0.0, y, skid_z), along_x, "gear"))
        out += [visual(f'<cylinder radius="{SKID_RADIUS}" length="{-strut:.9g}"/>', (x, y, skid_z - strut / 2), colour="gear")
                for x in (-STRUT_X, STRUT_X)]
    return out


def link_visuals(length: float) -> list[str]:
    """An arm segment: a cylinder of LINK_RADIUS from the link's joint along its z, a disc at the joint."""
    return [visual(f'<cylinder radius="{LINK_RADIUS}" length="{length}"/>', (0.0, 0.0, length / 2)),
            visual(f'<cylinder radius="{LINK_RADIUS * 1.1:.9g}" length="0.02"/>', colour="joint")]


def tool_visuals(tool: np.ndarray) -> list[str]:
    """The probe from the flange to {e} (drawn in {e}: the flange is at -R^T [0, 0, L]) and its tip."""
    centre = tool.T @ np.array((0.0, 0.0, -TOOL_LENGTH / 2))
    return [visual(f'<cylinder radius="0.015" length="{TOOL_LENGTH}"/>', tuple(centre), rpy_of(tool.T), "tool"),
            visual(f'<sphere radius="{TOOL_TIP_RADIUS}"/>', colour="tool")]


def main() -> None:
    mount = pin.rpy.rpyToMatrix(MOUNT_ROLL, MOUNT_PITCH, 0) @ pin.rpy.rpyToMatrix(0, 0, MOUNT_SPIN)
    tool = pin.rpy.rpyToMatrix(0, TOOL_PITCH, TOOL_YAW)
    out = ['<?xml version="1.0"?>',
           "<!-- Generated by tools/make_urdf.py: edit the numbers there, not here. -->",
           '<robot name="uavm">',
           '  <link name="fuselage">',
           inertial(UAV_MASS, 0.0, *UAV_INERTIA),
           *fuselage_visuals(),
           "  </link>"]
    parent = "fuselage"
    for i, (name, offset, mass, com_z, length) in enumerate(LINKS):
        out.append(f'  <link name="{name}">')
        out.append(inertial(mass, com_z, *cylinder(mass, length)))
        out += link_visuals(length)
        out.append("  </link>")
        if i == 0:
            xyz = " ".join(str(c) for c in MOUNT_XYZ)
            out.append(f'  <joint name="mount" type="fixed"><parent link="fuselage"/><child link="{name}"/>'
                       f'<origin xyz="{xyz}" rpy="{rpy_of(mount)}"/></joint>')
        elif i <= len(JOINTS):
            jname, axis, limit = JOINTS[i - 1]
            lim = math.radians(limit)
            out.append(f'  <joint name="{jname}" type="revolute"><parent link="{parent}"/><child link="{name}"/>'
                       f'<origin xyz="0 0 {offset}" rpy="0 0 0"/><axis xyz="{axis}"/>'
                       f'<limit lower="{-lim:.9f}" upper="{lim:.9f}" effort="{EFFORT[i - 1]}" velocity="{VELOCITY[i - 1]}"/></joint>')
        else:
            out.append(f'  <joint name="a7_fixed" type="fixed"><parent link="{parent}"/><child link="{name}"/>'
                       f'<origin xyz="0 0 {offset}" rpy="0 0 0"/></joint>')
        parent = name
    out.append('  <link name="tool">')
    out.append(inertial(TOOL_MASS, 0.0, *cylinder(TOOL_MASS, TOOL_LENGTH, 0.015)))
    out += tool_visuals(tool)
    out.append("  </link>")
    out.append(f'  <joint name="tool_mount" type="fixed"><parent link="{parent}"/><child link="tool"/>'
               f'<origin xyz="0 0 {TOOL_LENGTH}" rpy="{rpy_of(tool)}"/></joint>')
    out.append("</robot>")
    print("\n".join(out))


if __name__ == "__main__":
    main()
