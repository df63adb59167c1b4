"""The simulated robot's URDF: the one robot description, plus the plant mismatch and the needle.

PyBullet loads `Robot.urdf_text` (the same text Pinocchio reads) with deliberate changes: masses and
inertias times `mass_scale`; the revolute joints made limitless so a run that leaves a joint limit
can be seen and stopped (PyBullet would otherwise hold it at a hard stop); a `needle` link fixed at
the jaw tip carrying the needle's drawing and the optional payload; the tissue block and trocar drawn
on the base; and the links on fixed joints folded into their parents (same dynamics, fewer links).
"""

from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

NEEDLE_LINK = "needle"
NEEDLE_MASS_KG = 1e-9  # the needle itself (a stand-in: far below anything the dynamics could show)
NEEDLE_WIRE_RADIUS_M = 3e-4  # drawn thickness of the needle
TISSUE_SIZE_M = (0.08, 0.08, 0.012)  # drawn block: 80 x 80 mm, 12 mm thick
TISSUE_RGBA = (0.86, 0.55, 0.52, 1.0)
TROCAR_RGBA = (0.85, 0.1, 0.1, 1.0)
TROCAR_RING_M = (0.012, 0.003)  # drawn trocar: radius, thickness
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _fmt(x: float) -> str:
    return repr(float(x))


def scale_inertials(root: ET.Element, mass_scale: float) -> None:
    """Every link's mass and inertia times mass_scale (COM positions unchanged)."""
    for inertial in root.iter("inertial"):
        mass = inertial.find("mass")
        if mass is not None:
            mass.set("value", _fmt(float(mass.get("value", "0")) * mass_scale))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key in _INERTIA_KEYS:
                if key in inertia.attrib:
                    inertia.set(key, _fmt(float(inertia.get(key)) * mass_scale))


def remove_hard_stops(root: ET.Element) -> None:
    """Revolute joints as continuous: PyBullet builds no limit constraint for them.

    Effort and velocity limits stay in the text; the run itself watches the position limits.
    """
    for joint in root.iter("joint"):
        if joint.get("type") == "revolute":
            joint.set("type", "continuous")


def _rpy_z_to(direction: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a frame whose z axis points along `direction`."""
    # Rz(yaw) Ry(pitch) maps z to (cos yaw sin pitch, sin yaw sin pitch, cos pitch) (URDF rpy is
    # extrinsic x-y-z, R = Rz(y) Ry(p) Rx(r)); roll about the cylinder's own axis does not matter.
    dx, dy, dz = (direction / np.linalg.norm(direction)).tolist()
    return 0.0, math.atan2(math.hypot(dx, dy), dz), math.atan2(dy, dx)


def add_needle(root: ET.Element, points_in_jaw: np.ndarray, payload_kg: float, parent: str = "jaw_tip") -> None:
    """A rigid `needle` link fixed to `parent` (the jaw frame), drawn as cylinders along its arc.

    Its mass is the payload (a point mass at the jaw tip) or a negligible NEEDLE_MASS_KG.
    """
    mass = max(payload_kg, NEEDLE_MASS_KG)
    joint = ET.SubElement(root, "joint", name=f"{NEEDLE_LINK}_joint", type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=NEEDLE_LINK)
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    link = ET.SubElement(root, "link", name=NEEDLE_LINK)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_fmt(mass))
    i0 = _fmt(mass * 1e-8)  # a point mass; a tiny positive inertia keeps the solver well posed
    ET.SubElement(inertial, "inertia", ixx=i0, ixy="0", ixz="0", iyy=i0, iyz="0", izz=i0)
    for a, b in itertools.pairwise(points_in_jaw):
        seg = b - a
        length = float(np.linalg.norm(seg))
        if length < 1e-9:
            continue
        mid = 0.5 * (a + b)
        visual = ET.SubElement(link, "visual")
        ET.SubElement(visual, "origin", xyz=" ".join(_fmt(v) for v in mid),
                      rpy=" ".join(_fmt(v) for v in _rpy_z_to(seg)))
        geom = ET.SubElement(visual, "geometry")
        ET.SubElement(geom, "cylinder", radius=_fmt(NEEDLE_WIRE_RADIUS_M), length=_fmt(length * 1.05))
        material = ET.SubElement(visual, "material", name="needle_steel")
        ET.SubElement(material, "color", rgba="0.15 0.15 0.18 1")


def _visual(link: ET.Element, xyz: np.ndarray, rpy: tuple[float, float, float], shape: str,
            rgba: tuple[float, ...], **size: str) -> None:
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz=" ".join(_fmt(v) for v in xyz), rpy=" ".join(_fmt(v) for v in rpy))
    ET.SubElement(ET.SubElement(visual, "geometry"), shape, **size)
    material = ET.SubElement(visual, "material", name=f"scene_{shape}")
    ET.SubElement(material, "color", rgba=" ".join(_fmt(v) for v in rgba))


def add_scene(root: ET.Element, tissue_point: np.ndarray, tissue_normal: np.ndarray, trocar: np.ndarray,
              base: str = "link_0") -> None:
    """The tissue block and the trocar, drawn on the fixed base link (its frame is the world frame).

    Visual only: the needle passes through the block; the tissue's forces on it come from the
    needle-tissue model (`sim.contact`), not from PyBullet contacts.
    As part of the robot they cost nothing per step, where extra bodies would.
    """
    link = root.find(f"./link[@name='{base}']")
    if link is None:
        raise ValueError(f"URDF has no base link '{base}'")
    n = tissue_normal / np.linalg.norm(tissue_normal)
    thickness = TISSUE_SIZE_M[2]
    _visual(link, tissue_point - 0.5 * thickness * n, _rpy_z_to(n), "box", TISSUE_RGBA,
            size=" ".join(_fmt(v) for v in TISSUE_SIZE_M))
    # The trocar as a ring around the shaft (a thin wide disc in the tissue's plane): a sphere at the trocar
    # would sit inside the 8 mm shaft, hidden.
    _visual(link, trocar, _rpy_z_to(n), "cylinder", TROCAR_RGBA, radius=_fmt(TROCAR_RING_M[0]),
            length=_fmt(TROCAR_RING_M[1]))


def _placement(el: ET.Element | None) -> pin.SE3:
    """The placement of a URDF <origin> (identity when absent); rpy is extrinsic x-y-z: R = Rz(y) Ry(p) Rx(r)."""
    if el is None:
        return pin.SE3.Identity()
    xyz = np.array([float(v) for v in el.get("xyz", "0 0 0").split()])
    r, p, y = (float(v) for v in el.get("rpy", "0 0 0").split())
    return pin.SE3(pin.rpy.rpyToMatrix(r, p, y), xyz)


def _set_origin(el: ET.Element, M: pin.SE3) -> None:
    origin = el.find("origin")
    if origin is None:
        origin = ET.Element("origin")
        el.insert(0, origin)
    origin.set("xyz", " ".join(_fmt(v) for v in M.translation))
    origin.set("rpy", " ".join(_fmt(v) for v in pin.rpy.matrixToRpy(M.rotation)))


def _inertial(link: ET.Element, M_link: pin.SE3) -> pin.Inertia:
    """A link's spatial inertia (mass, COM, inertia about the COM) in the frame M_link maps its own frame into."""
    el = link.find("inertial")
    if el is None:
        return pin.Inertia.Zero()
    mass = float(el.find("mass").get("value"))
    a = {k: float(el.find("inertia").get(k, "0")) for k in _INERTIA_KEYS}
    I = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]])
    return (M_link * _placement(el.find("origin"))).act(pin.Inertia(mass, np.zeros(3), I))


def _write_inertial(link: ET.Element, Y: pin.Inertia) -> None:
    old = link.find("inertial")
    if old is not None:
        link.remove(old)
    I = Y.inertia
    el = ET.Element("inertial")
    ET.SubElement(el, "origin", xyz=" ".join(_fmt(v) for v in Y.lever), rpy="0 0 0")
    ET.SubElement(el, "mass", value=_fmt(Y.mass))
    ET.SubElement(el, "inertia", ixx=_fmt(I[0, 0]), ixy=_fmt(I[0, 1]), ixz=_fmt(I[0, 2]), iyy=_fmt(I[1, 1]),
                  iyz=_fmt(I[1, 2]), izz=_fmt(I[2, 2]))
    link.insert(0, el)


def merge_fixed_links(root: ET.Element) -> None:
    """Fold every link hanging on a fixed joint into its parent (masses, visuals, child joints).

    The same rigid bodies with fewer links: PyBullet's Featherstone step costs per link, and its own
    URDF_MERGE_FIXED_LINKS gets the combined inertia wrong (tests/test_dynamics.py compares both
    models' inverse dynamics). Inertias combine by the parallel-axis theorem about the joint COM (the sum of
    Pinocchio's spatial inertias, each moved into the parent frame by `SE3.act`).
    """
    links = {link.get("name"): link for link in root.findall("link")}
    while True:
        fixed = next((j for j in root.findall("joint") if j.get("type") == "fixed"), None)
        if fixed is None:
            return
        parent, child = links[fixed.find("parent").get("link")], links[fixed.find("child").get("link")]
        M = _placement(fixed.find("origin"))
        _write_inertial(parent, _inertial(parent, pin.SE3.Identity()) + _inertial(child, M))
        for tag in ("visual", "collision"):
            for el in child.findall(tag):
                _set_origin(el, M * _placement(el.find("origin")))
                parent.append(el)
        for joint in root.findall("joint"):
            if joint.find("parent").get("link") == child.get("name"):
                joint.find("parent").set("link", parent.get("name"))
                _set_origin(joint, M * _placement(joint.find("origin")))
        root.remove(fixed)
        root.remove(child)
        del links[child.get("name")]


def plant_urdf(urdf_text: str, mass_scale: float, payload_kg: float, needle_points_in_jaw: np.ndarray,
               scene: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> str:
    """URDF text of the simulated plant (see the module docstring); scene = (tissue point, normal, trocar)."""
    root = ET.fromstring(urdf_text)
    if not math.isclose(mass_scale, 1.0):
        scale_inertials(root, mass_scale)
    remove_hard_stops(root)
    add_needle(root, needle_points_in_jaw, payload_kg)
    if scene is not None:
        add_scene(root, *scene)
    merge_fixed_links(root)
    ET.indent(root)  # PyBullet's URDF reader garbles lines longer than a few kB
    return ET.tostring(root, encoding="unicode")
