"""Entities of the reach-avoid scene (dm_control composer).

``PandaArm``     the Panda of :mod:`rmpl.robot` (collision meshes, motors, ``ee_site``).
``Obstacle``     one static obstacle slot per shape: cuboid, sphere or cylinder, each with its
                 own procedural texture; resized and moved per episode through ``physics.bind``
                 (no recompile), parked far below the floor when unused.
``GoalMarker``   a red, visual-only sphere.
``Arena``        floor with a grey checker texture, one near-vertical directional light (casting
                 shadows with ``shadows=True``: a depth cue for the camera, ``env.shadows``),
                 the static front camera ``front`` (the paper's green block) and a third-person
                 camera ``side`` for videos.

Collision classes: robot geoms ``contype=2, conaffinity=0``; obstacles ``contype=0,
conaffinity=2``; everything else collides with nothing. So every contact MuJoCo reports is a
robot-obstacle contact, and the robot never collides with itself or the floor.
"""

from __future__ import annotations

import numpy as np
from dm_control import composer, mjcf

from rmpl import robot

SHAPES = ("cuboid", "sphere", "cylinder")
PARK_POS = np.array([0.0, 0.0, -10.0])

# Shape -> (MuJoCo geom type, texture kwargs, material rgba)
_TEXTURES = {
    "cuboid": dict(builtin="checker", rgb1=(0.1, 0.3, 0.9), rgb2=(0.95, 0.95, 0.95), mark="none"),
    "sphere": dict(builtin="gradient", rgb1=(1.0, 0.85, 0.1), rgb2=(0.1, 0.6, 0.15), mark="none"),
    "cylinder": dict(
        builtin="flat", rgb1=(0.55, 0.2, 0.7), rgb2=(0.1, 0.1, 0.1), mark="random", random=0.35
    ),
}
_GEOM = {"cuboid": "box", "sphere": "sphere", "cylinder": "cylinder"}


def look_at_xyaxes(pos, target, up=(0.0, 0.0, 1.0)) -> str:
    """MuJoCo ``xyaxes`` for a camera at ``pos`` looking at ``target`` (camera looks along -z)."""
    f = np.asarray(target, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    right = np.cross(f, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, f)
    return " ".join(f"{v:.6f}" for v in (*right, *cam_up))


class PandaArm(composer.Entity):
    """The 7-dof Panda, fingers fixed."""

    def _build(self):
        self._mjcf_root = mjcf.from_path(str(robot.panda_mjcf_path()))
        self._mjcf_root.model = "panda"
        self.joints = [self._mjcf_root.find("joint", n) for n in robot.JOINT_NAMES]
        self.actuators = [self._mjcf_root.find("actuator", f"{n}_motor") for n in robot.JOINT_NAMES]
        self.ee_site = self._mjcf_root.find("site", robot.EE_SITE)
        self.geoms = [g for g in self._mjcf_root.find_all("geom")]

    @property
    def mjcf_model(self):
        return self._mjcf_root


class Obstacle(composer.Entity):
    """One obstacle of a fixed shape; size and pose are set per episode."""

    def _build(self, shape: str, name: str):
        if shape not in SHAPES:
            raise ValueError(f"unknown obstacle shape {shape!r}; allowed: {', '.join(SHAPES)}")
        self.shape = shape
        self._mjcf_root = mjcf.RootElement(model=name)
        tex = self._mjcf_root.asset.add(
            "texture", name="tex", type="2d", width=64, height=64, **_TEXTURES[shape]
        )
        mat = self._mjcf_root.asset.add("material", name="mat", texture=tex, texrepeat=(3, 3))
        self.body = self._mjcf_root.worldbody.add("body", name="body", pos=PARK_POS)
        size = {"cuboid": (0.05, 0.05, 0.05), "sphere": (0.05,), "cylinder": (0.05, 0.05)}[shape]
        self.geom = self.body.add(
            "geom",
            name="geom",
            type=_GEOM[shape],
            size=size,
            material=mat,
            contype=0,
            conaffinity=2,
            group=1,
        )

    @property
    def mjcf_model(self):
        return self._mjcf_root

    @staticmethod
    def half_extents(shape: str, size: np.ndarray) -> np.ndarray:
        """Axis-aligned half extents (x, y, z) of a geom of ``shape`` with MuJoCo ``size``."""
        if shape == "cuboid":
            return np.asarray(size[:3], float)
        if shape == "sphere":
            return np.full(3, size[0])
        return np.array([size[0], size[0], size[1]])

    def set_pose(self, physics, pos, size):
        """Move and resize (MuJoCo ``size`` convention); keeps the broad-phase bounds in sync."""
        g = physics.bind(self.geom)
        full = np.zeros(3)
        full[: len(size)] = size
        g.size = full
        he = self.half_extents(self.shape, full)
        g.rbound = float(np.linalg.norm(he)) if self.shape != "sphere" else float(full[0])
        physics.model.geom_aabb[g.element_id] = np.concatenate([np.zeros(3), he])
        physics.bind(self.body).pos = pos

    def park(self, physics):
        physics.bind(self.body).pos = PARK_POS


class GoalMarker(composer.Entity):
    RADIUS = 0.035  # m, the red sphere the camera sees

    def _build(self, radius: float = RADIUS):
        self._mjcf_root = mjcf.RootElement(model="goal")
        self.body = self._mjcf_root.worldbody.add("body", name="body", pos=(0.5, 0.0, 0.4))
        self.body.add(
            "geom", name="geom", type="sphere", size=(radius,), rgba=(1.0, 0.0, 0.0, 1.0),
            contype=0, conaffinity=0, group=1,
        )  # fmt: skip

    @property
    def mjcf_model(self):
        return self._mjcf_root


class Arena(composer.Entity):
    """Floor, light and cameras."""

    FRONT_CAM_POS = (1.2, 0.0, 1.05)
    FRONT_CAM_TARGET = (0.45, 0.0, 0.3)
    FRONT_CAM_FOVY = 60.0  # looks down on the whole goal workspace (y = +-0.4 m)
    SIDE_CAM_POS = (0.9, -1.3, 1.0)
    SIDE_CAM_TARGET = (0.4, 0.0, 0.35)

    SUN_DIR = (
        0.2,
        0.1,
        -1.0,
    )  # the light's direction; a point p casts its shadow at p - p_z d / d_z
    SHADOW_MAP = 256  # px; 64x64 frames cost ~3 ms with shadows against ~1 ms without (one core)

    def _build(self, shadows: bool = False):
        root = mjcf.RootElement(model="arena")
        root.visual.quality.shadowsize = self.SHADOW_MAP if shadows else 0
        root.visual.quality.offsamples = 0
        getattr(root.visual, "global").offwidth = 640
        getattr(root.visual, "global").offheight = 480
        root.visual.headlight.ambient = (0.45, 0.45, 0.45)
        root.visual.headlight.diffuse = (0.35, 0.35, 0.35)
        tex = root.asset.add(
            "texture", name="floor_tex", type="2d", builtin="checker",
            rgb1=(0.55, 0.55, 0.55), rgb2=(0.45, 0.45, 0.45), width=128, height=128,
        )  # fmt: skip
        mat = root.asset.add("material", name="floor_mat", texture=tex, texrepeat=(8, 8))
        root.worldbody.add(
            "geom",
            name="floor",
            type="plane",
            size=(3, 3, 0.1),
            material=mat,
            contype=0,
            conaffinity=0,
        )
        root.worldbody.add(
            "light", name="sun", directional=True, castshadow=shadows, pos=(0, 0, 3), dir=self.SUN_DIR,
            diffuse=(0.5, 0.5, 0.5),
        )  # fmt: skip
        root.worldbody.add(
            "camera", name="front", pos=self.FRONT_CAM_POS, fovy=self.FRONT_CAM_FOVY,
            xyaxes=look_at_xyaxes(self.FRONT_CAM_POS, self.FRONT_CAM_TARGET),
        )  # fmt: skip
        root.worldbody.add(
            "camera", name="side", pos=self.SIDE_CAM_POS, fovy=55,
            xyaxes=look_at_xyaxes(self.SIDE_CAM_POS, self.SIDE_CAM_TARGET),
        )  # fmt: skip
        self._mjcf_root = root

    @property
    def mjcf_model(self):
        return self._mjcf_root
