"""Generator of the I-AUV URDF files kept under ``scenarios/urdf/``.

The files are generated (``python -m scenarios._urdf``) and shipped as
package data; a test checks the shipped files equal the generator's output.
Frames follow PyBullet: x forward, y to port (left), z up.

Vehicle (after the Girona 500): a 1.5 x 1.0 x 1.0 m collision box, 140 kg,
three torpedo hulls as visuals.  Arm (after the ARM5E): slew (z), elevation
(y), elbow (y), roll (x) on the front of the vehicle, then a fixed wrist
joint that carries the F/T sensor, then the tool: a passive V-gripper with a
camera in hand (``vgripper_ft``) or a two-finger jaw (``jaw``).
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["TOOLS", "ARM_JOINTS", "VALVE_LAYOUT", "iauv_urdf", "panel_urdf", "urdf_path", "write_all"]

TOOLS = ("vgripper_ft", "jaw")
#: (name, axis, lower, upper, max velocity rad/s) of the four arm joints
ARM_JOINTS = (
    ("slew", (0, 0, 1), -1.2, 1.2, 0.6),
    ("elevation", (0, -1, 0), -0.8, 1.3, 0.6),
    ("elbow", (0, -1, 0), -1.8, 1.3, 0.6),
    ("roll", (1, 0, 0), -3.1, 3.1, 1.2),
)
_URDF_DIR = Path(__file__).resolve().parent / "urdf"
#: V-gripper: apex distance from the wrist flange, half opening angle, and the seat (tool tip), m / rad
V_APEX = 0.07
V_HALF_ANGLE = 0.61
V_TIP = round(V_APEX + 0.0125 / math.sin(0.61), 4)

_MATERIALS = """  <material name="yellow"><color rgba="0.95 0.75 0.1 1"/></material>
  <material name="grey"><color rgba="0.45 0.45 0.5 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="red"><color rgba="0.8 0.15 0.1 1"/></material>
"""


def _inertial(mass: float, ixx: float, iyy: float, izz: float, xyz: str = "0 0 0") -> str:
    return (
        f'    <inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/></inertial>\n'
    )


def _box_inertia(m: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    return m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12


def _visual(geom: str, xyz: str = "0 0 0", rpy: str = "0 0 0", mat: str = "grey") -> str:
    return (
        f'    <visual><origin xyz="{xyz}" rpy="{rpy}"/><geometry>{geom}</geometry><material name="{mat}"/></visual>\n'
    )


def _collision(geom: str, xyz: str = "0 0 0", rpy: str = "0 0 0") -> str:
    return f'    <collision><origin xyz="{xyz}" rpy="{rpy}"/><geometry>{geom}</geometry></collision>\n'


def _link(name: str, body: str) -> str:
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: str,
    axis: str | None = None,
    limits: tuple[float, float, float, float] | None = None,
) -> str:
    s = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/><child link="{child}"/>\n'
    s += f'    <origin xyz="{xyz}" rpy="0 0 0"/>\n'
    if axis is not None:
        s += f'    <axis xyz="{axis}"/>\n'
    if limits is not None:
        lo, hi, effort, vel = limits
        s += f'    <limit lower="{lo}" upper="{hi}" effort="{effort}" velocity="{vel}"/>\n'
        s += '    <dynamics damping="0.0" friction="0.0"/>\n'
    return s + "  </joint>\n"


def iauv_urdf(tool: str) -> str:
    """URDF text of the vehicle with the arm and ``tool`` (one of :data:`TOOLS`)."""
    if tool not in TOOLS:
        raise ValueError(f"unknown tool {tool!r}; expected one of {', '.join(TOOLS)}")
    out = ['<?xml version="1.0"?>\n', f'<robot name="girona500_{tool}">\n', _MATERIALS]
    ixx, iyy, izz = _box_inertia(140.0, 1.5, 1.0, 1.0)
    hull = '<cylinder radius="0.16" length="1.5"/>'
    body = _inertial(140.0, ixx, iyy, izz)
    body += _visual(hull, "0 0.3 0.3", "0 1.5708 0", "yellow")
    body += _visual(hull, "0 -0.3 0.3", "0 1.5708 0", "yellow")
    body += _visual(hull, "0 0 -0.3", "0 1.5708 0", "grey")
    body += _visual('<box size="0.9 0.7 0.08"/>', "0 0 0.0", mat="dark")
    body += _visual('<box size="0.08 0.08 0.7"/>', "0.45 0 0", mat="dark")
    body += _visual('<box size="0.08 0.08 0.7"/>', "-0.45 0 0", mat="dark")
    body += _collision('<box size="1.5 1.0 1.0"/>')
    out.append(_link("vehicle", body))
    # arm chain
    seg = {"slew": 0.10, "elevation": 0.35, "elbow": 0.30, "roll": 0.06}
    parent, origin = "vehicle", "0.80 0 -0.30"
    for name, axis, lo, hi, vel in ARM_JOINTS:
        child = f"{name}_link"
        length = seg[name]
        m = 0.4
        i = _box_inertia(m, length, 0.08, 0.08)
        lk = _inertial(m, *i, xyz=f"{length / 2} 0 0")
        lk += _visual(f'<box size="{length} 0.07 0.07"/>', f"{length / 2} 0 0", mat="dark")
        lk += _collision(f'<box size="{length} 0.07 0.07"/>', f"{length / 2} 0 0")
        out.append(_link(child, lk))
        out.append(_joint(name, "revolute", parent, child, origin, " ".join(map(str, axis)), (lo, hi, 60.0, vel)))
        parent, origin = child, f"{length} 0 0"
    # wrist with the F/T sensor (a fixed joint whose reaction is read); a light
    # tool keeps the gravity part of the reading small as the wrist turns
    m = 0.08
    if tool == "vgripper_ft":
        lk = _inertial(m, *_box_inertia(m, 0.12, 0.1, 0.1), xyz="0.06 0 0")
        lk += _visual('<cylinder radius="0.04" length="0.04"/>', "0.02 0 0", "0 1.5708 0", "red")
        lk += _visual('<box size="0.04 0.03 0.03"/>', "0.03 0 0.06", mat="dark")  # camera in hand
        # the V: two plates from an apex at x = V_APEX, opening forward by +-V_HALF_ANGLE;
        # the tool tip is the seat, where a bar of the valves' thickness rests in the V
        ca, sa = math.cos(V_HALF_ANGLE), math.sin(V_HALF_ANGLE)
        for side in (1, -1):
            cx = V_APEX + 0.03 * ca + 0.006 * sa
            cy = side * (0.03 * sa + 0.006 * ca)
            xyz = f"{cx:.4f} {cy:.4f} 0"
            rpy = f"0 0 {side * V_HALF_ANGLE:.4f}"
            lk += _visual('<box size="0.06 0.012 0.05"/>', xyz, rpy, "grey")
            lk += _collision('<box size="0.06 0.012 0.05"/>', xyz, rpy)
        out.append(_link("tool", lk))
        out.append(_joint("ft_sensor", "fixed", parent, "tool", origin))
        tip = _inertial(0.01, 1e-6, 1e-6, 1e-6)
        out.append(_link("tool_tip", tip))
        out.append(_joint("tool_tip_joint", "fixed", "tool", "tool_tip", f"{V_TIP} 0 0"))
    else:
        lk = _inertial(m, *_box_inertia(m, 0.05, 0.12, 0.06), xyz="0.025 0 0")
        lk += _visual('<box size="0.05 0.12 0.06"/>', "0.025 0 0", mat="red")
        lk += _collision('<box size="0.05 0.12 0.06"/>', "0.025 0 0")
        out.append(_link("tool", lk))
        out.append(_joint("ft_sensor", "fixed", parent, "tool", origin))
        for side, name in ((1, "jaw_left"), (-1, "jaw_right")):
            f = _inertial(0.05, 1e-5, 1e-5, 1e-5, xyz="0.04 0 0")
            f += _visual('<box size="0.08 0.012 0.04"/>', f"0.04 {side * 0.006} 0", mat="grey")
            f += _collision('<box size="0.08 0.012 0.04"/>', f"0.04 {side * 0.006} 0")
            out.append(_link(f"{name}_link", f))
            jaw_axis = f"0 {side} 0"
            out.append(_joint(name, "prismatic", "tool", f"{name}_link", "0.05 0 0", jaw_axis, (0.0, 0.06, 40.0, 0.1)))
        tip = _inertial(0.01, 1e-6, 1e-6, 1e-6)
        out.append(_link("tool_tip", tip))
        out.append(_joint("tool_tip_joint", "fixed", "tool", "tool_tip", "0.10 0 0"))
    out.append("</robot>\n")
    return "".join(out)


#: valve positions (y, z) on the panel face, m, in the panel frame
VALVE_LAYOUT = ((0.36, 0.15), (0.12, 0.15), (-0.12, 0.15), (-0.36, 0.15))
#: stem length (the T-bar's centre sits this far in front of the panel face), m
VALVE_STEM = 0.10
#: T-bar length and thickness, m
VALVE_BAR = (0.16, 0.025)


def panel_urdf() -> str:
    """URDF text of the valve panel: a vertical plate and four T-bar valves.

    Panel frame: x into the panel (its face is the plane x = 0, the plate
    lies behind it), y to the left seen from the vehicle, z up.  Each valve
    turns about the panel's x axis, from 0 (bar vertical) to a quarter turn.
    """
    out = ['<?xml version="1.0"?>\n', '<robot name="valve_panel">\n', _MATERIALS]
    body = _inertial(0.0, 0, 0, 0)
    body += _visual('<box size="0.05 1.2 0.8"/>', "0.025 0 0.1", mat="yellow")
    body += _collision('<box size="0.05 1.2 0.8"/>', "0.025 0 0.1")
    body += _visual('<box size="0.04 0.06 1.6"/>', "0.07 0.58 -0.3", mat="grey")
    body += _visual('<box size="0.04 0.06 1.6"/>', "0.07 -0.58 -0.3", mat="grey")
    out.append(_link("panel", body))
    bar_l, bar_t = VALVE_BAR
    for i, (y, z) in enumerate(VALVE_LAYOUT):
        lk = _inertial(0.5, 0.02, 0.02, 0.02, xyz=f"{-VALVE_STEM / 2} 0 0")  # a heavy valve wheel
        lk += _visual(
            f'<cylinder radius="0.012" length="{VALVE_STEM}"/>', f"{-VALVE_STEM / 2} 0 0", "0 1.5708 0", "grey"
        )
        lk += _collision(f'<cylinder radius="0.012" length="{VALVE_STEM}"/>', f"{-VALVE_STEM / 2} 0 0", "0 1.5708 0")
        lk += _visual(f'<box size="{bar_t} {bar_t} {bar_l}"/>', f"{-VALVE_STEM} 0 0", mat="red")
        lk += _collision(f'<box size="{bar_t} {bar_t} {bar_l}"/>', f"{-VALVE_STEM} 0 0")
        lk += _visual('<cylinder radius="0.05" length="0.01"/>', "-0.005 0 0", "0 1.5708 0", "dark")
        out.append(_link(f"valve{i}", lk))
        out.append(
            _joint(
                f"valve{i}_joint",
                "revolute",
                "panel",
                f"valve{i}",
                f"0 {y} {z}",
                "1 0 0",
                (0.0, 1.5708 + 0.05, 20.0, 2.0),
            )
        )
    out.append("</robot>\n")
    return "".join(out)


def urdf_path(tool: str) -> Path:
    """Path of the shipped URDF file of ``tool`` (or ``"panel"``)."""
    if tool == "panel":
        return _URDF_DIR / "valve_panel.urdf"
    if tool not in TOOLS:
        raise ValueError(f"unknown tool {tool!r}; expected one of {', '.join(TOOLS)}")
    return _URDF_DIR / f"girona500_{tool}.urdf"


def write_all() -> None:
    """Regenerate every shipped URDF file."""
    from cogskills._atomic import is_text_file, write_text

    for tool in TOOLS:
        write_text(urdf_path(tool), iauv_urdf(tool), overwrite=True, is_ours=is_text_file)
    write_text(urdf_path("panel"), panel_urdf(), overwrite=True, is_ours=is_text_file)


if __name__ == "__main__":  # pragma: no cover
    write_all()
