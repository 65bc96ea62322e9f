#!/usr/bin/env python3
"""Generate ``hri_envs/assets/pepper.urdf`` from the Pepper kinematic reference.

Usage::

    python tools/make_pepper_urdf.py [path/to/pepper_kinematics.json] [-o out.urdf]

The JSON (default ``../shared/reference/pepper_kinematics.json`` beside the checkout) supplies every
number that matters for kinematics and dynamics: joint origins, axes, limits,
velocity limits, efforts, masses, COMs, inertias and the camera frames.  The
visual/collision geometry is written here from scratch with primitive shapes only
(cylinders, boxes, spheres); no SoftBank mesh is used or needed.

The tree is the floor-rooted variant of the reference (``floor_rooted_variant``):

    base_footprint (floor) -fixed-> Tibia -KneePitch-> Pelvis -HipPitch-> Hip
        -HipRoll-> torso_hiproll -fixed-> torso (= NAOqi FRAME_TORSO, 0.82 m up)

with the leg axes negated (parent and child swapped), so that a leg angle bends the
robot exactly as on the real robot.  Head and arms hang below ``torso`` exactly as in
SoftBank's model, keeping joint names, frames (x forward, y left, z up), axes and sign
conventions.  LHand/RHand and the three omni-wheels are fixed joints here.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from predictors.cli import HelpFormatter

DEFAULT_JSON = str(Path(__file__).resolve().parents[2] / "shared" / "reference" / "pepper_kinematics.json")
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "hri_envs" / "assets" / "pepper.urdf"

HALF_PI = math.pi / 2.0

# Colours (rgba)
COLOURS = {
    "white": (0.95, 0.95, 0.95, 1.0),
    "light_grey": (0.80, 0.81, 0.83, 1.0),
    "dark": (0.08, 0.08, 0.10, 1.0),
    "eye_ring": (0.35, 0.65, 0.95, 1.0),
    "screen": (0.05, 0.06, 0.09, 1.0),
    "screen_bezel": (0.20, 0.20, 0.22, 1.0),
}

# Tiny inertial used for massless frames (PyBullet gives links without <inertial> a
# default mass of 1 kg, so every frame gets an explicit negligible one).
MASSLESS = (1e-6, (0.0, 0.0, 0.0), dict(ixx=1e-9, iyy=1e-9, izz=1e-9, ixy=0.0, ixz=0.0, iyz=0.0))


def fmt(x: float) -> str:
    s = f"{float(x):.10g}"
    return "0" if s in ("-0", "0") else s


def vec(v) -> str:
    return " ".join(fmt(x) for x in v)


# ----------------------------------------------------------------------------------
# Primitive geometry helpers.  Each returns a dict describing one shape.
# ----------------------------------------------------------------------------------


def cyl(r, length, xyz=(0, 0, 0), rpy=(0, 0, 0), colour="white", collide=True):
    return dict(kind="cylinder", radius=r, length=length, xyz=xyz, rpy=rpy, colour=colour, collide=collide)


def zcyl(r, z0, z1, x=0.0, y=0.0, colour="white", collide=True):
    """Vertical cylinder from z0 to z1 (link frame)."""
    return cyl(r, z1 - z0, (x, y, 0.5 * (z0 + z1)), (0, 0, 0), colour, collide)


def xcyl(r, x0, x1, y=0.0, z=0.0, colour="white", collide=True):
    """Cylinder along the link x axis from x0 to x1."""
    return cyl(r, x1 - x0, (0.5 * (x0 + x1), y, z), (0, HALF_PI, 0), colour, collide)


def box(size, xyz=(0, 0, 0), rpy=(0, 0, 0), colour="white", collide=True):
    return dict(kind="box", size=size, xyz=xyz, rpy=rpy, colour=colour, collide=collide)


def sphere(r, xyz=(0, 0, 0), colour="white", collide=True):
    return dict(kind="sphere", radius=r, xyz=xyz, rpy=(0, 0, 0), colour=colour, collide=collide)


def geometry_xml(s) -> str:
    if s["kind"] == "cylinder":
        return f'<cylinder radius="{fmt(s["radius"])}" length="{fmt(s["length"])}"/>'
    if s["kind"] == "box":
        return f'<box size="{vec(s["size"])}"/>'
    if s["kind"] == "sphere":
        return f'<sphere radius="{fmt(s["radius"])}"/>'
    raise ValueError(s["kind"])


# ----------------------------------------------------------------------------------
# Visual design (own work, primitives only).  Heights above the floor at the zero
# posture: KneePitch axis 0.334, HipPitch 0.602, HipRoll 0.681, Torso 0.820,
# shoulders 0.907, neck 0.990, head top 1.206.
# ----------------------------------------------------------------------------------

KNEE_Z = 0.334  # KneePitch axis above the floor (Tibia frame origin)


def base_shapes():
    """Tibia: the conic omni-wheel base, a stack of cylinders (Tibia frame: z=0 at the knee axis)."""
    rings = [  # (height above floor from, to, radius)
        (0.012, 0.045, 0.205),
        (0.045, 0.120, 0.238),
        (0.120, 0.175, 0.222),
        (0.175, 0.225, 0.198),
        (0.225, 0.270, 0.170),
        (0.270, 0.305, 0.145),
        (0.305, 0.345, 0.128),
    ]
    shapes = [zcyl(r, h0 - KNEE_Z, h1 - KNEE_Z, x=-0.01) for h0, h1, r in rings]
    # dark bumper band near the floor, and the front sonar / laser window
    shapes.append(zcyl(0.207, 0.020 - KNEE_Z, 0.040 - KNEE_Z, x=-0.01, colour="dark", collide=False))
    shapes.append(box((0.02, 0.12, 0.025), (0.222, 0.0, 0.085 - KNEE_Z), colour="dark", collide=False))
    return shapes


def wheel_shapes():
    # wheel spin axis = link x; small dark cylinders, mostly hidden inside the skirt
    return [xcyl(0.07, -0.015, 0.015, colour="dark", collide=False)]


def pelvis_shapes():
    """Pelvis (frame on the KneePitch axis): the tapering 'leg' column up to the hip."""
    return [
        zcyl(0.120, -0.012, 0.090),
        zcyl(0.106, 0.090, 0.180),
        zcyl(0.094, 0.180, 0.262),
    ]


def hip_shapes():
    """Hip (frame on the HipPitch axis, HipRoll 0.079 above)."""
    return [zcyl(0.088, -0.006, 0.075), sphere(0.05, (0, 0, 0.079), colour="light_grey", collide=False)]


def torso_shapes():
    """torso = NAOqi Torso frame (HipRoll axis 0.139 below, shoulders 0.087 above)."""
    s = [
        zcyl(0.090, -0.140, -0.095, x=-0.010),  # waist
        zcyl(0.104, -0.095, -0.050, x=-0.018),
        zcyl(0.118, -0.050, 0.105, x=-0.030),  # chest
        zcyl(0.100, 0.105, 0.135, x=-0.040),  # upper chest / shoulder line
        zcyl(0.070, 0.135, 0.150, x=-0.040),
        zcyl(0.046, 0.150, 0.172, x=-0.038, colour="light_grey"),  # neck
        # shoulder caps
        sphere(0.058, (-0.057, 0.135, 0.087)),
        sphere(0.058, (-0.057, -0.135, 0.087)),
    ]
    # chest tablet: dark screen in a grey bezel, centred on the reference Tablet_frame
    # (torso (0.0839, 0, 0.0625)); the reference frame is pitched -30 deg, the visual
    # uses a milder -12 deg so it sits flush on the (vertical) primitive chest.
    tilt = -0.21
    c, sn = math.cos(tilt), math.sin(tilt)

    def on_tablet(dx, dz):  # point in tablet frame (x normal, z up) -> torso frame
        return (0.0839249 + 0.012 + c * dx + sn * dz, 0.0, 0.06251 - sn * dx + c * dz)

    s.append(box((0.016, 0.250, 0.175), on_tablet(-0.004, -0.035), (0, tilt, 0), colour="screen_bezel"))
    s.append(box((0.006, 0.222, 0.140), on_tablet(0.006, -0.035), (0, tilt, 0), colour="screen", collide=False))
    return s


def neck_shapes():
    return [zcyl(0.040, -0.02, 0.03, colour="light_grey", collide=False)]


def head_shapes():
    """Head (frame on the neck point): a round white head with two dark eyes."""
    r = 0.116
    centre = (0.0, 0.0, 0.100)  # top at 0.216 = HeadTouchMiddle
    s = [sphere(r, centre), zcyl(0.075, -0.005, 0.05, colour="white")]  # skull + chin/jaw
    for side in (1.0, -1.0):
        y, z = 0.039 * side, 0.1194
        # point on the sphere surface in front of the depth camera / eye position
        x = math.sqrt(max(r * r - y * y - (z - centre[2]) ** 2, 0.0))
        yaw = math.atan2(y, x)
        pitch = -math.atan2(z - centre[2], math.hypot(x, y))
        # cylinder axis along the surface normal: rpy (0, pi/2 + pitch', yaw) on z-axis
        rpy = (0.0, HALF_PI + pitch, yaw)
        n = (x / r, y / r, (z - centre[2]) / r)
        s.append(
            cyl(
                0.027,
                0.004,
                (x + 0.001 * n[0], y + 0.001 * n[1], z + 0.001 * n[2]),
                rpy,
                colour="eye_ring",
                collide=False,
            )
        )
        s.append(
            cyl(
                0.020,
                0.004,
                (x + 0.0025 * n[0], y + 0.0025 * n[1], z + 0.0025 * n[2]),
                rpy,
                colour="dark",
                collide=False,
            )
        )
        # ear / speaker discs on the sides
        s.append(
            cyl(0.04, 0.006, (-0.005, side * (r - 0.002), 0.100), (HALF_PI, 0, 0), colour="light_grey", collide=False)
        )
    # small dark camera lenses on the surface: CameraTop (forehead), CameraBottom (mouth)
    for z in (0.1630, 0.0620):
        x = math.sqrt(r * r - (z - centre[2]) ** 2)
        pitch = math.atan2(x, z - centre[2])
        s.append(cyl(0.008, 0.004, (x, 0.0, z), (0, pitch, 0), colour="dark", collide=False))
    return s


def shoulder_shapes():
    return []  # the shoulder cap is on the torso


def bicep_shapes(side):
    y = 0.015 * side
    return [
        sphere(0.050, (0.0, 0.0, 0.0)),
        xcyl(0.043, 0.02, 0.165, y=0.5 * y),
    ]


def elbow_shapes():
    return [sphere(0.040, (0.0, 0.0, 0.0), colour="light_grey")]


def forearm_shapes():
    return [xcyl(0.036, 0.0, 0.095), xcyl(0.031, 0.095, 0.14)]


def wrist_shapes(side):
    """l_wrist / r_wrist: the hand (WristYaw body); palm faces down at the zero posture."""
    s = [
        xcyl(0.028, -0.01, 0.03, colour="white"),
        box((0.065, 0.058, 0.030), (0.055, 0.0, -0.004)),
    ]
    for fy in (-0.021, -0.007, 0.007, 0.021):
        s.append(box((0.055, 0.012, 0.016), (0.112, fy, -0.006), colour="light_grey", collide=False))
    return s


def thumb_shapes(side):
    return [box((0.035, 0.013, 0.016), (0.012, 0.0, 0.0), colour="light_grey", collide=False)]


VISUALS = {
    "Tibia": base_shapes,
    "WheelFL_link": wheel_shapes,
    "WheelFR_link": wheel_shapes,
    "WheelB_link": wheel_shapes,
    "Pelvis": pelvis_shapes,
    "Hip": hip_shapes,
    "torso": torso_shapes,
    "Neck": neck_shapes,
    "Head": head_shapes,
    "LBicep": lambda: bicep_shapes(+1),
    "RBicep": lambda: bicep_shapes(-1),
    "LElbow": elbow_shapes,
    "RElbow": elbow_shapes,
    "LForeArm": forearm_shapes,
    "RForeArm": forearm_shapes,
    "l_wrist": lambda: wrist_shapes(+1),
    "r_wrist": lambda: wrist_shapes(-1),
    "LThumb1_link": lambda: thumb_shapes(+1),
    "RThumb1_link": lambda: thumb_shapes(-1),
}


# ----------------------------------------------------------------------------------
# Tree assembly
# ----------------------------------------------------------------------------------


def build(ref: dict):
    links_ref = {l["name"]: l for l in ref["links"]}
    joints_ref = {j["name"]: j for j in ref["joints"]}
    frv = ref["floor_rooted_variant"]
    com_rev = frv["com_in_reversed_frames"]

    def inertial_of(name, com_override=None):
        l = links_ref[name]
        com = com_override if com_override is not None else l["com_xyz"]
        return (l["mass_kg"], tuple(com), dict(l["inertia_about_com"]))

    links: dict[str, tuple] = {}  # name -> inertial
    order: list[str] = []
    joints: list[dict] = []

    def add_link(name, inertial):
        links[name] = inertial
        order.append(name)

    def add_joint(name, jtype, parent, child, xyz, rpy, axis=None, lim=None):
        joints.append(
            dict(name=name, type=jtype, parent=parent, child=child, xyz=tuple(xyz), rpy=tuple(rpy), axis=axis, lim=lim)
        )

    def lim_of(jname):
        j = joints_ref[jname]
        return dict(
            lower=j["limits"]["lower"],
            upper=j["limits"]["upper"],
            velocity=j["velocity_max_rad_s"],
            effort=j["effort_max_Nm"],
        )

    # --- floor-rooted legs ---------------------------------------------------------
    add_link("base_footprint", MASSLESS)
    fr_joints = {j["name"]: j for j in frv["joints"]}
    add_link("Tibia", inertial_of("Tibia", com_rev["Tibia"]))
    j = fr_joints["base_footprint_joint"]
    add_joint("base_footprint_joint", "fixed", "base_footprint", "Tibia", j["origin_xyz"], j["origin_rpy"])

    for wname in ("WheelFL", "WheelFR", "WheelB"):
        wj = joints_ref[wname]
        add_link(wj["child"], inertial_of(wj["child"]))
        # the reference gives the wheel origin in the Tibia frame; Tibia is the same frame here
        add_joint(wname, "fixed", "Tibia", wj["child"], wj["origin_xyz"], wj["origin_rpy"])

    add_link("Pelvis", inertial_of("Pelvis", com_rev["Pelvis"]))
    j = fr_joints["KneePitch"]
    add_joint(
        "KneePitch", "revolute", "Tibia", "Pelvis", j["origin_xyz"], j["origin_rpy"], j["axis"], lim_of("KneePitch")
    )
    add_link("Hip", inertial_of("Hip", com_rev["Hip"]))
    j = fr_joints["HipPitch"]
    add_joint("HipPitch", "revolute", "Pelvis", "Hip", j["origin_xyz"], j["origin_rpy"], j["axis"], lim_of("HipPitch"))
    add_link("torso_hiproll", MASSLESS)
    j = fr_joints["HipRoll"]
    add_joint(
        "HipRoll", "revolute", "Hip", "torso_hiproll", j["origin_xyz"], j["origin_rpy"], j["axis"], lim_of("HipRoll")
    )
    add_link("torso", inertial_of("torso"))
    j = fr_joints["torso_offset"]
    add_joint("torso_offset", "fixed", "torso_hiproll", "torso", j["origin_xyz"], j["origin_rpy"])

    # --- head and arms: as in the torso-rooted reference -----------------------------
    for jname in (
        "HeadYaw",
        "HeadPitch",
        "LShoulderPitch",
        "LShoulderRoll",
        "LElbowYaw",
        "LElbowRoll",
        "LWristYaw",
        "LHand",
        "RShoulderPitch",
        "RShoulderRoll",
        "RElbowYaw",
        "RElbowRoll",
        "RWristYaw",
        "RHand",
    ):
        jr = joints_ref[jname]
        add_link(jr["child"], inertial_of(jr["child"]))
        if jname.endswith("Hand"):
            # hand opening actuator: fixed in this primitive model (fingers are rigid)
            add_joint(jname, "fixed", jr["parent"], jr["child"], jr["origin_xyz"], jr["origin_rpy"])
        else:
            add_joint(
                jname,
                "revolute",
                jr["parent"],
                jr["child"],
                jr["origin_xyz"],
                jr["origin_rpy"],
                jr["axis"],
                lim_of(jname),
            )

    # thumb base frames (first thumb joint origin, fixed): used for WristYaw retargeting
    fingers = {f["name"]: f for f in ref["hand_finger_joints"]["joints"]}
    for side, wrist in (("L", "l_wrist"), ("R", "r_wrist")):
        fj = fingers[f"{side}Thumb1"]
        add_link(f"{side}Thumb1_link", MASSLESS)
        add_joint(f"{side}Thumb1_fixedjoint", "fixed", wrist, f"{side}Thumb1_link", fj["origin_xyz"], fj["origin_rpy"])

    # --- massless sensor frames --------------------------------------------------------
    fixed = {f["child"]: f for f in ref["fixed_frames"]}
    for cam in ("CameraTop", "CameraBottom", "CameraDepth"):
        for child in (f"{cam}_frame", f"{cam}_optical_frame"):
            f = fixed[child]
            add_link(child, MASSLESS)
            add_joint(f["name"], "fixed", f["parent"], child, f["origin_xyz"], f["origin_rpy"])
    for child in ("Tablet_frame", "HeadTouchMiddle_frame"):
        f = fixed[child]
        add_link(child, MASSLESS)
        add_joint(f["name"].replace("/", "_"), "fixed", f["parent"], child, f["origin_xyz"], f["origin_rpy"])
    return order, links, joints


def link_xml(name, inertial) -> str:
    mass, com, I = inertial
    out = [
        f'  <link name="{name}">',
        "    <inertial>",
        f'      <origin xyz="{vec(com)}" rpy="0 0 0"/>',
        f'      <mass value="{fmt(mass)}"/>',
        '      <inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/>'.format(
            *(fmt(I[k]) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        ),
        "    </inertial>",
    ]
    shapes = VISUALS.get(name, lambda: [])()
    for s in shapes:
        out += [
            "    <visual>",
            f'      <origin xyz="{vec(s["xyz"])}" rpy="{vec(s["rpy"])}"/>',
            f"      <geometry>{geometry_xml(s)}</geometry>",
            f'      <material name="{s["colour"]}"/>',
            "    </visual>",
        ]
    for s in shapes:
        if s["collide"]:
            out += [
                "    <collision>",
                f'      <origin xyz="{vec(s["xyz"])}" rpy="{vec(s["rpy"])}"/>',
                f"      <geometry>{geometry_xml(s)}</geometry>",
                "    </collision>",
            ]
    out.append("  </link>")
    return "\n".join(out)


def joint_xml(j) -> str:
    out = [
        f'  <joint name="{j["name"]}" type="{j["type"]}">',
        f'    <parent link="{j["parent"]}"/>',
        f'    <child link="{j["child"]}"/>',
        f'    <origin xyz="{vec(j["xyz"])}" rpy="{vec(j["rpy"])}"/>',
    ]
    if j["axis"] is not None:
        out.append(f'    <axis xyz="{vec(j["axis"])}"/>')
    if j["lim"] is not None:
        L = j["lim"]
        out.append(
            f'    <limit lower="{fmt(L["lower"])}" upper="{fmt(L["upper"])}" '
            f'effort="{fmt(L["effort"])}" velocity="{fmt(L["velocity"])}"/>'
        )
    out.append("  </joint>")
    return "\n".join(out)


def make_urdf(ref: dict, source: str) -> str:
    order, links, joints = build(ref)
    total = sum(links[n][0] for n in order)
    head = [
        '<?xml version="1.0"?>',
        "<!--",
        "  SoftBank Pepper, primitive-shape model for PyBullet (floor-rooted).",
        "  GENERATED by tools/make_pepper_urdf.py from pepper_kinematics.json - do not edit by hand.",
        f"  source: {Path(source).name} (schema {ref.get('schema_version')});",
        "  kinematics/inertia numbers from SoftBank's Pepper 1.0 model as summarised there; limits",
        "  primary (HeadPitch upper = 0.4451, NAOqi doc).  Geometry: own primitive shapes, no meshes.",
        "  Root base_footprint is on the floor; link 'torso' is the NAOqi Torso frame (0.82 m up).",
        "  LHand/RHand and the wheels are fixed joints.",
        f"  total mass {total:.4f} kg",
        "-->",
        '<robot name="pepper">',
    ]
    mats = [f'  <material name="{k}"><color rgba="{vec(v)}"/></material>' for k, v in COLOURS.items()]
    body = [link_xml(n, links[n]) for n in order] + [joint_xml(j) for j in joints]
    return "\n".join(head + mats + body + ["</robot>", ""])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0], formatter_class=HelpFormatter)
    ap.add_argument("json", nargs="?", default=DEFAULT_JSON, help="pepper_kinematics.json")
    ap.add_argument("-o", "--out", default=str(DEFAULT_OUT), help="output URDF path")
    args = ap.parse_args(argv)
    ref = json.loads(Path(args.json).read_text())
    text = make_urdf(ref, args.json)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out} ({len(text)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
