"""The Franka Panda, from one URDF, for both MuJoCo and Pinocchio.

The URDF of the ``example-robot-data`` package is rewritten once into a cache
directory: mesh paths become absolute and the two finger joints become fixed
(the paper's arm never grasps). That single file is what Pinocchio loads and
what MuJoCo compiles; the MJCF MuJoCo saves from it contains ``<frame>``
elements that ``dm_control.mjcf`` rejects, so :func:`panda_mjcf_path` folds
every frame's pose into its children before saving.

Frames and names:
    joints      ``panda_joint1`` .. ``panda_joint7``
    end effector ``panda_hand_tcp`` (Pinocchio frame) == MJCF site ``ee_site``,
                 0.107 + 0.1034 m along link 7's z axis, yawed by -pi/4.
"""

from __future__ import annotations

import functools
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))
EE_FRAME = "panda_hand_tcp"
EE_SITE = "ee_site"
LINK_NAMES = tuple(f"panda_link{i}" for i in range(1, 8))
# A comfortable, collision-free home posture (radians), the usual "ready" pose.
Q_HOME = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, np.pi / 4])
# TCP pose in the link-7 frame: panda_joint8 (z 0.107) + hand yaw (-pi/4) + tcp (z 0.1034).
_TCP_POS_IN_LINK7 = (0.0, 0.0, 0.107 + 0.1034)
_TCP_QUAT_IN_LINK7 = (np.cos(-np.pi / 8), 0.0, 0.0, np.sin(-np.pi / 8))


def _erd_share() -> Path:
    """The ``robots`` folder of the installed example-robot-data package."""
    import importlib.metadata as md

    dist = md.distribution("example-robot-data")
    for f in dist.files or ():
        s = str(f)
        if s.endswith("panda_description/urdf/panda.urdf"):
            return Path(dist.locate_file(f)).resolve().parents[2]
    raise FileNotFoundError(
        "example-robot-data is installed but has no panda_description/urdf/panda.urdf"
    )


def _cache_dir() -> Path:
    root = Path(os.environ.get("RMPL_CACHE", Path(tempfile.gettempdir()) / "rmpl-cache"))
    root.mkdir(parents=True, exist_ok=True)
    return root


@functools.cache
def panda_urdf_path() -> Path:
    """The project's Panda URDF: absolute mesh paths, fingers fixed."""
    robots = _erd_share()
    src = robots / "panda_description" / "urdf" / "panda.urdf"
    txt = src.read_text()
    txt = txt.replace("package://example-robot-data/robots/", f"{robots}/")
    txt = re.sub(r'(<joint name="panda_finger_joint\d" type=")prismatic', r"\1fixed", txt)
    out = _cache_dir() / "panda_fixed_fingers.urdf"
    if not out.exists() or out.read_text() != txt:
        tmp = out.with_suffix(f".{os.getpid()}.tmp")  # per process: parallel jobs share the cache
        tmp.write_text(txt)
        tmp.replace(out)
    return out


def _fold_frames(parent: ET.Element) -> None:
    """Replace every ``<frame pos quat>`` below ``parent`` by its children, poses composed."""
    import mujoco

    for child in list(parent):
        if child.tag == "frame":
            _fold_frames(child)  # inner frames first: child now holds only non-frame elements
            fpos = np.array([float(v) for v in child.get("pos", "0 0 0").split()])
            fquat = np.array([float(v) for v in child.get("quat", "1 0 0 0").split()])
            idx = list(parent).index(child)
            parent.remove(child)
            for k, sub in enumerate(list(child)):
                pos = np.array([float(v) for v in sub.get("pos", "0 0 0").split()])
                quat = np.array([float(v) for v in sub.get("quat", "1 0 0 0").split()])
                rpos = np.zeros(3)
                mujoco.mju_rotVecQuat(rpos, pos, fquat)
                nquat = np.zeros(4)
                mujoco.mju_mulQuat(nquat, fquat, quat)
                sub.set("pos", " ".join(f"{v:.9g}" for v in fpos + rpos))
                sub.set("quat", " ".join(f"{v:.9g}" for v in nquat))
                parent.insert(idx + k, sub)
        else:
            _fold_frames(child)


@functools.cache
def panda_mjcf_path() -> Path:
    """An MJCF of the Panda that ``dm_control.mjcf.from_path`` accepts.

    Collision meshes only, no ``<frame>``, an ``ee_site`` at the TCP, motor
    actuators with the URDF's effort limits, and the robot's own geoms in
    collision class ``contype=2, conaffinity=0`` (no self-collision; obstacles
    opt in with ``conaffinity=2``).
    """
    import mujoco

    urdf = panda_urdf_path().read_text()
    urdf = urdf.replace(
        '<robot name="panda">',
        '<robot name="panda"><mujoco><compiler strippath="false" discardvisual="true" '
        'fusestatic="false"/></mujoco>',
        1,
    )
    cache = _cache_dir()
    # Intermediate files are per process and the result is renamed into place, so parallel jobs
    # (a joblib sweep) never read each other's half-written files.
    pid = os.getpid()
    tmp_urdf = cache / f"panda_for_mujoco.{pid}.urdf"
    tmp_urdf.write_text(urdf)
    model = mujoco.MjModel.from_xml_path(str(tmp_urdf))
    raw = cache / f"panda_raw.{pid}.xml"
    mujoco.mj_saveLastXML(str(raw), model)
    tree = ET.parse(raw)
    tmp_urdf.unlink(missing_ok=True)
    raw.unlink(missing_ok=True)
    root = tree.getroot()
    _fold_frames(root)
    world = root.find("worldbody")
    # Base link geom sits in the worldbody: wrap it in a named body so it belongs to the robot.
    base = ET.Element("body", {"name": "panda_link0"})
    for g in [e for e in world if e.tag == "geom"]:
        world.remove(g)
        base.append(g)
    world.insert(0, base)
    for body in root.iter("body"):
        for i, g in enumerate(e for e in body if e.tag == "geom"):
            g.set("name", f"{body.get('name')}_geom{i}")
            g.set("contype", "2")
            g.set("conaffinity", "0")
            g.set("group", "2")
            g.set("rgba", "0.92 0.92 0.95 1")
    link7 = next(b for b in root.iter("body") if b.get("name") == "panda_link7")
    ET.SubElement(
        link7,
        "site",
        {
            "name": EE_SITE,
            "pos": " ".join(map(str, _TCP_POS_IN_LINK7)),
            "quat": " ".join(f"{v:.9g}" for v in _TCP_QUAT_IN_LINK7),
            "size": "0.01",
            "rgba": "0 0 1 0",
        },
    )
    act = ET.SubElement(root, "actuator")
    limits = joint_limits()
    for name, tau in zip(JOINT_NAMES, limits.tau_max):
        ET.SubElement(
            act,
            "motor",
            {
                "name": f"{name}_motor",
                "joint": name,
                "ctrlrange": f"{-tau} {tau}",
                "ctrllimited": "true",
            },
        )
    # frictionloss/armature are left as the URDF gives them (none); damping from the URDF.
    out = cache / "panda.xml"
    tmp = out.with_suffix(f".{pid}.tmp.xml")
    tree.write(tmp)
    tmp.replace(out)
    return out


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of the 7 arm joints, from the URDF (radians, rad/s, N m)."""

    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    tau_max: np.ndarray


@functools.cache
def joint_limits() -> JointLimits:
    root = ET.parse(panda_urdf_path()).getroot()
    lo, hi, vel, eff = [], [], [], []
    for name in JOINT_NAMES:
        j = next(e for e in root.iter("joint") if e.get("name") == name)
        lim = j.find("limit")
        lo.append(float(lim.get("lower")))
        hi.append(float(lim.get("upper")))
        vel.append(float(lim.get("velocity")))
        eff.append(float(lim.get("effort")))
    return JointLimits(*(np.asarray(v, dtype=np.float64) for v in (lo, hi, vel, eff)))


@functools.cache
def pinocchio_model():
    """Pinocchio model of the arm (7 dof, fingers fixed) built from the same URDF."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(panda_urdf_path()))
    if model.nq != 7:
        raise RuntimeError(f"expected a 7-dof Panda, the URDF gives nq={model.nq}")
    return model


def ee_frame_id() -> int:
    return pinocchio_model().getFrameId(EE_FRAME)
